"""float32 rounding, shared by the tree model and the verifier.

A tree routes float32 states (scikit-learn casts its input), so every
question the verifier asks is about float32 values. This module holds the
one definition of each rounding used to get there:

* :func:`floor_array` — largest float32 ``<= t`` for float64 thresholds
  (vectorised: the left branch of a node is ``x <= floor_array(threshold)``);
* :func:`floor`, :func:`ceil`, :func:`below`, :func:`above` — the float32
  neighbours of an exact rational (spec constants, folded bounds);
* :func:`next_up`, :func:`next_down` — adjacent float32 values;
* :func:`cast` — the float32 image of a real interval under round-to-nearest
  (the domain of a real feature, see :meth:`Schema.observation_bounds`);
* :func:`snaps` — float32 candidates next to a rational (z3's real models);
* :func:`segments` — the float32 values of an interval as arithmetic runs
  (exact float32-only z3 queries).

Scalar results are Python floats holding float32 values (exact in float64).
Values beyond the float32 range round to ``±inf`` or to ``±MAX`` exactly as
the rounding direction says, never to an error.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = [
    "MAX",
    "above",
    "below",
    "cast",
    "ceil",
    "floor",
    "floor_array",
    "next_down",
    "next_up",
    "segments",
    "snaps",
]

_UP = np.float32(np.inf)
_DOWN = np.float32(-np.inf)
#: Largest finite float32 value.
MAX = float(np.finfo(np.float32).max)
_QMAX = Fraction(MAX)


def next_up(x):
    """The float32 value(s) just above ``x`` (float32 in, float32 out; MAX goes to inf)."""
    with np.errstate(over="ignore"):
        return np.nextafter(np.float32(x) if np.ndim(x) == 0 else x, _UP)


def next_down(x):
    """The float32 value(s) just below ``x`` (float32 in, float32 out; -MAX goes to -inf)."""
    with np.errstate(over="ignore"):
        return np.nextafter(np.float32(x) if np.ndim(x) == 0 else x, _DOWN)


def floor_array(t) -> np.ndarray:
    """Largest float32 value ``<= t`` for each float64 ``t`` (inf stays inf)."""
    t = np.asarray(t, dtype=np.float64)
    with np.errstate(over="ignore"):
        f = t.astype(np.float32)  # round to nearest; beyond MAX this is inf
    up = f.astype(np.float64) > t
    f[up] = np.nextafter(f[up], _DOWN)
    return f


def floor(q: Fraction) -> float:
    """Largest float32 value ``<= q`` (``-inf`` below ``-MAX``)."""
    if q > _QMAX:
        return MAX
    if q < -_QMAX:
        return -np.inf
    f = np.float32(float(q))  # within one step of the answer (double rounding)
    while Fraction(float(f)) > q:
        f = np.nextafter(f, _DOWN)
    while f < MAX and Fraction(float(np.nextafter(f, _UP))) <= q:
        f = np.nextafter(f, _UP)
    return float(f)


def ceil(q: Fraction) -> float:
    """Smallest float32 value ``>= q`` (``inf`` above ``MAX``)."""
    return -floor(-q)


def below(q: Fraction) -> float:
    """Largest float32 value ``< q``."""
    f = floor(q)
    return float(next_down(f)) if f != -np.inf and Fraction(f) == q else f


def above(q: Fraction) -> float:
    """Smallest float32 value ``> q``."""
    return -below(-q)


def cast(low: float, high: float) -> tuple[float, float]:
    """The float32 values a cast of some ``x`` in ``[low, high]`` can produce, as ``(lo, hi)``.

    Round-to-nearest is monotone, so the image of the interval is every
    float32 value between the casts of its ends. Each end moves outward when
    the nearest float32 lies outside the interval (``float32(pi) > pi``) and
    inward otherwise: the value beyond it is never produced by a cast.
    """
    return float(np.float32(low)), float(np.float32(high))


def snaps(q: Fraction, lo: float, hi: float) -> list[float]:
    """float32 values near ``q`` inside ``[lo, hi]``: nearest first, then below and above."""
    near = np.float32(float(q))
    down = near if Fraction(float(near)) <= q else next_down(near)
    up = near if Fraction(float(near)) >= q else next_up(near)
    out = []
    for v in (near, down, up):
        v = float(min(max(float(v), lo), hi))
        if v not in out:
            out.append(v)
    return out


def segments(lo: float, hi: float, *, limit: int):
    """``[(a, u, count)]``: the float32 values in ``[lo, hi]`` are ``a + k*u``, ``k = 0..count``.

    ``lo`` and ``hi`` are finite float32 values; ``a`` and ``u`` are exact
    Fractions. One segment per binade (run of constant spacing ``u``); None
    if there are more than ``limit`` segments.
    """
    out = []
    a = np.float32(lo)
    top = Fraction(float(np.float32(hi)))
    while Fraction(float(a)) <= top:
        if len(out) >= limit:
            return None
        fa = Fraction(float(a))
        # MAX has no float32 above it; the spacing below it is the same.
        u = Fraction(float(next_up(a))) - fa if a < MAX else fa - Fraction(float(next_down(a)))
        if a >= 0:
            end = u * 2**24  # top of the binade [2^e, 2^(e+1)] where the spacing is u
        else:
            end = -(u * 2**23)
            if end < fa:  # negative subnormals: the spacing stays u through zero
                end = u * 2**24
        end = min(end, top)
        count = (end - fa) / u
        assert count.denominator == 1
        out.append((fa, u, int(count)))
        a = next_up(float(end))
        if not np.isfinite(a):
            break
    return out
