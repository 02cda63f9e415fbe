"""replay --all's witnesses as executor batches: the summaries of the in-process replay."""

import pytest
from support import REPO, run_cli

from xain_verify import TreePolicy
from xain_verify.execute import Executor
from xain_verify.simtest import (
    bound_specs,
    replay,
    replay_summary,
    replay_witnesses,
    report_witnesses,
)

HANDBUILT = REPO / "trees/examples/handbuilt.json"
AT_REST = REPO / "tests/data/freezing-at-rest.toml"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("reports") / "r.json"
    code, _, err = run_cli(
        "check", HANDBUILT, "--spec", "freezing", "--spec", AT_REST, "--format", "json", "-o", path
    )
    assert code == 1, err
    return path


@pytest.mark.parametrize("exact", [False, True])
def test_batched_replays_are_the_in_process_ones(report, exact):
    tree = TreePolicy.load(HANDBUILT)
    treport, found = report_witnesses(report, tree)
    assert len(found) >= 2
    bound = bound_specs(treport, tree.schema)
    expected = [
        replay_summary(
            replay(
                tree,
                v.witness,
                v.action,
                steps=20,
                backend="fast",
                leaf=v.leaf,
                condition=None if exact else bound[name] and bound[name].condition,
                spec=bound[name],  # every run judged against its spec, as `replay` does
            )
        )
        for name, _, v in found
    ]
    with Executor(jobs=2, progress=False) as ex:
        got = replay_witnesses(
            tree, treport, found, steps=20, backend="fast", exact=exact, executor=ex
        )
    assert got == expected
    assert any(s["searched"] for s in got) != exact  # the leaf search ran only without --exact
