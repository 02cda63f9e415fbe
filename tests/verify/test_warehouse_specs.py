"""The warehouse's person-blocking specs (specs/warehouse/, opt-in): they bind to the
warehouse schema only, the shipped tree repaired against them is certified and is what
`fix` makes from the M-VIPER tree, and the M-VIPER tree violates them."""

import pytest
from support import REPO

from xain_verify import TreePolicy
from xain_verify.exceptions import InputError
from xain_verify.verify import check, load_spec

SPECS = sorted((REPO / "specs" / "warehouse").glob("*.toml"))
WAREHOUSE = REPO / "trees" / "warehouse"


def test_the_three_yield_specs_bind_to_the_warehouse_only():
    assert [p.stem for p in SPECS] == ["yield-go", "yield-left", "yield-right"]
    crowd = TreePolicy.load(REPO / "trees" / "crowdnav" / "mviper.json")
    with pytest.raises(InputError, match="applies to schemas warehouse"):
        check(crowd, [str(SPECS[0])])
    for p in SPECS:
        assert load_spec(p).repair  # each carries its repair


def test_repaired_tree_is_certified_and_mviper_violates():
    fixed = TreePolicy.load(WAREHOUSE / "xain_yield.json")
    assert check(fixed, [str(p) for p in SPECS]).verdict == "certified"
    mviper = TreePolicy.load(WAREHOUSE / "mviper.json")
    report = check(mviper, [str(p) for p in SPECS])
    got = {r.name: len(r.violations) for r in report.trees[0].results}
    assert got == {"yield-go": 198, "yield-left": 287, "yield-right": 183}


def test_fix_makes_the_shipped_tree():
    from xain_verify.repair import fix

    mviper = TreePolicy.load(WAREHOUSE / "mviper.json")
    result = fix(mviper, [str(p) for p in SPECS])
    shipped = TreePolicy.load(WAREHOUSE / "xain_yield.json")
    assert result.exit_code == 0
    for field in ("left", "right", "feature", "threshold", "action"):
        assert (getattr(result.tree, field) == getattr(shipped, field)).all(), field
