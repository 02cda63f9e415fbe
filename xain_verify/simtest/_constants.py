"""Keep hypothesis's "local constants" out of the search's draws.

Hypothesis (6.155) draws, with probability 0.05 per number (0.15 per float),
a constant from a pool, half the time from the literals it harvested from the
source of every imported module outside site-packages, the stdlib and tests
(``_get_local_constants`` in ``hypothesis/internal/conjecture/providers.py``).
That pool depends on which modules happen to be imported, on the install mode
(an editable checkout counts as local, a wheel does not) and on any unrelated
literal anywhere in the code, so the same ``--seed`` drew different worlds.
:func:`no_local_constants` swaps the pool for an empty one while the search
runs; the global pool (fixed per hypothesis version) stays.

It touches hypothesis internals, hence the pinned version range in
``pyproject.toml`` and :func:`check_internals`, which raises
:class:`HypothesisInternalsChanged` before a search rather than letting the
draws drift silently (``tests/simtest/test_simtest_determinism.py`` also checks
that the override still has its effect).
"""

from __future__ import annotations

import functools
from contextlib import contextmanager

import hypothesis
from hypothesis.internal.conjecture import providers as _providers

__all__ = ["HypothesisInternalsChanged", "check_internals", "no_local_constants"]


class HypothesisInternalsChanged(RuntimeError):
    """The hypothesis internals that :func:`no_local_constants` patches are not as expected."""


def check_internals() -> None:
    """Raise :class:`HypothesisInternalsChanged` unless the patched names are as in 6.155."""
    lazy = _providers.HypothesisProvider.__dict__.get("_local_constants")
    ok = (
        callable(getattr(_providers, "_get_local_constants", None))
        and isinstance(lazy, functools.cached_property)
        and callable(getattr(_providers, "Constants", None))
        and callable(getattr(getattr(_providers, "CONSTANTS_CACHE", None), "cache", {}).clear)
    )
    if not ok:
        raise HypothesisInternalsChanged(
            f"hypothesis {hypothesis.__version__} no longer has the local-constant pool "
            "xain-verify switches off (providers._get_local_constants, CONSTANTS_CACHE); "
            "simtest seeds would not be reproducible. Install the range pinned in "
            "pyproject.toml, or update xain_verify/simtest/_constants.py."
        )


@contextmanager
def no_local_constants():
    """Within the block, hypothesis draws no constants harvested from local modules.

    Not thread-safe (it swaps a module attribute); the search runs hypothesis in
    one thread. The constant cache is cleared on entry and exit, since its
    entries hold the local constants allowed for each kind of draw.
    """
    check_internals()
    original = _providers._get_local_constants
    empty = _providers.Constants()
    _providers._get_local_constants = lambda: empty
    _providers.CONSTANTS_CACHE.cache.clear()
    try:
        yield
    finally:
        _providers._get_local_constants = original
        _providers.CONSTANTS_CACHE.cache.clear()
