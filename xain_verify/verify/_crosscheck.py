"""A second solver re-decides every leaf of a check: ``check --cross-check cvc5``.

A report's verdicts rest on z3 for some leaves and on the interval engine for
most. :func:`cross_check` re-decides all of them with cvc5, from the SMT-LIB2
encoding of :mod:`._smtlib` (written from the node arrays and the spec's IR,
with float32 states as IEEE floating-point constants: nothing of the engine's
boxes, intervals or float32 rounding is reused):

* **UNSAT claims** (every leaf the report does not list as violating or
  undecided: certified by intervals or z3, an allowed action, an unreachable
  box): one query per (tree, spec), the disjunction of those leaves' queries.
  A disjunction is UNSAT iff each of its leaves is, so cvc5 answering UNSAT
  re-decides every one of them; a SAT answer names a leaf (the one cvc5's
  model reaches), which is a disagreement, and that leaf is left out and the
  query asked again to find the others (up to :data:`MAX_DISAGREEMENTS`).
* **SAT claims** (violating leaves): per leaf, cvc5 searches a model of its
  own (``check-sat-assuming``); and the engine's witness is evaluated on the
  leaf's SMT-LIB2 text by :func:`._smtlib.evaluate`, a rational evaluator that
  shares no code with ``lang``.

Any disagreement, or a cvc5 ``unknown`` (timeout), makes the cross-check fail:
:attr:`CrossCheck.exit_code` is 3 and nothing is certified.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import InputError
from . import _smtlib

__all__ = ["SOLVERS", "CrossCheck", "Disagreement", "cross_check", "require_solver"]

#: Second solvers ``--cross-check`` accepts.
SOLVERS = ("cvc5",)
#: Disagreements listed per (tree, spec) before the search for more stops.
MAX_DISAGREEMENTS = 20


@dataclass
class Disagreement:
    """A leaf on which xain-verify and the second solver answer differently."""

    tree: str
    spec: str
    leaf: int
    engine: str  # what the report says, e.g. "unsat (certified)" or "sat (witness ...)"
    solver: str  # what the second solver says

    def __str__(self) -> str:
        return (
            f"{self.tree}: spec {self.spec!r}, leaf {self.leaf}: "
            f"xain-verify says {self.engine}, cvc5 says {self.solver}"
        )


@dataclass
class CrossCheck:
    """The outcome of :func:`cross_check`.

    Attributes
    ----------
    solver, version : str
        The second solver and its version.
    leaves : int
        Leaf verdicts re-decided (every leaf of every (tree, spec)).
    witnesses : int
        Witnesses evaluated by the independent rational evaluator.
    disagreements : list of Disagreement
    unknown : list of str
        Queries the second solver did not decide (a timeout): nothing certified.
    time_s : float
    """

    solver: str
    version: str
    leaves: int = 0
    witnesses: int = 0
    disagreements: list = field(default_factory=list)
    unknown: list = field(default_factory=list)
    time_s: float = 0.0

    @property
    def agreed(self) -> bool:
        return not self.disagreements and not self.unknown

    @property
    def exit_code(self) -> int:
        """0 when the second solver agrees on every leaf, else 3 (nothing certified)."""
        return 0 if self.agreed else 3

    def summary(self) -> str:
        if self.agreed:
            return (
                f"cross-check: {self.solver} {self.version} agrees on all {self.leaves:,} leaf "
                f"verdicts ({self.witnesses:,} witnesses evaluated independently) "
                f"in {self.time_s:.2f} s"
            )
        lines = [str(d) for d in self.disagreements]
        lines += [f"{self.solver} undecided: {u}" for u in self.unknown]
        lines.append(
            f"cross-check FAILED: {len(self.disagreements)} disagreement(s), "
            f"{len(self.unknown)} undecided query(ies); nothing certified"
        )
        return "\n".join(f"cross-check: {line}" for line in lines[:-1]) + "\n" + lines[-1]

    def to_dict(self) -> dict:
        return {
            "name": self.solver,
            "version": self.version,
            "agreed": self.agreed,
            "leaves": self.leaves,
            "witnesses": self.witnesses,
        }


def _cvc5():
    try:
        import cvc5
    except ImportError:
        raise InputError(
            "the cvc5 solver is not installed",
            where="--cross-check cvc5",
            fix="install `xain-verify[cvc5]` (pip install 'xain-verify[cvc5]')",
        ) from None
    return cvc5


def require_solver(solver: str = "cvc5") -> str:
    """The installed version of a second solver; InputError (exit 2, "install
    `xain-verify[cvc5]`") if it is unknown or not installed."""
    _check_solver(solver)
    return _cvc5().__version__


def _check_solver(solver: str) -> None:
    if solver not in SOLVERS:
        raise InputError(
            f"unknown solver {solver!r}",
            where=f"--cross-check {solver}",
            fix=f"choose one of: {', '.join(SOLVERS)}",
        )


class _Script:
    """One cvc5 solver fed SMT-LIB2 text, command by command (as a file would be)."""

    def __init__(self, timeout: float | None) -> None:
        cvc5 = _cvc5()
        self._cvc5 = cvc5
        self._tm = cvc5.TermManager()
        self.solver = cvc5.Solver(self._tm)
        self.symbols = cvc5.SymbolManager(self._tm)
        opts = [
            "(set-option :incremental true)",
            "(set-option :produce-models true)",
            "(set-logic ALL)",
        ]
        if timeout is not None:
            opts.append(f"(set-option :tlimit-per {max(1, round(timeout * 1000))})")
        self.run("\n".join(opts))

    def run(self, text: str) -> str:
        parser = self._cvc5.InputParser(self.solver, self.symbols)
        parser.setStringInput(self._cvc5.InputLanguage.SMT_LIB_2_6, text, "cross-check")
        out = []
        while True:
            cmd = parser.nextCommand()
            if cmd.isNull():
                break
            out.append(cmd.invoke(self.solver, self.symbols))
        return "".join(out)

    def ask(self, term: str) -> str:
        """Is ``term`` satisfiable (asserted in its own push level)?"""
        self.run(f"(push 1)\n(assert {term})")
        try:
            return self.check("(check-sat)")
        finally:
            self.run("(pop 1)")

    def check(self, text: str) -> str:
        """Run ``text`` ending in a check; ``"sat"``, ``"unsat"`` or ``"unknown"``."""
        answer = self.run(text).strip().split("\n")[-1].strip()
        if answer.startswith("unknown"):
            return "unknown"
        if answer not in ("sat", "unsat"):
            raise RuntimeError(f"cvc5 answered {answer!r}")
        return answer

    def terms(self, texts: list[str]) -> list:
        """Each SMT-LIB2 term text parsed (by cvc5's parser, in one input) over the
        symbols declared so far."""
        parser = self._cvc5.InputParser(self.solver, self.symbols)
        parser.setStringInput(self._cvc5.InputLanguage.SMT_LIB_2_6, "\n".join(texts), "terms")
        out = [parser.nextTerm() for _ in texts]
        if any(t.isNull() for t in out) or not parser.nextTerm().isNull():
            raise RuntimeError("cvc5 parsed a different number of terms than given")
        return out

    def evaluate(self, queries, features, kinds: dict, states) -> list:
        """cvc5's own evaluation of each query (the conjunction of its term texts) on
        its state: the state's values substituted for the constants ``x<i>`` it
        reads (``features[r]`` for query ``r``), the ground term rewritten by cvc5
        (what its model evaluation does). Per query True, False, or None when cvc5
        does not rewrite it to a Boolean value (a constant left over: not true)."""
        tm, kind = self._tm, self._cvc5.Kind
        texts = list(dict.fromkeys(t for q in queries for t in q))
        parsed = dict(zip(texts, self.terms(texts), strict=True))
        used = sorted({i for f in features for i in f})
        xs = dict(zip(used, self.terms([f"x{i}" for i in used]), strict=True))
        literals: dict = {}

        def literal(i: int, v: float):
            key = (kinds[i], v)
            if key not in literals:
                if kinds[i] != "real" and not (
                    v.is_integer() and (kinds[i] != "binary" or v in (0, 1))
                ):
                    literals[key] = None  # not a value of the sort: not a state of the query
                elif kinds[i] == "binary":
                    literals[key] = tm.mkBoolean(bool(v))
                elif kinds[i] != "real":
                    literals[key] = tm.mkInteger(int(v))
                else:
                    (bits,) = struct.unpack(">I", struct.pack(">f", v))
                    literals[key] = tm.mkFloatingPoint(8, 24, tm.mkBitVector(32, bits))
            return literals[key]

        ground = []
        for q, f, x in zip(queries, features, states, strict=True):
            term = tm.mkTerm(kind.AND, tm.mkTrue(), *(parsed[t] for t in q))
            values = [literal(i, float(x[i])) for i in f]
            if any(v is None for v in values):
                term, values = tm.mkFalse(), []
            ground.append(term.substitute([xs[i] for i in f if values], values))
        every = self.solver.simplify(tm.mkTerm(kind.AND, tm.mkTrue(), *ground))
        if every.isBooleanValue() and every.getBooleanValue():
            return [True] * len(ground)
        out = []
        for g in ground:  # which ones fail
            v = self.solver.simplify(g)
            out.append(v.getBooleanValue() if v.isBooleanValue() else None)
        return out

    def values(self, names: list[str]) -> dict:
        """``get-value`` of constants/definitions, as parsed s-expressions."""
        if not names:
            return {}
        (pairs,) = _smtlib.parse(self.run(f"(get-value ({' '.join(names)}))"))
        return {name: value for name, value in pairs}


def _state(script: _Script, features, dlo: np.ndarray) -> np.ndarray:
    """A model as a state, float64 (features not declared: the domain's low end)."""
    x = dlo.astype(np.float64).copy()
    for name, v in script.values([f"x{i}" for i in features]).items():
        x[int(name[1:])] = float(_smtlib.constant(v))
    return x


def cross_check(report, *, solver: str = "cvc5", timeout: float | None = 10.0) -> CrossCheck:
    """Re-decide every leaf verdict of ``report`` with a second solver.

    Parameters
    ----------
    report : Report
        A report of :func:`xain_verify.verify.check` (its trees attached).
    solver : {"cvc5"}
    timeout : float or None, default=10.0
        Per-query time limit in seconds; a query not decided in time is
        recorded in :attr:`CrossCheck.unknown` (the cross-check fails).

    Returns
    -------
    CrossCheck

    Raises
    ------
    InputError
        An unknown solver, or cvc5 not installed (``xain-verify[cvc5]``).
    """
    from ._engine import domain_bounds

    _check_solver(solver)
    out = CrossCheck(solver=solver, version=require_solver(solver))
    t0 = time.perf_counter()
    for t in report.trees:
        tree = t.tree
        if tree is None:
            raise ValueError("the report has no trees attached (a report read back from JSON)")
        name = t.path or "tree"
        dlo, _ = domain_bounds(tree.schema)
        bounds = [_smtlib.bound_spec(tree, r) for r in t.results]
        scripts = _TreeScripts(tree, bounds, timeout)
        for r, bound in zip(t.results, bounds, strict=True):
            _Spec(out, tree, name, bound, r, dlo, timeout, scripts).run()
    out.time_s = time.perf_counter() - t0
    return out


#: Certified leaves per disjunctive query (smaller queries, each under the timeout).
CHUNK = 1000
#: Leaves the relaxed (real-valued) query finds SAT that are re-asked over float32
#: values before the cross-check gives up (undecided) on a (tree, spec).
MAX_EXACT = 200


class _TreeScripts:
    """Per tree, one relaxed (real-valued) and one exact (float32) cvc5 script holding
    the declarations, the domain and the reach definitions ``r<n>``, shared by every
    spec; a spec asserts its condition inside a ``push``."""

    def __init__(self, tree, bounds, timeout) -> None:
        used = set()
        for b in bounds:
            used |= set(_smtlib.TreeEncoding(tree, b).features)
        self.tree, self.features, self.timeout = tree, sorted(used), timeout
        self._scripts: dict = {}

    def evaluator(self, enc) -> _Script:
        """A script declaring the constants only, with ``enc``'s sorts (exact: float32)."""
        key = ("evaluate", enc.relaxed)
        if key not in self._scripts:
            s = _Script(self.timeout)
            s.run("\n".join(enc.declarations(self.features)))
            self._scripts[key] = s
        return self._scripts[key]

    def get(self, enc) -> _Script:
        if enc.relaxed not in self._scripts:
            s = _Script(self.timeout)
            lines = [*enc.declarations(self.features)]
            lines += [f"(assert {d})" for d in enc.domain(self.features)]
            lines += enc.reach_definitions()
            s.run("\n".join(lines))
            self._scripts[enc.relaxed] = s
        return self._scripts[enc.relaxed]


class _Spec:
    """The cross-check of one (tree, spec) result."""

    def __init__(self, out, tree, name, bound, result, dlo, timeout, scripts) -> None:
        self.out, self.tree, self.name, self.bound, self.r = out, tree, name, bound, result
        self.dlo, self.timeout, self.scripts = dlo, timeout, scripts
        self.where = f"spec {result.name!r} on {name}"
        feats = scripts.features
        self.exact = _smtlib.TreeEncoding(tree, bound, features=feats)
        self.relaxed = _smtlib.TreeEncoding(tree, bound, relaxed=True, features=feats)
        self.forb = {
            leaf: self.exact.forbidden(int(tree.action[leaf])) for leaf in tree.leaves.tolist()
        }

    def query(self, leaf: int) -> str:
        """Leaf ``leaf``'s query given the condition: it is reached, its action forbidden."""
        return f"(and r{leaf} {self.forb[leaf]})"

    def disagree(self, leaf: int, engine: str, solver: str) -> None:
        self.out.disagreements.append(Disagreement(self.name, self.r.name, leaf, engine, solver))

    def run(self) -> None:
        r, tree = self.r, self.tree
        violating = {v.leaf: v for v in r.violations}
        undecided = {u.leaf for u in r.undecided}
        self.sat_claims(r.violations)
        if r.stopped_at_first:
            return  # the other leaves were not decided: nothing is claimed UNSAT
        claimed = [k for k in tree.leaves.tolist() if k not in violating and k not in undecided]
        self.out.leaves += len(claimed)
        self.unsat_claims(claimed)

    def sat_claims(self, violations) -> None:
        """Violating leaves: each engine witness is evaluated on its leaf's exact
        (float32) query, the SMT-LIB2 text of :meth:`TreeEncoding.leaf_assertions`
        (a model is a proof of SAT), twice and independently: by cvc5 (the state
        substituted into the parsed query, rewritten to a Boolean value) and by
        the rational evaluator of :mod:`._smtlib` (each distinct term once over
        the witnesses that assert it)."""
        if not violations:
            return
        self.out.leaves += len(violations)
        self.out.witnesses += len(violations)
        queries = [[t for _, t in self.exact.leaf_assertions(v.leaf)] for v in violations]
        W = np.array([v.witness for v in violations], dtype=np.float64)
        ok = _smtlib.holds_rows(queries, W, kinds=self.exact.kind)
        for v, good in zip(violations, ok.tolist(), strict=True):
            if not good:
                self.disagree(
                    v.leaf,
                    f"sat (witness found by {v.found_by})",
                    "the witness does not satisfy the leaf's query (rational evaluation)",
                )
        feats = [self.exact.leaf_features(v.leaf) for v in violations]
        answers = self.scripts.evaluator(self.exact).evaluate(queries, feats, self.exact.kind, W)
        for v, answer in zip(violations, answers, strict=True):
            if answer is None:  # not rewritten to a value: ask cvc5 to decide the ground query
                answer = {"sat": True, "unsat": False}.get(
                    _Script(self.timeout).ask(self.exact.ground(v.leaf, v.witness))
                )
            if answer is None:
                self.out.unknown.append(f"{self.where}, leaf {v.leaf} (witness evaluation)")
            elif not answer:
                self.disagree(
                    v.leaf,
                    f"sat (witness found by {v.found_by})",
                    "false on the witness (model evaluation)",
                )

    def unsat_claims(self, claimed: list[int]) -> None:
        """Leaves certified: disjunctions of :data:`CHUNK` leaves over the reals (a
        superset of the float32 states, so UNSAT is exact); a leaf they find SAT is
        re-asked over float32 values."""
        s = self.scripts.get(self.relaxed)
        budget = {"exact": MAX_EXACT, "disagree": MAX_DISAGREEMENTS}
        s.run(f"(push 1)\n(assert {self.relaxed.condition()})")
        try:
            for start in range(0, len(claimed), CHUNK):
                if not self._chunk(s, list(claimed[start : start + CHUNK]), budget):
                    return
        finally:
            s.run("(pop 1)")

    def _chunk(self, s: _Script, remaining: list[int], budget: dict) -> bool:
        """One chunk of certified leaves; False when the search for more stops."""
        while remaining:
            s.run("(push 1)\n(assert (or " + " ".join(self.query(k) for k in remaining) + "))")
            answer = s.check("(check-sat)")
            if answer != "sat":
                s.run("(pop 1)")
                if answer == "unknown":
                    self.out.unknown.append(
                        f"{self.where}: {len(remaining):,} of the leaves it certifies "
                        f"(leaves {remaining[0]}..{remaining[-1]})"
                    )
                return True
            # The leaf whose query the model satisfies: it reaches it, the action is forbidden.
            forbidden = [k for k in remaining if int(self.tree.action[k]) in self.bound.forbidden]
            values = s.values([f"r{k}" for k in forbidden])
            s.run("(pop 1)")
            leaf = next(int(n[1:]) for n, v in values.items() if v == "true")
            budget["exact"] -= 1
            if budget["exact"] < 0:
                self.out.unknown.append(f"{self.where}: more than {MAX_EXACT} leaves to re-ask")
                return False
            answer, x = self.exact_leaf(leaf)
            if answer == "unknown":
                self.out.unknown.append(f"{self.where}, leaf {leaf} (float32 query)")
            elif answer == "sat":
                how = _how(self.tree, self.bound, leaf)
                self.disagree(leaf, f"unsat ({how})", f"sat, state {_brief(self.tree, x)}")
                budget["disagree"] -= 1
                if budget["disagree"] <= 0:
                    return False
            remaining.remove(leaf)
        return True

    def exact_leaf(self, leaf: int):
        """One leaf over float32 values (the exact encoding): answer and cvc5's state."""
        s = self.scripts.get(self.exact)
        s.run(f"(push 1)\n(assert {self.exact.condition()})")
        try:
            answer = s.check(f"(check-sat-assuming ({self.query(leaf)}))")
            x = _state(s, self.exact.features, self.dlo) if answer == "sat" else None
        finally:
            s.run("(pop 1)")
        return answer, x


def _how(tree, bound, leaf: int) -> str:
    if int(tree.action[leaf]) not in bound.forbidden:
        return "its action is allowed"
    return "certified"


def _brief(tree, x: np.ndarray) -> str:
    names = tree.schema.feature_names
    nz = [f"{names[i]}={float(np.float32(x[i]))!r}" for i in np.flatnonzero(x)[:12].tolist()]
    return "{" + ", ".join(nz) + ("" if np.count_nonzero(x) <= 12 else ", ...") + "}"
