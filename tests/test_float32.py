"""The float32 rounding helpers shared by the tree model and the verifier."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xain_verify import _float32 as F
from xain_verify.model import float32_floor

MAX = Fraction(F.MAX)
rationals = st.fractions(max_denominator=10**12).filter(
    lambda q: abs(q) < 2**130
) | st.sampled_from(
    [Fraction(0), MAX, -MAX, MAX + 1, -MAX - 1, Fraction(10**40), Fraction(1, 10**50)]
)


def is_float32(v: float) -> bool:
    return np.isinf(v) or float(np.float32(v)) == v


def test_float32_floor_is_the_largest_float32_not_above():
    rng = np.random.default_rng(0)
    t = np.concatenate([rng.normal(size=10_000), [0.5, 1e-45, -1e-45, 3.4e38, 1e300, -1e300]])
    f = float32_floor(t)
    assert f.dtype == np.float32
    assert (f.astype(np.float64) <= t).all()
    assert (F.next_up(f).astype(np.float64) > t).all()
    assert f[-2] == np.float32(F.MAX) and f[-1] == -np.inf
    # About a quarter of thresholds round up under a plain float32 cast: that is
    # exactly the case a verifier reasoning over float64 thresholds gets wrong.
    t = t[:-2]
    assert ((t.astype(np.float32).astype(np.float64) > t).mean()) > 0.2


@given(rationals)
def test_exact_neighbours_of_a_rational(q):
    lo, hi, b, a = F.floor(q), F.ceil(q), F.below(q), F.above(q)
    assert all(is_float32(v) for v in (lo, hi, b, a))
    # floor <= q <= ceil, with no float32 strictly between them and q.
    assert lo == -np.inf or Fraction(lo) <= q
    assert hi == np.inf or Fraction(hi) >= q
    if np.isfinite(lo) and lo < F.MAX:
        assert Fraction(float(F.next_up(lo))) > q
    if np.isfinite(hi) and hi > -F.MAX:
        assert Fraction(float(F.next_down(hi))) < q
    # below / above are strict.
    assert b == -np.inf or Fraction(b) < q
    assert a == np.inf or Fraction(a) > q
    assert b == (lo if lo == -np.inf or Fraction(lo) != q else float(F.next_down(lo)))


def test_beyond_the_float32_range():
    assert F.floor(MAX + 1) == F.MAX and F.ceil(MAX + 1) == np.inf
    assert F.ceil(-MAX - 1) == -F.MAX and F.floor(-MAX - 1) == -np.inf
    assert F.floor(Fraction(10**400)) == F.MAX  # no OverflowError from float()
    assert F.above(MAX) == np.inf and F.below(-MAX) == -np.inf


def test_cast_is_the_image_of_round_to_nearest():
    pi = float(np.pi)
    lo, hi = F.cast(-pi, pi)
    # float32(pi) lies above pi: both ends move outward.
    assert lo == float(np.float32(-np.pi)) < -pi and hi > pi
    # float32(0.1) lies above 0.1: the low end moves inward, as every cast of 0.1 does.
    lo, hi = F.cast(0.1, 0.3)
    assert lo == F.ceil(Fraction(0.1)) > 0.1 and hi == F.ceil(Fraction(0.3)) > 0.3
    rng = np.random.default_rng(3)
    x = rng.uniform(0.1, 0.3, 100_000)
    x32 = x.astype(np.float32).astype(np.float64)
    assert lo <= x32.min() and x32.max() <= hi
    assert F.cast(0.0, 20.0) == (0.0, 20.0)


@given(st.fractions(min_value=-(2**100), max_value=2**100, max_denominator=10**12))
def test_snaps_are_the_float32_values_around_a_rational(q):
    near = float(np.float32(float(q)))
    lo, hi = float(F.next_down(near)), float(F.next_up(near))
    out = F.snaps(q, lo, hi)
    assert out[0] == near and len(set(out)) == len(out)
    assert all(lo <= v <= hi and is_float32(v) for v in out)
    assert F.floor(q) in out and F.ceil(q) in out
    # Clipped to the box: a box of one value has one candidate.
    assert F.snaps(q, near, near) == [near]


def all_float32(lo, hi):
    """Every float32 in [lo, hi], by walking the bit patterns (small ranges only)."""
    v, out = np.float32(lo), []
    while v <= np.float32(hi):
        out.append(Fraction(float(v)))
        if v == np.float32(F.MAX):
            break
        v = F.next_up(v)
    return out


@pytest.mark.parametrize(
    "lo, hi",
    [
        (1.0, 1.0000009536743164),
        (-1.0, -0.99999),
        (float(np.float32(-1e-44)), float(np.float32(1e-44))),
        (0.999999, 1.000001),
        (2.0**-126 - 2.0**-140, 2.0**-126 + 2.0**-140),  # subnormals into normals
        (float(np.float32(F.MAX) - np.float32(2**105)), F.MAX),
    ],
)
def test_segments_enumerate_every_float32_exactly(lo, hi):
    lo, hi = float(np.float32(lo)), float(np.float32(hi))
    segs = F.segments(lo, hi, limit=300)
    values = [a + k * u for a, u, c in segs for k in range(c + 1)]
    assert values == all_float32(lo, hi)


def test_segments_limit():
    assert F.segments(-1.0, 1.0, limit=10) is None
    segs = F.segments(0.0, 3.0, limit=300)
    total = sum(c + 1 for _, _, c in segs)
    bits = np.array([0.0, 3.0], dtype=np.float32).view(np.int32).astype(np.int64)
    assert total == bits[1] - bits[0] + 1
