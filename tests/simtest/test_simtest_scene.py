"""Scene injection: CrowdNavEnv.reset(options=...) builds a given scene on both backends."""

import numpy as np
import pytest

from xain_verify.exceptions import InputError
from xain_verify.sim import CrowdNavEnv, Layout


def _layout():
    return Layout(
        start=np.array([0.0, 0.0, 0.3]),
        goal=np.array([3.0, 1.0]),
        boxes=np.array([[1.2, -0.8, 0.3, 0.1, 0.5]]),
        circles=np.array([[0.9, 0.3, 0.05], [1.5, -0.2, 0.2]]),
        routes=[np.array([[2.0, 2.0], [2.0, -2.0]])],
        speeds=np.array([0.5]),
        radii=np.array([0.25]),
    )


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
def test_reset_builds_the_given_scene(backend):
    env = CrowdNavEnv(scenario="stage3", backend=backend, action_set=10)
    history = [[-0.1, 0.0, 0.3], [-0.2, -0.05, 0.25]]
    obs, info = env.reset(options={"layout": _layout(), "previous_action": 2, "history": history})
    assert env.layout.circles.shape == (2, 3)  # not a stage3 sample
    np.testing.assert_array_equal(info["pose"], [0.0, 0.0, 0.3])
    np.testing.assert_array_equal(info["goal"], [3.0, 1.0])
    assert obs[2] == 2
    # Each history frame is sensed at its own pose: t-2 is the scan from the oldest pose.
    ref = CrowdNavEnv(scenario="stage3", backend=backend, action_set=10)
    lay = _layout()
    old = Layout(**{**lay.__dict__, "start": np.array(history[1])})
    o_old, _ = ref.reset(options={"layout": old})
    np.testing.assert_array_equal(obs[143:213], o_old[3:73])
    env.close()
    ref.close()


def test_backends_agree_on_an_injected_scene():
    runs = []
    for backend in ("fast", "pybullet"):
        env = CrowdNavEnv(scenario="stage1", backend=backend, action_set=10)
        obs, _ = env.reset(options={"layout": _layout(), "history": [[-0.1, 0.0, 0.3]]})
        seq = [obs]
        for a in [2, 2, 0, 4, 2, 1]:
            seq.append(env.step(a)[0])
        runs.append(np.array(seq))
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_defaults_without_options_are_unchanged():
    env = CrowdNavEnv(scenario="stage2")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3, options={})
    np.testing.assert_array_equal(a, b)
    assert a[2] == 3  # stop
    np.testing.assert_array_equal(a[3:73], a[73:143])  # history repeats the t frame


@pytest.mark.parametrize(
    "options",
    [
        {"layout": "stage1"},
        {"previous_action": 10},
        {"previous_action": 2.0},
        {"history": [[0, 0, 0]] * 3},
        {"history": [[0, 0, np.nan]]},
        {"scene": 1},
    ],
)
def test_bad_options_are_input_errors(options):
    env = CrowdNavEnv(scenario="stage1", action_set=10)
    with pytest.raises(InputError):
        env.reset(options=options)
