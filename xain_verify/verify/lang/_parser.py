"""Recursive-descent parser of the spec language (grammar in :mod:`..lang`).

Nesting is bounded (:data:`xain_verify._limits.MAX_EXPRESSION_DEPTH`) so that no input reaches
Python's recursion limit; chains of ``+``/``-`` and ``and``/``or`` are
parsed in loops.
"""

from __future__ import annotations

from ..._limits import MAX_EXPRESSION_DEPTH
from ._ast import (
    Binary,
    BoolLit,
    Call,
    Cell,
    In,
    Logic,
    Name,
    Node,
    Not,
    Num,
    SetLit,
    Slice,
    Unary,
)
from ._lexer import ParseError, Source, Token, read_number, tokenize

__all__ = ["parse"]


class _Parser:
    def __init__(self, src: Source) -> None:
        self.src = src
        self.toks = tokenize(src)
        self.i = 0
        self.depth = 0

    def nest(self, pos: int, levels: int = 1) -> None:
        """Enter ``levels`` nesting levels (left with :meth:`unnest`); refuse beyond MAX_EXPRESSION_DEPTH."""
        self.depth += levels
        if self.depth > MAX_EXPRESSION_DEPTH:
            raise self.src.error(
                pos,
                f"expression nested more than {MAX_EXPRESSION_DEPTH} levels deep",
                fix="simplify the expression",
            )

    def unnest(self, levels: int = 1) -> None:
        self.depth -= levels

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
        self.nest(self.tok.pos)
        try:
            return self._expr()
        finally:
            self.unnest()

    def _expr(self) -> Node:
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
            self.nest(pos)
            try:
                return Not(pos, self.not_())
            finally:
                self.unnest()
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
        levels = 0
        try:
            while self.tok.kind == "op" and self.tok.text in ("*", "/"):
                op = self.advance()
                # A product is a left-deep tree: each factor is one level.
                self.nest(op.pos)
                levels += 1
                node = Binary(op.pos, op.text, node, self.unary())
        finally:
            self.unnest(levels)
        return node

    def unary(self) -> Node:
        if self.at("-") or self.at("+"):
            t = self.advance()
            self.nest(t.pos)
            try:
                operand = self.unary()
            finally:
                self.unnest()
            return Unary(t.pos, "-", operand) if t.text == "-" else operand
        return self.atom()

    def atom(self) -> Node:
        t = self.tok
        if t.kind == "num":
            self.advance()
            value, problem = read_number(t.text)
            if problem:
                shown = t.text if len(t.text) <= 24 else t.text[:20] + "..."
                raise self.src.error(t.pos, f"number {shown} {problem}")
            return Num(t.pos, value, value.denominator == 1)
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


def parse(text: str, *, path=None, locate=None) -> tuple[Node, Source]:
    """Parse an expression; return its AST and the source (for error positions)."""
    src = Source(text, path=path, locate=locate)
    return _Parser(src).parse(), src
