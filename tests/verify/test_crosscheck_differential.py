"""Differential tests: the interval engine against z3 against cvc5, leaf by leaf.

Random trees over ``tests/data/verify_tiny.toml`` (an int ``mode`` 0..2, a
real ``r`` whose domain holds 9 float32 values, a 2x2 grid over three frames)
and random conditions over the whole spec language: counts, ``moving``,
``any``/``all``/``none``, single cells, ``in``, bounds on ``r`` with constants
on float32 values, halfway between them and one ulp beyond the domain's ends,
``abs``, relational sums over several features (the float32 lattice: ``r + 2 *
r`` is a multiple of 2**-23), products, constants beyond the float32 range,
and any ``and``/``or``/``not`` of these. Tree thresholds sit on float32 values,
between them, just below them, and on and beyond the domain's ends.

For every (tree, spec) the engine (intervals + z3) and z3 alone
(``solver_only``) must report the same violating leaves with nothing
undecided, and cvc5 (:func:`cross_check`, over its own IEEE float encoding)
must agree on every leaf. The default run compares at least 10,000 leaf
verdicts; the slow one five times as many.
"""

from pathlib import Path

import numpy as np
import pytest
from support import grow_splits

from xain_verify import TreePolicy, load_schema
from xain_verify.verify import check, load_spec
from xain_verify.verify._crosscheck import cross_check

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "data" / "verify_tiny.toml"
SCHEMA = load_schema(SCHEMA_PATH)
ULP = 2.0**-23
TOP = 1 + 8 * ULP  # the domain of r is 1 .. 1 + 8 ulp


def _dec(q: float) -> str:
    """The exact decimal of a dyadic float (the spec reads the same number)."""
    from decimal import Decimal

    s = format(Decimal(q), "f")
    return s if "." in s else s + ".0"


R_THRESHOLDS = (
    [1 + k * ULP for k in range(-1, 10)]  # on float32 values (and one ulp beyond each end)
    + [1 + (k + 0.5) * ULP for k in range(-1, 9)]  # halfway
    + [1 + k * ULP - 2**-40 for k in range(0, 9)]  # just below a float32 value
    + [1 - ULP / 2, 0.5, 2.0, -1e39, 1e39]
)
MODE_THRESHOLDS = [-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 1 - 2**-30]
CELL_THRESHOLDS = [0.5, 0.5, 0.5, 0.0, 1.0, -0.5, 1.5]
R_CONSTANTS = [_dec(1 + j * 2**-24) for j in range(-3, 19)] + [_dec(TOP + ULP), _dec(1 - ULP)]


def random_tree(rng, leaves: int) -> TreePolicy:
    """A random tree with about ``leaves`` leaves (best-first growth)."""

    def pick(rng, f):
        pool = MODE_THRESHOLDS if f == 0 else R_THRESHOLDS if f == 1 else CELL_THRESHOLDS
        return float(pool[int(rng.integers(len(pool)))])

    left, right, feature, threshold = grow_splits(rng, SCHEMA.n_features, leaves, pick)
    acts = rng.integers(0, SCHEMA.n_actions, len(left))
    action = [int(a) if left[i] == -1 else -1 for i, a in enumerate(acts)]
    return TreePolicy(
        schema=SCHEMA, left=left, right=right, feature=feature, threshold=threshold, action=action
    )


OPS = ["<", "<=", "==", "!=", ">", ">="]


def random_atom(rng) -> str:
    def pick(xs):
        return xs[int(rng.integers(len(xs)))]

    op = pick(OPS)
    frame, r, c = pick(["t", "t-1", "t-2", ":"]), pick(["0", "1", "0..1", ":"]), pick("01:")
    cells = f"occ[{frame}][{r}][{c}]"
    kind = int(rng.integers(15))
    return [
        lambda: f"moving_cells {op} {rng.integers(0, 7)}",
        lambda: f"moving(occ[:][{r}][{c}]) {op} {rng.integers(0, 4)}",
        lambda: f"count({cells}) {op} {rng.integers(0, 5)}",
        lambda: f"{pick(['any', 'all', 'none'])}({cells})",
        lambda: f"occ[{pick(['t', 't-1', 't-2'])}][{pick('01')}][{pick('01')}] == {pick('01')}",
        lambda: f"mode {op} {pick(['0', '1', '2', '0.5', '3', '-1'])}",
        lambda: "mode in {stop, forward}",
        lambda: f"r {op} {pick(R_CONSTANTS)}",
        lambda: f"abs(r - {pick(R_CONSTANTS)}) {op} {_dec(int(rng.integers(0, 20)) * 2**-24)}",
        lambda: f"{pick(['1', '2', '-1'])} * r + mode {op} {pick(R_CONSTANTS)}",
        lambda: f"r + count(occ[t][0][:]) {op} {pick(R_CONSTANTS)}",
        lambda: f"r + 2 * r - moving_cells {op} {_dec(3 + int(rng.integers(-2, 30)) * 2**-24)}",
        lambda: f"r * mode {op} {pick(R_CONSTANTS)}",
        lambda: f"r {op} {pick(['1e39', '-1e39', '3.5e38'])}",
        lambda: f"count(occ[t][:][0]) - count(occ[t-1][:][1]) + mode {op} {rng.integers(-2, 5)}",
    ][kind]()


def random_condition(rng, depth: int = 2) -> str:
    k = int(rng.integers(4)) if depth else 0
    if k == 0:
        return random_atom(rng)
    if k == 3:
        return f"not ({random_condition(rng, depth - 1)})"
    joint = " and " if k == 1 else " or "
    return joint.join(f"({random_condition(rng, depth - 1)})" for _ in range(2))


FORBIDDEN = ["{stop}", "tagged(forward)", "actions - {stop}", "{rotate-left, stop}", "actions"]


def _spec(folder: Path, n: int, condition: str, forbidden: str):
    p = folder / f"random{n}.toml"
    p.write_text(
        f'name = "random{n}"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        f"condition = '{condition}'\nforbidden = '{forbidden}'\n"
    )
    return load_spec(p)


def _run(tmp_path, seed: int, verdicts: int) -> int:
    rng = np.random.default_rng(seed)
    compared = n = 0
    while compared < verdicts:
        tree = random_tree(rng, int(rng.integers(40, 240)))
        specs = [
            _spec(
                tmp_path,
                (n := n + 1),
                random_condition(rng),
                FORBIDDEN[int(rng.integers(len(FORBIDDEN)))],
            )
            for _ in range(3)
        ]
        engine = check(tree, specs, vacuous="flag")
        solver = check(tree, specs, solver_only=True, vacuous="flag")
        for a, b in zip(engine.trees[0].results, solver.trees[0].results, strict=True):
            assert not a.undecided and not b.undecided, (a.name, a.undecided, b.undecided)
            assert a.violating_leaves == b.violating_leaves, a.name
        crossed = cross_check(engine)
        assert crossed.agreed, crossed.summary()
        assert crossed.leaves == tree.n_leaves * len(specs)
        compared += crossed.leaves
    return compared


def test_engine_z3_and_cvc5_agree_on_every_leaf(tmp_path):
    assert _run(tmp_path, seed=27, verdicts=10_000) >= 10_000


@pytest.mark.slow
def test_engine_z3_and_cvc5_agree_on_every_leaf_long(tmp_path):
    assert _run(tmp_path, seed=2027, verdicts=50_000) >= 50_000
