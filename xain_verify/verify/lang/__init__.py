"""The spec expression language: lexer, parser, binder, typed IR and exact evaluators.

The language is small and closed: the lexer (:mod:`._lexer`) accepts a fixed
ASCII character set within fixed limits, the parser (:mod:`._parser`) a fixed
grammar, and the binder (:mod:`._bind`) resolves every name against the
schema and the spec's parameters. Nothing is ever handed to Python's
``eval``/``compile``; user text never becomes Python code.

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
and ``cells`` (a set of grid cells). Binding produces the typed IR
(:mod:`._ir`) that every consumer shares, dispatching on it with ``match``:
the interval engine, the z3 encoder, and the exact evaluators
(:func:`evaluate`, the reference, and :func:`evaluate_batch`, vectorised).

Arithmetic is exact over the rationals: a state's float32 values are read as
the exact numbers they represent.
"""

from ._bind import bind
from ._eval import evaluate, evaluate_batch
from ._ir import (
    FALSE,
    TRUE,
    Abs,
    Add,
    And,
    BoolConst,
    BoolExpr,
    Cmp,
    Const,
    Div,
    Expr,
    Moving,
    Mul,
    Not,
    NumExpr,
    Or,
    Var,
    unknown_node,
    variables,
)
from ._lexer import (
    KEYWORDS,
    ParseError,
    Source,
    magnitude_problem,
)
from ._linear import MIRROR, LinearForm, linear_form
from ._parser import parse

__all__ = [
    "FALSE",
    "KEYWORDS",
    "MIRROR",
    "TRUE",
    "Abs",
    "Add",
    "And",
    "BoolConst",
    "BoolExpr",
    "Cmp",
    "Const",
    "Div",
    "Expr",
    "LinearForm",
    "Moving",
    "Mul",
    "Not",
    "NumExpr",
    "Or",
    "ParseError",
    "Source",
    "Var",
    "bind",
    "evaluate",
    "evaluate_batch",
    "linear_form",
    "magnitude_problem",
    "parse",
    "unknown_node",
    "variables",
]
