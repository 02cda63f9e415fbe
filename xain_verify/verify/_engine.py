"""The verification engine: one query per leaf, intervals first, z3 for the rest.

For a tree and a bound spec, leaf ``k``'s query is

    box_k ∩ domain  ∧  condition  ∧  action_k ∈ forbidden

where ``box_k`` is the exact float32 box of the states reaching the leaf
(:meth:`TreePolicy.leaf_boxes`) and the domain is the schema's, rounded
inward to float32 values (real features) or integers (int and binary ones).
The spec holds iff every query is UNSAT.

Leaves whose action is allowed or whose box misses the domain are UNSAT
without any reasoning. The other leaves go to the interval program
(:mod:`._intervals`); what it cannot decide exactly goes to z3 (:mod:`._smt`).
A condition whose relational atoms share no variable with the rest is
decomposed (:meth:`Program.decomposition`): intervals decide the rest, and
only the leaves they find SAT get a small z3 query on the relational part.
Every SAT answer yields a witness state that is replayed through the tree and
re-evaluated exactly (:func:`_replay`): a mismatch raises
:class:`InternalCheckError`, never a silent pass.
"""

from __future__ import annotations

import time
from fractions import Fraction

import numpy as np

from ..exceptions import ExitCode, XainError
from . import lang
from ._intervals import SAT, UNKNOWN, Program, f32_ceil, f32_floor
from ._report import SpecResult, TreeReport, Undecided, Violation
from ._smt import Session
from ._spec import BoundSpec, Spec, load_spec

__all__ = ["InternalCheckError", "check_tree", "domain_bounds"]


class InternalCheckError(XainError):
    """A witness that does not replay: a bug in xain-verify, never a pass."""

    exit_code = ExitCode.UNDECIDED


def domain_bounds(schema) -> tuple[np.ndarray, np.ndarray]:
    """The schema domain rounded inward: float32 values for real features, integers otherwise."""
    lo = schema.low.copy()
    hi = schema.high.copy()
    for i, f in enumerate(schema.features):
        if f.kind == "real":
            lo[i] = f32_ceil(Fraction(f.low))
            hi[i] = f32_floor(Fraction(f.high))
    return lo, hi


class _Boxes:
    """Leaf boxes intersected with the domain, shared by every spec checked on one tree."""

    def __init__(self, tree) -> None:
        schema = tree.schema
        self.dlo, self.dhi = domain_bounds(schema)
        b = tree.leaf_boxes()
        self.leaves = b.leaves
        self.lo = np.maximum(b.low, self.dlo, out=b.low)
        self.hi = np.minimum(b.high, self.dhi, out=b.high)
        integral = np.flatnonzero(schema.integral)
        self.lo[:, integral] = np.ceil(self.lo[:, integral])
        self.hi[:, integral] = np.floor(self.hi[:, integral])
        self.reachable = (self.lo <= self.hi).all(1)


def _bind(spec, schema) -> BoundSpec:
    if isinstance(spec, BoundSpec):
        return spec
    if not isinstance(spec, Spec):
        spec = load_spec(spec)
    return spec.bind(schema)


def check_tree(
    tree,
    specs,
    *,
    timeout: float | None = None,
    solver_only: bool = False,
    first: bool = False,
    tree_path: str | None = None,
) -> TreeReport:
    """Check one tree against specs; see :func:`xain_verify.verify.check`."""
    t0 = time.perf_counter()
    bound = [_bind(s, tree.schema) for s in specs]
    boxes = _Boxes(tree)
    prep = time.perf_counter() - t0
    results = [
        _check_spec(tree, b, boxes, timeout=timeout, solver_only=solver_only, first=first)
        for b in bound
    ]
    return TreeReport(
        path=tree_path,
        content_hash=tree.content_hash,
        schema=tree.schema.name,
        schema_hash=tree.schema.hash,
        nodes=tree.node_count,
        leaves=tree.n_leaves,
        prepare_time_s=prep,
        results=results,
        grid=None
        if tree.schema.grid is None
        else (
            tree.schema.grid.offset,
            tree.schema.grid.frames,
            tree.schema.grid.rows,
            tree.schema.grid.cols,
        ),
    )


def _check_spec(tree, bound: BoundSpec, boxes: _Boxes, *, timeout, solver_only, first):
    t0 = time.perf_counter()
    schema = tree.schema
    leaves = boxes.leaves
    forbidden = np.isin(tree.action[leaves], np.array(sorted(bound.forbidden), dtype=np.int64))
    candidates = np.flatnonzero(forbidden & boxes.reachable)
    timeout_ms = None if timeout is None else max(1, round(timeout * 1000))
    violations: list[Violation] = []
    undecided: list[Undecided] = []
    by_intervals = 0
    session = None

    def new_session(condition, features):
        return Session(
            schema=schema,
            condition=condition,
            features=features,
            domain_lo=boxes.dlo,
            domain_hi=boxes.dhi,
            timeout_ms=timeout_ms,
        )

    sub = None
    if solver_only:
        # Every leaf is a z3 query over every feature: the reference the intervals are tested against.
        session = new_session(bound.condition, range(schema.n_features))
        to_solver = np.arange(leaves.size)
    else:
        program = Program(bound.condition, schema)
        parts = program.decomposition()
        if parts is not None:
            # Independent parts: intervals for one, small z3 queries for the other.
            program = Program(parts[0], schema)
        status, W, _ = program.decide_split(boxes.lo[candidates], boxes.hi[candidates])
        sat = candidates[status == SAT]
        to_solver = candidates[status == UNKNOWN]
        by_intervals = int(candidates.size - to_solver.size)
        if parts is None:
            if first:
                sat, W = sat[:1], W[:1]
            violations += _replay(tree, bound, boxes, sat, W, "intervals")
        else:
            by_intervals -= sat.size
            sub = new_session(parts[1], lang.variables(parts[1]))
            zvars = sub.features
            for k, w in zip(sat, W, strict=True):
                res, x = _solve(sub, parts[1], tree, k, boxes, True, undecided)
                if res == "sat":
                    w = w.copy()
                    w[zvars] = x[zvars]
                    violations += _replay(
                        tree, bound, boxes, np.array([k]), w[None, :], "intervals+z3"
                    )
                    if first:
                        break
    if not (first and violations):
        for k in to_solver:
            if session is None:
                session = new_session(bound.condition, lang.variables(bound.condition))
            res, x = _solve(session, bound.condition, tree, k, boxes, bool(forbidden[k]), undecided)
            if res == "sat":
                violations += _replay(tree, bound, boxes, np.array([k]), x[None, :], "z3")
                if first:
                    break
    violations.sort(key=lambda v: v.leaf)
    spec = bound.spec
    return SpecResult(
        name=spec.name,
        path=str(spec.path),
        file_hash=spec.file_hash,
        source=spec.source,
        parameters=dict(spec.parameters),
        leaves=int(leaves.size),
        unreachable=int((~boxes.reachable).sum()),
        allowed=int((~forbidden & boxes.reachable).sum()),
        by_intervals=by_intervals,
        z3_queries=sum(s.queries for s in (session, sub) if s is not None),
        violations=violations,
        undecided=undecided,
        time_s=time.perf_counter() - t0,
        solver_only=solver_only,
        stopped_at_first=bool(first and violations),
    )


def _solve(session: Session, condition, tree, k, boxes: _Boxes, extra: bool, undecided: list):
    """One z3 leaf query; ``("sat", float32 state)``, ``("unsat", None)`` or ``("unknown", None)``.

    An unknown answer is appended to ``undecided``. z3's real-valued model is
    snapped to float32 candidates; if none satisfies ``condition`` exactly the
    leaf is asked again over float32 values only.
    """
    leaf = int(boxes.leaves[k])
    lo, hi = boxes.lo[k], boxes.hi[k]
    result, info = session.query(leaf, lo, hi, extra=extra)
    if result == "unknown":
        undecided.append(_undecided(tree, leaf, f"z3 returned unknown ({info})"))
        return "unknown", None
    if result == "unsat":
        return "unsat", None
    for x in session.witnesses(info, lo, hi):
        if lang.evaluate(condition, x.astype(np.float32)):
            return "sat", x
    # No float32 state next to z3's real model works: ask again over float32 values
    # only (exact, slower).
    result, info = session.query_float32(leaf, lo, hi, model=info)
    if result == "unknown":
        undecided.append(_undecided(tree, leaf, f"float32 re-query undecided ({info})"))
        return "unknown", None
    return result, info


def _replay(tree, bound: BoundSpec, boxes: _Boxes, ks, X, by: str) -> list[Violation]:
    """Check witnesses (rows of ``X`` for leaf positions ``ks``) against the tree and the spec.

    Raises InternalCheckError on any mismatch: a witness must be a float32
    state of the domain that the tree routes to the leaf, whose action is
    forbidden, and on which the condition evaluates to true exactly.
    """
    if len(ks) == 0:
        return []
    X = np.asarray(X, dtype=np.float64)
    X32 = X.astype(np.float32)
    schema = tree.schema
    integral = schema.integral
    reached = tree.apply(X32)
    actions = tree.action[reached]
    bad = {
        "it is not a float32 state": ~(X32.astype(np.float64) == X).all(1),
        "it is outside the schema domain": ~((boxes.dlo <= X32) & (X32 <= boxes.dhi)).all(1),
        "an integral feature has a fractional value": ~(
            X32[:, integral] == np.round(X32[:, integral])
        ).all(1),
        "the tree routes it to another node": reached != boxes.leaves[ks],
        "the tree's action is not forbidden": ~np.isin(actions, sorted(bound.forbidden)),
    }
    names = schema.feature_names
    grid_start = schema.grid.offset if schema.grid is not None else schema.n_features
    out = []
    for row, k in enumerate(ks):
        leaf = int(boxes.leaves[k])
        problems = [p for p, mask in bad.items() if mask[row]]
        if not lang.evaluate(bound.condition, X32[row]):
            problems.append("the condition is false on it")
        if problems:
            raise InternalCheckError(
                f"internal error: the witness for leaf {leaf} of spec {bound.name!r} "
                f"(found by {by}) does not replay: {'; '.join(problems)}; please report this"
            )
        keep = [
            *range(grid_start),
            *(i for i in np.flatnonzero(X32[row]).tolist() if i >= grid_start),
        ]
        compact = {names[i]: _num(v) for i, v in zip(keep, X32[row, keep].tolist(), strict=True)}
        out.append(
            Violation(
                leaf=leaf,
                action=schema.action_names[int(actions[row])],
                path=tree.describe_path(leaf),
                witness=X32[row],
                nonzero=compact,
                found_by=by,
            )
        )
    return out


def _num(v):
    f = float(v)
    return int(f) if f.is_integer() and abs(f) < 2**53 else f


def _undecided(tree, leaf, reason: str) -> Undecided:
    leaf = int(leaf)
    return Undecided(
        leaf=leaf,
        action=tree.schema.action_names[int(tree.action[leaf])],
        path=tree.describe_path(leaf),
        reason=reason,
    )
