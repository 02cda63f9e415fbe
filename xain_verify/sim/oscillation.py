"""Detecting where a tree oscillates: the paper's Algorithm 3 (Detect Oscillation Nodes).

:func:`detect_oscillation` runs a tree for ``n_e`` episodes through the one
rollout path and, for every leaf, collects the states visited inside and
outside oscillation. The repair step (Algorithm 4) then gives a leaf whose
visits all oscillate the slower variant of its action, or splits it on the
test that best separates the two sets.

Rule (after the paper, offline): at each step ``t`` the history ``H_t`` is
the last ``window`` steps (fewer at the start of an episode). ``H_t`` is
oscillating when the detector flags a pattern that lies wholly inside it:

- ``"window5"``: a flagged window-5 action pattern
  (:func:`~xain_verify.sim.metrics.oscillation_flags`; needs ``window >= 5``);
- ``"dither"``: a run of at least three reversals in a row, i.e. left/right
  alternation (:func:`~xain_verify.sim.metrics.dither_steps`);
- ``"both"``: either.

Every state of an oscillating history is *inside* oscillation; every other
visited state is *outside*. The paper's online loop adds a state to the
outside set at its own step and to the inside set again once a later
history that contains it is flagged; here each visited state is in exactly
one of the two sets, so that a split can separate them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InputError
from .metrics import (
    DITHER_MIN_REVERSALS,
    OSCILLATION_WINDOW,
    Trajectory,
    dither_steps,
    oscillation_flags,
    reversal_steps,
    turn_signs,
)

__all__ = ["OscillationVisits", "detect_oscillation", "steps_in_oscillating_histories"]

DETECTORS = ("window5", "dither", "both")


@dataclass
class OscillationVisits:
    """What :func:`detect_oscillation` found.

    Attributes
    ----------
    flagged : list of int
        Leaf ids with at least one state inside oscillation (the paper's N), sorted.
    inside, outside : dict of int to ndarray of shape (k, n_features)
        Per leaf id, the float32 states visited inside oscillation (O_C) and
        outside it (O_X); every visited leaf has both keys, possibly with
        zero rows.
    trajectories : list of Trajectory
        The episodes, with their states.
    """

    flagged: list[int]
    inside: dict[int, np.ndarray]
    outside: dict[int, np.ndarray]
    trajectories: list[Trajectory] = field(repr=False)


def steps_in_oscillating_histories(
    signs, *, window: int = OSCILLATION_WINDOW, detector: str = "window5"
):
    """Boolean mask of the steps inside some oscillating history of ``window`` steps.

    A flagged pattern spanning steps ``a..b`` makes every history ``H_t``
    with ``t - window < a`` and ``t >= b`` oscillating; the union of those
    histories is ``b - window + 1 .. a + window - 1``.
    """
    if detector not in DETECTORS:
        raise InputError(f"unknown detector {detector!r}", fix=f"use one of {', '.join(DETECTORS)}")
    s = np.asarray(signs, int)
    spans = []  # (first, last) step of each flagged pattern
    if detector in ("window5", "both"):
        if window < OSCILLATION_WINDOW:
            raise InputError(
                f"the window-5 detector needs a window of at least {OSCILLATION_WINDOW}, "
                f"got {window}"
            )
        spans += [(k, k + OSCILLATION_WINDOW - 1) for k in np.flatnonzero(oscillation_flags(s))]
    if detector in ("dither", "both"):
        # Every DITHER_MIN_REVERSALS + 1 consecutive turns of a dither run (the
        # reversed turn and the reversals) is one pattern.
        turns = np.flatnonzero(dither_steps(s))
        rev = reversal_steps(s)
        n = DITHER_MIN_REVERSALS + 1
        for i in range(len(turns) - n + 1):
            group = turns[i : i + n]
            if rev[group[1:]].all():
                spans.append((int(group[0]), int(group[-1])))
    mask = np.zeros(len(s), bool)
    for a, b in spans:
        if b - a + 1 <= window:
            mask[max(0, b - window + 1) : a + window] = True
    return mask


def detect_oscillation(
    tree,
    *,
    scenarios,
    episodes: int,
    seed: int = 0,
    window: int = OSCILLATION_WINDOW,
    detector: str = "window5",
    backend: str = "fast",
    executor=None,
    **env_kwargs,
) -> OscillationVisits:
    """Algorithm 3: run ``tree`` and record, per leaf, the states inside and outside oscillation.

    Parameters
    ----------
    tree : TreePolicy
        Over the ``crowdnav`` schema.
    scenarios : list of str or Scenario
        ``episodes`` episodes are run in each (seeds ``seed, seed + 1, ...``).
    episodes : int
        Episodes per scenario (the paper's ``n_e``, 20 in its Table I run).
    window : int
        History length ``L`` (the paper's 5).
    detector : {"window5", "dither", "both"}
        See the module docstring.
    executor : Executor, optional
        Where the episodes run (:mod:`xain_verify.execute`; default this
        process); the visits do not depend on it.

    Returns
    -------
    OscillationVisits
    """
    from . import load_world
    from .tasks import evaluate_all

    steps_in_oscillating_histories(
        [], window=window, detector=detector
    )  # validate before any episode
    if episodes < 1:
        raise InputError(f"episodes must be at least 1, got {episodes}")
    worlds = {}
    for s in scenarios:  # a world named twice runs once: its episodes are the same
        world = load_world(s)[1]
        worlds.setdefault(world.name, world)
    runs = evaluate_all(
        {"tree": tree},
        list(worlds.values()),
        episodes=episodes,
        seed=seed,
        backend=backend,
        executor=executor,
        record=True,
        **env_kwargs,
    )
    trajectories = [t for s in scenarios for t in runs[load_world(s)[1].name]["tree"].trajectories]
    inside: dict[int, list] = {}
    outside: dict[int, list] = {}
    for t in trajectories:
        if not t.length:
            continue
        mask = steps_in_oscillating_histories(
            turn_signs(t.actions, tree.schema), window=window, detector=detector
        )
        leaves = tree.apply(t.states)
        for leaf in np.unique(leaves):
            here = leaves == leaf
            inside.setdefault(int(leaf), []).append(t.states[here & mask])
            outside.setdefault(int(leaf), []).append(t.states[here & ~mask])
    n = tree.schema.n_features

    def stack(parts):
        return {
            k: np.concatenate(v) if v else np.zeros((0, n), np.float32) for k, v in parts.items()
        }

    inside_s, outside_s = stack(inside), stack(outside)
    flagged = sorted(k for k, v in inside_s.items() if len(v))
    return OscillationVisits(flagged, inside_s, outside_s, trajectories)
