"""The Ray backend against the local one: the same results bit for bit; bad addresses."""

import json
import time

import pytest

from xain_verify.exceptions import InputError
from xain_verify.execute import Batch, Executor

ray = pytest.importorskip("ray")


def _eval(executor, episodes=12):
    from xain_verify.tables import evaluate_worlds, worlds_of
    from xain_verify.train import load_policy

    env, worlds = worlds_of(["stage5"])
    policies = {
        "tree": load_policy("trees/crowdnav/xain.json", env=env),
        "baseline": load_policy("baseline", env=env),
    }
    return evaluate_worlds(
        policies,
        worlds,
        episodes=episodes,
        seed=64_000,
        backend="fast",
        collision="footprint",
        executor=executor,
    )


def _bits(results) -> str:
    """Every trajectory as journal JSON (arrays exactly), and every summary."""
    from xain_verify.sim.tasks import encode_trajectories

    return json.dumps(
        {
            w: {
                label: [encode_trajectories(r.trajectories), repr(r.summary)]
                for label, r in by.items()
            }
            for w, by in results.items()
        }
    )


def test_an_unreachable_address_is_one_line_naming_it():
    t0 = time.monotonic()
    with pytest.raises(InputError, match=r"127\.0\.0\.1:9") as info:
        Executor("ray", address="127.0.0.1:9")
    assert time.monotonic() - t0 < 10
    assert "ray start --head" in str(info.value)
    with pytest.raises(InputError, match="not HOST:PORT"):
        Executor("ray", address="no-port-here")


@pytest.fixture(scope="module")
def local_ray():
    with Executor("ray", jobs=2, progress=False) as ex:
        yield ex


def test_ray_results_are_the_local_ones_bit_for_bit(local_ray):
    # Two policies x 12 episodes: four batches (10 + 2 seeds each), finishing in any order.
    with Executor(progress=False) as here:
        local = _eval(here)
    with Executor(jobs=2, progress=False) as pool:
        pooled = _eval(pool)
    on_ray = _eval(local_ray)
    assert _bits(local) == _bits(pooled) == _bits(on_ray)
    assert local["stage5"]["tree"].summary["episodes"] == 12


def test_a_refused_batch_on_ray_stops_the_run(local_ray):
    batches = [Batch({"value": 0, "fail": "bad scenario: arena"})]
    batches += [Batch({"value": k, "sleep": 30}) for k in range(1, 4)]
    t0 = time.monotonic()
    with pytest.raises(InputError, match="bad scenario: arena"):
        local_ray.map("execute.echo", batches)
    assert time.monotonic() - t0 < 25  # the 30-second batches were cancelled
