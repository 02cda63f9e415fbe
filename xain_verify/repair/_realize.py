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

NO, YES, OPEN = 0, 1, 2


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
        # Keyed by the IR itself (frozen, structural equality): compiling costs milliseconds.
        if ir not in self.programs:
            self.programs[ir] = Program(ir, schema)
        return self.programs[ir]

    def split_points(self, ir, schema) -> list:
        if ir not in self.points:
            self.points[ir] = split_points(ir, schema)
        return self.points[ir]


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
        # A guard matters only where its spec holds: decided under the condition.
        self.guards = {}
        for i, s in enumerate(specs):
            for r, rule in enumerate(s.rules):
                if rule.guard != E.TRUE:
                    self.guards[(i, r)] = (
                        s.program(_and(s.condition, rule.guard), sc),
                        s.program(_and(s.condition, E.Not(rule.guard)), sc),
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
        self.failures: list[Failure] = []

    # ------------------------------------------------------------------ driver

    def run(self, leaves, flagged, lo, hi) -> list[_Node]:
        """One root :class:`_Node` per flagged leaf ``leaves[k]`` (box ``lo[k]..hi[k]``,
        flagged by the spec indices ``flagged[k]``), every node decided."""
        self.leaves, self.flagged = leaves, flagged
        self.old = [int(self.tree.action[leaf]) for leaf in leaves]
        n_specs = len(self.specs)
        roots = [_Node(k, lo[k], hi[k], [None] * n_specs, {}) for k in range(len(leaves))]
        self.splits = [0] * len(leaves)
        pending = list(roots)
        while pending:
            self._statuses(pending)
            cuts = self._cuts(pending)
            nxt: list[_Node] = []
            split_rows: list[tuple] = []
            conflicts, uncovered, at_point = [], [], []
            for j, n in enumerate(pending):
                out = self._decide(n, cuts[j])
                if out is None:
                    continue
                kind, arg = out
                if kind == "split":
                    f, t = arg
                    self.splits[n.owner] += 1
                    n.split = (int(f), float(t))
                    n.left = _Node(n.owner, None, None, list(n.cond), dict(n.guard), notes=n.notes)
                    n.right = _Node(n.owner, None, None, list(n.cond), dict(n.guard), notes=n.notes)
                    split_rows.append((j, f, t, n.left, n.right))
                    nxt += (n.left, n.right)
                elif kind == "conflict":
                    conflicts.append((n, arg))
                elif kind == "point":
                    at_point.append((n, arg))
                elif kind == "uncovered":
                    uncovered.append((n, arg))
            if split_rows:
                LO = np.array([n.lo for n in pending])
                HI = np.array([n.hi for n in pending])
                _split_boxes(self.schema, LO, HI, split_rows)
            for n, (yes, possible) in at_point:
                self._label_at_point(n, yes, possible)
            for n, active in conflicts:
                self._prove_conflict(n, active)
            for n, checks in uncovered:
                self._uncovered(n, checks)
            pending = nxt
        return roots

    # ------------------------------------------------------------------ statuses

    def _statuses(self, nodes) -> None:
        """Fill ``cond`` for every spec and ``guard`` for the flagging specs' rules."""
        LO = np.array([n.lo for n in nodes])
        HI = np.array([n.hi for n in nodes])
        for s, (yes, no) in enumerate(self.cond):
            rows = [j for j, n in enumerate(nodes) if n.cond[s] is None or n.cond[s] == OPEN]
            self._decide_rows(nodes, rows, LO, HI, yes, no, lambda n, v, s=s: n.cond.__setitem__(s, v))
        for (s, r), (yes, no, _, _) in self.guards.items():
            rows = [
                j
                for j, n in enumerate(nodes)
                if s in self.flagged[n.owner]
                and n.cond[s] != NO
                and n.guard.get((s, r), OPEN) == OPEN
                and all(n.guard.get((s, q), YES if (s, q) not in self.guards else OPEN) != YES for q in range(r))
            ]
            self._decide_rows(
                nodes, rows, LO, HI, yes, no, lambda n, v, key=(s, r): n.guard.__setitem__(key, v)
            )

    @staticmethod
    def _decide_rows(nodes, rows, LO, HI, yes, no, put) -> None:
        if not rows:
            return
        rows = np.array(rows, dtype=np.int64)
        s_yes, _ = _status(yes, LO[rows], HI[rows])
        live = np.flatnonzero(s_yes != UNSAT)
        s_no = np.full(rows.size, UNKNOWN, dtype=s_yes.dtype)
        if live.size:
            s_no[live] = _status(no, LO[rows[live]], HI[rows[live]])[0]
        for j, a, b in zip(rows.tolist(), s_yes.tolist(), s_no.tolist(), strict=True):
            put(nodes[j], NO if a == UNSAT else YES if b == UNSAT else OPEN)

    def _cuts(self, nodes) -> list[dict]:
        """Per node: the first cutting test of each open condition and guard, by key
        (``("c", s)`` or ``("g", s, r)``); only keys with a cut are present."""
        out: list[dict] = [{} for _ in nodes]
        LO = np.array([n.lo for n in nodes])
        HI = np.array([n.hi for n in nodes])
        work = [(("c", s), self.cond_points[s], self.cond_chains[s]) for s in range(len(self.specs))]
        work += [(("g", *k), v[2], v[3]) for k, v in self.guards.items()]
        for key, points, chains in work:
            if key[0] == "c":
                rows = [j for j, n in enumerate(nodes) if n.cond[key[1]] == OPEN]
            else:
                rows = [j for j, n in enumerate(nodes) if n.guard.get(key[1:]) == OPEN]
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

    def _decide(self, n: _Node, cuts: dict):
        """Label ``n`` or say what to do with it: ``("split", (f, t))``, ``("point", ...)``,
        ``("conflict", active)`` or ``("uncovered", checks)``; None when labelled."""
        specs = self.specs
        can_cut = self.splits[n.owner] < MAX_SPLITS
        flagged = self.flagged[n.owner]
        yes = [s for s in flagged if n.cond[s] == YES]
        if not yes:
            open_f = [s for s in flagged if n.cond[s] == OPEN]
            if not open_f:
                n.action = KEEP
                return None
            # A spec no test can decide here is taken to hold on the whole part (the part
            # changes anyway), so the others need no cuts for behaviour's sake: they then
            # restrict and propose like any spec that may hold.
            undecidable = [s for s in open_f if not can_cut or ("c", s) not in cuts]
            if not undecidable:
                return "split", cuts[("c", open_f[0])]
            open_f = undecidable
            for s in open_f:
                what = " ".join(specs[s].spec._condition[1].text.split())
                n.notes += (f"{specs[s].name}: condition {what!r} taken to hold on the whole part",)
                n.cond[s] = YES  # decided over the part
            yes = open_f
        active = [s for s in range(len(specs)) if n.cond[s] != NO]
        barred = set().union(*(specs[s].forbidden for s in active))
        allowed = [a for a in range(self.n_actions) if a not in barred]
        if not allowed:
            if can_cut:
                for s in active:
                    if n.cond[s] == OPEN and ("c", s) in cuts:
                        return "split", cuts[("c", s)]
            n.action = KEEP
            return "conflict", active
        possible = {}
        checks = []  # (spec, rules possible) where a state may be covered by no rule
        for s in yes:
            rules = []
            for r in range(len(specs[s].rules)):
                st = n.guard.get((s, r), YES)
                if st == NO:
                    continue
                rules.append(r)
                if st == YES:
                    break
            else:
                checks.append((s, tuple(rules)))
            possible[s] = rules
        if any(not rules for rules in possible.values()):
            n.action = KEEP
            return "uncovered", checks
        old = self.old[n.owner]
        combos = list(itertools.islice(itertools.product(*possible.values()), MAX_COMBOS + 1))
        choices = {self._choose(allowed, dict(zip(possible, c, strict=True)), old) for c in combos}
        if len(choices) > 1 or len(combos) > MAX_COMBOS:
            if can_cut:
                for s in yes:
                    for r in possible[s]:
                        if ("g", s, r) in cuts:
                            return "split", cuts[("g", s, r)]
            return "point", (yes, possible)
        self._label(n, allowed, {s: rules[0] for s, rules in possible.items()}, exact=possible)
        return ("uncovered", checks) if checks else None

    def _choose(self, allowed, rule_of: dict, old: int) -> int:
        props = [self.specs[s].rules[r].actions for s, r in rule_of.items()]
        dist = self.dist[old]
        return min(allowed, key=lambda a: (-sum(a in p for p in props), dist[a], a))

    def _label(self, n: _Node, allowed, rule_of: dict, *, exact=None) -> None:
        a = self._choose(allowed, rule_of, self.old[n.owner])
        n.action = a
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
        n.rules = tuple(dict.fromkeys(used))
        n.notes += tuple(notes)

    def _label_at_point(self, n: _Node, yes, possible) -> None:
        """Fix each open guard at the part's representative state, then label."""
        x = _representative(self.schema, n.lo, n.hi)
        x32 = x.astype(np.float32)
        rule_of = {}
        for s, rules in possible.items():
            pick = rules[-1]
            for r in rules:
                if n.guard.get((s, r), YES) == YES or E.evaluate(self.specs[s].rules[r].guard, x32):
                    pick = r
                    break
            rule_of[s] = pick
            if len(rules) > 1:
                rule = self.specs[s].rules[pick]
                n.notes += (
                    f"{self.specs[s].name}: guards decided at the part's known obstacles: "
                    f"rule {rule.index} ({rule.when or 'always'})",
                )
        active = [s for s in range(len(self.specs)) if n.cond[s] != NO]
        barred = set().union(*(self.specs[s].forbidden for s in active))
        allowed = [a for a in range(self.n_actions) if a not in barred]
        self._label(n, allowed, rule_of)
        checks = [(s, tuple(r)) for s, r in possible.items() if n.guard.get((s, r[-1]), YES) != YES]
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
