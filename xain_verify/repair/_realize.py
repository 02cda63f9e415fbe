"""The joint realiser: one action choice per part of a flagged leaf, over every spec at once.

A flagged leaf's box is cut into parts by axis-aligned tests
(:mod:`._points`); each part ends as a label: ``KEEP`` (the leaf's own action)
or one action. Per part and per spec the realiser knows whether the spec's
condition is false on the whole part (``NO``), true on the whole part
(``YES``) or neither (``OPEN``), decided exactly by the check engine's
interval program (sub-boxes inherit a parent's ``NO``/``YES``). Then, in this
order:

1. **Behaviour.** Where no spec that flagged the leaf can hold, the part keeps
   the leaf's action. Where one may hold but none surely does, the part is cut
   on that spec's tests (the tests its first rules' guards share first); with
   none left (or the leaf's budget of :data:`MAX_SPLITS` tests spent) the
   condition is *decided over the part*: taken to hold on all of it (sound,
   and recorded).
2. **Allowed actions.** The part's action must avoid the forbidden set of every
   spec whose condition may hold on it (``YES`` or ``OPEN``). If no action is
   left, the part is cut on an open spec's tests; with none left the realiser
   looks for a *proof of conflict*: a state of the part at which the
   conditions of specs whose forbidden sets together cover every action all
   hold (intervals, then z3). Only such a state is reported as a conflict,
   with the spec that forbids each action there. If no such state exists the
   part is *unrealisable* (its specs are never all in force at once, but no
   axis-aligned test separates them): exit 1 too, never called a conflict.
3. **Rules.** Each spec that surely holds (and flagged the leaf) proposes the
   actions of its applicable rule: the first whose guard holds. A guard that is
   open on the part leaves several rules possible; the part is cut on the
   guard's tests only if the choice below differs between them. With no test
   left, the guards are evaluated at the part's representative state (free
   cells empty, reals at the midpoint: the paper's reading of a leaf) and that
   is recorded. A state of the part where the spec holds and no rule's guard
   does is *uncovered*: exit 1 with that state.
4. **Choice (the tie-break).** Among the allowed actions: the most specs whose
   proposed set contains it, then the nearest to the leaf's own action in
   ``(v, w)``, then the lowest action index. Every term depends on the set of
   specs only, never on their order, so the output is a function of that set.
   When the chosen action is outside some spec's proposal (the rules clash, or
   another spec forbids what a rule proposes), the part's notes say so.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..verify import lang
from ..verify.engine import SAT, UNKNOWN, UNSAT, Program, domain_bounds
from ._points import (
    _chain_splits,
    _first_splits,
    _moving_chains,
    _representative,
    _status,
    split_points,
)

#: Tests added at most per flagged leaf per round; past it a part is decided over its box.
MAX_SPLITS = 32
#: The label of a part that keeps the flagged leaf's own action.
KEEP = -1
#: Rule combinations compared per part before the guards are cut on regardless.
MAX_COMBOS = 64

NO, YES, OPEN, MAY, UNK = 0, 1, 2, 3, -1  # MAY: not NO (YES or OPEN not asked); UNK: not asked


@dataclass
class Rules:
    """One spec prepared for repair: its bound form, rules and compiled programs."""

    spec: object
    bound: object  # the BoundSpec the check engine takes
    rules: tuple
    programs: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def condition(self):
        """The bound condition, the spec's ``assume`` (domain constraint) included."""
        return self.bound.condition

    @property
    def parts(self):
        """``(assume, core)``: the domain constraint (TRUE if none) and the condition proper.

        Only the core is cut on: outside the domain no state occurs, so its
        action there is free, and a test on ``goal_dist > 0.3`` would only
        grow the tree.
        """
        return self.bound.assume, self.bound.core

    @property
    def forbidden(self) -> frozenset:
        return self.bound.forbidden

    def program(self, ir, schema) -> Program:
        return _program(ir, schema)

    def split_points(self, ir, schema) -> list:
        if ir not in self.points:
            self.points[ir] = split_points(ir, schema)
        return self.points[ir]


_PROGRAMS: dict = {}
#: A condition on one integral feature with at most this many values is decided by table.
MAX_TABLE = 256


class _Table:
    """A condition that reads one integral feature, as its truth table over the domain.

    Exact and vectorised: on a box the condition is ``NO`` where no integer of the
    box's range satisfies it, ``YES`` where all do. (Set membership such as
    ``prev_action in tagged(left)`` expands, negated, into 2^k interval
    conjunctions; the table costs two prefix-sum lookups per box.)
    """

    def __init__(self, feature: int, low: int, truth: np.ndarray) -> None:
        self.feature, self.low = feature, low
        self.true = np.concatenate([[0], np.cumsum(truth)])

    @classmethod
    def of(cls, ir, schema, dlo, dhi):
        used = sorted(lang.variables(ir))
        if len(used) != 1 or schema.features[used[0]].kind == "real":
            return None
        f = used[0]
        low, high = int(dlo[f]), int(dhi[f])
        if high - low + 1 > MAX_TABLE:
            return None
        X = np.repeat(dlo[None].astype(np.float32), high - low + 1, axis=0)
        X[:, f] = np.arange(low, high + 1, dtype=np.float32)
        return cls(f, low, lang.evaluate_batch(ir, X).astype(np.int64))

    def status(self, LO, HI, rows=None) -> np.ndarray:
        """Per box (rows of ``LO``/``HI``, or those of ``rows``)."""
        at = slice(None) if rows is None else rows
        a = LO[at, self.feature].astype(np.int64) - self.low
        b = HI[at, self.feature].astype(np.int64) - self.low + 1
        n_true = self.true[b] - self.true[a]
        return np.where(n_true == 0, NO, np.where(n_true == b - a, YES, OPEN))


def _program(ir, schema) -> Program:
    """The compiled program of ``ir``, kept across calls (compiling a negated chain costs
    tens of milliseconds, more than a small repair). Keyed by the IR itself (frozen,
    structural equality) and the schema's hash; a Program is never mutated."""
    key = (ir, schema.hash)
    if key not in _PROGRAMS:
        if len(_PROGRAMS) >= 512:
            _PROGRAMS.clear()
        _PROGRAMS[key] = Program(ir, schema)
    return _PROGRAMS[key]


class _LinearCmp:
    """A comparison of two integer-linear terms over integral features (``count(...) >
    count(...)``), decided on boxes by its exact range: a linear function takes its
    extremes over a box at corners, and with integer coefficients and values the
    float64 sums are exact."""

    def __init__(self, features, coef, const, op) -> None:
        self.features, self.op = features, op
        self.pos, self.neg = np.maximum(coef, 0), np.minimum(coef, 0)
        self.const = const

    @classmethod
    def of(cls, ir, schema):
        from ._points import _linear

        if not isinstance(ir, lang.Cmp) or ir.op not in ("<", "<=", ">", ">="):
            return None
        a, b = _linear(ir.left), _linear(ir.right)
        if a is None or b is None:
            return None
        coef = dict(a[0])
        for k, v in b[0].items():
            coef[k] = coef.get(k, 0) - v
        const = a[1] - b[1]
        feats = sorted(k for k, v in coef.items() if v != 0)
        if not feats or any(schema.features[f].kind == "real" for f in feats):
            return None
        values = [coef[f] for f in feats] + [const]
        if any(v.denominator != 1 or abs(v) > 2**20 for v in values) or len(feats) > 4096:
            return None
        return cls(
            np.array(feats, dtype=np.int64),
            np.array([int(coef[f]) for f in feats], dtype=np.float64),
            float(const),
            ir.op,
        )

    def status(self, LO, HI, rows=None) -> np.ndarray:
        """Per box (rows of ``LO``/``HI``, or those of ``rows``)."""
        if rows is None:
            lo, hi = LO[:, self.features], HI[:, self.features]
        else:
            lo, hi = LO[np.ix_(rows, self.features)], HI[np.ix_(rows, self.features)]
        low = lo @ self.pos + hi @ self.neg + self.const  # min of sum(coef * x) + const
        high = hi @ self.pos + lo @ self.neg + self.const
        holds_all, holds_none = {
            ">": (low > 0, high <= 0),
            ">=": (low >= 0, high < 0),
            "<": (high < 0, low >= 0),
            "<=": (high <= 0, low > 0),
        }[self.op]
        return np.where(holds_none, NO, np.where(holds_all, YES, OPEN))


@dataclass(frozen=True)
class _Part:
    """A part's owner (flagged leaf index) and box, for the exact searches."""

    owner: int
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True)
class Failure:
    """Why a round cannot complete: ``kind`` is ``"conflict"``, ``"uncovered"`` or
    ``"unrealisable"``; ``witness`` a float32 state of the part (None for unrealisable);
    ``forbidders`` maps each action name to the specs forbidding it at the witness."""

    kind: str
    reason: str
    owner: int
    specs: tuple
    witness: np.ndarray | None
    forbidders: dict = field(default_factory=dict)


def _unique_rows(key: np.ndarray):
    """``np.unique(key, axis=0, return_inverse=True)`` for a non-negative-or-minus-one int
    matrix, packed into one int64 per row when the columns' bit widths fit (much faster)."""
    shifted = key.astype(np.int64) + 1
    widths = [max(1, int(c.max()).bit_length()) for c in shifted.T] if key.size else []
    if key.size and sum(widths) <= 62:
        packed = np.zeros(key.shape[0], dtype=np.int64)
        for c, w in zip(shifted.T, widths, strict=True):
            packed = (packed << w) | c
        _, first, inv = np.unique(packed, return_index=True, return_inverse=True)
        return key[first], inv.ravel()
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    return uniq, inv.ravel()


def _and(*values):
    return lang.And(tuple(v for v in values if v != lang.TRUE)) if len(values) > 1 else values[0]


def join(f, t, left, right):
    """The patch of the test ``x[f] <= t`` over two patches: an int label or
    ``(f, t, left, right)``, equal children collapsed and runs of tests on one
    feature rebuilt minimal."""
    if left == right:
        return left
    if isinstance(left, int) and isinstance(right, int):
        return (f, t, left, right)
    return _one_feature((f, t, left, right))


def _one_feature(p):
    """A subtree whose tests all read one feature is a step function of it: rebuilt with
    one test per change of label (the realiser cuts guard by guard, e.g. on each value
    of ``prev_action`` a set-membership guard names, where the label changes less often)."""
    f = p[0]
    cuts: list = []  # (threshold, label of the interval ending there), in order

    def walk(q) -> bool:
        if isinstance(q, int):
            cuts.append(q)
            return True
        if q[0] != f:
            return False
        if not walk(q[2]):
            return False
        cuts.append(q[1])
        return walk(q[3])

    if not walk(p):
        return p
    # cuts alternates label, threshold, label, ...: merge runs of one label.
    labels, thresholds = [cuts[0]], []
    for k in range(1, len(cuts), 2):
        if cuts[k + 1] != labels[-1]:
            thresholds.append(cuts[k])
            labels.append(cuts[k + 1])

    def rebuild(lo: int, hi: int):
        # Labels lo..hi (inclusive) with the thresholds between them: balanced.
        if lo == hi:
            return labels[lo]
        mid = (lo + hi) // 2
        return (f, thresholds[mid], rebuild(lo, mid), rebuild(mid + 1, hi))

    return rebuild(0, len(labels) - 1)


class Realizer:
    """Turns the flagged leaves of one round into patches, one action per part (see above).

    Parameters
    ----------
    tree : TreePolicy
    specs : list of Rules
        In canonical order (the caller sorts them).
    split_moving : bool
        Also cut ``moving`` terms on the known obstacles' other frames.
    find : callable
        ``find(ir, lo, hi) -> (status, state)``: an exact search for a state of
        the box satisfying ``ir`` (intervals, then z3).
    coarse : bool, default=False
        Cut only where no action suits a whole part (step 2) or the rules' choice
        depends on a guard (step 3), never for behaviour (step 1): a flagging
        spec's open condition is taken to hold on the whole part. Fewer tests;
        states of the leaf outside the violating region may change action
        (``max_growth``'s smaller candidate, recorded per part).
    """

    def __init__(self, tree, specs: list[Rules], *, split_moving: bool, find, coarse=False) -> None:
        self.tree, self.specs, self.split_moving, self.find = tree, specs, split_moving, find
        self.coarse = coarse
        sc = self.schema = tree.schema
        self.n_actions = sc.n_actions
        acts = sc.actions
        self.dist = [
            [math.hypot(acts[a].v - acts[b].v, acts[a].w - acts[b].w) for b in range(sc.n_actions)]
            for a in range(sc.n_actions)
        ]
        # YES on a part: no domain state of it falsifies the condition; NO: none satisfies it.
        self.cond = []
        for s in specs:
            assume, core = s.parts
            self.cond.append(
                (s.program(s.condition, sc), s.program(_and(assume, lang.Not(core)), sc))
            )
        # Guards on their own (under the condition they would be more precise, but the
        # conjunction's expansion costs several times more per part); the uncovered-state
        # check is exact under the condition all the same.
        self.guards = {}
        for i, s in enumerate(specs):
            for r, rule in enumerate(s.rules):
                if rule.guard != lang.TRUE:
                    self.guards[(i, r)] = (
                        s.program(rule.guard, sc),
                        s.program(lang.Not(rule.guard), sc),
                        s.split_points(rule.guard, sc),
                        _moving_chains(rule.guard),
                    )
        # A spec's condition tests, those its rules' guards share first: a cut that decides
        # a guard too spares a later cut of the same cell.
        self.cond_points = []
        for i, s in enumerate(specs):
            own = s.split_points(s.parts[1], sc)
            shared = [
                p
                for r in range(len(s.rules))
                if (i, r) in self.guards
                for p in self.guards[(i, r)][2]
                if p in own
            ]
            self.cond_points.append(list(dict.fromkeys(shared + own)))
        self.cond_chains = [_moving_chains(s.parts[1]) for s in specs]
        dlo, dhi = domain_bounds(sc)
        self.tables = {}
        for key, (_, _, _, _) in self.guards.items():
            guard_ir = specs[key[0]].rules[key[1]].guard
            table = _Table.of(guard_ir, sc, dlo, dhi) or _LinearCmp.of(guard_ir, sc)
            if table is not None:
                self.tables[key] = table
        self.failures: list[Failure] = []
        self._memo: dict = {}  # choices and labels by what they depend on: few distinct keys

    # ------------------------------------------------------------------ driver

    def run(self, leaves, flagged, lo, hi) -> list:
        """One patch (:meth:`patches`) per flagged leaf ``leaves[k]`` (box ``lo[k]..hi[k]``,
        flagged by the spec indices ``flagged[k]``), every part decided.

        The open parts of all leaves are one batch: per pass, the steps of the
        module docstring run as array operations over the batch (statuses per
        spec and guard, cuts per test list, allowed actions as bit masks), and
        the choice itself is made once per distinct combination of what it
        depends on (allowed actions, the leaf's action, the rules possible),
        however many parts share it. A part's notes and rules are gathered per
        flagged leaf (its change record reports them per leaf).
        """
        S = len(self.specs)
        L = len(leaves)
        self.leaves, self.flagged = leaves, flagged
        self.old = np.array([int(self.tree.action[leaf]) for leaf in leaves], dtype=np.int64)
        self.notes = [set() for _ in range(L)]
        self.used = [set() for _ in range(L)]
        self.splits = np.zeros(L, dtype=np.int64)
        F = np.zeros((L, S), dtype=bool)
        for k, fl in enumerate(flagged):
            F[k, list(fl)] = True
        gkeys = [(s, r) for s in range(S) for r in range(len(self.specs[s].rules))]
        self.gkeys = gkeys
        G = len(gkeys)
        fmask = np.array([sum(1 << a for a in sp.forbidden) for sp in self.specs], dtype=np.int64)
        every = (1 << self.n_actions) - 1
        # The part trees: node k < L is leaf k's root.
        self.node_split: list = [None] * L
        self.node_kids: list = [None] * L
        self.node_action: list = [None] * L
        ids = np.arange(L)
        owner = np.arange(L)
        LO, HI = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        cond = np.full((L, S), UNK, dtype=np.int8)
        guard = np.full((L, G), UNK, dtype=np.int8)
        for g, (sp, r) in enumerate(gkeys):
            if (sp, r) not in self.guards:
                guard[:, g] = YES
        while ids.size:
            n = ids.size
            Fo = F[owner]
            split_f = np.full(n, -1, dtype=np.int64)
            split_t = np.zeros(n, dtype=np.float64)
            done = np.zeros(n, dtype=bool)
            can_cut = self.splits[owner] < MAX_SPLITS

            cutting = (split_f, split_t, done, owner)
            # 1. Behaviour: the flagging specs' conditions, exactly.
            self._ask(cond, LO, HI, Fo, exact=True)
            yesF = Fo & (cond == YES)
            openF = Fo & (cond == OPEN)
            keep = ~yesF.any(1) & ~openF.any(1)
            for i in np.flatnonzero(keep).tolist():
                self.node_action[ids[i]] = KEEP
            done |= keep
            need = ~done & ~yesF.any(1)
            if self.coarse:
                # Not cut for behaviour: the condition is taken to hold on the part, and
                # asked again (not inherited) in the parts a later cut makes.
                undecidable = openF & need[:, None]
            else:
                cut_c = self._cut_conditions(LO, HI, openF & need[:, None])
                has_cut = cut_c[0] >= 0  # (n, S)
                undecidable = openF & need[:, None] & (~has_cut | ~can_cut[:, None])
                split_b = need & ~undecidable.any(1)
                if split_b.any():
                    rows = np.flatnonzero(split_b)
                    first = np.argmax(openF[rows], axis=1)
                    self._take_cut(cutting, rows, cut_c[0][rows, first], cut_c[1][rows, first])
            take = need & undecidable.any(1)
            Y = yesF.copy()
            if take.any():
                Y[take] = undecidable[take]
                if not self.coarse:
                    cond[take] = np.where(undecidable[take], YES, cond[take])
                take_rows = np.flatnonzero(take)
                i, sp = np.nonzero(undecidable[take])
                pairs, _ = _unique_rows(np.column_stack([owner[take_rows[i]], sp]))
                for k, sp_ in pairs.tolist():
                    what = " ".join(self.specs[sp_].spec.text["condition"].split())
                    self.notes[k].add(
                        f"{self.specs[sp_].name}: condition {what!r} taken to hold on the whole part"
                    )
            changing = ~done & Y.any(1)
            # 2. Allowed actions: may each spec hold?
            self._ask(cond, LO, HI, np.repeat(changing[:, None], S, axis=1), exact=False)
            may = cond != NO
            barred = np.bitwise_or.reduce(np.where(may, fmask[None, :], 0), axis=1)
            allowed = every & ~barred
            empty = changing & (allowed == 0)
            if empty.any():
                self._ask(cond, LO, HI, np.repeat(empty[:, None], S, axis=1) & may, exact=True)
                cut_e = self._cut_conditions(LO, HI, empty[:, None] & (cond == OPEN))
                ok = (cut_e[0] >= 0) & can_cut[:, None]
                rows = np.flatnonzero(empty & ok.any(1))
                if rows.size:
                    first = np.argmax(ok[rows], axis=1)
                    self._take_cut(cutting, rows, cut_e[0][rows, first], cut_e[1][rows, first])
                for i in np.flatnonzero(empty & ~ok.any(1)).tolist():
                    self.node_action[ids[i]] = KEEP
                    done[i] = True
                    active = [sp for sp in range(S) if cond[i, sp] != NO]
                    spent = bool((cut_e[0][i] >= 0).any())  # a test exists, the budget is gone
                    self._prove_conflict(_Part(int(owner[i]), LO[i], HI[i]), active, spent)
            # 3. Rules.
            ruled = changing & ~done
            possible, covered = self._ask_guards(guard, LO, HI, Y & ruled[:, None])
            none = ruled & (Y & (possible == 0)).any(1)
            for i in np.flatnonzero(none).tolist():
                self.node_action[ids[i]] = KEEP
                done[i] = True
                self._uncovered_row(i, owner, LO, HI, Y, possible, covered)
            ruled &= ~none
            if ruled.any():
                rows = np.flatnonzero(ruled)
                key = np.column_stack([allowed[rows], self.old[owner[rows]], possible[rows]])
                uniq, inv = _unique_rows(key)
                single = np.array([self._single(u) for u in uniq.tolist()], dtype=bool)[inv]
                lab = rows[single]
                if lab.size:
                    self._label_rows(lab, ids, owner, allowed, possible, exact=True)
                    self._check_covered(lab, owner, LO, HI, Y, possible, covered)
                multi = rows[~single]
                if multi.size:
                    cut_g = self._cut_guards(LO, HI, guard, possible, multi)
                    ok = (cut_g[0] >= 0) & can_cut[multi, None]
                    by_guard = ok.any(1)
                    if by_guard.any():
                        first = np.argmax(ok[by_guard], axis=1)
                        self._take_cut(
                            cutting,
                            multi[by_guard],
                            cut_g[0][by_guard, first],
                            cut_g[1][by_guard, first],
                        )
                    point = multi[~by_guard]
                    if point.size:
                        rule_of = self._at_points(point, LO, HI, guard, possible, owner)
                        self._label_rows(point, ids, owner, allowed, rule_of, exact=False)
                        self._check_covered(point, owner, LO, HI, Y, possible, covered)
            # 4. Cut: children inherit NO/YES/OPEN (OPEN is asked again), never MAY.
            rows = np.flatnonzero(split_f >= 0)
            if not rows.size:
                break
            f, t = split_f[rows], split_t[rows]
            integral = np.asarray(self.schema.integral, dtype=bool)[f]
            k = np.arange(rows.size)
            lo_l, hi_l, lo_r, hi_r = LO[rows], HI[rows], LO[rows].copy(), HI[rows].copy()
            hi_l = hi_l.copy()
            hi_l[k, f] = np.where(integral, np.floor(t), t)
            up = np.nextafter(t.astype(np.float32), np.float32(np.inf)).astype(np.float64)
            lo_r[k, f] = np.where(integral, np.floor(t) + 1, up)
            base = len(self.node_action)
            m = rows.size
            self.node_split += [None] * (2 * m)
            self.node_kids += [None] * (2 * m)
            self.node_action += [None] * (2 * m)
            for j, (i, ff, tt) in enumerate(
                zip(rows.tolist(), f.tolist(), t.tolist(), strict=True)
            ):
                self.node_split[ids[i]] = (int(ff), float(tt))
                self.node_kids[ids[i]] = (base + j, base + m + j)
            ids = np.concatenate([base + np.arange(m), base + m + np.arange(m)])
            owner = np.concatenate([owner[rows], owner[rows]])
            LO = np.concatenate([lo_l, lo_r])
            HI = np.concatenate([hi_l, hi_r])
            c = np.where(cond[rows] == MAY, UNK, cond[rows]).astype(np.int8)
            cond = np.concatenate([c, c])
            guard = np.concatenate([guard[rows], guard[rows]])
        return self.patches()

    def patches(self) -> list:
        """The patch of every flagged leaf of the last :meth:`run`: an int label or
        ``(f, t, left, right)`` (:func:`join`), made bottom-up from the part
        arrays (children are numbered after their parent)."""
        n = len(self.node_action)
        out: list = [None] * n
        split, kids, act = self.node_split, self.node_kids, self.node_action
        for i in range(n - 1, -1, -1):
            if split[i] is None:
                out[i] = int(act[i])
            else:
                a, b = kids[i]
                out[i] = join(split[i][0], split[i][1], out[a], out[b])
                out[a] = out[b] = None
        return out[: len(self.leaves)]

    def _take_cut(self, cutting, rows, feats, thrs) -> None:
        """Rows (open, not yet decided this pass) that get a test; the budget is counted."""
        split_f, split_t, done, owner = cutting
        split_f[rows], split_t[rows] = feats, thrs
        done[rows] = True
        np.add.at(self.splits, owner[rows], 1)

    # ------------------------------------------------------------------ statuses

    def _ask(self, cond, LO, HI, want, *, exact: bool) -> None:
        """Fill ``cond[i, s]`` where ``want[i, s]`` and it is not known: ``NO``/``YES``/``OPEN``
        when ``exact``, else ``NO`` or ``MAY`` (may hold)."""
        for s, (yes, no) in enumerate(self.cond):
            c = cond[:, s]
            todo = want[:, s] & ((c == UNK) | (c == OPEN) | ((c == MAY) if exact else False))
            rows = np.flatnonzero(todo & (c != MAY))
            if rows.size:
                st = _status(yes, LO, HI, rows=rows)[0]
                cond[rows, s] = np.where(st == UNSAT, NO, MAY)
            if exact:
                rows = np.flatnonzero(todo & (cond[:, s] == MAY))
                if rows.size:
                    st = _status(no, LO, HI, rows=rows)[0]
                    cond[rows, s] = np.where(st == UNSAT, YES, OPEN)

    def _ask_guards(self, guard, LO, HI, want):
        """Fill the guards of each spec in ``want[i, s]``, rule by rule until one surely
        holds; return ``possible`` (per row and spec: a bit mask of the rules that may
        apply) and ``covered`` (whether the last of them surely applies)."""
        n, S = want.shape
        possible = np.zeros((n, S), dtype=np.int64)
        covered = np.zeros((n, S), dtype=bool)
        stopped = np.zeros((n, S), dtype=bool)
        for g, (s, r) in enumerate(self.gkeys):
            live = want[:, s] & ~stopped[:, s]
            rows = np.flatnonzero(live & ((guard[:, g] == UNK) | (guard[:, g] == OPEN)))
            if rows.size:
                table = self.tables.get((s, r))
                if table is not None:
                    guard[rows, g] = table.status(LO, HI, rows)
                else:
                    yes, no, _, _ = self.guards[(s, r)]
                    st = _status(yes, LO, HI, rows=rows)[0]
                    v = np.where(st == UNSAT, NO, OPEN).astype(np.int8)
                    live_rows = rows[v == OPEN]
                    if live_rows.size:
                        st2 = _status(no, LO, HI, rows=live_rows)[0]
                        v[v == OPEN] = np.where(st2 == UNSAT, YES, OPEN)
                    guard[rows, g] = v
            on = live & (guard[:, g] != NO)
            possible[on, s] |= 1 << r
            hit = live & (guard[:, g] == YES)
            covered[hit, s] = True
            stopped[hit, s] = True
        return possible, covered

    def _cut_conditions(self, LO, HI, want):
        """Per row and spec where ``want``: the first cutting test of the spec's condition,
        as ``(features, thresholds)`` arrays of shape (n, S) (feature -1: none)."""
        n, S = want.shape
        feats = np.full((n, S), -1, dtype=np.int64)
        thrs = np.zeros((n, S), dtype=np.float64)
        for s in range(S):
            rows = np.flatnonzero(want[:, s])
            if rows.size:
                f, t = self._first_cut(self.cond_points[s], self.cond_chains[s], LO, HI, rows)
                feats[rows, s], thrs[rows, s] = f, t
        return feats, thrs

    def _cut_guards(self, LO, HI, guard, possible, at):
        """Per row of ``at`` and guard key (in order): the first cutting test of an open,
        possible guard."""
        n = at.size
        G = len(self.gkeys)
        feats = np.full((n, G), -1, dtype=np.int64)
        thrs = np.zeros((n, G), dtype=np.float64)
        for g, (s, r) in enumerate(self.gkeys):
            if (s, r) not in self.guards:
                continue
            _, _, points, chains = self.guards[(s, r)]
            if not points and not (self.split_moving and chains.size):
                continue  # nothing to cut on
            rows = np.flatnonzero((guard[at, g] == OPEN) & ((possible[at, s] >> r) & 1 == 1))
            if rows.size:
                f, t = self._first_cut(points, chains, LO, HI, at[rows])
                feats[rows, g], thrs[rows, g] = f, t
        return feats, thrs

    def _first_cut(self, points, chains, lo, hi, rows):
        """The first cutting test of ``points`` (then ``chains``) per box ``rows``."""
        first = _first_splits(points, lo, hi, self.schema, rows)
        f = np.full(rows.size, -1, dtype=np.int64)
        t = np.zeros(rows.size, dtype=np.float64)
        if points:
            pf = np.array([p[0] for p in points], dtype=np.int64)
            pt = np.array([p[1] for p in points], dtype=np.float64)
            hit = first >= 0
            f[hit], t[hit] = pf[first[hit]], pt[first[hit]]
        if self.split_moving:
            chain = _chain_splits(chains, lo, hi, rows)
            use = (f < 0) & (chain >= 0)
            f[use], t[use] = chain[use], 0.5
        return f, t

    # ------------------------------------------------------------------ decision

    def _rules_of(self, masks) -> dict:
        """``{spec: [rules]}`` from per-spec bit masks (specs with an empty mask left out)."""
        out = {}
        for s, m in enumerate(masks):
            if m:
                out[s] = [r for r in range(len(self.specs[s].rules)) if (m >> r) & 1]
        return out

    def _single(self, key) -> bool:
        """Whether the choice is the same for every combination of possible rules."""
        key = tuple(key)
        if key not in self._memo:
            allowed_mask, old, *masks = key
            allowed = [a for a in range(self.n_actions) if (allowed_mask >> a) & 1]
            possible = self._rules_of(masks)
            combos = list(itertools.islice(itertools.product(*possible.values()), MAX_COMBOS + 1))
            choices = {
                self._choose(allowed, dict(zip(possible, c, strict=True)), old) for c in combos
            }
            self._memo[key] = len(choices) == 1 and len(combos) <= MAX_COMBOS
        return self._memo[key]

    def _label_rows(self, rows, ids, owner, allowed, rules, *, exact: bool) -> None:
        """Label ``rows``: ``rules`` is the possible-rule mask matrix (``exact``: the choice
        is the same for all of them) or, after a point decision, the chosen rule per spec
        (-1: none) as a matrix. One choice per distinct key; notes and rules per leaf."""
        key = np.column_stack([allowed[rows], self.old[owner[rows]], rules[rows]])
        uniq, inv = _unique_rows(key)
        out = []
        for u in uniq.tolist():
            allowed_mask, old, *masks = u
            if exact:
                possible = self._rules_of(masks)
                rule_of = {s: rs[0] for s, rs in possible.items()}
            else:
                possible = {s: [r] for s, r in enumerate(masks) if r >= 0}
                rule_of = {s: r for s, r in enumerate(masks) if r >= 0}
            allowed_list = tuple(a for a in range(self.n_actions) if (allowed_mask >> a) & 1)
            out.append(self._label(allowed_list, old, rule_of, possible))
        pairs, _ = _unique_rows(np.column_stack([inv, owner[rows]]))
        for j, k in pairs.tolist():
            _, used, notes = out[j]
            self.used[k].update(used)
            self.notes[k].update(notes)
        for i, j in zip(ids[rows].tolist(), inv.tolist(), strict=True):
            self.node_action[i] = out[j][0]

    def _label(self, allowed, old, rule_of: dict, possible: dict):
        key = (
            "label",
            allowed,
            old,
            tuple(rule_of.items()),
            tuple((s, tuple(r)) for s, r in possible.items()),
        )
        if key not in self._memo:
            a = self._choose(allowed, rule_of, old)
            names = self.schema.action_names
            used, notes = [], []
            for s, rules in possible.items():
                for q in rules:
                    rule = self.specs[s].rules[q]
                    if a in rule.actions:
                        used.append((self.specs[s].name, rule.index))
                    else:
                        proposed = ", ".join(names[x] for x in rule.actions)
                        notes.append(
                            f"{self.specs[s].name} rule {rule.index} proposes {proposed}; "
                            f"{names[a]} is used, allowed by every spec here"
                        )
            self._memo[key] = (a, tuple(dict.fromkeys(used)), tuple(notes))
        return self._memo[key]

    def _choose(self, allowed, rule_of: dict, old: int) -> int:
        props = [self.specs[s].rules[r].actions for s, r in rule_of.items()]
        dist = self.dist[old]
        return min(allowed, key=lambda a: (-sum(a in p for p in props), dist[a], a))

    def _at_points(self, rows, LO, HI, guard, possible, owner):
        """Per row: the rule of each spec fixed at the part's representative state (one
        exact batch evaluation per guard): a matrix of rule indices (-1: spec not held)."""
        S = possible.shape[1]
        X32 = _representative(self.schema, LO[rows], HI[rows]).astype(np.float32)
        X64 = X32.astype(np.float64)
        pick = np.full((rows.size, S), -1, dtype=np.int64)
        last = np.full((rows.size, S), -1, dtype=np.int64)
        for g, (s, r) in enumerate(self.gkeys):
            on = ((possible[rows, s] >> r) & 1 == 1) & (pick[:, s] < 0)
            if not on.any():
                continue
            last[on, s] = r
            holds = guard[rows, g] == YES
            test = np.flatnonzero(on & ~holds)
            if test.size:
                # A point box is decided exactly by the interval program; evaluation
                # (exact rationals, slower) only where it answers UNKNOWN.
                table = self.tables.get((s, r))
                if table is not None:
                    st = np.where(table.status(X64, X64, test) == YES, SAT, UNSAT)
                else:
                    st = self.guards[(s, r)][0].decide(X64, X64, rows=test)
                value = st == SAT
                unknown = np.flatnonzero(st == UNKNOWN)
                if unknown.size:
                    guard_ir = self.specs[s].rules[r].guard
                    value[unknown] = lang.evaluate_batch(guard_ir, X32[test[unknown]])
                holds[test] = value
            pick[on & holds, s] = r
        pick = np.where((pick < 0) & (last >= 0), last, pick)
        masks = possible[rows]
        multi = (masks & (masks - 1)) != 0  # more than one rule possible
        i, sp = np.nonzero(multi)
        if i.size:
            seen, _ = _unique_rows(np.column_stack([owner[rows[i]], sp, pick[i, sp]]))
            for k, sp_, q in seen.tolist():
                rule = self.specs[sp_].rules[q]
                self.notes[k].add(
                    f"{self.specs[sp_].name}: guards decided at the part's known obstacles: "
                    f"rule {rule.index} ({rule.when or 'always'})"
                )
        out = np.full((LO.shape[0], S), -1, dtype=np.int64)
        out[rows] = pick
        return out

    def _check_covered(self, rows, owner, LO, HI, Y, possible, covered) -> None:
        """Rows where a spec holds but its last possible rule may not apply: look for a
        state no rule covers (exact)."""
        open_ = Y[rows] & ~covered[rows]
        for i in rows[open_.any(1)].tolist():
            self._uncovered_row(i, owner, LO, HI, Y, possible, covered)

    def _uncovered_row(self, i, owner, LO, HI, Y, possible, covered) -> None:
        checks = [
            (s, tuple(r for r in range(len(self.specs[s].rules)) if (possible[i, s] >> r) & 1))
            for s in range(Y.shape[1])
            if Y[i, s] and not covered[i, s]
        ]
        self._uncovered(_Part(int(owner[i]), LO[i], HI[i]), checks)

    # ------------------------------------------------------------------ failures

    def _uncovered(self, n: _Part, checks) -> None:
        """A state of ``n`` where spec ``s`` holds and none of its possible rules' guards do."""
        for s, rules in checks:
            spec = self.specs[s]
            ir = lang.And((spec.condition, *(lang.Not(spec.rules[r].guard) for r in rules)))
            st, x = self.find(ir, n.lo, n.hi)
            if st == SAT:
                self.failures.append(
                    Failure(
                        "uncovered",
                        f"no repair rule of spec {spec.name!r} applies to this state",
                        n.owner,
                        (spec.name,),
                        x,
                    )
                )
                return

    def _prove_conflict(self, n: _Part, active, spent: bool = False) -> None:
        """Search ``n`` for a state where specs covering every action all hold (``spent``:
        a test would still cut the part, but the leaf's :data:`MAX_SPLITS` are used)."""
        specs = self.specs
        every = set(range(self.n_actions))
        covers = []
        for size in range(1, len(active) + 1):
            for combo in itertools.combinations(active, size):
                if set().union(*(specs[s].forbidden for s in combo)) >= every and not any(
                    set(c) <= set(combo) for c in covers
                ):
                    covers.append(combo)
        names = self.schema.action_names
        for combo in covers:
            ir = lang.And(tuple(specs[s].condition for s in combo))
            st, x = self.find(ir, n.lo, n.hi)
            if st != SAT:
                continue
            x32 = x.astype(np.float32)
            holding = [s for s in active if lang.evaluate(specs[s].condition, x32)]
            forbidders = {
                names[a]: [specs[s].name for s in holding if a in specs[s].forbidden]
                for a in range(self.n_actions)
            }
            listed = "; ".join(f"{a}: {', '.join(v)}" for a, v in forbidders.items())
            self.failures.append(
                Failure(
                    "conflict",
                    f"specs {', '.join(specs[s].name for s in combo)} forbid every action "
                    f"here ({listed})",
                    n.owner,
                    tuple(specs[s].name for s in combo),
                    x,
                    forbidders,
                )
            )
            return
        why = (
            f"the leaf's budget of {MAX_SPLITS} tests (MAX_SPLITS) is spent before its tests "
            "separate "
            if spent
            else "no axis-aligned test separates "
        )
        self.failures.append(
            Failure(
                "unrealisable",
                "no action is allowed by every spec that may hold on a part of this leaf, and "
                + why
                + ", ".join(specs[s].name for s in active)
                + " there (no state has them all in force: not a conflict)",
                n.owner,
                tuple(specs[s].name for s in active),
                None,
            )
        )
