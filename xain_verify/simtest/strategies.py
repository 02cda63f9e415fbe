"""Hypothesis strategies for simulated worlds (public; use them with ``@given``).

::

    from hypothesis import given
    from xain_verify.simtest import check_world
    from xain_verify.simtest.strategies import worlds

    @given(worlds(obstacles=(0, 4)))
    def test_policy_is_safe(policy, world):
        check_world(policy, world, properties=["no-collision"])
"""

from ._strategies import InvalidArgument, scenario_worlds, worlds

__all__ = ["InvalidArgument", "scenario_worlds", "worlds"]
