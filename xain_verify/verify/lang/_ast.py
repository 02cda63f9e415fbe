"""The syntax tree of a spec expression, as the parser builds it (before binding).

Every node carries ``pos``, its offset in the expression text, for
``FILE:LINE:COLUMN`` errors.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "Binary",
    "BoolLit",
    "Call",
    "Cell",
    "In",
    "Logic",
    "Name",
    "Node",
    "Not",
    "Num",
    "SetLit",
    "Slice",
    "Unary",
]


@dataclass(frozen=True, slots=True)
class Node:
    pos: int


@dataclass(frozen=True, slots=True)
class Num(Node):
    value: Fraction
    integral: bool


@dataclass(frozen=True, slots=True)
class BoolLit(Node):
    value: bool


@dataclass(frozen=True, slots=True)
class Name(Node):
    id: str


@dataclass(frozen=True, slots=True)
class Call(Node):
    fn: str
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Unary(Node):
    op: str
    operand: Node


@dataclass(frozen=True, slots=True)
class Binary(Node):
    op: str
    left: Node
    right: Node


@dataclass(frozen=True, slots=True)
class Logic(Node):
    op: str  # "and" / "or"
    values: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Not(Node):
    operand: Node


@dataclass(frozen=True, slots=True)
class In(Node):
    left: Node
    right: Node
    negated: bool


@dataclass(frozen=True, slots=True)
class SetLit(Node):
    names: tuple[tuple[str, int], ...]  # (name, pos) pairs


@dataclass(frozen=True, slots=True)
class Slice(Node):
    """A grid subscript: ``:`` (lo is None), one value, or ``lo..hi``."""

    lo: Node | None
    hi: Node | None


@dataclass(frozen=True, slots=True)
class Cell(Node):
    grid: str
    frame: tuple[str | None, int]  # (frame name, or None for ":"; pos)
    row: Slice
    col: Slice
