"""Linear forms of IR terms: ``sum(c_i * x_i) + sum(c_j * moving_j) + k``, exactly.

Shared by the interval engine (which lowers comparisons to atoms) and repair
(which turns comparisons into split points): one reading of "linear" for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from ._ir import Abs, Add, Const, Div, Moving, Mul, NumExpr, Var, unknown_node

__all__ = ["MIRROR", "LinearForm", "linear_form"]

#: ``a op b`` iff ``b MIRROR[op] a``: the comparison with its sides swapped.
MIRROR = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}


@dataclass(frozen=True)
class LinearForm:
    """``sum(coeffs[i] * x_i) + sum(c * m for c, m in moving) + const``.

    ``coeffs`` maps a feature index to its non-zero coefficient; ``moving`` is
    a list of ``(coefficient, Moving)`` terms, coefficients non-zero.
    """

    coeffs: dict
    const: Fraction
    moving: list

    @property
    def constant(self) -> bool:
        return not self.coeffs and not self.moving


class _NotLinear(Exception):
    pass


def linear_form(n: NumExpr) -> LinearForm | None:
    """The linear form of ``n``; None for a product of non-constants or an ``abs``.

    Examples
    --------
    >>> from fractions import Fraction
    >>> x0, x1 = Var(0), Var(1)
    >>> linear_form(Add((Mul(Const(Fraction(2)), x0), Div(x1, Fraction(4)), Const(Fraction(1)))))
    LinearForm(coeffs={0: Fraction(2, 1), 1: Fraction(1, 4)}, const=Fraction(1, 1), moving=[])
    >>> linear_form(Mul(x0, x1)) is None
    True
    """
    try:
        return LinearForm(*_linear(n))
    except _NotLinear:
        return None


def _linear(n: NumExpr):
    match n:
        case Const(value):
            return {}, value, []
        case Var(i):
            return {i: Fraction(1)}, Fraction(0), []
        case Moving():
            return {}, Fraction(0), [(Fraction(1), n)]
        case Add(terms):
            coeffs, const, moving = {}, Fraction(0), []
            for t in terms:
                c2, k2, m2 = _linear(t)
                for i, v in c2.items():
                    coeffs[i] = coeffs.get(i, 0) + v
                const += k2
                moving += m2
            return {i: v for i, v in coeffs.items() if v != 0}, const, moving
        case Div(other, divisor):
            scale = 1 / divisor
        case Mul(a, b):
            lc, rc = _const(a), _const(b)
            if lc is None and rc is None:
                raise _NotLinear  # a product of two non-constants: relational, for z3
            scale, other = (lc, b) if lc is not None else (rc, a)
        case Abs():
            raise _NotLinear
        case _:
            raise unknown_node(n)
    c2, k2, m2 = _linear(other)
    return (
        {i: v * scale for i, v in c2.items() if v * scale != 0},
        k2 * scale,
        [(c * scale, m) for c, m in m2 if c * scale != 0],
    )


def _const(n):
    try:
        c, k, m = _linear(n)
    except _NotLinear:
        return None
    return k if not c and not m else None
