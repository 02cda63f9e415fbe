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

from ..verify import lang as E
from ..verify._engine import domain_bounds
from ..verify._intervals import SAT, UNKNOWN, UNSAT, Program
from ._points import (
    _chain_splits,
    _first_splits,
    _moving_chains,
    _representative,
    _split_boxes,
    _status,
    split_points,
)

#: Tests added at most per flagged leaf per round; past it a part is decided over its box.
MAX_SPLITS = 32
#: The label of a part that keeps the flagged leaf's own action.
KEEP = -1
#: Rule combinations compared per part before the guards are cut on regardless.
MAX_COMBOS = 64

NO, YES, OPEN, MAY = 0, 1, 2, 3  # MAY: not NO; YES or OPEN not yet asked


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
        c = self.bound.condition
        if self.spec._assume is not None and isinstance(c, E.And) and len(c.values) == 2:
            return c.values[0], c.values[1]
        return E.TRUE, c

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
        used = sorted(E.variables(ir))
        if len(used) != 1 or schema.features[used[0]].kind == "real":
            return None
        f = used[0]
        low, high = int(dlo[f]), int(dhi[f])
        if high - low + 1 > MAX_TABLE:
            return None
        X = np.repeat(dlo[None].astype(np.float32), high - low + 1, axis=0)
        X[:, f] = np.arange(low, high + 1, dtype=np.float32)
        return cls(f, low, E.evaluate_batch(ir, X).astype(np.int64))

    def status(self, LO, HI) -> np.ndarray:
        a = LO[:, self.feature].astype(np.int64) - self.low
        b = HI[:, self.feature].astype(np.int64) - self.low + 1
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


@dataclass(slots=True, eq=False)  # tens of thousands per round on a large tree
class _Node:
    """A part of a flagged leaf: a box, what is known on it, and (once decided) a test or label.

    ``cond[s]`` is ``NO``/``YES``/``OPEN`` for spec ``s`` (``None`` until
    computed); ``guard[(s, r)]`` the same for rule ``r`` of spec ``s``. A
    decided node has either ``split`` (``(feature, threshold)``, with
    ``left``/``right``) or ``action`` (an action index or :data:`KEEP`).
    """

    owner: int  # index of the flagged leaf in the round
    lo: np.ndarray | None
    hi: np.ndarray | None
    cond: list
    guard: dict
    split: tuple | None = None
    left: _Node | None = None
    right: _Node | None = None
    action: int | None = None
    notes: tuple = ()
    rules: tuple = ()  # (spec name, rule number) whose proposal the label follows
    yes: list | None = None  # while deciding: the flagging specs that hold on it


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


def _and(*values):
    return E.And(tuple(v for v in values if v != E.TRUE)) if len(values) > 1 else values[0]


class Realizer:
    """Turns the flagged leaves of one round into labelled part trees (:class:`_Node`).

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
    """

    def __init__(self, tree, specs: list[Rules], *, split_moving: bool, find) -> None:
        self.tree, self.specs, self.split_moving, self.find = tree, specs, split_moving, find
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
                (s.program(s.condition, sc), s.program(_and(assume, E.Not(core)), sc))
            )
        # Guards on their own (under the condition they would be more precise, but the
        # conjunction's expansion costs several times more per part); the uncovered-state
        # check is exact under the condition all the same.
        self.guards = {}
        for i, s in enumerate(specs):
            for r, rule in enumerate(s.rules):
                if rule.guard != E.TRUE:
                    self.guards[(i, r)] = (
                        s.program(rule.guard, sc),
                        s.program(E.Not(rule.guard), sc),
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
            table = _Table.of(specs[key[0]].rules[key[1]].guard, sc, dlo, dhi)
            if table is not None:
                self.tables[key] = table
        self.failures: list[Failure] = []
        self._memo: dict = {}  # choices and labels by what they depend on: few distinct keys

    # ------------------------------------------------------------------ driver

    def run(self, leaves, flagged, lo, hi) -> list[_Node]:
        """One root :class:`_Node` per flagged leaf ``leaves[k]`` (box ``lo[k]..hi[k]``,
        flagged by the spec indices ``flagged[k]``), every node decided.

        Each pass over the open nodes asks the engine only what the steps of the
        module docstring read, in their order and batched over the nodes: the
        flagging specs' conditions, then (for parts that change) whether each
        other spec may hold, then the guards.
        """
        self.leaves, self.flagged = leaves, flagged
        self.old = [int(self.tree.action[leaf]) for leaf in leaves]
        n_specs = len(self.specs)
        roots = [_Node(k, lo[k], hi[k], [None] * n_specs, {}) for k in range(len(leaves))]
        self.splits = [0] * len(leaves)
        pending = list(roots)
        while pending:
            LO = np.array([n.lo for n in pending])
            HI = np.array([n.hi for n in pending])
            splits: list[tuple] = []  # (row, feature, threshold, left, right)

            def cut(j, n, key, cuts):
                if key not in cuts or self.splits[n.owner] >= MAX_SPLITS:
                    return False
                f, t = cuts[key]
                self.splits[n.owner] += 1
                n.split = (int(f), float(t))
                # NO/YES/OPEN hold on a sub-box (OPEN is asked again); MAY must be asked again.
                cond = [None if v == MAY else v for v in n.cond]
                n.left = _Node(n.owner, None, None, cond, dict(n.guard), notes=n.notes)
                n.right = _Node(n.owner, None, None, list(cond), dict(n.guard), notes=n.notes)
                splits.append((j, f, t, n.left, n.right))
                return True

            # 1. Behaviour: the flagging specs' conditions.
            rows = list(range(len(pending)))
            keys = {j: [("c", s) for s in self.flagged[pending[j].owner]] for j in rows}
            self._ask(pending, LO, HI, keys, exact=True)
            cuts = self._cuts(pending, LO, HI, keys)
            changing = []
            for j in rows:
                n = pending[j]
                step = self._behaviour(n, cuts[j])
                if step == "split":
                    if not cut(j, n, ("c", self._to_cut), cuts[j]):
                        raise AssertionError("a cut was promised")
                elif step == "change":
                    changing.append(j)
            # 2. Allowed actions: may each other spec hold?
            keys = {j: [("c", s) for s in range(n_specs)] for j in changing}
            self._ask(pending, LO, HI, keys, exact=False)
            empty = [j for j in changing if not self._allowed(pending[j])]
            if empty:
                keys = {j: [("c", s) for s in range(n_specs)] for j in empty}
                self._ask(pending, LO, HI, keys, exact=True)
                cuts = self._cuts(pending, LO, HI, keys)
                for j in empty:
                    n = pending[j]
                    active = [s for s in range(n_specs) if n.cond[s] != NO]
                    if not any(n.cond[s] == OPEN and cut(j, n, ("c", s), cuts[j]) for s in active):
                        n.action = KEEP
                        self._prove_conflict(n, active)
            # 3. Rules: the guards of the specs that hold, where the choice depends on them.
            ruled = [j for j in changing if pending[j].split is None and pending[j].action is None]
            keys = {
                j: [("g", s, r) for s in pending[j].yes for r in range(len(self.specs[s].rules))]
                for j in ruled
            }
            self._ask_guards(pending, LO, HI, keys)
            cuts = self._cuts(pending, LO, HI, keys)
            at_point = []
            for j in ruled:
                n = pending[j]
                step = self._rules(n)
                if step is None:
                    continue
                kind, arg = step
                if kind == "split":
                    if not any(cut(j, n, key, cuts[j]) for key in arg):
                        at_point.append(j)
                elif kind == "uncovered":
                    self._uncovered(n, arg)
            if at_point:
                self._label_at_points([pending[j] for j in at_point], LO[at_point], HI[at_point])
            if splits:
                _split_boxes(self.schema, LO, HI, splits)
            pending = [c for _, _, _, left, right in splits for c in (left, right)]
        return roots

    # ------------------------------------------------------------------ statuses

    def _ask(self, nodes, LO, HI, keys: dict, *, exact: bool) -> None:
        """Fill ``cond[s]`` for every ``("c", s)`` of ``keys[j]`` still unknown on node ``j``:
        ``NO``/``YES``/``OPEN`` when ``exact``, else ``NO`` or ``MAY`` (may hold)."""
        for s, (yes, no) in enumerate(self.cond):
            want = (None, OPEN, MAY) if exact else (None, OPEN)
            rows = [j for j, ks in keys.items() if ("c", s) in ks and nodes[j].cond[s] in want]
            if not rows:
                continue
            rows = np.array(rows, dtype=np.int64)
            # MAY rows already passed the first program.
            first = [j for j in rows.tolist() if nodes[j].cond[s] != MAY]
            st = {}
            if first:
                f = np.array(first, dtype=np.int64)
                for j, a in zip(first, _status(yes, LO[f], HI[f])[0].tolist(), strict=True):
                    st[j] = NO if a == UNSAT else MAY
            for j in rows.tolist():
                st.setdefault(j, MAY)
            live = [j for j in rows.tolist() if st[j] == MAY]
            if exact and live:
                f = np.array(live, dtype=np.int64)
                for j, b in zip(live, _status(no, LO[f], HI[f])[0].tolist(), strict=True):
                    st[j] = YES if b == UNSAT else OPEN
            for j, v in st.items():
                nodes[j].cond[s] = v

    def _ask_guards(self, nodes, LO, HI, keys: dict) -> None:
        """Fill each wanted guard, rule by rule, until one surely holds on the node."""
        for (s, r), (yes, no, _, _) in self.guards.items():
            rows = [
                j
                for j, ks in keys.items()
                if ("g", s, r) in ks
                and nodes[j].guard.get((s, r), OPEN) == OPEN
                and all(nodes[j].guard.get((s, q), YES) != YES for q in range(r))
            ]
            if not rows:
                continue
            rows = np.array(rows, dtype=np.int64)
            table = self.tables.get((s, r))
            if table is not None:
                for j, v in zip(rows.tolist(), table.status(LO[rows], HI[rows]).tolist(), strict=True):
                    nodes[j].guard[(s, r)] = v
                continue
            s_yes = _status(yes, LO[rows], HI[rows])[0]
            live = np.flatnonzero(s_yes != UNSAT)
            s_no = np.full(rows.size, UNKNOWN, dtype=s_yes.dtype)
            if live.size:
                s_no[live] = _status(no, LO[rows[live]], HI[rows[live]])[0]
            for j, a, b in zip(rows.tolist(), s_yes.tolist(), s_no.tolist(), strict=True):
                nodes[j].guard[(s, r)] = NO if a == UNSAT else YES if b == UNSAT else OPEN

    def _cuts(self, nodes, LO, HI, keys: dict) -> dict:
        """Per node ``j`` of ``keys``: the first cutting test of each of its open conditions
        and guards (``("c", s)`` or ``("g", s, r)``); only keys with a cut are present."""
        out: dict = {j: {} for j in keys}
        work = [(("c", s), self.cond_points[s], self.cond_chains[s]) for s in range(len(self.specs))]
        work += [(("g", *k), v[2], v[3]) for k, v in self.guards.items()]
        for key, points, chains in work:
            if key[0] == "c":
                rows = [j for j, ks in keys.items() if key in ks and nodes[j].cond[key[1]] == OPEN]
            else:
                rows = [j for j, ks in keys.items() if key in ks and nodes[j].guard.get(key[1:]) == OPEN]
            if not rows:
                continue
            rows = np.array(rows, dtype=np.int64)
            first = _first_splits(points, LO[rows], HI[rows], self.schema)
            chain = (
                _chain_splits(chains, LO[rows], HI[rows])
                if self.split_moving
                else np.full(rows.size, -1, dtype=np.int64)
            )
            for j, p, c in zip(rows.tolist(), first.tolist(), chain.tolist(), strict=True):
                if p >= 0:
                    out[j][key] = points[p]
                elif c >= 0:
                    out[j][key] = (c, 0.5)
        return out

    # ------------------------------------------------------------------ decision

    def _behaviour(self, n: _Node, cuts: dict) -> str:
        """Step 1: ``"keep"`` (labelled), ``"split"`` (on spec :attr:`_to_cut`) or
        ``"change"`` (``n.yes``: the flagging specs that hold, or are taken to)."""
        flagged = self.flagged[n.owner]
        yes = [s for s in flagged if n.cond[s] == YES]
        if not yes:
            open_f = [s for s in flagged if n.cond[s] == OPEN]
            if not open_f:
                n.action = KEEP
                return "keep"
            # A spec no test can decide here is taken to hold on the whole part (the part
            # changes anyway), so the others need no cuts for behaviour's sake: they then
            # restrict and propose like any spec that may hold.
            can_cut = self.splits[n.owner] < MAX_SPLITS
            undecidable = [s for s in open_f if not can_cut or ("c", s) not in cuts]
            if not undecidable:
                self._to_cut = open_f[0]
                return "split"
            for s in undecidable:
                what = " ".join(self.specs[s].spec._condition[1].text.split())
                n.notes += (
                    f"{self.specs[s].name}: condition {what!r} taken to hold on the whole part",
                )
                n.cond[s] = YES  # decided over the part
            yes = undecidable
        n.yes = yes
        return "change"

    def _allowed(self, n: _Node) -> tuple:
        key = tuple(v != NO for v in n.cond)
        out = self._memo.get(key)
        if out is None:
            specs = self.specs
            barred = set().union(*(specs[s].forbidden for s, may in enumerate(key) if may))
            out = self._memo[key] = tuple(a for a in range(self.n_actions) if a not in barred)
        return out

    def _possible(self, n: _Node) -> dict:
        """Per spec that holds: its rules still possible on the node, up to one that surely applies."""
        out = {}
        for s in n.yes:
            rules = []
            for r in range(len(self.specs[s].rules)):
                st = n.guard.get((s, r), YES)
                if st == NO:
                    continue
                rules.append(r)
                if st == YES:
                    break
            out[s] = rules
        return out

    def _rules(self, n: _Node):
        """Step 3: label ``n`` or return ``("split", guard keys to cut on, in order)`` or
        ``("uncovered", checks)`` (labelled too); None when labelled and covered."""
        possible = self._possible(n)
        checks = [
            (s, tuple(rules))
            for s, rules in possible.items()
            if not rules or n.guard.get((s, rules[-1]), YES) != YES
        ]
        if any(not rules for rules in possible.values()):
            n.action = KEEP
            return "uncovered", checks
        allowed = self._allowed(n)
        old = self.old[n.owner]
        key = (allowed, old, tuple((s, tuple(r)) for s, r in possible.items()))
        single = self._memo.get(key)
        if single is None:
            combos = list(itertools.islice(itertools.product(*possible.values()), MAX_COMBOS + 1))
            choices = {self._choose(allowed, dict(zip(possible, c, strict=True)), old) for c in combos}
            single = self._memo[key] = len(choices) == 1 and len(combos) <= MAX_COMBOS
        if not single:
            return "split", [("g", s, r) for s in n.yes for r in possible[s]]
        self._label(n, allowed, {s: rules[0] for s, rules in possible.items()}, exact=possible)
        return ("uncovered", checks) if checks else None

    def _choose(self, allowed, rule_of: dict, old: int) -> int:
        props = [self.specs[s].rules[r].actions for s, r in rule_of.items()]
        dist = self.dist[old]
        return min(allowed, key=lambda a: (-sum(a in p for p in props), dist[a], a))

    def _label(self, n: _Node, allowed, rule_of: dict, *, exact=None) -> None:
        old = self.old[n.owner]
        key = (
            "label",
            allowed,
            old,
            tuple(rule_of.items()),
            None if exact is None else tuple((s, tuple(r)) for s, r in exact.items()),
        )
        if key not in self._memo:
            a = self._choose(allowed, rule_of, old)
            names = self.schema.action_names
            used, notes = [], []
            for s, r in rule_of.items():
                rules = exact[s] if exact is not None else [r]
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
        n.action, n.rules, notes = self._memo[key]
        n.notes += notes

    def _label_at_points(self, nodes, LO, HI) -> None:
        """Fix each open guard at its part's representative state (one exact batch
        evaluation per guard), then label."""
        X32 = _representative(self.schema, LO, HI).astype(np.float32)
        possible = [self._possible(n) for n in nodes]
        holds: dict = {}
        for key, (_, _, _, _) in self.guards.items():
            rows = [k for k, p in enumerate(possible) if key[1] in p.get(key[0], ())]
            if rows:
                value = E.evaluate_batch(self.specs[key[0]].rules[key[1]].guard, X32[rows])
                holds.update({(k, key): bool(v) for k, v in zip(rows, value.tolist(), strict=True)})
        for k, n in enumerate(nodes):
            rule_of = {}
            for s, rules in possible[k].items():
                pick = next(
                    (r for r in rules if n.guard.get((s, r), YES) == YES or holds.get((k, (s, r)))),
                    rules[-1],
                )
                rule_of[s] = pick
                if len(rules) > 1:
                    rule = self.specs[s].rules[pick]
                    n.notes += (
                        f"{self.specs[s].name}: guards decided at the part's known obstacles: "
                        f"rule {rule.index} ({rule.when or 'always'})",
                    )
            self._label(n, self._allowed(n), rule_of)
            checks = [
                (s, tuple(r)) for s, r in possible[k].items() if n.guard.get((s, r[-1]), YES) != YES
            ]
            if checks:
                self._uncovered(n, checks)

    # ------------------------------------------------------------------ failures

    def _uncovered(self, n: _Node, checks) -> None:
        """A state of ``n`` where spec ``s`` holds and none of its possible rules' guards do."""
        for s, rules in checks:
            spec = self.specs[s]
            ir = E.And((spec.condition, *(E.Not(spec.rules[r].guard) for r in rules)))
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

    def _prove_conflict(self, n: _Node, active) -> None:
        """Search ``n`` for a state where specs covering every action all hold."""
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
            ir = E.And(tuple(specs[s].condition for s in combo))
            st, x = self.find(ir, n.lo, n.hi)
            if st != SAT:
                continue
            x32 = x.astype(np.float32)
            holding = [s for s in active if E.evaluate(specs[s].condition, x32)]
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
        self.failures.append(
            Failure(
                "unrealisable",
                "no action is allowed by every spec that may hold on a part of this leaf, and "
                "no axis-aligned test separates "
                + ", ".join(specs[s].name for s in active)
                + " there (no state has them all in force: not a conflict)",
                n.owner,
                tuple(specs[s].name for s in active),
                None,
            )
        )
