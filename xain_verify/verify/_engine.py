"""The verification engine: one query per leaf, intervals first, z3 for the rest.

For a tree and a bound spec, leaf ``k``'s query is

    box_k ∩ domain  ∧  condition  ∧  action_k ∈ forbidden

where ``box_k`` is the exact float32 box of the states reaching the leaf
(:meth:`TreePolicy.leaf_boxes`) and the domain is :func:`domain_bounds`: the
float32 casts of each real feature's interval (both ends rounded to nearest,
as an env's cast rounds them) and the integers of each int and binary one.
The spec holds iff every query is UNSAT.

Leaves whose action is allowed or whose box misses the domain are UNSAT
without any reasoning. The other leaves go to the interval program
(:mod:`._intervals`); what it cannot decide exactly goes to z3 (:mod:`._smt`).
A condition whose relational atoms share no variable with the rest is
decomposed (:meth:`Program.decomposition`): intervals decide the rest, and
only the leaves they find SAT get a small z3 query on the relational part.
Every SAT answer yields a witness state. All witnesses of a spec are replayed
together (:func:`_replay`): one batched ``tree.apply``, and the condition
re-evaluated exactly on all of them at once (:func:`_holds`); a mismatch
raises :class:`InternalCheckError`, never a silent pass.

Before any leaf, :func:`non_vacuous` decides whether the spec can be violated
at all (the condition over the whole domain box, a non-empty forbidden set);
:func:`xain_verify.verify.check` refuses or flags a vacuous spec.

A z3 query stopped by SIGINT (z3 handles the signal while it solves, so Python
never sees it) comes back "unknown"; :func:`_answer` turns it into
``KeyboardInterrupt``, so Ctrl-C stops a check instead of marking a leaf
undecided.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from ..exceptions import InternalCheckError
from . import _prune, lang
from ._intervals import SAT, UNKNOWN, UNSAT, Program
from ._report import SpecResult, TreeReport, Undecided, Violation, _grid_tuple
from ._spec import BoundSpec, Spec, load_spec

__all__ = ["InternalCheckError", "LeafBoxes", "check_tree", "domain_bounds", "non_vacuous"]

#: z3's reasons for a query stopped by SIGINT (z3 catches the signal while it solves and
#: Python never sees it). "canceled" is also what some z3 versions say on a timeout, so
#: it counts as an interrupt only when the query stopped before its timeout.
_INTERRUPTED = "interrupted from keyboard"
_CANCELED = "canceled"


def domain_bounds(schema) -> tuple[np.ndarray, np.ndarray]:
    """The domain every query ranges over, as float64 arrays (exact float32 values).

    It is :meth:`Schema.observation_bounds`, the bounds of every env's
    ``observation_space``: a real feature spans the float32 casts of its real
    interval, an integral one its integers. Fresh arrays (computed once per
    schema content: a check asks for them several times).
    """
    lo, hi = _domain(schema.hash, schema)
    return lo.copy(), hi.copy()


@functools.lru_cache(maxsize=32)
def _domain(_hash: str, schema):
    lo, hi = schema.observation_bounds()
    return lo.astype(np.float64), hi.astype(np.float64)


def _program(condition, schema) -> Program:
    """The interval program of a condition, built once per check (vacuity, pruning and
    the leaf pass all read it; a Program is not modified by deciding)."""
    key = (condition, schema.hash)
    program = _PROGRAMS.get(key)
    if program is None:
        if len(_PROGRAMS) >= 64:
            _PROGRAMS.clear()
        program = _PROGRAMS[key] = Program(condition, schema)
    return program


_PROGRAMS: dict = {}


class LeafBoxes:
    """Leaf boxes intersected with the domain, shared by every spec checked on one tree
    (of ``leaves`` only, when given: node ids in increasing order)."""

    def __init__(self, tree, leaves=None) -> None:
        self.dlo, self.dhi = domain_bounds(tree.schema)
        # The domain and the integer rounding are folded into the boxes' walk: no full
        # passes over the (n_leaves, n_features) arrays (tree.leaf_boxes(domain=True)).
        b = tree.leaf_boxes(domain=True, leaves=leaves)
        self.leaves, self.lo, self.hi = b.leaves, b.low, b.high
        self.reachable = ~b.empty


_Boxes = LeafBoxes  # the old private name (repair/_fix.py until it imports .engine)


def bind(spec, schema) -> BoundSpec:
    """``spec`` (a name, path, :class:`Spec` or :class:`BoundSpec`) bound to ``schema``."""
    if isinstance(spec, BoundSpec):
        return spec
    if not isinstance(spec, Spec):
        spec = load_spec(spec)
    return spec.bind(schema)


def non_vacuous(bound: BoundSpec, *, timeout: float | None = None) -> bool | None:
    """Can the spec be violated at all: a domain state satisfies the condition, and
    some action is forbidden? True, False (vacuous), or None (undecided).

    Decided like a leaf query on the whole domain box: intervals first, then z3
    over float32 states; a True answer has a witness that evaluates the
    condition to true exactly.
    """
    if not bound.forbidden:
        return False
    schema = bound.schema
    lo, hi = domain_bounds(schema)
    status, W, _ = _program(bound.condition, schema).decide_split(lo[None], hi[None])
    if status[0] == SAT:
        return bool(_holds(bound.condition, W[:1].astype(np.float32))[0])
    if status[0] == UNSAT:
        return False
    from ._smt import Session  # z3 loads only when a query needs it (start-up time)

    session = Session(
        schema=schema,
        condition=bound.condition,
        features=lang.variables(bound.condition),
        domain_lo=lo,
        domain_hi=hi,
        timeout_ms=_timeout_ms(timeout),
    )
    result, _ = _solve(session, bound.condition, -1, lo, hi, True, timeout)
    return {"sat": True, "unsat": False}.get(result)


def _timeout_ms(timeout: float | None) -> int | None:
    return None if timeout is None else max(1, round(timeout * 1000))


#: z3 queries in one spec from which ``check`` shows a progress bar (on a terminal).
PROGRESS_QUERIES = 20


def _progress(items, *, name: str):
    """``items`` with a tqdm bar on stderr when there are many z3 queries to wait for.

    The interval decisions take well under a second even on a 100,000-node tree;
    what a user waits for is z3, up to ``--timeout`` per leaf. tqdm leaves the bar
    out when stderr is not a terminal, so reports and CI logs are unchanged.
    """
    if len(items) < PROGRESS_QUERIES:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=f"{name}: z3 queries", unit="leaf", disable=None, leave=False)


def check_tree(
    tree,
    specs,
    *,
    timeout: float | None = None,
    solver_only: bool = False,
    first: bool = False,
    tree_path: str | None = None,
    vacuity: list | None = None,
    proven: list | None = None,
    content_hash: str | None = None,
) -> TreeReport:
    """Check one tree against specs; see :func:`xain_verify.verify.check`.

    ``vacuity`` holds each spec's :func:`non_vacuous` answer, when the caller
    has already decided it (recorded in the results). ``proven`` holds, per
    spec, None or a boolean array over the tree's node ids: the leaves whose
    query is already known UNSAT (see :func:`xain_verify.verify.check`).
    ``content_hash`` is recorded instead of hashing the tree (which
    re-serialises it) when the caller has it, or has no use for it.
    """
    t0 = time.perf_counter()
    bound = [bind(s, tree.schema) for s in specs]
    if proven is not None and len(proven) != len(bound):
        raise ValueError(f"proven has {len(proven)} entries for {len(bound)} specs")
    masks = [None if p is None else _proven_mask(tree, p) for p in proven or [None] * len(bound)]
    need = None  # the leaves some spec still asks about: only their boxes are needed
    if masks and all(m is not None for m in masks):
        need = tree.leaves[~np.logical_and.reduce([m[tree.leaves] for m in masks])]
    # Condition-box pruning (_prune): per spec, the leaves the condition's boxes reach
    # within the domain; only those with a forbidden action are asked (and boxed).
    dlo, dhi = domain_bounds(tree.schema)
    paths = _prune.path_intervals(tree)
    domain = _prune.reached(tree, dlo[None], dhi[None], paths=paths)
    reach = [None] * len(bound)
    if not solver_only:
        asked = np.zeros(tree.node_count, dtype=bool)
        for i, b in enumerate(bound):
            cboxes = _prune.condition_boxes(_program(b.condition, tree.schema), dlo, dhi)
            reach[i] = domain if cboxes is None else _prune.reached(tree, *cboxes, paths=paths)
            ask = reach[i] & np.isin(tree.action, sorted(b.forbidden))
            asked |= ask if masks[i] is None else ask & ~masks[i]
        asked &= tree.is_leaf
        need = np.flatnonzero(asked) if need is None else need[asked[need]]
    boxes = LeafBoxes(tree, need)
    prep = time.perf_counter() - t0
    results = [
        _check_spec(
            tree,
            b,
            boxes,
            timeout=timeout,
            solver_only=solver_only,
            first=first,
            non_vacuous=None if vacuity is None else vacuity[i],
            proven=masks[i],
            domain=domain,
            reach=reach[i],
        )
        for i, b in enumerate(bound)
    ]
    return TreeReport(
        path=tree_path,
        content_hash=tree.content_hash if content_hash is None else content_hash,
        schema=tree.schema.name,
        schema_hash=tree.schema.hash,
        nodes=tree.node_count,
        leaves=tree.n_leaves,
        prepare_time_s=prep,
        results=results,
        grid=_grid_tuple(tree.schema),
        feature_names=tuple(tree.schema.feature_names),
        tree=tree,
    )


def _check_spec(
    tree,
    bound: BoundSpec,
    boxes: LeafBoxes,
    *,
    timeout,
    solver_only,
    first,
    non_vacuous=None,
    proven=None,
    domain=None,
    reach=None,
):
    t0 = time.perf_counter()
    schema = tree.schema
    leaves = boxes.leaves
    forbidden_ids = np.array(sorted(bound.forbidden), dtype=np.int64)
    forbidden = np.isin(tree.action[leaves], forbidden_ids)
    # Known UNSAT from an earlier check (a sub-box of a proven leaf, same action): not
    # asked again. Leaves without a box here are proven, allowed, unreachable, or pruned.
    inherited = np.zeros(leaves.size, dtype=bool) if proven is None else proven[leaves]
    n_inherited = 0 if proven is None else int(proven[tree.leaves].sum())
    # Counts over every leaf: the domain walk decides reachability (boxes.reachable on
    # the boxed leaves), and the condition's boxes prune (counted as by intervals).
    every = tree.leaves
    if domain is None:  # the boxes of every leaf are at hand
        reach_all, forb_all, inh_all = boxes.reachable, forbidden, inherited
    else:
        inh_all = np.zeros(every.size, dtype=bool) if proven is None else proven[every]
        reach_all = domain[every]
        forb_all = np.isin(tree.action[every], forbidden_ids)
    in_cond = np.ones(leaves.size, dtype=bool) if reach is None else reach[leaves]
    n_pruned = 0 if reach is None else int((forb_all & reach_all & ~inh_all & ~reach[every]).sum())
    candidates = np.flatnonzero(forbidden & boxes.reachable & ~inherited & in_cond)
    timeout_ms = _timeout_ms(timeout)
    undecided: list[Undecided] = []
    # Witnesses found, replayed together at the end: (leaf positions, states, found by).
    found: list[tuple[np.ndarray, np.ndarray, str]] = []
    by_intervals = 0
    session = None

    def new_session(condition, features):
        from ._smt import Session  # z3 loads only when a query needs it (start-up time)

        return Session(
            schema=schema,
            condition=condition,
            features=features,
            domain_lo=boxes.dlo,
            domain_hi=boxes.dhi,
            timeout_ms=timeout_ms,
        )

    def solve(session, condition, k, extra):
        leaf = int(leaves[k])
        res, info = _solve(session, condition, leaf, boxes.lo[k], boxes.hi[k], extra, timeout)
        if res == "unknown":
            undecided.append(_undecided(tree, leaf, info))
        return res, info

    sub = None
    if solver_only:
        # Every leaf is a z3 query over every feature: the reference the intervals are tested against.
        session = new_session(bound.condition, range(schema.n_features))
        to_solver = np.flatnonzero(~inherited)
    else:
        program = _program(bound.condition, schema)
        parts = program.decomposition()
        if parts is not None:
            # Independent parts: intervals for one, small z3 queries for the other.
            program = Program(parts[0], schema)
        status, W, _ = program.decide_split(boxes.lo, boxes.hi, rows=candidates)
        sat = candidates[status == SAT]
        to_solver = candidates[status == UNKNOWN]
        by_intervals = int(candidates.size - to_solver.size) + n_pruned
        if parts is None:
            if first:
                sat, W = sat[:1], W[:1]
            found.append((sat, W, "intervals"))
        else:
            by_intervals -= sat.size
            sub = new_session(parts[1], lang.variables(parts[1]))
            zvars = sub.features
            for k, w in zip(sat, W, strict=True):
                res, x = solve(sub, parts[1], k, True)
                if res == "sat":
                    w = w.copy()
                    w[zvars] = x[zvars]
                    found.append((np.array([k]), w[None, :], "intervals+z3"))
                    if first:
                        break
    if not (first and any(len(ks) for ks, _, _ in found)):
        for k in _progress(to_solver, name=bound.spec.name):
            if session is None:
                session = new_session(bound.condition, lang.variables(bound.condition))
            res, x = solve(session, bound.condition, k, bool(forbidden[k]))
            if res == "sat":
                found.append((np.array([k]), x[None, :], "z3"))
                if first:
                    break
    violations = _replay(tree, bound, boxes, found)
    spec = bound.spec
    return SpecResult(
        name=spec.name,
        path=str(spec.path),
        file_hash=spec.file_hash,
        source=spec.source,
        parameters=dict(spec.parameters),
        leaves=tree.n_leaves,
        unreachable=int((~reach_all & ~inh_all).sum()),
        allowed=int((~forb_all & reach_all & ~inh_all).sum()),
        inherited=n_inherited,
        by_intervals=by_intervals,
        z3_queries=sum(s.queries for s in (session, sub) if s is not None),
        violations=violations,
        undecided=undecided,
        time_s=time.perf_counter() - t0,
        solver_only=solver_only,
        stopped_at_first=bool(first and violations),
        non_vacuous=non_vacuous,
    )


def _proven_mask(tree, proven) -> np.ndarray:
    mask = np.asarray(proven)
    if mask.dtype != bool or mask.shape != (tree.node_count,):
        raise ValueError(f"a proven mask must be a bool array of shape ({tree.node_count},)")
    return mask


def _answer(session, ask, timeout):
    """Run one z3 query ``ask()``; a query z3 stopped on SIGINT is a KeyboardInterrupt."""
    t0 = time.perf_counter()
    result, info = ask()
    if result == "unknown":
        reason = str(info)
        early = timeout is None or time.perf_counter() - t0 < timeout
        if _INTERRUPTED in reason or (_CANCELED in reason and early):
            raise KeyboardInterrupt
    return result, info


def _solve(session, condition, leaf: int, lo, hi, extra: bool, timeout):
    """One z3 leaf query: ``("sat", float32 state)``, ``("unsat", None)`` or
    ``("unknown", reason)``.

    z3's real-valued model is snapped to float32 candidates; if none satisfies
    ``condition`` exactly the leaf is asked again over float32 values only.
    """
    result, info = _answer(session, lambda: session.query(leaf, lo, hi, extra=extra), timeout)
    if result == "unknown":
        return "unknown", f"z3 returned unknown ({info})"
    if result == "unsat":
        return "unsat", None
    model = info
    for x in session.witnesses(model, lo, hi):
        if lang.evaluate(condition, x.astype(np.float32)):
            return "sat", x
    # No float32 state next to z3's real model works: ask again over float32 values
    # only (exact, slower).
    result, info = _answer(
        session, lambda: session.query_float32(leaf, lo, hi, model=model), timeout
    )
    if result == "unknown":
        return "unknown", f"float32 re-query undecided ({info})"
    return result, info


def _holds(condition, X32: np.ndarray) -> np.ndarray:
    """The condition on each row of ``X32``, exactly (float32 values as exact rationals)."""
    return lang.evaluate_batch(condition, X32)


def _replay(tree, bound: BoundSpec, boxes: LeafBoxes, found) -> list[Violation]:
    """Check every witness of a spec at once against the tree and the spec.

    ``found`` lists ``(leaf positions, states, found by)``. One batched
    ``tree.apply`` routes all witnesses. Raises InternalCheckError on any
    mismatch: a witness must be a float32 state of the domain that the tree
    routes to the leaf, whose action is forbidden, and on which the condition
    evaluates to true exactly. Returns the violations sorted by leaf.
    """
    found = [f for f in found if len(f[0])]
    if not found:
        return []
    ks = np.concatenate([f[0] for f in found]).astype(np.int64)
    X = np.concatenate([np.asarray(f[1], dtype=np.float64) for f in found])
    by = [b for f in found for b in [f[2]] * len(f[0])]
    X32 = X.astype(np.float32)
    schema = tree.schema
    integral = schema.integral
    reached = tree.apply(X32)
    actions = tree.action[reached]
    leaves = boxes.leaves[ks]
    bad = {
        "it is not a float32 state": ~(X32.astype(np.float64) == X).all(1),
        "it is outside the schema domain": ~((boxes.dlo <= X32) & (X32 <= boxes.dhi)).all(1),
        "an integral feature has a fractional value": ~(
            X32[:, integral] == np.round(X32[:, integral])
        ).all(1),
        "the tree routes it to another node": reached != leaves,
        "the tree's action is not forbidden": ~np.isin(actions, sorted(bound.forbidden)),
        "the condition is false on it": ~_holds(bound.condition, X32),
    }
    failed = np.logical_or.reduce(list(bad.values()))
    if failed.any():
        row = int(np.flatnonzero(failed)[0])
        problems = [p for p, mask in bad.items() if mask[row]]
        raise InternalCheckError(
            f"internal error: the witness for leaf {int(leaves[row])} of spec {bound.name!r} "
            f"(found by {by[row]}) does not replay: {'; '.join(problems)}; please report this"
        )
    names = schema.action_names
    order = np.argsort(leaves, kind="stable")
    return [
        Violation(leaf=leaf, action=names[a], witness=X32[row], found_by=by[row])
        for row, leaf, a in zip(
            order.tolist(), leaves[order].tolist(), actions[order].tolist(), strict=True
        )
    ]


def _undecided(tree, leaf, reason: str) -> Undecided:
    leaf = int(leaf)
    return Undecided(
        leaf=leaf, action=tree.schema.action_names[int(tree.action[leaf])], reason=reason
    )


def find_state(condition, schema, lo, hi, *, timeout: float | None = None):
    """A float32 state of the box ``lo..hi`` (within the domain) where ``condition`` holds.

    Decided like a leaf query: intervals with case splits first, then z3 over
    float32 values. Returns ``("sat", state)``, ``("unsat", None)`` or
    ``("unknown", reason)``; a state is checked exactly before it is returned.
    """
    status, W, _ = Program(condition, schema).decide_split(lo[None], hi[None])
    if status[0] == SAT:
        x = W[0].astype(np.float32)
        if _holds(condition, x[None])[0]:
            return "sat", x
    elif status[0] == UNSAT:
        return "unsat", None
    from ._smt import Session  # z3 loads only when a query needs it (start-up time)

    dlo, dhi = domain_bounds(schema)
    session = Session(
        schema=schema,
        condition=condition,
        features=lang.variables(condition),
        domain_lo=dlo,
        domain_hi=dhi,
        timeout_ms=_timeout_ms(timeout),
    )
    result, info = _solve(session, condition, -1, lo, hi, True, timeout)
    if result == "sat":
        return "sat", np.asarray(info, dtype=np.float32)
    return result, info
