"""Spec-driven repair: detect with the check engine, rewrite flagged leaves jointly, re-verify.

One round:

1. **Detect.** The check engine on the current tree against every spec (the
   same queries, the same replayed witnesses).
2. **Realise.** Every flagged leaf's box is cut into parts and each part gets
   one action chosen over *all* specs at once: the forbidden sets of every spec
   that may hold there and the repair rules of every spec that does
   (:mod:`._realize`, which documents the choice and its tie-break). The specs
   are taken in a canonical order (name, file hash, parameters), and nothing in
   the choice depends on order, so the output is a function of the *set* of
   specs: every ``--spec`` order gives the same bytes.
3. **Build small.** Each leaf's parts become a patch; equal patches of a
   subtree are placed once above it, sibling leaves with one action merge
   (:mod:`._build`). Behaviour is what the per-leaf patches give, state by
   state: no state outside the violating region changes action, except where a
   change record says a condition was decided over a part.
4. **Re-verify** every spec on the new tree and repeat until none is violated
   (certified) or :data:`MAX_ROUNDS` rounds pass (exit 1, "no fixed point",
   with the leaves still violating and a witness). The re-check asks the
   engine again about every (leaf, spec) pair except those the last check
   proved: a leaf that is an input leaf unchanged (same action, a sub-box)
   which the spec certified (a sub-box of an UNSAT box is UNSAT); the report
   counts them as ``inherited``. ``check`` and ``verify-certificate`` on the
   output check everything afresh.

A round stops with exit 1 and a witness state on a proven conflict (every
action forbidden by some spec at one state), on a state no repair rule
covers, or on a part no axis-aligned test can realise; and, before any
re-check, when the output would pass :data:`~xain_verify.model.MAX_NODES`
nodes or ``max_growth`` times the input's.

Provenance is flat across re-fixes: ``origin`` is the first non-repair
ancestor's provenance, ``history`` every earlier repair generation, and the
top level this generation (``parent``, ``specs``, ``summary``, ``changes``).
A change's ``leaf`` is a node id of the tree its round started from (round 1:
the input tree); the output is renumbered in depth-first preorder.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import time
from dataclasses import dataclass, field

import numpy as np

from .._limits import MAX_NODES
from ..exceptions import ExitCode, InputError
from ..model import TreePolicy
from ..verify import Report, check
from ..verify.engine import (
    SAT,
    UNKNOWN,
    UNSAT,
    LeafBoxes,
    bind_repair,
    check_tree,
    find_state,
    specs_for,
)
from ._build import build, patch_size, place
from ._points import _status
from ._realize import KEEP, MAX_SPLITS, Realizer, Rules

__all__ = ["MAX_ROUNDS", "MAX_SPLITS", "Conflict", "FixResult", "fix"]

#: Rounds of detect-realise-reverify before giving up on a fixed point (exit 1).
MAX_ROUNDS = 10


@dataclass(frozen=True)
class Conflict:
    """Why a repair stopped with exit 1.

    ``kind`` is ``"conflict"`` (at ``witness`` every action of the schema is
    forbidden by some spec whose condition holds there; ``forbidders`` maps
    each action to those specs), ``"uncovered"`` (a state where a spec holds
    and none of its repair rules' guards does), ``"unrealisable"`` (no action
    fits a part and no axis-aligned test separates its specs; no witness),
    ``"no fixed point"`` (``leaves``: those still violating after the last
    round) or ``"too large"``. ``witness`` is a float32 state reaching
    ``leaf`` of the returned tree.
    """

    reason: str
    leaf: int
    specs: tuple
    witness: np.ndarray | None
    kind: str = "conflict"
    forbidders: dict = field(default_factory=dict)
    leaves: tuple = ()


@dataclass
class FixResult:
    """The outcome of :func:`fix`.

    Attributes
    ----------
    tree : TreePolicy
        The repaired tree (flat provenance: parent hash, history, every change).
    report : Report
        The final check of ``tree`` against every spec.
    changes : list of dict
        One per rewritten leaf: ``leaf``, ``old_action``, ``new`` (action name
        or subtree JSON), ``specs``, ``rules``, ``round``, ``how``
        (``"whole leaf"``, ``"split"`` or ``"shared"``), ``nodes_added`` (for a
        shared patch: the patch's nodes over the leaves sharing it),
        ``shared`` (how many leaves share the patch) and ``decided_over_box``
        (what was not decided exactly, if anything; rule clashes too).
    summary : dict
        Node counts in the paper's style (see :attr:`summary_line`).
    conflict : Conflict or None
    rounds : int
    exit_code : ExitCode
        0 certified against every spec, 1 conflict, uncovered state, no
        fixed point or too large, 3 undecided (a solver timeout).
    """

    tree: TreePolicy
    report: Report
    changes: list
    summary: dict
    conflict: Conflict | None
    rounds: int
    exit_code: ExitCode
    time_s: float = 0.0
    original: TreePolicy | None = field(default=None, repr=False)

    @property
    def summary_line(self) -> str:
        s = self.summary
        per = s.get("nodes_added_per_leaf")
        return (
            f"{s['nodes_modified']} of {s['nodes_before']} nodes modified; "
            f"{s['leaves_split']} leaves split, {s.get('leaves_shared', 0)} sharing a patch "
            f"(+{s['nodes_added']} nodes"
            + (f", {per:.2f} per rewritten leaf" if per is not None else "")
            + f"); {s['leaves_relabelled']} leaves relabelled; "
            f"{s['nodes_after']} nodes after repair"
        )


def _prepare(tree, specs, params) -> list[Rules]:
    """The specs chosen and given parameters exactly as :func:`~xain_verify.verify.check`
    does, in canonical order (name, file hash, parameters): the repair's order."""
    chosen = specs_for(tree, specs, params)
    out = []
    for spec in chosen:
        spec = spec.spec if hasattr(spec, "spec") else spec
        out.append(Rules(spec, spec.bind(tree.schema), bind_repair(spec, tree.schema)))
    out.sort(key=_canonical)
    return out


def _canonical(r: Rules):
    return (r.name, r.spec.file_hash, json.dumps(r.spec.parameters, sort_keys=True, default=str))


def fix(
    tree: TreePolicy,
    specs=None,
    *,
    params: dict | None = None,
    timeout: float | None = 10.0,
    max_rounds: int = MAX_ROUNDS,
    split_moving: bool = False,
    max_growth: float | None = None,
) -> FixResult:
    """Repair ``tree`` against ``specs`` by their ``[repair]`` rules; see the module docstring.

    Parameters
    ----------
    tree : TreePolicy
    specs : list of Spec or str, optional
        Default: every shipped spec that applies to the tree's schema. Every
        spec must have a ``[repair]`` table. Their order does not matter.
    params : dict, optional
        Parameter overrides keyed ``"SPEC.NAME"``, as for
        :func:`~xain_verify.verify.check` (and ``--param``).
    timeout : float or None, default=10.0
        Per-query z3 timeout of the checks.
    max_rounds : int, default=MAX_ROUNDS
    split_moving : bool, default=False
        Also split ``moving`` terms (``moving_cells < m_A``, the stillness of
        ``freezing`` and ``blocking``) exactly at the positions where the
        leaf's box knows an obstacle: on that position's other frames, so a
        known obstacle that moved keeps the leaf's own action. By default a
        stillness term the box leaves open is decided over the part (the
        paper's whole-leaf change).
    max_growth : float, optional
        Stop (exit 1) before a round whose output would have more than
        ``max_growth`` times the input's nodes. With it, leaves whose exact
        patch would not fit are relabelled whole with one action every spec
        allows on the whole leaf (or a coarse patch), the fewest such leaves,
        largest savings first (:func:`_fit_growth`).

    Returns
    -------
    FixResult
        ``exit_code`` 0 only when the output is certified against every spec.

    Raises
    ------
    InputError
        A spec without ``[repair]``, a rule that does not bind to the schema
        (unknown action, tag or feature; not a condition), or a rule action
        the spec forbids; ``max_growth`` below 1.

    Examples
    --------
    >>> from xain_verify import TreePolicy
    >>> from xain_verify.repair import fix
    >>> result = fix(TreePolicy.load("trees/examples/handbuilt.json"))
    >>> int(result.exit_code), result.tree.node_count >= 1
    (0, True)
    """
    t0 = time.perf_counter()
    if max_growth is not None and not max_growth >= 1:
        raise InputError(f"max_growth must be at least 1, got {max_growth}")
    bound = _prepare(tree, specs, params)
    # The realiser allocates hundreds of thousands of small objects and makes no
    # reference cycles: the cyclic collector would only rescan them.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _fix(
            tree,
            bound,
            timeout=timeout,
            max_rounds=max_rounds,
            split_moving=split_moving,
            max_growth=max_growth,
            started=t0,
        )
    finally:
        if gc_was_enabled:
            gc.enable()


class _Stop(Exception):
    def __init__(self, conflict: Conflict) -> None:
        self.conflict = conflict


def _fix(tree, bound, *, timeout, max_rounds, split_moving, max_growth, started) -> FixResult:
    """:func:`fix` after its specs are prepared (``started``: its start time)."""
    checked = [b.spec for b in bound]
    vacuity = None

    def verify(t, proven=None):
        nonlocal vacuity
        if vacuity is None:
            # vacuous="error": a spec no tree can violate certifies nothing (exit 2).
            report = check([t], checked, timeout=timeout, vacuous="error")
            vacuity = [r.non_vacuous for r in report.trees[0].results]
            return report
        t0 = time.perf_counter()
        tr = check_tree(
            t,
            [b.bound for b in bound],
            timeout=timeout,
            vacuity=vacuity,
            proven=proven,
            content_hash="",
        )
        return Report(trees=[tr], time_s=time.perf_counter() - t0)

    def find(ir, lo, hi):
        result, x = find_state(ir, tree.schema, lo, hi, timeout=timeout)
        return {"sat": SAT, "unsat": UNSAT}.get(result, UNKNOWN), x if result == "sat" else None

    limit = MAX_NODES if max_growth is None else min(MAX_NODES, int(max_growth * tree.node_count))
    current = tree
    changes: list[dict] = []
    conflict = None
    exit_code = ExitCode.VIOLATED
    rounds = 0
    report = None
    proven = None
    tree_hash = None
    for rounds in range(1, max_rounds + 2):
        report = verify(current, proven)
        tr = report.trees[0]
        tree_hash = tree_hash or tr.content_hash
        if any(r.undecided for r in tr.results):
            exit_code = ExitCode.UNDECIDED
            break
        flagged: dict[int, list[int]] = {}
        for i, r in enumerate(tr.results):
            for v in r.violations:
                flagged.setdefault(v.leaf, []).append(i)
        if not flagged:
            exit_code = ExitCode.OK
            break
        if rounds > max_rounds:
            conflict = _no_fixed_point(tr, max_rounds)
            break
        try:
            edited, origin, new_changes = _round(
                current,
                bound,
                flagged,
                rounds,
                split_moving=split_moving,
                find=find,
                limit=limit,
                max_growth=max_growth,
                base=tree.node_count,
            )
        except _Stop as stop:
            conflict = stop.conflict
            break
        proven = _proven(current, edited, origin, tr)
        current = edited
        changes += new_changes
    summary = _summary(tree, current, changes)
    out = TreePolicy(
        schema=current.schema,
        left=current.left,
        right=current.right,
        feature=current.feature,
        threshold=current.threshold,
        action=current.action,
        provenance=_provenance(tree, tree_hash, bound, split_moving, summary, changes),
    )
    # The last check was of these very node arrays; only the provenance (and so the
    # content hash) differs, and no check result depends on the provenance.
    tr = report.trees[0]
    report = dataclasses.replace(
        report, trees=[dataclasses.replace(tr, content_hash=out.content_hash, tree=out)]
    )
    if conflict is not None and conflict.witness is not None:
        conflict = dataclasses.replace(conflict, leaf=int(out.apply(conflict.witness[None])[0]))
    return FixResult(
        tree=out,
        report=report,
        changes=changes,
        summary=summary,
        conflict=conflict,
        rounds=rounds,
        exit_code=exit_code,
        time_s=time.perf_counter() - started,
        original=tree,
    )


def _provenance(tree, tree_hash, bound, split_moving, summary, changes) -> dict:
    """Flat across re-fixes: the parent's own generation joins ``history``."""
    prov = tree.provenance
    if prov.get("method") == "repair" and "origin" in prov:
        origin = prov["origin"]
        own = {k: v for k, v in prov.items() if k not in ("method", "origin", "history")}
        history = [*prov.get("history", []), own]
    else:
        origin, history = prov, []
    return {
        "method": "repair",
        "origin": origin,
        "history": history,
        "parent": {"content_hash": tree_hash or tree.content_hash},
        "specs": [
            {"name": b.name, "file_hash": b.spec.file_hash, "parameters": b.spec.parameters}
            for b in bound
        ],
        "split_moving": split_moving,
        "summary": summary,
        "changes": changes,
    }


def _no_fixed_point(tr, max_rounds) -> Conflict:
    leaves, first = [], None
    for r in tr.results:
        for v in r.violations:
            leaves.append(v.leaf)
            if first is None:
                first = (r.name, v)
    name, v = first
    return Conflict(
        f"no fixed point after {max_rounds} rounds: {len(set(leaves))} leaves still violate "
        f"(first: {name!r} at leaf {v.leaf})",
        v.leaf,
        tuple(sorted({r.name for r in tr.results if r.violations})),
        np.asarray(v.witness, dtype=np.float32),
        kind="no fixed point",
        leaves=tuple(sorted(set(leaves))),
    )


def _proven(before: TreePolicy, after: TreePolicy, origin: np.ndarray, tr) -> list[np.ndarray]:
    """Per spec of ``tr`` (the check of ``before``): the leaves of ``after`` whose query
    that check already answered UNSAT, so the re-check need not ask again.

    ``origin[i]`` is the leaf of ``before`` that leaf ``i`` of ``after`` is, with
    the same action on a sub-box (:func:`._build.build`), or -1 for a leaf the
    repair made. Where the spec found that leaf neither violating nor
    undecided, the query is a restriction of an UNSAT query, so it is UNSAT.
    Every other leaf is checked again in full.
    """
    kept = after.is_leaf & (origin >= 0)
    kept[kept] = after.action[kept] == before.action[origin[kept]]
    out = []
    for r in tr.results:
        open_ = np.zeros(before.node_count, dtype=bool)
        open_[[v.leaf for v in r.violations] + [u.leaf for u in r.undecided]] = True
        mask = kept.copy()
        mask[kept] = ~open_[origin[kept]]
        out.append(mask)
    return out


def _round(tree, bound, flagged, round_no, *, split_moving, find, limit, max_growth, base):
    """One realise step: the new tree, its origin map and the change records."""
    order = sorted(flagged)
    boxes = LeafBoxes(tree, order)
    realizer = Realizer(tree, bound, split_moving=split_moving, find=find)
    realizer.run(order, [tuple(flagged[leaf]) for leaf in order], boxes.lo, boxes.hi)
    if realizer.failures:
        f = min(realizer.failures, key=lambda f: (f.kind != "conflict", order[f.owner]))
        raise _Stop(
            Conflict(
                f.reason, order[f.owner], f.specs, f.witness, kind=f.kind, forbidders=f.forbidders
            )
        )
    patches = realizer.patches()
    all_boxes = tree.leaf_boxes(domain=True) if len(patches) > 1 else None

    def placement(patches):
        if all_boxes is None:
            return {leaf: (p, [leaf]) for leaf, p in zip(order, patches, strict=True)}
        return place(tree, order, patches, all_boxes)

    placed = placement(patches)
    if max_growth is not None and _predicted(tree, placed) > limit:
        # Per-leaf costs as placed (a shared patch's nodes over its leaves); a coarse
        # patch may share less than it did, so the budget tightens by any overshoot.
        budget = limit - tree.node_count
        shares = {leaf: len(under) for _, under in placed.values() for leaf in under}
        costs = [(patch_size(p) - 1) / shares[leaf] for leaf, p in zip(order, patches, strict=True)]
        coarse = _Candidates(
            lambda: Realizer(tree, bound, split_moving=split_moving, find=find, coarse=True)
        )
        for _ in range(3):
            chosen, picks = _fit_growth(
                tree, order, patches, costs, boxes, realizer, budget, coarse
            )
            placed = placement(chosen)
            over = _predicted(tree, placed) - limit
            if over <= 0 or not picks:  # fits, or no choice fits the budget
                break
            budget -= over
        if picks:
            _note_growth(realizer, coarse.realizer, picks)
        patches = chosen
    predicted = _predicted(tree, placed)
    if predicted > limit:
        what = f"{MAX_NODES} nodes" if limit == MAX_NODES else f"{limit} nodes (max_growth)"
        raise _Stop(
            Conflict(
                f"repair would exceed {what}: round {round_no} would make {predicted}; "
                "see --max-growth",
                order[0],
                tuple(b.name for b in bound),
                None,
                kind="too large",
            )
        )
    try:
        new, origin = build(tree, placed, provenance={})
    except InputError as exc:  # deeper than MAX_DEPTH (the node count was predicted above)
        raise _Stop(
            Conflict(
                f"repair would make an invalid tree: {exc.problem}; see --max-growth",
                order[0],
                tuple(b.name for b in bound),
                None,
                kind="too large",
            )
        ) from None
    schema = tree.schema
    by_leaf = {}
    for at, (p, under) in placed.items():
        for leaf in under:
            by_leaf[leaf] = (at, p, len(under))
    records = []
    for k, leaf in enumerate(order):
        at, p, shared = by_leaf[leaf]
        old = int(tree.action[leaf])
        shown = _as_json(p, old, schema)
        used, notes = realizer.used[k], realizer.notes[k]
        if shared > 1:
            how = "shared"
        else:
            how = "split" if isinstance(p, tuple) else "whole leaf"
        records.append(
            {
                "leaf": leaf,
                "old_action": schema.action_names[old],
                "new": shown,
                "spec": bound[flagged[leaf][0]].name,
                "specs": [bound[i].name for i in flagged[leaf]],
                "rules": [f"{name}#{r}" for name, r in sorted(used)],
                "round": round_no,
                "how": how,
                "nodes_added": round((patch_size(p) - 1) / shared, 3),
                "shared": {"node": int(at), "leaves": shared} if shared > 1 else None,
                "decided_over_box": sorted(notes),
            }
        )
    return new, origin, records


def _predicted(tree, placed) -> int:
    """The node count of the tree with ``placed`` (before merges: an upper bound)."""
    return tree.node_count + sum(patch_size(p) - 1 for p, _ in placed.values())


class _Candidates:
    """The coarse realisation of a round's flagged leaves, made once when first asked."""

    def __init__(self, make) -> None:
        self.make, self.realizer, self.patches = make, None, None

    def get(self, order, flagged, boxes):
        if self.realizer is None:
            self.realizer = self.make()
            self.realizer.run(order, flagged, boxes.lo, boxes.hi)
            failed = {f.owner for f in self.realizer.failures}
            self.patches = [
                None if k in failed else p for k, p in enumerate(self.realizer.patches())
            ]
        return self.realizer, self.patches


def _as_json(p, old: int, schema):
    """A patch as the change log's JSON (``KEEP`` shown as the leaf's own action), in the
    form :func:`~xain_verify.model.subtree_to_json` writes (patch thresholds are float32)."""
    features, actions = schema.feature_names, schema.action_names

    def walk(q):
        if isinstance(q, tuple):
            f, t, left, right = q
            return {
                "feature": features[f],
                "threshold": t,
                "left": walk(left),
                "right": walk(right),
            }
        return actions[old if q == KEEP else q]

    return walk(p)


def _fit_growth(tree, order, patches, costs, boxes, realizer, budget, candidates):
    """With ``max_growth``: coarsen the fewest leaves so the round's patches fit ``budget``.

    Each flagged leaf has up to three candidates: its exact patch (``costs``:
    its added nodes as placed; behaviour-minimal), its *coarse* patch (the
    realiser with ``coarse=True``: cut only where no action suits a whole part
    or the rules' choice depends on a guard, so states of the leaf outside the
    violating region may change action) and, where one action is allowed by
    every spec that may hold anywhere on the leaf's box, the whole leaf
    relabelled with it (cost 0). The choice minimises the number of leaves not
    given their exact patch (exactly: a budget on a sum with the count as
    objective is met by the largest savings first; z3's Optimize took minutes
    on 300 leaves), then prefers coarse to whole; every such leaf's change
    record says so (``decided_over_box``). Returns the patches and
    ``{leaf index: "coarse" or "whole"}``.
    """
    schema = tree.schema
    _, small = candidates.get(order, realizer.flagged, boxes)
    whole = []
    for k, leaf in enumerate(order):
        lo, hi = boxes.lo[k][None], boxes.hi[k][None]
        barred = set()
        for s in realizer.specs:
            if _status(s.program(s.condition, schema), lo, hi)[0][0] != UNSAT:
                barred |= s.forbidden
        allowed = [a for a in range(schema.n_actions) if a not in barred]
        whole.append(
            None
            if not allowed
            else min(allowed, key=lambda a: (realizer.dist[int(tree.action[leaf])][a], a))
        )
    # Savings per leaf and candidate; the fewest leaves whose savings reach the
    # overshoot are the largest savings first (any k leaves save at most the k
    # largest), so this greedy order is exact for the count. Ties: the leaf's
    # position. Then a whole-leaf pick turns coarse where the budget still holds
    # (coarse keeps the rules' choice), largest coarse saving first.
    need = sum(costs) - budget
    options = []
    for k in range(len(order)):
        coarse_save = 0.0 if small[k] is None else costs[k] - (patch_size(small[k]) - 1)
        whole_save = costs[k] if whole[k] is not None else 0.0
        best = max(coarse_save, whole_save)
        if best > 0:
            options.append((-best, k, coarse_save, whole_save))
    options.sort()
    picks: dict = {}
    saved = 0.0
    for neg, k, coarse_save, whole_save in options:
        if saved >= need:
            break
        picks[k] = "coarse" if coarse_save >= whole_save else "whole"
        saved -= neg
    if saved < need:
        return patches, {}  # the caller reports "would exceed"
    swaps = sorted(
        (k for k, how in picks.items() if how == "whole" and small[k] is not None),
        key=lambda k: (-(costs[k] - (patch_size(small[k]) - 1)), k),
    )
    for k in swaps:
        loss = patch_size(small[k]) - 1  # whole saves costs[k]; coarse saves costs[k] - loss
        if loss < costs[k] and saved - loss >= need:
            picks[k], saved = "coarse", saved - loss
    out = list(patches)
    for k, how in picks.items():
        out[k] = small[k] if how == "coarse" else whole[k]
    return out, picks


def _note_growth(realizer, coarse, picks) -> None:
    """The change records of the leaves :func:`_fit_growth` did not give their exact patch."""
    for k, how in picks.items():
        if how == "whole":
            realizer.notes[k].add(
                "max_growth: the whole leaf relabelled with an action every spec allows on it"
            )
        else:
            realizer.used[k] = coarse.used[k]
            realizer.notes[k] = coarse.notes[k] | {
                "max_growth: cut only where the specs or rules need it (coarse patch)"
            }


def _summary(before: TreePolicy, after: TreePolicy, changes: list) -> dict:
    first = [c for c in changes if c["round"] == 1]
    split = [c for c in first if c["how"] == "split"]
    shared = [c for c in first if c["how"] == "shared"]
    rewritten = len(changes)
    added = after.node_count - before.node_count
    return {
        "nodes_before": before.node_count,
        "nodes_after": after.node_count,
        "nodes_modified": len(first),
        "leaves_split": len(split),
        "leaves_shared": len(shared),
        "leaves_relabelled": len(first) - len(split) - len(shared),
        "nodes_added": added,
        "nodes_added_per_leaf": round(added / rewritten, 3) if rewritten else None,
        "changes": rewritten,
    }
