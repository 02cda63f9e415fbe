"""The Ray backend on a local two-node cluster: a node killed mid-eval, refusals."""

import json

import pytest

from xain_verify.exceptions import InputError
from xain_verify.execute import Batch, Executor

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.slow  # a Ray cluster takes tens of seconds to start on 2 cores


@pytest.fixture(scope="module")
def cluster():
    from xain_verify.execute._ray import local_cluster

    c = local_cluster(nodes=2)
    yield c
    if ray.is_initialized():
        ray.shutdown()
    c.shutdown()


def _eval(executor):
    from xain_verify.tables import evaluate_worlds, worlds_of
    from xain_verify.train import load_policy

    env, worlds = worlds_of(["stage5"])
    policies = {
        "tree": load_policy("trees/crowdnav/xain.json", env=env),
        "baseline": load_policy("baseline", env=env),
    }
    return evaluate_worlds(
        policies, worlds, episodes=40, seed=64_000, backend="fast", collision="footprint",
        executor=executor,
    )  # fmt: skip


def _bits(results) -> str:
    from xain_verify.sim.tasks import encode_trajectories

    return json.dumps(
        {
            w: {k: encode_trajectories(r.trajectories) for k, r in by.items()}
            for w, by in results.items()
        }
    )


def test_workers_of_another_version_refuse(cluster, monkeypatch):
    theirs = {"xain-verify": "9.9.9", "protocol": 1, "schemas": "x"}
    monkeypatch.setattr("xain_verify.execute._executor.versions", lambda: theirs)
    with (
        Executor("ray", address=cluster.address, progress=False) as ex,
        pytest.raises(
            InputError,
            match=r"refused: the worker on .* xain-verify '0\.1\.0' \(driver: '9\.9\.9'\)",
        ),
    ):
        ex.map("execute.echo", [Batch({"value": k}) for k in range(4)])


# Last: it leaves the cluster one node short.
def test_a_node_killed_mid_eval_loses_no_episode_and_counts_none_twice(cluster):
    with Executor(progress=False) as here:
        expected = _eval(here)
    lines, killed = [], []

    def log(line):
        lines.append(json.loads(line))
        if not killed:  # the first batch is back: the other node is busy with one
            (worker,) = [n for n in cluster.list_all_nodes() if n is not cluster.head_node]
            cluster.remove_node(worker, allow_graceful=False)
            killed.append(worker)

    with Executor("ray", address=cluster.address, progress=False, log=log) as ex:
        got = _eval(ex)
    assert killed
    assert _bits(got) == _bits(expected)
    assert sorted(r["batch"] for r in lines) == list(range(8))  # each batch taken once
    assert got["stage5"]["tree"].summary["episodes"] == 40
