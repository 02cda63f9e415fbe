"""Algorithm 3 (Detect Oscillation Nodes): per-leaf states inside and outside oscillation."""

import numpy as np
import pytest
from support import alternating_tree as _alternating_tree

from xain_verify import InputError, TreePolicy, load_schema
from xain_verify.sim.oscillation import detect_oscillation, steps_in_oscillating_histories

SCHEMA = load_schema("crowdnav")
L, R, F = 1, -1, 0


def _hysteresis_tree():
    """Rotate towards the goal, holding the direction inside a +-0.15 rad band: LLLRRR..."""
    return TreePolicy(
        schema="crowdnav",
        left=[1, -1, 3, 5, -1, -1, -1],
        right=[2, -1, 4, 6, -1, -1, -1],
        feature=[1, 0, 1, 2, 0, 0, 0],
        threshold=[-0.15, 0, 0.15, 3, 0, 0, 0],
        action=[0, 5, 0, 0, 1, 1, 5],  # leaves 1: rotate-right, 4, 5: rotate-left, 6: rotate-right
    )


def test_histories_cover_the_flagged_patterns():
    signs = [F, F, L, L, F, R, R, F, F, F, F, F]
    assert steps_in_oscillating_histories(signs).tolist() == [False] * 2 + [True] * 5 + [False] * 5
    # A longer history reaches further on both sides.
    assert (
        steps_in_oscillating_histories(signs, window=6).tolist()
        == [False] + [True] * 7 + [False] * 4
    )
    alternation = [F, L, R, L, R, F, F]
    assert not steps_in_oscillating_histories(alternation).any()
    # The four alternating turns (steps 1-4) lie in the histories ending at steps 4 and 5.
    assert steps_in_oscillating_histories(alternation, detector="dither").tolist() == [True] * 6 + [
        False
    ]
    assert steps_in_oscillating_histories(alternation, detector="both").sum() == 6
    with pytest.raises(InputError, match="at least 5"):
        steps_in_oscillating_histories(signs, window=4)
    with pytest.raises(InputError, match="unknown detector"):
        steps_in_oscillating_histories(signs, detector="wobble")


@pytest.mark.parametrize(
    ("tree", "detector", "oscillates"),
    [
        (_hysteresis_tree(), "window5", True),
        (_hysteresis_tree(), "dither", False),
        (_alternating_tree(), "window5", False),
        (_alternating_tree(), "dither", True),
    ],
)
def test_detect_records_every_visited_state_once_in_its_leaf(tree, detector, oscillates):
    visits = detect_oscillation(
        tree, scenarios=["stage1"], episodes=2, seed=3, detector=detector, max_steps=60
    )
    steps = sum(t.length for t in visits.trajectories)
    assert steps == 120  # rotating on the spot never reaches the goal
    rows = sum(len(v) for v in visits.inside.values()) + sum(
        len(v) for v in visits.outside.values()
    )
    assert rows == steps
    for leaf in visits.inside:
        for states in (visits.inside[leaf], visits.outside[leaf]):
            assert states.dtype == np.float32
            assert (tree.apply(states) == leaf).all()
    assert bool(visits.flagged) == oscillates
    if oscillates:
        inside = sum(len(v) for v in visits.inside.values())
        assert inside > steps / 2
        # Only leaves that turn can oscillate.
        assert set(visits.flagged) <= {i for i in range(len(tree.left)) if tree.is_leaf[i]}
        assert all(tree.action[leaf] in (1, 5) for leaf in visits.flagged)


def test_detect_gives_the_same_visits_on_a_process_pool():
    from xain_verify.execute import Executor

    tree = _hysteresis_tree()
    run = dict(scenarios=["stage1", "stage2"], episodes=3, seed=3, max_steps=60)
    here = detect_oscillation(tree, **run)
    with Executor(jobs=2, progress=False) as pool:
        there = detect_oscillation(tree, executor=pool, **run)
    assert here.flagged == there.flagged
    for a, b in ((here.inside, there.inside), (here.outside, there.outside)):
        assert a.keys() == b.keys()
        assert all(np.array_equal(a[k], b[k]) for k in a)
