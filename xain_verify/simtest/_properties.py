"""Properties of one episode, and running a policy in a drawn world.

A property is a named check of a :class:`~xain_verify.sim.metrics.Trajectory`
that returns None when the episode satisfies it, or a sentence saying how it
failed ("collides at step 41"). The metrics come from
:mod:`xain_verify.sim.metrics`, the definitions the ``eval`` table uses;
the episode comes from :func:`xain_verify.sim.evaluate.evaluate`, the path
``eval`` takes, so a world written as a scenario file fails ``eval`` the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..exceptions import InputError
from ..model import load_schema
from ..sim import metrics

__all__ = ["PROPERTIES", "Property", "PropertyFailure", "check_world", "failures", "run_world"]


@dataclass(frozen=True)
class Property:
    """A named episode check; ``check(trajectory) -> None | str`` (the failure)."""

    name: str
    description: str
    check: Callable


def _no_collision(t) -> str | None:
    return f"collides at step {t.length}" if t.event == "collision" else None


def _no_freeze(t) -> str | None:
    events = metrics.freeze_events(t)
    if not events:
        return None
    a, b = events[0]
    return f"freezes from step {a} for {b - a} steps ({(b - a) * t.dt:.1f} s)"


def _not_stuck(t) -> str | None:
    start = metrics.stuck_start(t)
    if start is None:
        return None
    return (
        f"stuck from step {start}: within {metrics.STUCK_RADIUS_M:g} m for the last "
        f"{metrics.STUCK_WINDOW_S:g} s without reaching the goal"
    )


def _no_oscillation(t) -> str | None:
    flags = metrics.oscillation_flags(metrics.turn_signs(t.actions, load_schema("crowdnav")))
    hits = flags.nonzero()[0]
    return f"oscillates at step {hits[0]} ({len(hits)} flagged windows)" if len(hits) else None


def _reaches_goal(t) -> str | None:
    if t.event == "goal":
        return None
    return f"does not reach the goal within {t.length} steps (ends in {t.event})"


#: The shipped properties, in the order they are checked and reported.
PROPERTIES: dict[str, Property] = {
    p.name: p
    for p in [
        Property("no-collision", "the episode does not end in a collision", _no_collision),
        Property(
            "no-freeze",
            "the robot never stands still for 2 s away from the goal (metrics.freeze_events)",
            _no_freeze,
        ),
        Property(
            "not-stuck",
            "the robot does not end the episode stuck: within 0.5 m for its last 10 s without "
            "reaching the goal (metrics.stuck_start)",
            _not_stuck,
        ),
        Property(
            "no-oscillation",
            "no window of five actions oscillates (metrics.oscillation_flags)",
            _no_oscillation,
        ),
        Property(
            "reaches-goal", "the robot reaches the goal within the step budget", _reaches_goal
        ),
    ]
}


def resolve_properties(names: Sequence[str] | None) -> list[Property]:
    """The named properties (all when ``names`` is empty or None)."""
    if not names:
        return list(PROPERTIES.values())
    unknown = [n for n in names if n not in PROPERTIES]
    if unknown:
        raise InputError(
            f"unknown property {unknown[0]!r}", fix=f"use one of {', '.join(PROPERTIES)}"
        )
    return [PROPERTIES[n] for n in dict.fromkeys(names)]


def run_world(policy, world, *, backend: str = "fast"):
    """One episode of ``policy`` in ``world``: its :class:`~xain_verify.sim.metrics.Trajectory`.

    The world's scenario has no random part, so the episode does not depend
    on the seed; it is run with seed 0, as ``eval --scenario FILE`` runs its first episode.
    """
    from ..sim.evaluate import evaluate

    result = evaluate(policy, scenario=world.to_scenario(), episodes=1, seed=0, backend=backend)
    return result.trajectories[0], result.layouts[0]


def failures(trajectory, properties: Sequence[Property]) -> dict[str, str]:
    """``{property name: how it failed}`` for the properties the episode breaks."""
    out = {}
    for p in properties:
        why = p.check(trajectory)
        if why is not None:
            out[p.name] = why
    return out


class PropertyFailure(AssertionError):
    """An episode broke a property; the message says which and how."""


def check_world(policy, world, *, properties: Sequence[str] | None = None, backend="fast"):
    """Run ``policy`` in ``world`` and raise :class:`PropertyFailure` if a property fails.

    For use in a test under ``@given(worlds())``; hypothesis then shrinks the
    failing world. Returns the trajectory when every property holds.
    """
    trajectory, _ = run_world(policy, world, backend=backend)
    broken = failures(trajectory, resolve_properties(properties))
    if broken:
        raise PropertyFailure("; ".join(f"{k}: {v}" for k, v in broken.items()))
    return trajectory
