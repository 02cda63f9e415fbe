"""The spec expression language: tokenizer, parser, binder and exact evaluator.

The language is small and closed: the tokenizer accepts a fixed set of
characters, the parser a fixed grammar, and the binder resolves every name
against the schema and the spec's parameters. Nothing is ever handed to
Python's ``eval``/``compile``; user text never becomes Python code.

Grammar (lowest precedence first)::

    expr    := and ("or" and)*
    and     := not ("and" not)*
    not     := "not" not | compare
    compare := sum [("<" | "<=" | ">" | ">=" | "==" | "!=") sum]
             | sum ["not"] "in" sum
    sum     := term (("+" | "-" | "|" | "&") term)*
    term    := unary (("*" | "/") unary)*
    unary   := "-" unary | atom
    atom    := NUMBER | "true" | "false" | NAME | NAME "(" [expr ("," expr)*] ")"
             | GRID "[" frame "]" "[" index "]" "[" index "]"
             | "{" action-name ("," action-name)* "}" | "(" expr ")"
    frame   := ":" | frame-name            (e.g. t, t-1, t-2)
    index   := ":" | expr [".." expr]      (constant integers; ".." is inclusive)

Types: ``bool``, ``number`` (integral or real), ``actions`` (a set of actions)
and ``cells`` (a set of grid cells). Binding produces a typed tree (the IR
below) that three consumers share: the interval engine, the z3 encoder and
:func:`evaluate`, the exact plain-Python evaluator that re-checks witnesses.

Arithmetic is exact over the rationals: a state's float32 values are read as
the exact numbers they represent.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..exceptions import ParseError

__all__ = ["ParseError", "bind", "evaluate", "parse"]

# ----------------------------------------------------------------------------- tokens

_KEYWORDS = {"and", "or", "not", "in", "true", "false"}
# Python words that have no meaning here: a clear message instead of "unknown name".
_PYTHON_WORDS = {
    "lambda", "import", "from", "def", "class", "for", "while", "if", "else", "elif",
    "return", "yield", "exec", "eval", "compile", "open", "getattr", "setattr", "globals",
    "locals", "vars", "is", "with", "as", "try", "except", "raise", "del", "pass", "global",
    "nonlocal", "assert", "async", "await", "None", "True", "False",
}  # fmt: skip
_TOKEN_RE = re.compile(
    r"""
    (?P<ws>[ \t\r\n]+)
  | (?P<num>\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\.\.|<=|>=|==|!=|[-+*/<>()\[\]{},:|&])
    """,
    re.VERBOSE,
)
_BAD_CHARS = {
    ".": "attribute access ('.') is not part of the spec language",
    "'": "strings are not part of the spec language",
    '"': "strings are not part of the spec language",
    "=": "'=' is not an operator; compare with '=='",
    "!": "use 'not' for negation",
    "%": "'%' is not an operator",
    "@": "'@' is not an operator",
    ";": "';' is not allowed: a condition is one expression",
    "\\": "'\\' is not allowed",
    "#": "comments are not allowed inside an expression",
    "^": "'^' is not an operator",
    "~": "'~' is not an operator; use 'not' or set difference 'actions - A'",
    "`": "backquotes are not allowed",
    "$": "'$' is not allowed",
    "?": "'?' is not allowed",
}


@dataclass(frozen=True)
class Token:
    kind: str  # "num", "name", "op", "kw", "end"
    text: str
    pos: int  # offset into the expression text


class _Source:
    """An expression's text, with a mapping from offsets to file line:column."""

    def __init__(self, text: str, *, path=None, locate=None) -> None:
        self.text = text
        self.path = path
        self.locate = locate  # offset -> (line, col) in the file, or None

    def where(self, pos: int) -> str:
        if self.locate is not None:
            line, col = self.locate(pos)
        else:
            before = self.text[:pos]
            line = before.count("\n") + 1
            col = pos - (before.rfind("\n") + 1) + 1
        return f"{line}:{col}"

    def error(self, pos: int, problem: str, fix: str | None = None) -> ParseError:
        return ParseError(problem, path=self.path, where=self.where(pos), fix=fix)


def tokenize(src: _Source) -> list[Token]:
    text, pos, out = src.text, 0, []
    if "__" in text:
        raise src.error(text.index("__"), "names with '__' are not part of the spec language")
    while pos < len(text):
        if text.startswith("**", pos) or text.startswith("//", pos) or text.startswith(":=", pos):
            raise src.error(pos, f"{text[pos : pos + 2]!r} is not an operator")
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            ch = text[pos]
            raise src.error(pos, _BAD_CHARS.get(ch, f"unexpected character {ch!r}"))
        kind = m.lastgroup
        word = m.group()
        if kind == "name":
            if word in _PYTHON_WORDS:
                raise src.error(pos, f"{word!r} is Python, not part of the spec language")
            if word in _KEYWORDS:
                kind = "kw"
        if (
            kind == "num"
            and m.end() < len(text)
            and (text[m.end()].isalpha() or text[m.end()] == "_")
        ):
            raise src.error(pos, f"bad number {text[pos : m.end() + 1]!r}")
        if kind != "ws":
            out.append(Token(kind, word, pos))
        pos = m.end()
    out.append(Token("end", "", len(text)))
    return out


# ----------------------------------------------------------------------------- AST


@dataclass(frozen=True)
class Node:
    pos: int


@dataclass(frozen=True)
class Num(Node):
    value: Fraction
    integral: bool


@dataclass(frozen=True)
class BoolLit(Node):
    value: bool


@dataclass(frozen=True)
class Name(Node):
    id: str


@dataclass(frozen=True)
class Call(Node):
    fn: str
    args: tuple


@dataclass(frozen=True)
class Unary(Node):
    op: str
    operand: Node


@dataclass(frozen=True)
class Binary(Node):
    op: str
    left: Node
    right: Node


@dataclass(frozen=True)
class Logic(Node):
    op: str  # "and" / "or"
    values: tuple


@dataclass(frozen=True)
class Not(Node):
    operand: Node


@dataclass(frozen=True)
class In(Node):
    left: Node
    right: Node
    negated: bool


@dataclass(frozen=True)
class SetLit(Node):
    names: tuple  # (name, pos) pairs


@dataclass(frozen=True)
class Slice(Node):
    """A grid subscript: ``:`` (lo is None), one value, or ``lo..hi``."""

    lo: Node | None
    hi: Node | None


@dataclass(frozen=True)
class Cell(Node):
    grid: str
    frame: tuple  # (frame name or None for ':', pos)
    row: Slice
    col: Slice


class _Parser:
    def __init__(self, src: _Source) -> None:
        self.src = src
        self.toks = tokenize(src)
        self.i = 0

    @property
    def tok(self) -> Token:
        return self.toks[self.i]

    def advance(self) -> Token:
        t = self.toks[self.i]
        self.i += 1
        return t

    def at(self, text: str) -> bool:
        return self.tok.kind in ("op", "kw") and self.tok.text == text

    def expect(self, text: str) -> Token:
        if not self.at(text):
            raise self.unexpected(f"expected {text!r}")
        return self.advance()

    def unexpected(self, problem: str | None = None) -> ParseError:
        t = self.tok
        what = "end of expression" if t.kind == "end" else repr(t.text)
        return self.src.error(t.pos, f"{problem + ', found' if problem else 'unexpected'} {what}")

    def parse(self) -> Node:
        if self.tok.kind == "end":
            raise self.src.error(0, "empty expression")
        node = self.expr()
        if self.tok.kind != "end":
            if self.at(","):
                raise self.src.error(self.tok.pos, "',' outside a function call or set")
            raise self.unexpected("expected an operator or the end")
        return node

    def expr(self) -> Node:
        first = self.and_()
        values = [first]
        while self.at("or"):
            self.advance()
            values.append(self.and_())
        return first if len(values) == 1 else Logic(first.pos, "or", tuple(values))

    def and_(self) -> Node:
        first = self.not_()
        values = [first]
        while self.at("and"):
            self.advance()
            values.append(self.not_())
        return first if len(values) == 1 else Logic(first.pos, "and", tuple(values))

    def not_(self) -> Node:
        if self.at("not"):
            pos = self.advance().pos
            return Not(pos, self.not_())
        return self.compare()

    def compare(self) -> Node:
        left = self.sum_()
        if self.tok.kind == "op" and self.tok.text in ("<", "<=", ">", ">=", "==", "!="):
            op = self.advance()
            right = self.sum_()
            if self.tok.kind == "op" and self.tok.text in ("<", "<=", ">", ">=", "==", "!="):
                raise self.src.error(
                    self.tok.pos, "chained comparisons are not allowed", fix="use 'and'"
                )
            return Binary(op.pos, op.text, left, right)
        if self.at("in"):
            pos = self.advance().pos
            return In(pos, left, self.sum_(), False)
        if self.at("not") and self.toks[self.i + 1].text == "in":
            pos = self.advance().pos
            self.advance()
            return In(pos, left, self.sum_(), True)
        return left

    def sum_(self) -> Node:
        node = self.term()
        while self.tok.kind == "op" and self.tok.text in ("+", "-", "|", "&"):
            op = self.advance()
            node = Binary(op.pos, op.text, node, self.term())
        return node

    def term(self) -> Node:
        node = self.unary()
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            op = self.advance()
            node = Binary(op.pos, op.text, node, self.unary())
        return node

    def unary(self) -> Node:
        if self.at("-"):
            pos = self.advance().pos
            return Unary(pos, "-", self.unary())
        if self.at("+"):
            self.advance()
            return self.unary()
        return self.atom()

    def atom(self) -> Node:
        t = self.tok
        if t.kind == "num":
            self.advance()
            value = Fraction(t.text)
            integral = not any(c in t.text for c in ".eE") or value.denominator == 1
            return Num(t.pos, value, integral and value.denominator == 1)
        if t.kind == "kw" and t.text in ("true", "false"):
            self.advance()
            return BoolLit(t.pos, t.text == "true")
        if self.at("("):
            self.advance()
            node = self.expr()
            self.expect(")")
            return node
        if self.at("{"):
            return self.set_literal()
        if t.kind == "name":
            self.advance()
            if self.at("("):
                self.advance()
                args = []
                if not self.at(")"):
                    args.append(self.call_arg(t.text))
                    while self.at(","):
                        self.advance()
                        args.append(self.call_arg(t.text))
                self.expect(")")
                return Call(t.pos, t.text, tuple(args))
            if self.at("["):
                return self.cell(t)
            return Name(t.pos, t.text)
        if t.kind == "end":
            raise self.unexpected("expected a value")
        raise self.unexpected("expected a value")

    def call_arg(self, fn: str) -> Node:
        # tagged(rotate-left): tag and action names may contain '-'.
        if fn == "tagged":
            return self.action_name()
        return self.expr()

    def action_name(self) -> Node:
        t = self.tok
        if t.kind != "name":
            raise self.unexpected("expected an action or tag name")
        self.advance()
        parts, end = [t.text], t.pos + len(t.text)
        # Join NAME-NAME written without spaces, e.g. slow-forward-left.
        while (
            self.at("-")
            and self.tok.pos == end
            and self.toks[self.i + 1].kind in ("name", "kw")
            and self.toks[self.i + 1].pos == end + 1
        ):
            self.advance()
            nxt = self.advance()
            parts.append(nxt.text)
            end = nxt.pos + len(nxt.text)
        return Name(t.pos, "-".join(parts))

    def set_literal(self) -> Node:
        pos = self.expect("{").pos
        names = [self.action_name()]
        while self.at(","):
            self.advance()
            names.append(self.action_name())
        self.expect("}")
        return SetLit(pos, tuple((n.id, n.pos) for n in names))

    def cell(self, name: Token) -> Node:
        self.expect("[")
        if self.at(":"):
            frame = (None, self.advance().pos)
        else:
            t = self.tok
            if t.kind != "name":
                raise self.unexpected(
                    f"subscripts are only allowed on grid cells, written {name.text}[frame][row][col];"
                    " expected a frame name (such as t, t-1) or ':'"
                )
            self.advance()
            text = t.text
            while self.at("-") or self.at("+"):
                op = self.advance().text
                n = self.tok
                if n.kind not in ("num", "name"):
                    raise self.unexpected("expected a frame name")
                self.advance()
                text += op + n.text
            frame = (text, t.pos)
        self.expect("]")
        self.expect("[")
        row = self.slice_()
        self.expect("]")
        self.expect("[")
        col = self.slice_()
        self.expect("]")
        if self.at("["):
            raise self.src.error(self.tok.pos, "a grid cell takes exactly three subscripts")
        return Cell(name.pos, name.text, frame, row, col)

    def slice_(self) -> Slice:
        pos = self.tok.pos
        if self.at(":"):
            self.advance()
            return Slice(pos, None, None)
        lo = self.sum_()
        if self.at(".."):
            self.advance()
            return Slice(pos, lo, self.sum_())
        if self.at(":"):
            raise self.src.error(self.tok.pos, "ranges are written lo..hi (both included)")
        return Slice(pos, lo, lo)


def parse(text: str, *, path=None, locate=None) -> tuple[Node, _Source]:
    """Parse an expression; return its AST and the source (for error positions)."""
    src = _Source(text, path=path, locate=locate)
    return _Parser(src).parse(), src


# ----------------------------------------------------------------------------- IR
# The bound, typed form. Numbers are exact Fractions; variables are feature indices.


@dataclass(frozen=True)
class Const:
    value: Fraction


@dataclass(frozen=True)
class Var:
    index: int


@dataclass(frozen=True)
class Add:
    terms: tuple


@dataclass(frozen=True)
class Mul:
    left: object
    right: object


@dataclass(frozen=True)
class Div:
    left: object
    divisor: Fraction  # only division by a nonzero constant


@dataclass(frozen=True)
class Abs:
    operand: object


@dataclass(frozen=True)
class Moving:
    """Cells whose value differs between consecutive frames, counted per (cell, frame pair).

    ``chains`` holds, for every grid position, its feature indices from the
    newest frame to the oldest.
    """

    chains: tuple


@dataclass(frozen=True)
class Cmp:
    op: str  # "<", "<=", "==", "!=", ">", ">="
    left: object
    right: object


@dataclass(frozen=True)
class And:
    values: tuple


@dataclass(frozen=True)
class Or:
    values: tuple


@dataclass(frozen=True)
class NotB:
    operand: object


@dataclass(frozen=True)
class BoolC:
    value: bool


TRUE, FALSE = BoolC(True), BoolC(False)

# Binder values: (type, payload, integral)
_BOOL, _NUM, _ACTIONS, _CELLS = "bool", "number", "actions", "cells"


@dataclass(frozen=True)
class _Val:
    type: str
    ir: object  # IR node; frozenset of action indices; tuple of (frame, row, col)
    integral: bool = False
    const: Fraction | None = None  # value when it is a constant number


def _type_name(v: _Val) -> str:
    if v.type == _NUM:
        return "an integer" if v.integral else "a number"
    return {
        "bool": "a condition (bool)",
        "actions": "an action set",
        "cells": "a set of cells",
        "list": "a list (usable only as a grid index)",
    }[v.type]


class _Binder:
    """Resolves names against a schema and parameters; checks types."""

    def __init__(self, src: _Source, schema, params: dict) -> None:
        self.src = src
        self.schema = schema
        self.params = params
        grid = schema.grid
        self.grid = grid
        self.grid_name = grid.name_format.split("[")[0] if grid is not None else None
        self.tags = {t for a in schema.actions for t in a.tags}

    def err(self, node_or_pos, problem: str, fix: str | None = None) -> ParseError:
        pos = node_or_pos if isinstance(node_or_pos, int) else node_or_pos.pos
        return self.src.error(pos, problem, fix)

    # -- entry points
    def condition(self, node: Node):
        v = self.value(node)
        if v.type != _BOOL:
            raise self.err(node, f"a condition must be true or false, not {_type_name(v)}")
        return v.ir

    def action_set(self, node: Node) -> frozenset:
        v = self.value(node)
        if v.type != _ACTIONS:
            raise self.err(node, f"expected an action set, not {_type_name(v)}")
        return v.ir

    # -- values
    def value(self, node: Node) -> _Val:
        method = getattr(self, f"v_{type(node).__name__}")
        return method(node)

    def v_Num(self, node: Num) -> _Val:
        return _Val(_NUM, Const(node.value), node.integral, node.value)

    def v_BoolLit(self, node: BoolLit) -> _Val:
        return _Val(_BOOL, TRUE if node.value else FALSE)

    def v_Name(self, node: Name) -> _Val:
        name = node.id
        if name in self.params:
            return self.param(node, self.params[name])
        if name == "actions":
            return _Val(_ACTIONS, frozenset(range(self.schema.n_actions)))
        if name == "moving_cells":
            if self.grid is None:
                raise self.err(node, f"schema {self.schema.name!r} has no grid")
            return _Val(_NUM, Moving(self._chains(self._all_positions())), True)
        try:
            i = self.schema.feature_index(name)
        except KeyError:
            pass
        else:
            kind = self.schema.features[i].kind
            return _Val(_NUM, Var(i), kind != "real")
        if name in self.schema.action_names or name in self.tags:
            raise self.err(
                node,
                f"{name!r} is an action or tag; write {{{name}}} or tagged({name}) for an action set",
            )
        if name == self.grid_name:
            raise self.err(node, f"the grid needs subscripts: {name}[frame][row][col]")
        if name in _FUNCTIONS:
            raise self.err(node, f"{name!r} is a function; call it as {name}(...)")
        raise self.err(node, f"unknown name {name!r}", fix=self._suggest(name))

    def _suggest(self, name: str) -> str:
        import difflib

        pool = [
            *self.params,
            *(n for n in self.schema.feature_names if self.grid_name is None or "[" not in n),
            "moving_cells",
            "actions",
        ]
        close = difflib.get_close_matches(name, pool, n=1)
        if close:
            return f"did you mean {close[0]!r}?"
        return "names are features, parameters, moving_cells and actions"

    def param(self, node: Node, value) -> _Val:
        if isinstance(value, bool):
            return _Val(_BOOL, TRUE if value else FALSE)
        if isinstance(value, int):
            return _Val(_NUM, Const(Fraction(value)), True, Fraction(value))
        if isinstance(value, float):
            # The decimal the user wrote (0.2 is 1/5), as for literals in the text.
            f = Fraction(repr(value))
            return _Val(_NUM, Const(f), f.denominator == 1, f)
        if isinstance(value, list):
            return _Val("list", tuple(value))
        raise self.err(node, "parameter has an unsupported type")  # pragma: no cover

    def v_SetLit(self, node: SetLit) -> _Val:
        out = set()
        for name, pos in node.names:
            try:
                out.add(self.schema.action_index(name))
            except KeyError:
                raise self.err(
                    pos,
                    f"schema {self.schema.name!r} has no action {name!r}",
                    fix=f"actions are {', '.join(self.schema.action_names)}",
                ) from None
        return _Val(_ACTIONS, frozenset(out))

    def v_Unary(self, node: Unary) -> _Val:
        v = self.num(node.operand, "'-'")
        if v.const is not None:
            return _Val(_NUM, Const(-v.const), v.integral, -v.const)
        return _Val(_NUM, Mul(Const(Fraction(-1)), v.ir), v.integral)

    def v_Binary(self, node: Binary) -> _Val:
        op = node.op
        if op in ("<", "<=", ">", ">=", "==", "!="):
            left, right = self.value(node.left), self.value(node.right)
            for side, v in ((node.left, left), (node.right, right)):
                if v.type != _NUM:
                    raise self.err(side, f"cannot compare {_type_name(v)} with {op!r}")
            return _Val(_BOOL, Cmp(op, left.ir, right.ir))
        left, right = self.value(node.left), self.value(node.right)
        if op in ("|", "&") or (op == "-" and left.type == _ACTIONS):
            for side, v in ((node.left, left), (node.right, right)):
                if v.type != _ACTIONS:
                    raise self.err(
                        side, f"{op!r} needs action sets on both sides, not {_type_name(v)}"
                    )
            a, b = left.ir, right.ir
            return _Val(_ACTIONS, a | b if op == "|" else a & b if op == "&" else a - b)
        for side, v in ((node.left, left), (node.right, right)):
            if v.type != _NUM:
                raise self.err(side, f"{op!r} needs numbers, not {_type_name(v)}")
        integral = left.integral and right.integral
        if op == "+":
            if left.const is not None and right.const is not None:
                c = left.const + right.const
                return _Val(_NUM, Const(c), integral, c)
            return _Val(_NUM, Add((left.ir, right.ir)), integral)
        if op == "-":
            if left.const is not None and right.const is not None:
                c = left.const - right.const
                return _Val(_NUM, Const(c), integral, c)
            return _Val(_NUM, Add((left.ir, Mul(Const(Fraction(-1)), right.ir))), integral)
        if op == "*":
            if left.const is not None and right.const is not None:
                c = left.const * right.const
                return _Val(_NUM, Const(c), integral, c)
            return _Val(_NUM, Mul(left.ir, right.ir), integral)
        # "/": by a nonzero constant only, so that every condition stays piecewise linear.
        if right.const is None:
            raise self.err(node.right, "division is only by a constant number")
        if right.const == 0:
            raise self.err(node.right, "division by zero")
        if left.const is not None:
            c = left.const / right.const
            return _Val(_NUM, Const(c), c.denominator == 1, c)
        return _Val(_NUM, Div(left.ir, right.const), False)

    def num(self, node: Node, what: str) -> _Val:
        v = self.value(node)
        if v.type != _NUM:
            raise self.err(node, f"{what} needs a number, not {_type_name(v)}")
        return v

    def v_Logic(self, node: Logic) -> _Val:
        vals = []
        for sub in node.values:
            v = self.value(sub)
            if v.type != _BOOL:
                raise self.err(sub, f"{node.op!r} needs conditions, not {_type_name(v)}")
            vals.append(v.ir)
        return _Val(_BOOL, (And if node.op == "and" else Or)(tuple(vals)))

    def v_Not(self, node: Not) -> _Val:
        v = self.value(node.operand)
        if v.type != _BOOL:
            raise self.err(node.operand, f"'not' needs a condition, not {_type_name(v)}")
        return _Val(_BOOL, NotB(v.ir))

    def v_In(self, node: In) -> _Val:
        left, right = self.value(node.left), self.value(node.right)
        if right.type != _ACTIONS:
            raise self.err(
                node.right, f"'in' needs an action set on the right, not {_type_name(right)}"
            )
        if left.type != _NUM or not left.integral:
            raise self.err(
                node.left,
                f"'in' needs an integer (an action index) on the left, not {_type_name(left)}",
            )
        ir = Or(tuple(Cmp("==", left.ir, Const(Fraction(a))) for a in sorted(right.ir)))
        return _Val(_BOOL, NotB(ir) if node.negated else ir)

    def v_Cell(self, node: Cell) -> _Val:
        if node.grid != self.grid_name:
            if self.grid_name is None:
                raise self.err(node, f"schema {self.schema.name!r} has no grid")
            raise self.err(
                node,
                f"subscripts are only allowed on the grid, {self.grid_name}[frame][row][col]",
            )
        grid = self.grid
        fname, fpos = node.frame
        if fname is None:
            frames = list(range(len(grid.frames)))
        elif fname in grid.frames:
            frames = [grid.frames.index(fname)]
        else:
            raise self.err(
                fpos, f"unknown frame {fname!r}", fix=f"frames are {', '.join(grid.frames)}"
            )
        rows, one_row = self.indices(node.row, grid.rows, "row")
        cols, one_col = self.indices(node.col, grid.cols, "column")
        cells = tuple((f, r, c) for f in frames for r in rows for c in cols)
        if fname is not None and one_row and one_col:
            return _Val(_NUM, Var(grid.index(*cells[0])), True)
        return _Val(_CELLS, cells)

    def indices(self, s: Slice, n: int, what: str) -> tuple[list[int], bool]:
        """The indices a subscript selects, and whether it is a single plain index."""
        if s.lo is None:
            return list(range(n)), False
        lo = self._index_value(s.lo, what)
        if lo.type == "list" and s.lo is s.hi:
            out = []
            for v in lo.ir:
                if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < n:
                    raise self.err(s.lo, f"{what} {v!r} is out of range 0..{n - 1}")
                out.append(v)
            return sorted(set(out)), False
        a = self.const_int(s.lo, lo, what, n)
        if s.hi is s.lo:
            return [a], True
        hi = self._index_value(s.hi, what)
        if hi.const is not None and hi.const == a - 1:
            return [], False  # a..a-1: no rows, e.g. 0..n - 1 with n = 0
        b = self.const_int(s.hi, hi, what, n)
        if b < a:
            raise self.err(s, f"backwards {what} range {a}..{b}", fix="ranges are lo..hi")
        return list(range(a, b + 1)), False

    def _index_value(self, node: Node, what: str) -> _Val:
        # `r2` / `c4` as in the schema's cell names (occ[t][r2][c4]), unless a parameter.
        if isinstance(node, Name) and node.id not in self.params:
            m = re.fullmatch(r"([rc])(\d+)", node.id)
            if m and m.group(1) == what[0]:
                k = Fraction(int(m.group(2)))
                return _Val(_NUM, Const(k), True, k)
        return self.value(node)

    def const_int(self, node: Node, v: _Val, what: str, n: int) -> int:
        if v.const is None or v.const.denominator != 1:
            raise self.err(node, f"a {what} index must be a constant integer")
        i = int(v.const)
        if not 0 <= i < n:
            raise self.err(node, f"{what} {i} is out of range 0..{n - 1}")
        return i

    def _all_positions(self):
        g = self.grid
        return [(r, c) for r in range(g.rows) for c in range(g.cols)]

    def _chains(self, positions) -> tuple:
        g = self.grid
        return tuple(tuple(g.index(f, r, c) for f in range(len(g.frames))) for r, c in positions)

    def v_Call(self, node: Call) -> _Val:
        fn = node.fn
        if fn not in _FUNCTIONS:
            raise self.err(
                node,
                f"unknown function {fn!r}",
                fix=f"functions are {', '.join(sorted(_FUNCTIONS))}",
            )
        arity = _FUNCTIONS[fn]
        if fn != "tagged" and len(node.args) != arity:
            raise self.err(node, f"{fn}() takes {arity} argument{'s' if arity > 1 else ''}")
        if fn == "tagged":
            if not node.args:
                raise self.err(node, "tagged() needs at least one tag")
            out = set()
            for arg in node.args:
                if arg.id not in self.tags:
                    raise self.err(
                        arg,
                        f"no action of schema {self.schema.name!r} has tag {arg.id!r}",
                        fix=f"tags are {', '.join(sorted(self.tags))}",
                    )
                out.update(self.schema.actions_with_tag(arg.id))
            return _Val(_ACTIONS, frozenset(out))
        if fn == "abs":
            v = self.num(node.args[0], "abs()")
            if v.const is not None:
                return _Val(_NUM, Const(abs(v.const)), v.integral, abs(v.const))
            return _Val(_NUM, Abs(v.ir), v.integral)
        arg = self.value(node.args[0])
        if (
            arg.type == _NUM
            and isinstance(arg.ir, Var)
            and self.schema.features[arg.ir.index].kind == "binary"
        ):
            cells = None
            idx = (arg.ir.index,)
        elif arg.type == _CELLS:
            cells = arg.ir
            g = self.grid
            idx = tuple(g.index(*c) for c in cells)
        else:
            raise self.err(node.args[0], f"{fn}() needs grid cells, not {_type_name(arg)}")
        if fn == "moving":
            if cells is None:
                g = self.grid
                off = idx[0] - g.offset
                cells = (
                    (off // g.cells_per_frame, (off % g.cells_per_frame) // g.cols, off % g.cols),
                )
            positions = sorted({(r, c) for _, r, c in cells})
            return _Val(_NUM, Moving(self._chains(positions)), True)
        total = Add(tuple(Var(i) for i in idx))
        n = Const(Fraction(len(idx)))
        if fn == "count":
            return _Val(_NUM, total, True)
        if fn == "any":
            return _Val(_BOOL, Cmp(">=", total, Const(Fraction(1))))
        if fn == "all":
            return _Val(_BOOL, Cmp("==", total, n))
        assert fn == "none"
        return _Val(_BOOL, Cmp("==", total, Const(Fraction(0))))


_FUNCTIONS = {"abs": 1, "count": 1, "any": 1, "all": 1, "none": 1, "moving": 1, "tagged": -1}


def bind(node: Node, src: _Source, schema, params: dict, *, kind: str = "condition"):
    """Resolve and type-check an AST: a condition (bool IR) or an action set (frozenset)."""
    b = _Binder(src, schema, params)
    return b.condition(node) if kind == "condition" else b.action_set(node)


# ----------------------------------------------------------------------------- evaluation


def evaluate(ir, x) -> bool | Fraction:
    """Evaluate IR on one state exactly (float32 values read as exact rationals)."""
    # float32 -> float64 is exact; equality of floats is exact, so Moving compares floats.
    xs = np.asarray(x, dtype=np.float32).astype(np.float64).tolist()
    vals = {}

    def num(i: int) -> Fraction:
        if i not in vals:
            vals[i] = Fraction(xs[i])
        return vals[i]

    def ev(n):
        t = type(n)
        if t is Const:
            return n.value
        if t is Var:
            return num(n.index)
        if t is Add:
            return sum((ev(s) for s in n.terms), Fraction(0))
        if t is Mul:
            return ev(n.left) * ev(n.right)
        if t is Div:
            return ev(n.left) / n.divisor
        if t is Abs:
            return abs(ev(n.operand))
        if t is Moving:
            return Fraction(
                sum(xs[a] != xs[b] for chain in n.chains for a, b in itertools.pairwise(chain))
            )
        if t is Cmp:
            a, b = ev(n.left), ev(n.right)
            return {
                "<": a < b,
                "<=": a <= b,
                "==": a == b,
                "!=": a != b,
                ">": a > b,
                ">=": a >= b,
            }[n.op]
        if t is And:
            return all(ev(v) for v in n.values)
        if t is Or:
            return any(ev(v) for v in n.values)
        if t is NotB:
            return not ev(n.operand)
        if t is BoolC:
            return n.value
        raise TypeError(f"unknown IR node {n!r}")  # pragma: no cover

    return ev(ir)


def variables(ir) -> set[int]:
    """Feature indices an IR tree reads."""
    out: set[int] = set()

    def walk(n):
        t = type(n)
        if t is Var:
            out.add(n.index)
        elif t is Moving:
            for chain in n.chains:
                out.update(chain)
        elif t in (Add, And, Or):
            for s in n.terms if t is Add else n.values:
                walk(s)
        elif t in (Mul, Cmp):
            walk(n.left)
            walk(n.right)
        elif t in (Div,):
            walk(n.left)
        elif t in (Abs, NotB):
            walk(n.operand)

    walk(ir)
    return out
