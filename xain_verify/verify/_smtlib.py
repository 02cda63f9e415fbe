"""SMT-LIB2 text of leaf queries, and a rational evaluator for it that shares no code with ``lang``.

The encoding (documented for users in ``specs/README.md``, "SMT-LIB2 export")
is written from the tree's node arrays and the bound spec's IR, not from the
engine's leaf boxes, so a solver deciding it re-decides the whole query:

* a **real** feature is a ``(_ FloatingPoint 8 24)`` constant: a state is
  float32, exactly (no real-valued model to snap);
* an **int** or **binary** feature is an ``Int``;
* the **domain**: a real feature lies between ``((_ to_fp 8 24) RNE low)`` and
  ``((_ to_fp 8 24) RNE high)`` (the solver rounds the schema's ends itself, as
  an env's cast does); an integral one between its integer ends;
* a **path step** is scikit-learn's test literally: the float32 value widened
  to float64, compared with the float64 threshold,
  ``(fp.leq ((_ to_fp 11 53) RNE x) T)`` on the left, ``fp.gt`` on the right
  (``T`` a bit-exact float64 literal); on integral features ``(<= (to_real x) t)``
  with ``t`` the threshold's exact rational (an integer is exact in float32);
* the **condition** (the spec's ``assume`` conjoined) is exact arithmetic over
  the reals: a float32 feature reads as ``(fp.to_real x)``, an integral one as
  ``(to_real x)``; ``moving`` is a sum of ``(ite (= a b) 0.0 1.0)``;
* the **forbidden action**: ``action`` is the leaf's action index, asserted to
  be one of the forbidden indices.

The engine decides the same question with float32 boxes over the reals
(``x <= floor32(t)``, ``x >= next float32``); the two encodings agree on every
float32 state, which is what the cross-check (:mod:`._crosscheck`) and the
differential tests confirm.

:func:`evaluate` reads such a text back (a small s-expression reader) and
evaluates its assertions on a state with Python's :class:`~fractions.Fraction`
(IEEE rounding written out here, independently of :mod:`xain_verify._float32`):
every reported witness is checked against its leaf's text this way.
"""

from __future__ import annotations

import functools
import itertools
import math
import re
import struct
from fractions import Fraction
from pathlib import Path

import numpy as np

from .._io import check_output_dir, record_output
from ..exceptions import InputError
from . import lang

__all__ = [
    "TreeEncoding",
    "evaluate",
    "holds",
    "holds_batch",
    "holds_rows",
    "leaf_query",
    "parse",
    "prepare_smt2_folder",
    "write_smt2",
]

FLOAT32 = "(_ FloatingPoint 8 24)"


# ----------------------------------------------------------------------------- writing


def real(q) -> str:
    """An exact SMT-LIB2 real literal of a rational (or of a finite float)."""
    q = Fraction(q)
    body = f"{abs(q.numerator)}.0" if q.denominator == 1 else (
        f"(/ {abs(q.numerator)}.0 {q.denominator}.0)"
    )  # fmt: skip
    return f"(- {body})" if q < 0 else body


def fp64(t: float) -> str:
    """The bit-exact float64 literal of ``t`` (``(fp sign exponent significand)``)."""
    (bits,) = struct.unpack(">Q", struct.pack(">d", float(t)))
    s = f"{bits:064b}"
    return f"(fp #b{s[0]} #b{s[1:12]} #b{s[12:]})"


def fp32(v: float) -> str:
    """The bit-exact float32 literal of a float32 value ``v``."""
    (bits,) = struct.unpack(">I", struct.pack(">f", float(v)))
    if float(np.float32(v)) != float(v):
        raise ValueError(f"{v!r} is not a float32 value")
    b = f"{bits:032b}"
    return f"(fp #b{b[0]} #b{b[1:9]} #b{b[9:]})"


def _name(i: int) -> str:
    return f"x{i}"


def _safe(text: str) -> str:
    """A feature or spec name for a comment: printable ASCII, one line."""
    return re.sub(r"[^ -~]", "?", str(text))


class TreeEncoding:
    """The SMT-LIB2 pieces of every query on one (tree, bound spec) pair.

    ``features`` are the features declared: those the tree tests and those the
    condition reads (the others cannot matter to any query).
    """

    def __init__(self, tree, bound, *, relaxed: bool = False, features=None) -> None:
        self.relaxed = relaxed
        self.tree = tree
        self.bound = bound
        schema = tree.schema
        self.schema = schema
        used = set(lang.variables(bound.condition))
        used |= set(int(f) for f in np.unique(tree.feature[~tree.is_leaf]).tolist())
        self.features = sorted(used | set(features or ()))
        self.kind = {i: schema.features[i].kind for i in self.features}
        self._condition = None
        self._cond_vars = None
        self._tests: dict = {}
        self._forbidden: dict = {}
        self._hash = None
        self._domains: dict[int, str] = {}

    # -- pieces
    def declarations(self, features=None) -> list[str]:
        names = self.schema.feature_names
        out = []
        for i in self.features if features is None else features:
            sort = {"binary": "Bool", "int": "Int"}.get(self.kind[i]) or (
                "Real" if self.relaxed else FLOAT32
            )
            out.append(f"(declare-const {_name(i)} {sort}) ; {_safe(names[i])}")
        return out

    def domain(self, features=None) -> list[str]:
        """The domain constraint of each feature, one term per feature."""
        return [self._domain_term(i) for i in (self.features if features is None else features)]

    def _domain_term(self, i: int) -> str:
        if i in self._domains:
            return self._domains[i]
        f = self.schema.features[i]
        x = _name(i)
        if self.kind[i] == "real":
            lo = f"((_ to_fp 8 24) RNE {real(float(f.low))})"
            hi = f"((_ to_fp 8 24) RNE {real(float(f.high))})"
            if self.relaxed:
                lo, hi = f"(fp.to_real {lo})", f"(fp.to_real {hi})"
                term = f"(and (<= {lo} {x}) (<= {x} {hi}))"
            else:
                term = f"(and (fp.leq {lo} {x}) (fp.leq {x} {hi}))"
        elif self.kind[i] == "binary":
            lo, hi = max(math.ceil(float(f.low)), 0), min(math.floor(float(f.high)), 1)
            term = {(0, 1): "true", (0, 0): f"(not {x})", (1, 1): x}.get((lo, hi), "false")
        else:
            lo, hi = math.ceil(float(f.low)), math.floor(float(f.high))
            term = f"(and (<= {_int(lo)} {x}) (<= {x} {_int(hi)}))"
        self._domains[i] = term
        return term

    def test(self, node: int, left: bool) -> str:
        """The literal of one path step: the state goes ``left`` (or right) at ``node``."""
        key = (node, left)
        if key not in self._tests:
            self._tests[key] = self._test(node, left)
        return self._tests[key]

    def _test(self, node: int, left: bool) -> str:
        f = int(self.tree.feature[node])
        t = float(self.tree.threshold[node])
        x = _name(f)
        if self.kind[f] == "real" and not self.relaxed:
            return f"({'fp.leq' if left else 'fp.gt'} ((_ to_fp 11 53) RNE {x}) {fp64(t)})"
        if not math.isfinite(t):
            return "true" if (t > 0) == left else "false"
        if self.kind[f] == "binary":  # x <= t: never below 0, x = 0 below 1, always from 1
            go = "false" if t < 0 else f"(not {x})" if t < 1 else "true"
            return go if left else {"false": "true", "true": "false"}.get(go, x)
        if self.kind[f] == "real":  # a float32 widened to float64 is exact: a rational test
            return f"({'<=' if left else '>'} {x} {real(t)})"
        return f"({'<=' if left else '>'} (to_real {x}) {real(t)})"

    def condition(self) -> str:
        if self._condition is None:
            self._condition = condition_text(self.bound.condition, self.kind, relaxed=self.relaxed)
        return self._condition

    def forbidden(self, action: int) -> str:
        if action not in self._forbidden:
            allowed = sorted(int(a) for a in self.bound.forbidden)
            self._forbidden[action] = (
                "(or " + " ".join(f"(= {action} {a})" for a in allowed) + ")"
                if allowed
                else "false"
            )
        return self._forbidden[action]

    def _content_hash(self) -> str:
        if self._hash is None:
            self._hash = self.tree.content_hash
        return self._hash

    def header(self, what: str) -> list[str]:
        spec = self.bound.spec
        params = ", ".join(f"{k}={v}" for k, v in sorted(spec.parameters.items()))
        return [
            f"; xain-verify {what}",
            f"; tree {self._content_hash()}, schema {_safe(self.schema.name)}",
            f"; spec {_safe(spec.name)} ({_safe(params) or 'no parameters'})",
            "; sat iff a float32 state of the domain reaches the leaf, satisfies the",
            "; condition (with assume) and the leaf's action is forbidden;",
            "; encoding: xain-verify specs/README.md, 'SMT-LIB2 export'",
            "(set-logic ALL)",
        ]

    def leaf_features(self, leaf: int) -> list[int]:
        """The features one leaf's query reads: its path's and the condition's."""
        path = {int(self.tree.feature[n]) for n, _ in self.tree.path(leaf)}
        if self._cond_vars is None:
            self._cond_vars = frozenset(lang.variables(self.bound.condition))
        return sorted(path | self._cond_vars)

    def leaf_assertions(self, leaf: int) -> list[tuple[str, str]]:
        """``(comment, term)`` for each assertion of one leaf's query."""
        tree = self.tree
        feats = self.leaf_features(leaf)
        action = int(tree.action[leaf])
        out = [("domain", t) for t in self.domain(feats)]
        out += [(f"path: node {n}", self.test(n, left)) for n, left in tree.path(leaf)]
        out.append(("condition (with assume)", self.condition()))
        name = _safe(self.schema.action_names[action])
        out.append((f"the leaf's action, {action} ({name}), is forbidden", self.forbidden(action)))
        return out

    def leaf(self, leaf: int, *, status: str | None = None) -> str:
        """The standalone query of one leaf (a complete SMT-LIB2 script)."""
        lines = self.header(f"leaf query: leaf {leaf} (action {int(self.tree.action[leaf])})")
        if status is not None:
            lines.append(f"(set-info :status {status})")
        lines += ["(set-option :produce-models true)"]
        lines += self.declarations(self.leaf_features(leaf))
        last = None
        for comment, term in self.leaf_assertions(leaf):
            if comment != last and not comment.startswith("path"):
                lines.append(f"; {comment}")
            elif comment.startswith("path") and not (last or "").startswith("path"):
                lines.append(f"; path of leaf {leaf}, root first")
            last = comment
            lines.append(f"(assert {term})")
        lines += ["(check-sat)", "(get-model)", "(exit)", ""]
        return "\n".join(lines)

    def ground(self, leaf: int, state, assertions=None) -> str:
        """The leaf's query with ``state`` substituted: a ground term a solver evaluates."""
        lit = {}
        for i in self.leaf_features(leaf):
            v = float(state[i])
            if self.kind[i] == "binary":
                lit[f"x{i}"] = "true" if v else "false"
            elif self.kind[i] != "real":
                lit[f"x{i}"] = _int(int(v))
            elif self.relaxed:
                lit[f"x{i}"] = real(v)
            else:
                lit[f"x{i}"] = fp32(v)
        assertions = self.leaf_assertions(leaf) if assertions is None else assertions
        body = " ".join(t for _, t in assertions)
        return re.sub(r"\bx\d+\b", lambda m: lit[m.group(0)], f"(and {body})")

    def reach_definitions(self) -> list[str]:
        """``r<n>``: the state reaches node ``n`` (parents before children)."""
        tree = self.tree
        out = ["(define-fun r0 () Bool true)"]
        for n in np.flatnonzero(~tree.is_leaf).tolist():
            for child, left in ((int(tree.left[n]), True), (int(tree.right[n]), False)):
                out.append(f"(define-fun r{child} () Bool (and r{n} {self.test(n, left)}))")
        return out


def _int(v: int) -> str:
    return str(v) if v >= 0 else f"(- {-v})"


def condition_text(ir, kind: dict, *, relaxed: bool = False) -> str:
    """The SMT-LIB2 term of a bound condition (``kind``: feature index -> schema kind)."""

    def num(n) -> str:
        match n:
            case lang.Const(value):
                return real(value)
            case lang.Var(i):
                if kind[i] == "binary":
                    return f"(ite {_name(i)} 1.0 0.0)"
                if kind[i] != "real":
                    return f"(to_real {_name(i)})"
                return _name(i) if relaxed else f"(fp.to_real {_name(i)})"
            case lang.Add(terms):
                return "0.0" if not terms else num(terms[0]) if len(terms) == 1 else (
                    "(+ " + " ".join(num(t) for t in terms) + ")"
                )  # fmt: skip
            case lang.Mul(a, b):
                return f"(* {num(a)} {num(b)})"
            case lang.Div(a, divisor):
                return f"(/ {num(a)} {real(divisor)})"
            case lang.Abs(a):
                e = num(a)
                return f"(ite (>= {e} 0.0) {e} (- {e}))"
            case lang.Moving(chains):
                steps = [
                    f"(ite (= {_name(a)} {_name(b)}) 0.0 1.0)"
                    for chain in chains
                    for a, b in itertools.pairwise(chain)
                ]
                return "0.0" if not steps else steps[0] if len(steps) == 1 else (
                    "(+ " + " ".join(steps) + ")"
                )  # fmt: skip
        raise lang.unknown_node(n)

    ops = {"<": "<", "<=": "<=", "==": "=", "!=": "distinct", ">": ">", ">=": ">="}

    def boolean(n) -> str:
        match n:
            case lang.BoolConst(value):
                return "true" if value else "false"
            case lang.And(values):
                return "true" if not values else "(and " + " ".join(map(boolean, values)) + ")"
            case lang.Or(values):
                return "false" if not values else "(or " + " ".join(map(boolean, values)) + ")"
            case lang.Not(a):
                return f"(not {boolean(a)})"
            case lang.Cmp(op, left, right):
                return f"({ops[op]} {num(left)} {num(right)})"
        raise lang.unknown_node(n)

    return boolean(ir)


def leaf_query(tree, bound, leaf: int, *, status: str | None = None) -> str:
    """The standalone SMT-LIB2 query of one leaf; ``status`` ("sat"/"unsat") is the
    engine's answer, recorded as ``(set-info :status ...)``."""
    return TreeEncoding(tree, bound).leaf(int(leaf), status=status)


# ----------------------------------------------------------------------------- reading

_TOKEN = re.compile(r"\s*(?:;[^\n]*\n?\s*)*(\(|\)|\|[^|]*\||[^\s()]+)")


def parse(text: str) -> list:
    """The s-expressions of an SMT-LIB2 script: nested lists of atom strings."""
    out: list = []
    stack = [out]
    pos = 0
    text = text + "\n"
    while True:
        m = _TOKEN.match(text, pos)
        if m is None:
            break
        pos = m.end()
        tok = m.group(1)
        if tok == "(":
            stack.append([])
        elif tok == ")":
            if len(stack) == 1:
                raise ValueError("unbalanced ')'")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(tok)
    if len(stack) != 1:
        raise ValueError("unbalanced '('")
    return out


def _round(q: Fraction, eb: int, sb: int) -> Fraction | float:
    """``q`` rounded to the nearest IEEE value with ``eb`` exponent and ``sb`` significand
    bits (ties to even); infinities as float."""
    if q == 0:
        return Fraction(0)
    emax = 2 ** (eb - 1) - 1
    emin = 1 - emax
    a = abs(q)
    e = a.numerator.bit_length() - a.denominator.bit_length()
    if Fraction(2) ** e > a:
        e -= 1
    e = max(e, emin)
    ulp = Fraction(2) ** (e - (sb - 1))
    m = a / ulp
    k = math.floor(m)
    if m - k > Fraction(1, 2) or (m - k == Fraction(1, 2) and k % 2):
        k += 1
    r = k * ulp
    if r >= Fraction(2) ** (emax + 1):
        return math.copysign(math.inf, q)
    return r if q > 0 else -r


def _fp_literal(sign: str, exp: str, sig: str) -> Fraction | float:
    s, e, m = int(sign[2:], 2), int(exp[2:], 2), int(sig[2:], 2)
    eb, p = len(exp) - 2, len(sig) - 2
    bias = 2 ** (eb - 1) - 1
    if e == 2**eb - 1:
        return math.nan if m else (-math.inf if s else math.inf)
    v = Fraction(m, 2**p) * Fraction(2) ** (1 - bias) if e == 0 else (
        (1 + Fraction(m, 2**p)) * Fraction(2) ** (e - bias)
    )  # fmt: skip
    return -v if s else v


def holds(terms, state) -> bool:
    """Whether every term (an SMT-LIB2 Bool term over ``x<i>``) holds on ``state``.

    The same evaluation as :func:`evaluate` on a script asserting ``terms``;
    each distinct term text is parsed and compiled once.
    """
    values = _Values(np.asarray(state))
    return all(_compiled(t)(values) for t in terms)


def holds_batch(term: str, states: np.ndarray) -> np.ndarray:
    """:func:`holds` of one term on every row of ``states`` at once: a bool array.

    The same rational semantics, on columns of exact values (numpy object arrays
    of ints and Fractions), so a long condition is walked once, not per state.
    """
    return holds_rows([[term]] * len(states), states)


def holds_rows(terms: list[list[str]], states: np.ndarray, *, kinds=None) -> np.ndarray:
    """Per row ``r`` of ``states``: whether every term of ``terms[r]`` holds on it.

    :func:`holds` row by row, computed term by term: each distinct term text is
    evaluated once, on the exact columns of the rows that assert it (a leaf's
    path steps are shared by the witnesses below them; a condition by all).
    ``kinds`` (feature index -> schema kind): a row is also false where it is
    not a value of the sorts, an ``Int`` feature not an integer or a ``Bool``
    one not 0 or 1 (the terms alone read such a value as a number).
    """
    states = np.asarray(states)
    n = states.shape[0]
    ok = np.ones(n, dtype=bool)
    for i, kind in (kinds or {}).items():
        col = states[:, i].astype(np.float64)
        if kind == "binary":
            ok &= (col == 0) | (col == 1)
        elif kind != "real":
            ok &= np.isfinite(col) & (col == np.floor(col))
    columns: dict = {}

    def column(i: int):
        if i not in columns:
            columns[i] = _exact_column(states[:, i])
        return columns[i]

    rows_of: dict[str, list[int]] = {}
    for r, row in enumerate(terms):
        for t in dict.fromkeys(row):
            rows_of.setdefault(t, []).append(r)
    for t, rows in rows_of.items():
        idx = np.array(rows, dtype=np.int64)
        everyone = idx.size == n
        out = _batched(t)(column if everyone else (lambda i, idx=idx: column(i)[idx]))
        ok[idx] &= out.astype(bool) if isinstance(out, np.ndarray) else bool(out)
    return ok


@functools.lru_cache(maxsize=8192)
def _batched(term: str):
    (e,) = parse(term)
    return _compile_batch(e)


def _compile_batch(e):
    if isinstance(e, str):
        if _VAR.fullmatch(e):
            i = int(e[1:])
            return lambda column: column(i)
        v = constant(e)
        return lambda _: v
    if not _has_var(e):
        f = _compile(e, None)
        if isinstance(f, _Constant):  # literals and rounded constants
            v = f.value
            return lambda _: v
    head = e[0]
    if isinstance(head, list) and head[:2] == ["_", "to_fp"] and len(e) == 3 and e[1] == "RNE":
        inner = _compile_batch(e[2])  # a variable widened or rounded: per value
        eb, sb = int(head[2]), int(head[3])
        to_fp = np.frompyfunc(lambda v: _to_fp(v, eb, sb), 1, 1)
        return lambda column: to_fp(inner(column))
    if isinstance(head, list) or head not in _BATCH:
        raise ValueError(f"unsupported term {e!r}")
    args = [_compile_batch(a) for a in e[1:]]
    op = _BATCH[head]
    return lambda column: op([g(column) for g in args])


_VAR = re.compile(r"x\d+")


def _has_var(e) -> bool:
    """Does the s-expression mention a constant ``x<i>``?"""
    return bool(_VAR.fullmatch(e)) if isinstance(e, str) else any(map(_has_var, e))


def _bools(a):
    return [
        np.asarray(x, dtype=object).astype(bool) if isinstance(x, np.ndarray) else bool(x)
        for x in a
    ]


_BATCH = {
    "and": lambda a: np.logical_and.reduce(_bools(a)),
    "or": lambda a: np.logical_or.reduce(_bools(a)),
    "not": lambda a: np.logical_not(_bools(a)[0]),
    "ite": lambda a: np.where(_bools(a[:1])[0], a[1], a[2]),
    "=": lambda a: np.logical_and.reduce([np.equal(a[0], x) for x in a[1:]]),
    "distinct": lambda a: np.not_equal(a[0], a[1]) if len(a) == 2 else _distinct(a),
    "<": lambda a: np.less(a[0], a[1]),
    "fp.lt": lambda a: np.less(a[0], a[1]),
    "<=": lambda a: np.less_equal(a[0], a[1]),
    "fp.leq": lambda a: np.less_equal(a[0], a[1]),
    ">": lambda a: np.greater(a[0], a[1]),
    "fp.gt": lambda a: np.greater(a[0], a[1]),
    ">=": lambda a: np.greater_equal(a[0], a[1]),
    "fp.geq": lambda a: np.greater_equal(a[0], a[1]),
    "+": lambda a: functools.reduce(np.add, a),
    "-": lambda a: np.negative(a[0]) if len(a) == 1 else a[0] - functools.reduce(np.add, a[1:]),
    "*": lambda a: functools.reduce(np.multiply, a),
    "/": lambda a: np.true_divide(np.asarray(a[0], dtype=object) * Fraction(1), a[1]),
    "to_real": lambda a: a[0],
    "fp.to_real": lambda a: a[0],
}


def _distinct(a):
    out = True
    for i, x in enumerate(a):
        for y in a[i + 1 :]:
            out = np.logical_and(out, np.not_equal(x, y))
    return out


class _Values(dict):
    """Feature values of a state, read on first use as exact rationals."""

    def __init__(self, state) -> None:
        super().__init__()
        self.state = state

    def __missing__(self, i: int):
        v = _exact(float(self.state[i]))
        self[i] = v
        return v


def _exact(v: float):
    return int(v) if v.is_integer() else Fraction(v)


def _exact_column(values: np.ndarray) -> np.ndarray:
    """:func:`_exact` of every value, as an object array (integers in one step)."""
    values = np.asarray(values, dtype=np.float64)
    out = np.empty(values.size, dtype=object)
    small = np.isfinite(values) & (values == np.floor(values)) & (np.abs(values) < 2.0**53)
    out[small] = values[small].astype(np.int64).tolist()
    for k in np.flatnonzero(~small).tolist():
        out[k] = _exact(float(values[k]))
    return out


@functools.lru_cache(maxsize=4096)
def _compiled(term: str):
    """A term as a closure over a state's values (symbols resolved once, here)."""
    (e,) = parse(term)
    return _compile(e, None)


def _compile(e, declared):
    """A term as a closure over a state's values; ``declared``: the constants allowed
    (None: any ``x<i>``)."""
    if isinstance(e, str):
        if re.fullmatch(r"x\d+", e) and (declared is None or e in declared):
            i = int(e[1:])
            return lambda values: values[i]
        return _Constant(constant(e))
    head = e[0]
    if isinstance(head, list) or head == "fp":
        if head == "fp":
            if len(e) != 4 or not all(isinstance(b, str) and b.startswith("#b") for b in e[1:]):
                raise ValueError(f"unsupported term {e!r}")
            return _Constant(_fp_literal(*e[1:]))
        if head[:2] != ["_", "to_fp"] or e[1] != "RNE" or len(e) != 3:
            raise ValueError(f"unsupported term {e!r}")
        inner = _compile(e[2], declared)
        eb, sb = int(head[2]), int(head[3])
        if isinstance(inner, _Constant):
            return _Constant(_to_fp(inner.value, eb, sb))
        return lambda values: _to_fp(inner(values), eb, sb)
    args = [_compile(a, declared) for a in e[1:]]
    if head not in _OPS:
        raise ValueError(f"unsupported function {head!r}")
    op = _OPS[head]
    if head != "ite" and all(isinstance(f, _Constant) for f in args):
        return _Constant(op([f.value for f in args]))
    if head == "ite":
        c, x, y = args
        return lambda values: x(values) if c(values) else y(values)
    return lambda values: op([f(values) for f in args])


class _Constant:
    """A compiled term without variables (folded at compile time)."""

    __slots__ = ("value",)

    def __init__(self, value) -> None:
        self.value = value

    def __call__(self, _values):
        return self.value


def _to_fp(v, eb, sb):
    if isinstance(v, float):  # an infinity
        return v
    if (eb, sb) in ((11, 53), (8, 24)) and _representable(v, sb):
        return v  # already a value of the format: rounding leaves it alone
    return _round(Fraction(v), eb, sb)


def _representable(v, sb: int) -> bool:
    """Is the int or Fraction ``v`` a finite float64 (``sb`` 53) or float32 (24) value?"""
    try:
        f = float(v)
    except OverflowError:
        return False
    if f.as_integer_ratio() != (v.numerator, v.denominator):  # exact, both in lowest terms
        return False
    return sb == 53 or float(np.float32(f)) == f


_OPS = {
    # Bool features read as 0/1 (the terms are well-sorted: truthiness is exact).
    "and": all,
    "or": any,
    "not": lambda a: not a[0],
    "ite": None,
    "=": lambda a: all(x == a[0] for x in a[1:]),
    "distinct": lambda a: len(set(a)) == len(a),
    "<": lambda a: a[0] < a[1],
    "fp.lt": lambda a: a[0] < a[1],
    "<=": lambda a: a[0] <= a[1],
    "fp.leq": lambda a: a[0] <= a[1],
    ">": lambda a: a[0] > a[1],
    "fp.gt": lambda a: a[0] > a[1],
    ">=": lambda a: a[0] >= a[1],
    "fp.geq": lambda a: a[0] >= a[1],
    "+": sum,
    "-": lambda a: -a[0] if len(a) == 1 else a[0] - sum(a[1:]),
    "*": math.prod,
    "/": lambda a: Fraction(a[0]) / a[1],
    "to_real": lambda a: a[0],
    "fp.to_real": lambda a: a[0],
}


def evaluate(text: str, state) -> bool:
    """Whether every ``assert`` of the SMT-LIB2 script holds on ``state``.

    ``state`` gives each declared ``x<i>`` its value: feature ``i`` of a float32
    state, taken exactly. Supports the subset :class:`TreeEncoding` writes;
    anything else raises ValueError (never a silent ``True``).
    """
    declared = set()
    terms = []
    for cmd in parse(text):
        if not isinstance(cmd, list) or not cmd:
            raise ValueError(f"unexpected top-level {cmd!r}")
        head = cmd[0]
        if head == "declare-const":
            if not re.fullmatch(r"x\d+", cmd[1]):
                raise ValueError(f"unknown constant {cmd[1]!r}")
            declared.add(cmd[1])
        elif head == "assert":
            terms.append(cmd[1])
        elif head not in ("set-logic", "set-info", "set-option", "check-sat", "get-model", "exit"):
            raise ValueError(f"unsupported command {head!r}")
    values = _Values(np.asarray(state))
    return all(bool(_compile(t, declared)(values)) for t in terms)


def constant(e):
    """The value of a constant term: a numeral, ``(- c)``, ``(/ a b)``, an ``fp`` literal."""
    if isinstance(e, str):
        if re.fullmatch(r"\d+(\.0)?", e):
            return int(e.partition(".")[0])
        if re.fullmatch(r"\d+\.\d+", e):
            return Fraction(e)
        if e in ("true", "false"):
            return e == "true"
        raise ValueError(f"unknown symbol {e!r}")
    f = _compile(e, set())
    if not isinstance(f, _Constant):
        raise ValueError(f"not a constant: {e!r}")
    return f.value


# ----------------------------------------------------------------------------- files


def prepare_smt2_folder(folder) -> Path:
    """``folder`` made ready for :func:`write_smt2`: created if missing, writable and empty.

    Checked before any work, so a bad folder fails fast (InputError, exit 2) and
    nothing already there is overwritten.
    """
    folder = Path(folder)
    where = f"--emit-smt2 {folder}"
    if folder.exists() and not folder.is_dir():
        raise InputError("exists and is not a folder", path=folder, where=where,
                         fix="give a new or empty folder")  # fmt: skip
    check_output_dir(folder, option="--emit-smt2", create=True)  # a new one is the command's
    try:
        if any(folder.iterdir()):
            raise InputError("the folder is not empty", path=folder, where=where,
                             fix="give a new or empty folder (nothing is overwritten)")  # fmt: skip
        probe = folder / ".xain-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"cannot write there ({exc.strerror})", path=folder, where=where,
                         fix="give a folder you can write to") from None  # fmt: skip
    return folder


def bound_spec(tree, result):
    """The bound spec a report's spec result was checked with (reloaded from its file,
    which must still be the one checked)."""
    from ._spec import load_spec

    spec = load_spec(result.path, params=result.parameters)
    if spec.file_hash != result.file_hash:
        raise InputError(
            f"spec file changed since spec {result.name!r} was checked",
            path=result.path,
            fix="run the check again",
        )
    return spec.bind(tree.schema)


def write_smt2(report, folder) -> list[Path]:
    """Write one SMT-LIB2 file per (tree, spec, leaf) not trivially decided.

    A leaf is trivially decided when its action is allowed or its box misses the
    domain (UNSAT without reasoning); every other leaf gets
    ``FOLDER/<tree>/<spec>/leaf-<id>.smt2``, its ``:status`` the report's answer
    (``sat``, ``unsat`` or ``unknown``). ``FOLDER/index.tsv`` lists them. Returns
    the files written. ``folder`` should come from :func:`prepare_smt2_folder`.
    """
    folder = Path(folder)
    written = []
    index = ["file\ttree\tspec\tleaf\tstatus"]
    stems: dict[str, int] = {}
    for t in report.trees:
        tree = t.tree
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(t.path or "tree").stem) or "tree"
        stems[stem] = stems.get(stem, 0) + 1
        if stems[stem] > 1:
            stem = f"{stem}-{stems[stem]}"
        reachable = ~tree.leaf_boxes(domain=True).empty
        for r in t.results:
            bound = bound_spec(tree, r)
            enc = TreeEncoding(tree, bound)
            sat = {v.leaf for v in r.violations}
            open_ = {u.leaf for u in r.undecided}
            forbidden = np.isin(tree.action[tree.leaves], sorted(bound.forbidden))
            sub = folder / stem / re.sub(r"[^A-Za-z0-9_.-]", "_", r.name)
            check_output_dir(sub, option="--emit-smt2", create=True)
            for leaf in tree.leaves[forbidden & reachable].tolist():
                status = "sat" if leaf in sat else "unknown" if leaf in open_ else "unsat"
                if r.stopped_at_first and leaf not in sat:
                    status = "unknown"
                path = sub / f"leaf-{leaf}.smt2"
                record_output(path)  # many small files: no fsync each, still removed on failure
                path.write_text(enc.leaf(leaf, status=status))
                written.append(path)
                rel = path.relative_to(folder).as_posix()
                index.append(f"{rel}\t{_safe(t.path or 'tree')}\t{_safe(r.name)}\t{leaf}\t{status}")
    record_output(folder / "index.tsv")
    (folder / "index.tsv").write_text("\n".join(index) + "\n")
    return written
