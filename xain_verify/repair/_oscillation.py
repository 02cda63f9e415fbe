"""The paper's oscillation fix (Algorithm 4, Alleviate Oscillation Nodes), re-verified.

:func:`fix_oscillation` runs the tree in the world and records, per leaf, the
states visited inside and outside oscillation
(:func:`~xain_verify.sim.oscillation.detect_oscillation`, Algorithm 3), then
rewrites every flagged leaf (:func:`alleviate_oscillation`):

- **Whole leaf.** A leaf whose recorded visits all oscillate (no state
  outside), or every flagged leaf when ``z`` is set (the paper's Table-I run),
  gets the slower variant of its action.
- **Split.** Otherwise the leaf becomes a test ``x[f] <= t`` on the single
  feature and threshold that best separate its oscillating states from the
  others (least weighted Gini impurity over the recorded states, ties to the
  lowest feature and threshold). The side holding the larger share of
  oscillating states gets the slower action, the other side keeps the leaf's
  own action. ``t`` is the largest float32 value at or below the midpoint of
  the two recorded values it falls between (:func:`xain_verify._float32.floor`),
  so with the tree's own ``x <= t`` routing every recorded state goes to the
  side the counts were made for. Where no test separates the recorded states
  (all identical on every feature), the whole leaf is slowed when most of its
  visits oscillate and left alone otherwise.

Slower variant
    The action whose schema tags are the leaf action's tags plus ``slow``
    (``forward-left`` -> ``slow-forward-left``, ``rotate-right`` ->
    ``slow-rotate-right``). An action with no such variant (``forward``,
    ``stop``: the ``crowdnav`` schema has no slow forward) or one that is
    already slow is left as it is, and the leaf is reported under ``skipped``:
    a straight action has turn sign 0, so it never drives the turn pattern
    the detector flags.

Re-verification
    The slowed tree then goes through :func:`~xain_verify.repair.fix` against
    every applicable spec, like any repair: the spec repairs run on whatever
    is violated (a violation a slow action opens, or one the input tree
    already had) to a fixed point, and the result is certified only when
    every spec is. Node ids are stable, so the oscillation changes and the
    spec changes name nodes of the output tree; its provenance records the
    input tree's hash, the detection settings, and every change.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .. import _float32
from ..exceptions import ExitCode, InputError
from ..model import Change, Split, TreePolicy, edit
from ._fix import FixResult, _summary, fix

__all__ = [
    "OscillationFixResult",
    "OscillationPlan",
    "alleviate_oscillation",
    "best_split",
    "fix_oscillation",
    "observation_worlds",
    "slow_variant",
]


def slow_variant(schema, action: int) -> int | None:
    """The action with the tags of ``action`` plus ``slow``, or None (none, or already slow)."""
    tags = schema.actions[int(action)].tags
    if "slow" in tags:
        return None
    want = tags | {"slow"}
    for a in schema.actions:
        if a.tags == want:
            return a.index
    return None


def best_split(inside: np.ndarray, outside: np.ndarray):
    """The axis-aligned test that best separates ``inside`` from ``outside`` states.

    Parameters
    ----------
    inside, outside : ndarray of shape (k, n_features), float32
        Both non-empty.

    Returns
    -------
    (feature, threshold, impurity) or None
        ``threshold`` is float32-exact and lies in ``[a, b)`` for the two
        consecutive recorded values ``a < b`` it separates; ``impurity`` is the
        split's weighted Gini impurity. None when no test lowers the impurity
        (the recorded states cannot be told apart).
    """
    X = np.concatenate([inside, outside]).astype(np.float32)
    y = np.concatenate([np.ones(len(inside)), np.zeros(len(outside))])
    n = len(y)
    order = np.argsort(X, axis=0, kind="stable")
    V = np.take_along_axis(X, order, axis=0)
    cum = np.cumsum(y[order], axis=0)[:-1]  # inside states among the first k+1
    nl = np.arange(1, n)[:, None].astype(float)
    nr = n - nl
    pl, pr = cum / nl, (y.sum() - cum) / nr
    gini = (nl * 2 * pl * (1 - pl) + nr * 2 * pr * (1 - pr)) / n
    gini[V[:-1] == V[1:]] = np.inf  # no threshold between equal values
    p = y.mean()
    if not np.isfinite(gini).any() or gini.min() >= 2 * p * (1 - p) - 1e-12:
        return None
    # argmin over features first (column-major flat order): lowest feature, then threshold.
    k, f = np.unravel_index(int(np.argmin(gini.T.ravel())), gini.T.shape)[::-1]
    a, b = V[k, f], V[k + 1, f]
    t = _float32.floor((Fraction(float(a)) + Fraction(float(b))) / 2)
    assert np.float32(a) <= t < np.float32(b)
    return int(f), float(t), float(gini[k, f])


@dataclass
class OscillationPlan:
    """What :func:`alleviate_oscillation` did.

    Attributes
    ----------
    tree : TreePolicy
        The tree with the oscillation changes (provenance: parent hash, changes).
    changes : list of dict
        One per rewritten leaf: ``leaf``, ``old_action``, ``new``, ``how``
        (``"whole leaf"`` or ``"split"``), ``inside``/``outside`` (recorded
        states), and for a split ``feature``, ``threshold`` and ``routed``:
        recorded ``inside``/``outside`` states on the ``slow`` and ``kept``
        sides.
    skipped : list of dict
        Flagged leaves left alone, with the reason.
    """

    tree: TreePolicy
    changes: list
    skipped: list


def alleviate_oscillation(tree: TreePolicy, visits, *, z: bool = False) -> OscillationPlan:
    """Algorithm 4 on recorded visits; see the module docstring.

    Parameters
    ----------
    tree : TreePolicy
    visits : OscillationVisits
        From :func:`~xain_verify.sim.oscillation.detect_oscillation` on ``tree``
        (or hand-made: ``flagged``, ``inside``, ``outside``).
    z : bool, default=False
        Slow every flagged leaf whole (the paper's ``z``).
    """
    schema = tree.schema
    changes, records, skipped = [], [], []
    for leaf in visits.flagged:
        leaf = int(leaf)
        old = int(tree.action[leaf])
        inside = np.asarray(visits.inside[leaf], np.float32)
        outside = np.asarray(visits.outside.get(leaf, inside[:0]), np.float32)
        slow = slow_variant(schema, old)
        rec = {"leaf": leaf, "inside": len(inside), "outside": len(outside)}
        if slow is None:
            why = "already slow" if "slow" in schema.actions[old].tags else "no slow variant"
            skipped.append({**rec, "action": schema.action_names[old], "reason": why})
            continue
        split = None if (z or not len(outside)) else best_split(inside, outside)
        if split is None:
            if len(outside) and not z and len(inside) * 2 < len(inside) + len(outside):
                skipped.append(
                    {
                        **rec,
                        "action": schema.action_names[old],
                        "reason": "no test separates "
                        "the recorded states and most visits do not oscillate",
                    }
                )
                continue
            changes.append(Change(leaf, slow))
            records.append({**rec, "how": "whole leaf"})
            continue
        f, t, impurity = split
        ins_left = int((inside[:, f] <= t).sum())
        out_left = int((outside[:, f] <= t).sum())
        # The slow side: the larger share of oscillating states.
        left_share = ins_left / max(ins_left + out_left, 1)
        right_share = (len(inside) - ins_left) / max(
            len(inside) + len(outside) - ins_left - out_left, 1
        )
        slow_left = left_share >= right_share
        sub = Split(f, t, slow, old) if slow_left else Split(f, t, old, slow)
        on_slow = (
            (ins_left, out_left) if slow_left else (len(inside) - ins_left, len(outside) - out_left)
        )
        changes.append(Change(leaf, sub))
        records.append(
            {
                **rec,
                "how": "split",
                "feature": schema.feature_names[f],
                "threshold": t,
                "gini": impurity,
                "slow_side": "left" if slow_left else "right",
                "routed": {
                    "slow": {"inside": on_slow[0], "outside": on_slow[1]},
                    "kept": {
                        "inside": len(inside) - on_slow[0],
                        "outside": len(outside) - on_slow[1],
                    },
                },
            }
        )
    new = edit(tree, changes, method="oscillation-fix")
    for rec, entry in zip(records, new.provenance["changes"], strict=True):
        rec["old_action"], rec["new"] = entry["old_action"], entry["new"]
    return OscillationPlan(new, records, skipped)


@dataclass
class OscillationFixResult(FixResult):
    """A :class:`~xain_verify.repair.FixResult` with ``oscillation``: the detection record.

    ``oscillation`` holds the scenarios, episodes, seed, window, detector, ``z``,
    the steps observed, the flagged leaves and the ``skipped`` ones (with why).
    """

    oscillation: dict = field(default_factory=dict)


def observation_worlds(names, *, window: int, detector: str) -> list:
    """The worlds :func:`fix_oscillation` may observe a tree in, loaded and checked.

    Raises :class:`~xain_verify.exceptions.InputError` for no world, a held-out
    world (the held-out suite stays unseen) or a ``window`` shorter than the
    ``detector``'s shortest flagged pattern (five steps, or a dither's turns).
    """
    from ..sim import load_scenario
    from ..sim.metrics import DITHER_MIN_REVERSALS, OSCILLATION_WINDOW

    if not names:
        raise InputError("--oscillation needs a --scenario", fix="e.g. --scenario stage5")
    shortest = OSCILLATION_WINDOW if detector != "dither" else DITHER_MIN_REVERSALS + 1
    if window < shortest:
        raise InputError(
            f"--window {window} is too short for the {detector} detector",
            fix=f"use --window {shortest} or more",
        )
    out = []
    for name in names:
        s = load_scenario(name)
        if s.heldout:
            raise InputError(
                f"--scenario {name}: a held-out world",
                fix="observe the tree on training worlds (stage1..stage5) so the held-out "
                "suite stays unseen",
            )
        out.append(s)
    return out


def fix_oscillation(
    tree: TreePolicy,
    *,
    scenarios,
    episodes: int,
    window: int = 5,
    z: bool = False,
    seed: int = 0,
    detector: str = "window5",
    specs=None,
    params: dict | None = None,
    timeout: float | None = 10.0,
    backend: str = "fast",
    repair_specs: bool = True,
    split_moving: bool = False,
    **env_kwargs,
) -> FixResult:
    """Detect (Algorithm 3), alleviate (Algorithm 4), re-verify every spec; see the module doc.

    Parameters
    ----------
    tree : TreePolicy
        Over the ``crowdnav`` schema (a schema with ``slow`` actions).
    scenarios : list of str or Scenario
        Where to observe the tree; tune on training worlds only.
    episodes : int
        Episodes per scenario (the paper's ``n_e``).
    window : int, default=5
        History length ``L``.
    z : bool, default=False
        Slow every flagged leaf whole instead of splitting.
    seed : int, default=0
        Episode ``k`` of each scenario uses seed ``seed + k``.
    detector : {"window5", "dither", "both"}, default="window5"
        ``"dither"``/``"both"`` also flag in-place left/right alternation.
    specs, params, timeout
        As for :func:`~xain_verify.repair.fix`.
    repair_specs : bool, default=True
        Run the spec repairs on the slowed tree to a fixed point. With False
        the slowed tree is only checked (exit 0 iff it is certified): the
        oscillation fix alone, for measuring it.
    split_moving : bool, default=False
        As for :func:`~xain_verify.repair.fix`.

    Returns
    -------
    OscillationFixResult
        ``changes`` are the oscillation changes (``spec`` ``"oscillation"``,
        round 0) then the spec repairs'; ``exit_code`` 0 only when the output
        is certified against every spec. ``oscillation`` (extra attribute)
        holds the detection settings, the flagged leaves and the skipped ones.
    """
    from ..sim.oscillation import detect_oscillation
    from ..verify import check

    t0 = time.perf_counter()
    if not any("slow" in a.tags for a in tree.schema.actions):
        raise InputError(
            f"schema {tree.schema.name!r} has no action tagged 'slow'",
            fix="the oscillation fix needs slow variants of the turning actions",
        )
    names = [getattr(s, "name", s) for s in scenarios]
    visits = detect_oscillation(
        tree,
        scenarios=scenarios,
        episodes=episodes,
        seed=seed,
        window=window,
        detector=detector,
        backend=backend,
        **env_kwargs,
    )
    plan = alleviate_oscillation(tree, visits, z=z)
    osc_changes = [
        {
            **c,
            "spec": "oscillation",
            "specs": ["oscillation"],
            "rules": [f"oscillation#{c['how']}"],
            "round": 0,
            "decided_over_box": [],
        }
        for c in plan.changes
    ]
    if repair_specs:
        rep = fix(plan.tree, specs, params=params, timeout=timeout, split_moving=split_moving)
    else:
        rep = _check_only(plan.tree, specs, params, timeout, check)
    info = {
        "scenarios": [str(n) for n in names],
        "episodes": episodes,
        "seed": seed,
        "window": window,
        "detector": detector,
        "z": z,
        "backend": backend,
        "steps": int(sum(t.length for t in visits.trajectories)),
        "flagged": [int(v) for v in visits.flagged],
        "skipped": plan.skipped,
    }
    changes = osc_changes + list(rep.changes)
    summary = _summary(tree, rep.tree, changes)
    spec_prov = rep.tree.provenance.get("specs", [])
    out = TreePolicy(
        schema=tree.schema,
        left=rep.tree.left,
        right=rep.tree.right,
        feature=rep.tree.feature,
        threshold=rep.tree.threshold,
        action=rep.tree.action,
        provenance={
            "method": "oscillation-fix",
            "parent": {"content_hash": tree.content_hash, "provenance": tree.provenance},
            "oscillation": info,
            "spec_repairs": repair_specs,
            "specs": spec_prov,
            "summary": summary,
            "changes": changes,
        },
    )
    tr = rep.report.trees[0]
    report = dataclasses.replace(
        rep.report, trees=[dataclasses.replace(tr, content_hash=out.content_hash, tree=out)]
    )
    return OscillationFixResult(
        tree=out,
        report=report,
        changes=changes,
        summary=summary,
        conflict=rep.conflict,
        rounds=rep.rounds,
        exit_code=rep.exit_code,
        time_s=time.perf_counter() - t0,
        original=tree,
        oscillation=info,
    )


def _check_only(tree, specs, params, timeout, check) -> FixResult:
    from ._fix import _prepare

    bound = _prepare(tree, specs, params)
    report = check([tree], [b.spec for b in bound], timeout=timeout, vacuous="error")
    tr = report.trees[0]
    if any(r.undecided for r in tr.results):
        code = ExitCode.UNDECIDED
    elif any(r.violations for r in tr.results):
        code = ExitCode.VIOLATED
    else:
        code = ExitCode.OK
    return FixResult(
        tree=tree,
        report=report,
        changes=[],
        summary={},
        conflict=None,
        rounds=0,
        exit_code=code,
        original=tree,
    )
