"""The bound, typed form of a spec expression (IR) that every consumer shares.

Numbers are exact :class:`~fractions.Fraction`; variables are feature indices.
Every node is a frozen dataclass deriving from :class:`NumExpr` (a number) or
:class:`BoolExpr` (a condition), and every consumer (the interval engine, the
z3 encoder, the evaluators) dispatches on it with one mechanism: structural
pattern matching (``match node: case Add(terms): ...``). A consumer that
meets a node it does not know raises, so a new node cannot be skipped
silently.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

__all__ = [
    "FALSE",
    "TRUE",
    "Abs",
    "Add",
    "And",
    "BoolConst",
    "BoolExpr",
    "Cmp",
    "CmpOp",
    "Const",
    "Div",
    "Expr",
    "Moving",
    "Mul",
    "Not",
    "NumExpr",
    "Or",
    "Var",
    "unknown_node",
    "variables",
]

CmpOp = Literal["<", "<=", "==", "!=", ">", ">="]


class Expr:
    """Base class of IR nodes."""

    __slots__ = ()


class NumExpr(Expr):
    """A number: integral or real, exact."""

    __slots__ = ()


class BoolExpr(Expr):
    """A condition."""

    __slots__ = ()


@dataclass(frozen=True, slots=True)
class Const(NumExpr):
    value: Fraction


@dataclass(frozen=True, slots=True)
class Var(NumExpr):
    """Feature ``index`` of the state, read exactly (a float32 value as a rational)."""

    index: int


@dataclass(frozen=True, slots=True)
class Add(NumExpr):
    terms: tuple[NumExpr, ...]


@dataclass(frozen=True, slots=True)
class Mul(NumExpr):
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True, slots=True)
class Div(NumExpr):
    """Division by a nonzero constant only: conditions stay piecewise linear."""

    left: NumExpr
    divisor: Fraction


@dataclass(frozen=True, slots=True)
class Abs(NumExpr):
    operand: NumExpr


@dataclass(frozen=True, slots=True)
class Moving(NumExpr):
    """Cells whose value differs between consecutive frames, counted per (cell, frame pair).

    ``chains`` holds, for every grid position, its feature indices from the
    newest frame to the oldest.
    """

    chains: tuple[tuple[int, ...], ...]


@dataclass(frozen=True, slots=True)
class Cmp(BoolExpr):
    op: CmpOp
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True, slots=True)
class And(BoolExpr):
    values: tuple[BoolExpr, ...]


@dataclass(frozen=True, slots=True)
class Or(BoolExpr):
    values: tuple[BoolExpr, ...]


@dataclass(frozen=True, slots=True)
class Not(BoolExpr):
    operand: BoolExpr


@dataclass(frozen=True, slots=True)
class BoolConst(BoolExpr):
    value: bool


TRUE, FALSE = BoolConst(True), BoolConst(False)


def unknown_node(node) -> TypeError:
    """The error for a node a consumer does not handle (a bug, never user input)."""
    return TypeError(f"unknown IR node {node!r}")


def variables(ir: Expr) -> set[int]:
    """Feature indices an IR tree reads."""
    out: set[int] = set()
    stack = [ir]
    while stack:
        match stack.pop():
            case Var(i):
                out.add(i)
            case Moving(chains):
                for chain in chains:
                    out.update(chain)
            case Add(items) | And(items) | Or(items):
                stack.extend(items)
            case Mul(a, b) | Cmp(_, a, b):
                stack += [a, b]
            case Div(a, _) | Abs(a) | Not(a):
                stack.append(a)
            case Const() | BoolConst():
                pass
            case other:
                raise unknown_node(other)
    return out
