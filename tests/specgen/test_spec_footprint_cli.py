"""``xain-verify spec footprint``: files that bind and check, bad input writes nothing."""

import pytest
from support import REPO, run_cli

from xain_verify.model import TreePolicy, load_schema
from xain_verify.specgen import footprint_cells
from xain_verify.verify import check, load_spec


def test_writes_one_checkable_spec_per_swept_set(tmp_path):
    out = tmp_path / "fp"
    code, stdout, err = run_cli("spec", "footprint", "-s", "crowdnav", "-o", out)
    assert code == 0, err
    names = sorted(p.name for p in out.glob("*.toml"))
    assert names == [
        "footprint-forward-left.toml",
        "footprint-forward-right.toml",
        "footprint-forward.toml",
        "footprint-rotate-left.toml",
        "footprint-rotate-right.toml",
    ]
    assert "over-approximated" in stdout
    schema = load_schema("crowdnav")
    swept = {s.action: s.cells for s in footprint_cells(schema, touched=False)}
    for path in out.glob("*.toml"):
        spec = load_spec(path)
        bound = spec.bind(schema)
        # The condition reads exactly the swept cells of every action it forbids.
        (cells,) = {swept[schema.action_names[a]] for a in bound.forbidden}
        assert cells and spec.repair
        assert all(f"occ[t][{r}]" in spec._condition[1].text for r, _ in cells)
    # They check a shipped tree: M-VIPER's drives forward-left into occupied cells
    # beside it, which `collision`'s front cone never reads.
    tree = TreePolicy.load(REPO / "trees/crowdnav/mviper.json")
    report = check([tree], [load_spec(out / "footprint-forward-left.toml")])
    assert report.trees[0].results[0].violations


@pytest.mark.parametrize(
    "args, message",
    [
        (["--horizon", "0"], "--horizon"),
        (["--horizon", "-1"], "--horizon"),
        (["--horizon", "inf"], "--horizon"),
        (["--horizon", "100"], "horizon"),
        (["--margin", "-0.1"], "--margin"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "fp"
    code, _, err = run_cli("spec", "footprint", "-s", "crowdnav", *args, "-o", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not out.exists()


def test_schema_without_geometry_exits_2(tmp_path):
    text = (REPO / "xain_verify/model/schemas/crowdnav.toml").read_text()
    schema = tmp_path / "nogeo.toml"
    schema.write_text(text[: text.index("[robot]")] + text[text.index("[grid]") :])
    out = tmp_path / "fp"
    code, _, err = run_cli("spec", "footprint", "-s", schema, "-o", out)
    assert code == 2 and "no robot geometry" in err and "nogeo.toml" in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_output_file_takes_exactly_one_spec(tmp_path):
    """`-o FILE.toml` writes the one spec of the run (choose it with --action); a run
    that gives several is refused (exit 2) and writes nothing."""
    out = tmp_path / "fp.toml"
    code, _, err = run_cli("spec", "footprint", "-s", "crowdnav", "-o", out)
    assert code == 2 and "--action" in err and not out.exists()
    code, _, err = run_cli("spec", "footprint", "-s", "crowdnav", "--action", "forward", "-o", out)
    assert code == 0, err
    spec = load_spec(out)
    assert spec.name == "footprint-forward"
    code, _, err = run_cli("spec", "footprint", "-s", "crowdnav", "--action", "fly", "-o", out)
    assert code == 2 and "no action 'fly'" in err
