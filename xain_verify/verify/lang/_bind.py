"""The binder: resolves names against a schema and the spec's parameters, checks types.

It turns the syntax tree (:mod:`._ast`) into the typed IR (:mod:`._ir`):
features become :class:`~._ir.Var`, constants are folded exactly (and kept
within :data:`xain_verify._limits.MAX_CONSTANT_BITS`), sums are flattened, ``in`` and the cell
functions are expanded into comparisons.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from fractions import Fraction

from ..._limits import MAX_CONSTANT_BITS
from . import _ast as syntax
from ._ir import (
    FALSE,
    TRUE,
    Abs,
    Add,
    And,
    BoolExpr,
    Cmp,
    Const,
    Div,
    Moving,
    Mul,
    Not,
    NumExpr,
    Or,
    Var,
)
from ._lexer import ParseError, Source, constant_bits

__all__ = ["bind"]


# Binder values: (type, payload, integral)
_BOOL, _NUM, _ACTIONS, _CELLS = "bool", "number", "actions", "cells"


@dataclass(frozen=True)
class _Val:
    type: str
    # IR node (number or condition); frozenset of action indices; tuple of (frame, row,
    # col) cells; tuple of list-parameter values.
    ir: NumExpr | BoolExpr | frozenset | tuple
    integral: bool = False
    const: Fraction | None = None  # value when it is a constant number
    # Upper bound on the bits of any exact coefficient or constant derived from this value
    # (products and sums of its constants); kept below MAX_CONSTANT_BITS.
    bits: int = 0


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

    def __init__(self, src: Source, schema, params: dict) -> None:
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
    def condition(self, node: syntax.Node):
        v = self.value(node)
        if v.type != _BOOL:
            raise self.err(node, f"a condition must be true or false, not {_type_name(v)}")
        return v.ir

    def action_set(self, node: syntax.Node) -> frozenset:
        v = self.value(node)
        if v.type != _ACTIONS:
            raise self.err(node, f"expected an action set, not {_type_name(v)}")
        return v.ir

    # -- values
    def value(self, node: syntax.Node) -> _Val:
        match node:
            case syntax.Num():
                return self.v_Num(node)
            case syntax.BoolLit(value=b):
                return _Val(_BOOL, TRUE if b else FALSE)
            case syntax.Name():
                return self.v_Name(node)
            case syntax.SetLit():
                return self.v_SetLit(node)
            case syntax.Unary():
                return self.v_Unary(node)
            case syntax.Binary():
                return self.v_Binary(node)
            case syntax.Logic():
                return self.v_Logic(node)
            case syntax.Not():
                return self.v_Not(node)
            case syntax.In():
                return self.v_In(node)
            case syntax.Cell():
                return self.v_Cell(node)
            case syntax.Call():
                return self.v_Call(node)
        raise TypeError(f"unknown syntax node {node!r}")  # pragma: no cover

    def v_Num(self, node: syntax.Num) -> _Val:
        return self.const(node, node.value, node.integral)

    def const(self, node: syntax.Node, c: Fraction, integral: bool | None = None) -> _Val:
        """A constant number, refused when folding made it too large."""
        bits = constant_bits(c)
        if bits > MAX_CONSTANT_BITS:
            raise self.err(
                node,
                f"constant too large: its exact value needs more than {MAX_CONSTANT_BITS} bits",
                fix="simplify the arithmetic on constants",
            )
        return _Val(_NUM, Const(c), c.denominator == 1 if integral is None else integral, c, bits)

    def number(self, node: syntax.Node, ir, integral: bool, bits: int) -> _Val:
        """A non-constant number whose constants together have at most ``bits`` bits."""
        if bits > MAX_CONSTANT_BITS:
            raise self.err(
                node,
                f"constants too large: exact arithmetic here would exceed {MAX_CONSTANT_BITS} bits",
                fix="simplify the arithmetic on constants",
            )
        return _Val(_NUM, ir, integral, None, bits)

    def v_Name(self, node: syntax.Name) -> _Val:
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

    def param(self, node: syntax.Node, value) -> _Val:
        if isinstance(value, bool):
            return _Val(_BOOL, TRUE if value else FALSE)
        if isinstance(value, int):
            return self.const(node, Fraction(value), True)
        if isinstance(value, float):
            # The decimal the user wrote (0.2 is 1/5), as for literals in the text. Spec
            # loading has checked it is finite and within the limits.
            return self.const(node, Fraction(repr(value)))
        if isinstance(value, list):
            return _Val("list", tuple(value))
        raise self.err(node, "parameter has an unsupported type")  # pragma: no cover

    def v_SetLit(self, node: syntax.SetLit) -> _Val:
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

    def v_Unary(self, node: syntax.Unary) -> _Val:
        v = self.num(node.operand, "'-'")
        if v.const is not None:
            return self.const(node, -v.const, v.integral)
        return self.number(node, Mul(Const(Fraction(-1)), v.ir), v.integral, v.bits + 2)

    def v_Binary(self, node: syntax.Binary) -> _Val:
        op = node.op
        if op in ("<", "<=", ">", ">=", "==", "!="):
            left, right = self.value(node.left), self.value(node.right)
            for side, v in ((node.left, left), (node.right, right)):
                if v.type != _NUM:
                    raise self.err(side, f"cannot compare {_type_name(v)} with {op!r}")
            self.number(node, None, False, left.bits + right.bits)
            return _Val(_BOOL, Cmp(op, left.ir, right.ir))
        # A chain `a + b - c ...` is a left-deep tree as long as the text: fold it in a
        # loop (no recursion per operator), flattening sums into one Add.
        group = ("*", "/") if op in ("*", "/") else ("+", "-", "|", "&")
        spine = []
        n = node
        while isinstance(n, syntax.Binary) and n.op in group:
            spine.append(n)
            n = n.left
        acc = self.value(n)
        for b in reversed(spine):
            acc = self._binary(b, acc, self.value(b.right))
        return acc

    def _binary(self, node: syntax.Binary, left: _Val, right: _Val) -> _Val:
        op = node.op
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
        bits = left.bits + right.bits + 1
        both = left.const is not None and right.const is not None
        if op in ("+", "-"):
            if both:
                c = left.const + right.const if op == "+" else left.const - right.const
                return self.const(node, c, integral)
            r = right.ir if op == "+" else Mul(Const(Fraction(-1)), right.ir)
            terms = left.ir.terms if isinstance(left.ir, Add) else (left.ir,)
            return self.number(node, Add((*terms, r)), integral, bits)
        if op == "*":
            if both:
                return self.const(node, left.const * right.const, integral)
            return self.number(node, Mul(left.ir, right.ir), integral, bits)
        # "/": by a nonzero constant only, so that every condition stays piecewise linear.
        if right.const is None:
            raise self.err(node.right, "division is only by a constant number")
        if right.const == 0:
            raise self.err(node.right, "division by zero")
        if left.const is not None:
            return self.const(node, left.const / right.const)
        return self.number(node, Div(left.ir, right.const), False, bits)

    def num(self, node: syntax.Node, what: str) -> _Val:
        v = self.value(node)
        if v.type != _NUM:
            raise self.err(node, f"{what} needs a number, not {_type_name(v)}")
        return v

    def v_Logic(self, node: syntax.Logic) -> _Val:
        vals = []
        for sub in node.values:
            v = self.value(sub)
            if v.type != _BOOL:
                raise self.err(sub, f"{node.op!r} needs conditions, not {_type_name(v)}")
            vals.append(v.ir)
        return _Val(_BOOL, (And if node.op == "and" else Or)(tuple(vals)))

    def v_Not(self, node: syntax.Not) -> _Val:
        v = self.value(node.operand)
        if v.type != _BOOL:
            raise self.err(node.operand, f"'not' needs a condition, not {_type_name(v)}")
        return _Val(_BOOL, Not(v.ir))

    def v_In(self, node: syntax.In) -> _Val:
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
        return _Val(_BOOL, Not(ir) if node.negated else ir)

    def v_Cell(self, node: syntax.Cell) -> _Val:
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

    def indices(self, s: syntax.Slice, n: int, what: str) -> tuple[list[int], bool]:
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

    def _index_value(self, node: syntax.Node, what: str) -> _Val:
        # `r2` / `c4` as in the schema's cell names (occ[t][r2][c4]), unless a parameter.
        if isinstance(node, syntax.Name) and node.id not in self.params:
            m = re.fullmatch(r"([rc])(\d+)", node.id)
            if m and m.group(1) == what[0]:
                k = Fraction(int(m.group(2)))
                return _Val(_NUM, Const(k), True, k)
        return self.value(node)

    def const_int(self, node: syntax.Node, v: _Val, what: str, n: int) -> int:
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

    def v_Call(self, node: syntax.Call) -> _Val:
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
                return self.const(node, abs(v.const), v.integral)
            return self.number(node, Abs(v.ir), v.integral, v.bits)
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


def bind(node: syntax.Node, src: Source, schema, params: dict, *, kind: str = "condition"):
    """Resolve and type-check an AST: a condition (bool IR) or an action set (frozenset)."""
    b = _Binder(src, schema, params)
    return b.condition(node) if kind == "condition" else b.action_set(node)
