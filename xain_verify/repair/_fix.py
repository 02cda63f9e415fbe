"""Spec-driven repair: detect with the check engine, rewrite flagged leaves, re-verify.

One round:

1. **Detect.** :func:`xain_verify.verify.check` on the current tree against
   every applicable spec (the same engine, the same witnesses).
2. **Realize.** Each flagged leaf (for the first spec, in the order given,
   that flags it) becomes a subtree over its own box. Within the box the
   target is: the old action where the spec's condition is false, otherwise
   the action of the spec's first repair rule whose guard holds. The box is
   split, breadth-first, on the axis-aligned tests that decide the condition
   and the guards (a single feature against a constant; a cell of an
   ``any``/``none``/``all``/``count``/``moving`` term over at most
   :data:`MAX_ATOM_CELLS` cells), only on features the box leaves undecided,
   at float32-exact thresholds. Each part is decided exactly by the interval
   program of the check engine (:class:`~xain_verify.verify._intervals.Program`,
   UNSAT claims are exact). A part where the condition or a guard stays
   undecided and no such test is left (``moving_cells < 1``, "more obstacles
   on the right", a relational term) or the per-leaf budget
   (:data:`MAX_SPLITS` tests) is spent is *decided over the box*: the
   condition is taken to hold on the whole part (sound: every rule action is
   allowed by the spec, and the change stays inside the flagged leaf), and a
   guard is evaluated at the part's representative state (free cells empty,
   i.e. the box's known obstacles, as the paper reads a leaf; real features
   at the box's midpoint). Each change says which was done. With
   ``split_moving`` a ``moving`` term is also split on the other frames of
   the positions the box knows occupied (:func:`_chain_splits`).
3. **Choose.** A rule naming several actions uses the first (schema order)
   that no other spec forbids where that spec's condition may hold on the part.
   If a rule's action is forbidden by another spec at a state where both
   conditions and the rule's guard hold exactly, the specs contradict each
   other there: :class:`Conflict` with that witness state.
4. **Re-verify** every spec on the new tree and repeat until no spec is
   violated (certified) or :data:`MAX_ROUNDS` rounds pass without a fixed point.
   The re-check asks the engine again about every (leaf, spec) pair except
   those the last check already proved: a leaf with its origin's action
   inside a leaf the spec certified (:func:`_proven`; a sub-box of an UNSAT
   box is UNSAT). The report counts them as ``inherited``. ``xain-verify
   check`` and ``verify-certificate`` on the output check everything afresh.

Leaves no spec flags are never touched; node ids are stable
(:mod:`xain_verify.model._edit`), so every change names a node of the output.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .. import _float32
from ..exceptions import ExitCode
from ..model import Change, Split, TreePolicy
from ..model import edit as _edit
from ..model import node_origins as origins
from ..verify import Report, check
from ..verify import lang as E
from ..verify.engine import SAT, UNKNOWN, UNSAT, Program, Spec, bind_repair, check_tree, specs_for
from ..verify.engine import LeafBoxes as _Boxes
from ..verify.lang import MIRROR as _FLIP

__all__ = ["MAX_ATOM_CELLS", "MAX_ROUNDS", "MAX_SPLITS", "Conflict", "FixResult", "fix"]

#: Splits added at most per flagged leaf per round; past it the part is decided over its box.
MAX_SPLITS = 32
#: A count or moving term over more cells than this is not split on.
MAX_ATOM_CELLS = 8
#: An any/none/all term (a chain of one test per cell) is split on up to this many cells.
MAX_CHAIN_CELLS = 32
#: Rounds of detect-realize-reverify before giving up on a fixed point (exit 1).
MAX_ROUNDS = 10


@dataclass(frozen=True)
class Conflict:
    """Specs that demand contradictory actions (or no rule covers a state).

    ``witness`` is a float32 state of the domain reaching ``leaf`` of the
    output tree, on which the reason holds exactly.
    """

    reason: str
    leaf: int
    specs: tuple
    witness: np.ndarray


@dataclass
class FixResult:
    """The outcome of :func:`fix`.

    Attributes
    ----------
    tree : TreePolicy
        The repaired tree (provenance: parent hash, every change, summary).
    report : Report
        The final check of ``tree`` against every spec.
    changes : list of dict
        One per rewritten leaf: ``leaf``, ``old_action``, ``new`` (action name
        or subtree JSON), ``spec``, ``rules``, ``round``, ``how``
        (``"whole leaf"`` or ``"split"``) and ``decided_over_box`` (what was
        not split exactly, if anything).
    summary : dict
        Node counts in the paper's style (see :attr:`summary_line`).
    conflict : Conflict or None
    rounds : int
    exit_code : ExitCode
        0 certified against every spec, 1 conflict or no fixed point,
        3 undecided (a solver timeout).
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
        return (
            f"{s['nodes_modified']} of {s['nodes_before']} nodes modified; "
            f"{s['leaves_split']} leaves split (+{s['nodes_added']} nodes); "
            f"{s['leaves_relabelled']} leaves relabelled; "
            f"{s['nodes_after']} nodes after repair"
        )


# ----------------------------------------------------------------------------- rules


@dataclass
class _Bound:
    """One spec prepared for repair: condition, forbidden set, rules and their programs."""

    spec: Spec
    bound: object  # the BoundSpec the check engine takes
    rules: tuple
    programs: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)

    @property
    def condition(self):
        return self.bound.condition

    @property
    def forbidden(self) -> frozenset:
        return self.bound.forbidden

    def program(self, ir, schema) -> Program:
        # Keyed by the IR itself (frozen, structural equality): rounds rebuild the same
        # negations and conjunctions, and compiling a program costs milliseconds.
        if ir not in self.programs:
            self.programs[ir] = Program(ir, schema)
        return self.programs[ir]

    def split_points(self, ir, schema) -> list:
        if ir not in self.points:
            self.points[ir] = split_points(ir, schema)
        return self.points[ir]


def _prepare(tree, specs, params) -> list[_Bound]:
    """The specs chosen and given parameters exactly as :func:`~xain_verify.verify.check` does."""
    chosen = specs_for(tree, specs, params)
    out = []
    for spec in chosen:
        spec = spec.spec if hasattr(spec, "spec") else spec
        bound = spec.bind(tree.schema)
        out.append(_Bound(spec, bound, bind_repair(spec, tree.schema)))
    return out


# ----------------------------------------------------------------------------- split points


def _linear(ir):
    """``(coefficients by feature, constant)`` of a linear IR term without moving(), or None."""
    form = E.linear_form(ir)
    return None if form is None or form.moving else (form.coeffs, form.const)


def _thresholds(schema, f: int, b: Fraction, op: str) -> list[float]:
    """The float32-exact threshold(s) ``t`` with ``x <= t`` iff ``x op b`` (or its negation)."""
    kind = schema.features[f].kind
    if kind == "binary":
        return [0.5]
    if kind == "int":
        at = {"<=": [math.floor(b) + 0.5], "<": [math.ceil(b) - 0.5]}
    else:
        at = {"<=": [_float32.floor(b)], "<": [_float32.below(b)]}
    at[">"], at[">="] = at["<="], at["<"]
    at["=="] = at["!="] = list(dict.fromkeys(at["<"] + at["<="]))
    return at[op]


def _is_any_none_all(coef: dict, k: Fraction, op: str) -> bool:
    """Whether ``sum(coef * x) + k op 0`` over binary cells is any/none/all (a chain of tests)."""
    signs = set(coef.values())
    if signs not in ({Fraction(1)}, {Fraction(-1)}):
        return False
    n = len(coef)
    sign = next(iter(signs))
    # sum op' b, with the sum of the cells (0..n) on the left.
    b, op = -k / sign, op if sign > 0 else _FLIP[op]
    at = {"<=": [math.floor(b) + 0.5], "<": [math.ceil(b) - 0.5]}
    at[">"], at[">="] = at["<="], at["<"]
    at["=="] = at["!="] = at["<"] + at["<="]
    return all(t in (0.5, n - 0.5) or t < 0 or t > n for t in at[op])


def split_points(ir, schema) -> list[tuple[int, float]]:
    """Axis-aligned tests ``(feature, float32 threshold)`` that decide the atoms of ``ir``.

    Single-feature comparisons (also under ``abs``) give their boundary;
    comparisons of a sum of at most :data:`MAX_ATOM_CELLS` binary cells, and
    ``moving`` terms over as few cells, give a test per cell. Anything else
    (many cells, several real features) gives none: it is decided over the box.
    """
    out: list[tuple[int, float]] = []

    def bound(f, a, k, op, c):
        # a * x + k  op  c, as thresholds on x.
        out.extend((f, t) for t in _thresholds(schema, f, (c - k) / a, op if a > 0 else _FLIP[op]))

    def cmp(c):
        for side, other, op in ((c.left, c.right, c.op), (c.right, c.left, _FLIP[c.op])):
            if isinstance(side, E.Abs):
                lin, k = _linear(side.operand), _linear(other)
                if lin is not None and k is not None and len(lin[0]) == 1 and not k[0]:
                    # |y| op c: y op c, and y (flipped op) -c.
                    ((f, a),) = lin[0].items()
                    bound(f, a, lin[1], op, k[1])
                    bound(f, a, lin[1], _FLIP[op], -k[1])
                return
        if isinstance(c.left, E.Moving) or isinstance(c.right, E.Moving):
            mov = c.left if isinstance(c.left, E.Moving) else c.right
            cells = [v for chain in mov.chains for v in chain]
            if len(cells) <= MAX_ATOM_CELLS:
                out.extend((v, 0.5) for v in cells)
            return
        a, b = _linear(c.left), _linear(c.right)
        if a is None or b is None:
            return
        coef = dict(a[0])
        for k, v in b[0].items():
            coef[k] = coef.get(k, 0) - v
        coef = {k: v for k, v in coef.items() if v != 0}
        if len(coef) == 1:
            ((f, v),) = coef.items()
            bound(f, v, a[1] - b[1], c.op, Fraction(0))
        elif all(schema.features[f].kind == "binary" for f in coef) and (
            len(coef) <= MAX_ATOM_CELLS
            or (len(coef) <= MAX_CHAIN_CELLS and _is_any_none_all(coef, a[1] - b[1], c.op))
        ):
            out.extend((f, 0.5) for f in coef)

    def walk(n):
        match n:
            case E.Cmp():
                cmp(n)
            case E.And(values=vs) | E.Or(values=vs):
                for v in vs:
                    walk(v)
            case E.Not(operand=o):
                walk(o)

    walk(ir)
    return list(dict.fromkeys(out))


# ----------------------------------------------------------------------------- realization


@dataclass(slots=True)  # tens of thousands per round on a large tree
class _Part:
    """A sub-box of a flagged leaf on its way to a label."""

    owner: int  # index into the items of one realizer run
    lo: np.ndarray
    hi: np.ndarray
    stage: int  # -1: deciding the condition; r >= 0: deciding rule r's guard
    node: dict  # filled with {"split": ...} or {"action": ...}
    approx: tuple = ()  # notes on approximations; shared by a part's halves until one adds
    fallback: int = -1  # first rule whose guard was not refuted on this part


def _status(prog: Program, lo, hi, *, witnesses: bool = False):
    """UNSAT/SAT/UNKNOWN per box; case splits (and witnesses) only where needed."""
    if witnesses:
        st, W, _ = prog.decide_split(lo, hi)
        return st, W
    st = prog.decide(lo, hi)
    open_ = np.flatnonzero(st == UNKNOWN)
    if open_.size:
        st[open_] = prog.decide_split(lo[open_], hi[open_])[0]
    return st, None


def _representative(schema, lo, hi) -> np.ndarray:
    """Free integral features at their lower bound (free cells empty), reals at the midpoint
    (of a box, or of each row of a batch of boxes)."""
    x = lo.copy()
    real = ~np.asarray(schema.integral, dtype=bool)
    mid = (lo[..., real] + hi[..., real]) / 2
    x[..., real] = np.clip(mid.astype(np.float32).astype(np.float64), lo[..., real], hi[..., real])
    return x.astype(np.float32).astype(np.float64)


def _split_boxes(schema, lo, hi, cuts) -> None:
    """Give each ``(row, f, t, left, right)`` of ``cuts`` the two halves of box ``row``
    cut by the test ``x[f] <= t`` (an integral feature at integers, a real one at the
    next float32 above ``t``), in one pass over the batch."""
    rows = np.array([c[0] for c in cuts], dtype=np.int64)
    f = np.array([c[1] for c in cuts], dtype=np.int64)
    t = np.array([c[2] for c in cuts], dtype=np.float64)
    integral = np.asarray(schema.integral, dtype=bool)[f]
    ft = np.floor(t)
    up = np.nextafter(t.astype(np.float32), np.float32(np.inf)).astype(np.float64)
    k = np.arange(rows.size)
    lo_l, hi_l, lo_r, hi_r = lo[rows], hi[rows], lo[rows], hi[rows]
    hi_l[k, f] = np.where(integral, ft, t)
    lo_r[k, f] = np.where(integral, ft + 1, up)
    for i, (_, _, _, left, right) in enumerate(cuts):
        left.lo, left.hi, right.lo, right.hi = lo_l[i], hi_l[i], lo_r[i], hi_r[i]


def _first_splits(points, lo, hi, schema) -> np.ndarray:
    """Per box (rows of ``lo``/``hi``): the index of the first of ``points`` that cuts it
    into two non-empty parts (an integral feature between two integers), or -1."""
    if not points or lo.shape[0] == 0:
        return np.full(lo.shape[0], -1, dtype=np.int64)
    f = np.array([f for f, _ in points], dtype=np.int64)
    t = np.array([t for _, t in points], dtype=np.float64)
    ft = np.floor(t)
    A, B = lo[:, f], hi[:, f]
    cuts = np.where(
        np.asarray(schema.integral, dtype=bool)[f], (A <= ft) & (ft + 1 <= B), (A <= t) & (t < B)
    )
    return np.where(cuts.any(1), np.argmax(cuts, axis=1), -1)


def _moving_chains(ir) -> np.ndarray:
    """Feature indices ``(positions, frames)`` of every moving term in ``ir``."""
    out: list[tuple] = []

    def walk(n):
        match n:
            case E.Moving(chains=chains):
                out.extend(chains)
            case E.Cmp(left=left, right=right):
                walk(left)
                walk(right)
            case E.And(values=vs) | E.Or(values=vs):
                for v in vs:
                    walk(v)
            case E.Add(terms=terms):
                for v in terms:
                    walk(v)
            case E.Not(operand=o) | E.Abs(operand=o):
                walk(o)

    walk(ir)
    if not out:
        return np.empty((0, 0), dtype=np.int64)
    return np.array(list(dict.fromkeys(out)), dtype=np.int64)


def _chain_splits(chains: np.ndarray, lo, hi):
    """Per box (rows of ``lo``/``hi``): a moving term's free cell (its feature, to cut at
    0.5) at a grid position where the box fixes an obstacle, or -1 for none.

    A position whose cell is known occupied in some frame moves iff one of its
    free frames is empty, so splitting on those cells is decisive and cheap
    (two tests per known obstacle), unlike splitting on every cell of
    ``moving_cells``: where a known obstacle moves, the scene is moving where
    it matters and the leaf keeps its own action. Positions known empty are
    not split on (there are many, and an empty cell says little). Vectorised
    over the boxes of one batch: per-part Python here dominated large repairs.
    """
    n = lo.shape[0]
    if chains.size == 0 or n == 0:
        return np.full(n, -1, dtype=np.int64)
    L, H = lo[:, chains], hi[:, chains]  # (boxes, positions, frames)
    free = L < H
    mixed = free.any(2) & ~free.all(2)
    occupied = mixed & ((L == 1) & ~free).any(2)
    has = occupied.any(1)
    k = np.argmax(occupied, axis=1)  # first occupied position per box
    frame = np.argmax(free[np.arange(n), k], axis=1)  # its first free frame
    return np.where(has, chains[k, frame], -1)


class _Realizer:
    """Turns the flagged leaves of one round (for one spec) into subtrees."""

    def __init__(self, tree, bound: _Bound, others: list[_Bound], *, split_moving: bool) -> None:
        self.tree, self.b, self.others = tree, bound, others
        self.split_moving = split_moving
        self.schema = tree.schema
        sc = self.schema
        self.cond = bound.program(bound.condition, sc)
        self.not_cond = bound.program(E.Not(bound.condition), sc)
        self.cond_points = bound.split_points(bound.condition, sc)
        # Per stage (-1: the condition, r: rule r's guard): the grid chains of its moving terms.
        chains = {-1: _moving_chains(bound.condition)}
        chains.update({r: _moving_chains(rule.guard) for r, rule in enumerate(bound.rules)})
        self.chains = chains
        self.guards = [
            (
                bound.program(r.guard, sc),
                bound.program(E.Not(r.guard), sc),
                bound.split_points(r.guard, sc),
            )
            for r in bound.rules
        ]

    def run(self, leaves, lo, hi, roots, splits):
        """Fill each item's node dict (item k: tree leaf ``leaves[k]``, box ``lo[k]..hi[k]``).

        Returns the parts that got a rule (or ran out of rules) and the parts
        where the condition is false, which keep the leaf's own action (and
        may go on to the next spec that flags the leaf). ``splits`` counts the
        tests added per item, shared across specs of one leaf.
        """
        chains = self.chains
        pending = [_Part(k, lo[k], hi[k], -1, roots[k]) for k in range(len(leaves))]
        done: list[_Part] = []
        kept: list[_Part] = []
        while pending:
            by_stage: dict[int, list[_Part]] = {}
            for p in pending:
                by_stage.setdefault(p.stage, []).append(p)
            pending = []
            for stage, parts in by_stage.items():
                LO = np.array([p.lo for p in parts])
                HI = np.array([p.hi for p in parts])
                if stage == -1:
                    yes, no, points = self.cond, self.not_cond, self.cond_points
                elif stage < len(self.guards):
                    yes, no, points = self.guards[stage]
                else:
                    done += parts  # no rule left: resolved below
                    continue
                if stage >= 0 and self.b.rules[stage].guard == E.TRUE:
                    # `when` omitted: the rule applies to every part that gets here.
                    for p in parts:
                        p.fallback = stage if p.fallback < 0 else p.fallback
                        self._advance(p, stage, pending, done, holds=True)
                    continue
                s_yes, _ = _status(yes, LO, HI)
                # The negation, and the cuts, only where they are read below: on parts
                # where the condition (guard) may hold, resp. is undecided.
                live = np.flatnonzero(s_yes != UNSAT)
                s_no = np.full(len(parts), UNKNOWN, dtype=s_yes.dtype)
                if live.size:
                    s_no[live] = _status(no, LO[live], HI[live])[0]
                open_ = live[s_no[live] != UNSAT]
                point_cut = np.full(len(parts), -1, dtype=np.int64)
                chain_cut = point_cut.copy()  # feature of a moving cell, cut at 0.5
                if open_.size:
                    point_cut[open_] = _first_splits(points, LO[open_], HI[open_], self.schema)
                    if self.split_moving:
                        chain_cut[open_] = _chain_splits(chains[stage], LO[open_], HI[open_])
                at_point: list[_Part] = []
                cuts: list[tuple] = []  # (row, feature, threshold, left part, right part)
                # Python scalars: the loop below is per part.
                point_cut, chain_cut = point_cut.tolist(), chain_cut.tolist()
                for j, (p, sy, sn) in enumerate(
                    zip(parts, s_yes.tolist(), s_no.tolist(), strict=True)
                ):
                    if sy == UNSAT:  # false on the whole part
                        if stage == -1:
                            p.node["action"] = int(self.tree.action[leaves[p.owner]])
                            kept.append(p)
                        else:
                            p.stage += 1
                            pending.append(p)
                        continue
                    if stage >= 0 and p.fallback < 0:
                        p.fallback = stage
                    if sn == UNSAT:  # true on the whole part
                        self._advance(p, stage, pending, done, holds=True)
                        continue
                    cut = None if point_cut[j] < 0 else points[point_cut[j]]
                    if cut is None and chain_cut[j] >= 0:
                        cut = chain_cut[j], 0.5
                    if cut is not None and splits[p.owner] < MAX_SPLITS:
                        splits[p.owner] += 1
                        left, right = {}, {}
                        p.node["split"] = cut
                        p.node["left"], p.node["right"] = left, right
                        # Boxes filled in below, for all cut parts of the batch at once.
                        pair = [
                            _Part(p.owner, None, None, stage, nd, p.approx, p.fallback)
                            for nd in (left, right)
                        ]
                        pending += pair
                        cuts.append((j, *cut, *pair))
                        continue
                    # Undecided and nothing left to split on: decide over the part.
                    if stage == -1:
                        what = " ".join(_source_text(self.b.spec).split())
                        p.approx += (f"condition {what!r} taken to hold on the whole part",)
                        self._advance(p, stage, pending, done, holds=True)
                    else:
                        at_point.append(p)
                if cuts:
                    _split_boxes(self.schema, LO, HI, cuts)
                if at_point:
                    self._decide_at_points(yes, stage, at_point, pending, done)
                    at_point = []
        return done, kept

    def _decide_at_points(self, prog, stage, parts, pending, done) -> None:
        """A guard at each part's representative state, exactly (a point box), in one call."""
        rule = self.b.rules[stage]
        X = _representative(
            self.schema, np.array([p.lo for p in parts]), np.array([p.hi for p in parts])
        )
        st = prog.decide(X, X)
        notes = {
            holds: f"guard of rule {rule.index} ({rule.when}) decided at the part's "
            f"known obstacles: {'true' if holds else 'false'}"
            for holds in (True, False)
        }
        for p, s, x in zip(parts, st.tolist(), X, strict=True):
            holds = s == SAT if s != UNKNOWN else bool(E.evaluate(rule.guard, x))
            p.approx += (notes[holds],)
            self._advance(p, stage, pending, done, holds=holds)

    def _advance(self, p: _Part, stage: int, pending, done, *, holds: bool) -> None:
        if stage == -1:
            p.stage = 0
            pending.append(p)
        elif holds:
            p.node["rule"] = stage
            done.append(p)
        else:
            p.stage += 1
            pending.append(p)


# ----------------------------------------------------------------------------- fix


def fix(
    tree: TreePolicy,
    specs=None,
    *,
    params: dict | None = None,
    timeout: float | None = 10.0,
    max_rounds: int = MAX_ROUNDS,
    split_moving: bool = False,
) -> FixResult:
    """Repair ``tree`` against ``specs`` by their ``[repair]`` rules; see the module docstring.

    Parameters
    ----------
    tree : TreePolicy
    specs : list of Spec or str, optional
        Default: every shipped spec that applies to the tree's schema. Every
        spec must have a ``[repair]`` table.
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
        paper's whole-leaf change): with the shipped specs the split changed
        nothing measurable in the world (``trees/crowdnav/README.md``) and it
        makes trees larger and repairs slower (``benchmarks/repair.py``).

    Returns
    -------
    FixResult
        ``exit_code`` 0 only when the output is certified against every spec.

    Raises
    ------
    InputError
        A spec without ``[repair]``, a rule that does not bind to the schema
        (unknown action, tag or feature; not a condition), or a rule action
        the spec forbids.
    """
    t0 = time.perf_counter()
    bound = _prepare(tree, specs, params)
    # The realizer allocates hundreds of thousands of small objects (parts, node dicts)
    # and makes no reference cycles: the cyclic collector would only rescan them (about a
    # tenth of a large repair's time), and reference counting frees them all the same.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _fix(
            tree,
            bound,
            timeout=timeout,
            max_rounds=max_rounds,
            split_moving=split_moving,
            started=t0,
        )
    finally:
        if gc_was_enabled:
            gc.enable()


def _fix(tree, bound, *, timeout, max_rounds, split_moving, started) -> FixResult:
    """:func:`fix` after its specs are prepared (``started``: its start time)."""
    schema = tree.schema
    checked = [b.spec for b in bound]
    vacuity = None

    def verify(t, proven=None):
        nonlocal vacuity
        if vacuity is None:
            # vacuous="error": a spec no tree can violate certifies nothing (exit 2).
            report = check([t], checked, timeout=timeout, vacuous="error")
            vacuity = [r.non_vacuous for r in report.trees[0].results]
            return report
        # Later rounds: the same bound specs straight to the engine, re-asking only what
        # the last check did not prove. The edited trees' hashes go unused (the output's
        # provenance names the input), so they are not computed.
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

    current = tree
    changes: list[dict] = []
    conflict = None
    exit_code = ExitCode.VIOLATED
    rounds = 0
    report = None
    proven = None  # per spec: the leaves of `current` the last check already proved
    tree_hash = None  # the first check's hash of `tree` (hashing re-serialises it)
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
            break
        edited, new_changes, conflict = _round(
            current, tr.content_hash, bound, flagged, rounds, split_moving=split_moving
        )
        proven = _proven(current, edited, tr)
        current = edited
        changes += new_changes
        if conflict is not None:
            report = verify(current, proven)
            break
    summary = _summary(tree, current, changes)
    provenance = {
        "method": "repair",
        "parent": {
            "content_hash": tree_hash or tree.content_hash,
            "provenance": tree.provenance,
        },
        "specs": [
            {"name": b.spec.name, "file_hash": b.spec.file_hash, "parameters": b.spec.parameters}
            for b in bound
        ],
        "split_moving": split_moving,
        "summary": summary,
        "changes": changes,
    }
    out = TreePolicy(
        schema=schema,
        left=current.left,
        right=current.right,
        feature=current.feature,
        threshold=current.threshold,
        action=current.action,
        provenance=provenance,
    )
    # The last check was of these very node arrays; only the provenance (and so the
    # content hash) differs, and no check result depends on the provenance.
    tr = report.trees[0]
    report = dataclasses.replace(
        report, trees=[dataclasses.replace(tr, content_hash=out.content_hash, tree=out)]
    )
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


def _proven(before: TreePolicy, after: TreePolicy, tr) -> list[np.ndarray]:
    """Per spec of ``tr`` (the check of ``before``): the leaves of ``after`` whose query
    that check already answered UNSAT, so the re-check need not ask again.

    A leaf of ``after`` lies inside the box of its origin leaf in ``before``
    (:func:`~xain_verify.model.node_origins`: kept leaves are their own
    origin, new ones the replaced leaf). Where the spec found the origin
    neither violating nor undecided and the leaf has the origin's action, the
    leaf's query is a restriction of an UNSAT query, so it is UNSAT. Every
    other leaf (a new action, or a replaced leaf's part for the spec that
    flagged it) is checked again in full.
    """
    origin = origins(after, before.node_count)
    same = after.is_leaf & (after.action == before.action[origin])
    out = []
    for r in tr.results:
        open_ = np.zeros(before.node_count, dtype=bool)
        open_[[v.leaf for v in r.violations] + [u.leaf for u in r.undecided]] = True
        out.append(same & ~open_[origin])
    return out


def _source_text(spec: Spec) -> str:
    return spec._condition[1].text


def _round(tree, tree_hash, bound, flagged, round_no, *, split_moving: bool):
    """One realize step: a new tree, its change records, and a conflict if one was proven."""
    order = sorted(flagged)
    boxes = _Boxes(tree, order)  # the flagged leaves' boxes only
    pos = {leaf: k for k, leaf in enumerate(order)}
    conflict = None
    schema = tree.schema
    roots = {leaf: {} for leaf in order}
    splits = dict.fromkeys(order, 0)
    # Open parts per leaf, still to be handed to the leaf's next flagging spec.
    open_parts = {leaf: [(boxes.lo[pos[leaf]], boxes.hi[pos[leaf]], roots[leaf])] for leaf in order}
    used: dict[int, list] = {leaf: [] for leaf in order}  # (spec, rule) pairs
    approx: dict[int, set] = {leaf: set() for leaf in order}
    for i, b in enumerate(bound):
        items = [(leaf, part) for leaf in order if i in flagged[leaf] for part in open_parts[leaf]]
        if not items:
            continue
        leaves = [leaf for leaf, _ in items]
        lo = np.array([part[0] for _, part in items])
        hi = np.array([part[1] for _, part in items])
        nodes = [part[2] for _, part in items]
        budget = [splits[leaf] for leaf in leaves]
        realizer = _Realizer(tree, b, [o for o in bound if o is not b], split_moving=split_moving)
        done, kept = realizer.run(leaves, lo, hi, nodes, budget)
        for k, leaf in enumerate(leaves):
            splits[leaf] = max(splits[leaf], budget[k])
        for leaf in {leaf for leaf, _ in items}:
            open_parts[leaf] = []
        for p in kept:
            open_parts[leaves[p.owner]].append((p.lo, p.hi, p.node))
        # Parts that reached the end of the rules: the first rule not refuted there, or a gap.
        for p in done:
            if "rule" in p.node:
                continue
            if p.fallback >= 0:
                p.node["rule"] = p.fallback
                p.approx += (f"no guard held at the known obstacles; rule {p.fallback + 1} used",)
                continue
            st, W = _status(realizer.cond, p.lo[None], p.hi[None], witnesses=True)
            if st[0] == SAT and conflict is None:
                conflict = Conflict(
                    f"no repair rule of spec {b.spec.name!r} applies to this state",
                    leaves[p.owner],
                    (b.spec.name,),
                    W[0].astype(np.float32),
                )
            p.node["action"] = int(tree.action[leaves[p.owner]])
        labelled = [p for p in done if "rule" in p.node]
        for p in labelled:
            p.node["old"] = int(tree.action[leaves[p.owner]])
            leaf = leaves[p.owner]
            if (b.spec.name, p.node["rule"] + 1) not in used[leaf]:
                used[leaf].append((b.spec.name, p.node["rule"] + 1))
            if p.approx:
                approx[leaf].update(f"{b.spec.name}: {a}" for a in p.approx)
        conflict = _choose_actions(schema, b, bound, labelled, leaves, conflict)
    changes, records = [], []
    for leaf in order:
        sub = _to_subtree(roots[leaf])
        changes.append(Change(leaf, sub))
        records.append(
            {
                "leaf": leaf,
                "spec": bound[flagged[leaf][0]].spec.name,
                "specs": [bound[i].spec.name for i in flagged[leaf]],
                "rules": [f"{name}#{r}" for name, r in sorted(used[leaf])],
                "round": round_no,
                "how": "split" if isinstance(sub, Split) else "whole leaf",
                "decided_over_box": sorted(approx[leaf]),
            }
        )
    new = _edit(tree, changes, method="repair", record=None, parent_hash=tree_hash)
    if conflict is not None:  # name the leaf of the output tree that the witness reaches
        conflict = dataclasses.replace(conflict, leaf=int(new.apply(conflict.witness[None])[0]))
    log = new.provenance["changes"]
    for rec, entry in zip(records, log, strict=True):
        rec["old_action"] = entry["old_action"]
        rec["new"] = entry["new"]
    return new, records, conflict


def _choose_actions(schema, b: _Bound, bound, parts, leaves, conflict):
    """Pick each labelled part's action from its rule's set; find proven contradictions.

    A rule naming several actions uses the one nearest the leaf's own action in
    (v, w) (ties: schema order) that no other spec forbids where that spec's
    condition may hold on the part: rotate-right becomes slow-forward-right, not
    forward-left, so a repair keeps the tree's own turn where it can.
    """
    if not parts:
        return conflict
    LO = np.array([p.lo for p in parts])
    HI = np.array([p.hi for p in parts])
    others = [o for o in bound if o is not b]
    rule_of = np.array([p.node["rule"] for p in parts], dtype=np.int64)
    # Per part: the actions some other spec forbids where its condition may hold there.
    # Only parts whose rule offers an action a spec forbids need that spec's condition.
    barred: list[set] = [set() for _ in parts]
    for o in others:
        offers = np.array([bool(o.forbidden & set(r.actions)) for r in b.rules], dtype=bool)
        rows = np.flatnonzero(offers[rule_of])
        if rows.size:
            st = _status(o.program(o.condition, schema), LO[rows], HI[rows])[0]
            for row in rows[st != UNSAT].tolist():
                barred[row] |= o.forbidden
    order: dict[tuple, list] = {}  # (rule, old action) -> the rule's actions, nearest first
    for row, p in enumerate(parts):
        rule = b.rules[p.node["rule"]]
        key = (rule.index, p.node["old"])
        if key not in order:
            order[key] = _nearest_first(schema, rule.actions, int(p.node["old"]))
        choice = next((a for a in order[key] if a not in barred[row]), None)
        if choice is None:
            choice = rule.actions[0]
            if conflict is None:
                conflict = _prove_conflict(schema, b, rule, p, choice, others, leaves)
        p.node["action"] = choice
    return conflict


def _nearest_first(schema, actions, old: int) -> list[int]:
    o = schema.actions[old]
    return sorted(
        actions, key=lambda a: (math.hypot(schema.actions[a].v - o.v, schema.actions[a].w - o.w), a)
    )


def _prove_conflict(schema, b, rule, p, action, others, leaves):
    earlier = [E.Not(r.guard) for r in b.rules[: rule.index - 1]]
    for o in others:
        if action not in o.forbidden:
            continue
        both = E.And(tuple(dict.fromkeys((b.condition, rule.guard, *earlier, o.condition))))
        st, W = _status(b.program(both, schema), p.lo[None], p.hi[None], witnesses=True)
        if st[0] == UNKNOWN:
            # Intervals left it open: try the part's own corners, exactly.
            for x in (_representative(schema, p.lo, p.hi), p.lo, p.hi):
                if E.evaluate(both, x.astype(np.float32)):
                    st, W = np.array([SAT]), x[None]
                    break
        if st[0] == SAT:
            return Conflict(
                f"spec {b.spec.name!r} (rule {rule.index}) demands "
                f"{schema.action_names[action]!r}, which spec {o.spec.name!r} forbids here",
                leaves[p.owner],
                (b.spec.name, o.spec.name),
                W[0].astype(np.float32),
            )
    return None


def _to_subtree(node: dict):
    """Nested part dicts -> :class:`Split` / action index, merging equal-action siblings."""
    if "split" in node:
        left, right = _to_subtree(node["left"]), _to_subtree(node["right"])
        if not isinstance(left, Split) and not isinstance(right, Split) and left == right:
            return left
        f, t = node["split"]
        return Split(int(f), float(t), left, right)
    return int(node["action"])


def _summary(before: TreePolicy, after: TreePolicy, changes: list) -> dict:
    original = {c["leaf"] for c in changes if c["leaf"] < before.node_count}
    split = {c["leaf"] for c in changes if c["leaf"] < before.node_count and c["how"] == "split"}
    return {
        "nodes_before": before.node_count,
        "nodes_after": after.node_count,
        "nodes_modified": len(original),
        "leaves_split": len(split),
        "leaves_relabelled": len(original - split),
        "nodes_added": after.node_count - before.node_count,
        "changes": len(changes),
    }
