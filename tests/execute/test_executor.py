"""The executor on its local backend: order, plain data, refusals, faults, the journal."""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from xain_verify.exceptions import InputError
from xain_verify.execute import Batch, Executor, Load, task
from xain_verify.execute._data import check_plain, fingerprint, version_mismatch, versions
from xain_verify.execute._registry import lookup_task
from xain_verify.execute._worker import run_batch

BATCHES = [Batch({"value": k}, episodes=2) for k in range(7)]
EXPECTED = [[k, "s"] for k in range(7)]


@pytest.mark.parametrize("jobs", [1, 2])
def test_results_come_back_in_batch_order(jobs):
    # Later batches finish first (shorter sleeps): the order is the batches', not theirs.
    batches = [Batch({"value": k, "sleep": 0.05 * (6 - k)}) for k in range(7)]
    with Executor(jobs=jobs, progress=False) as ex:
        assert ex.map("execute.echo", batches, shared={"salt": "s"}) == EXPECTED


def test_a_refused_batch_stops_the_run_with_its_error():
    batches = [Batch({"value": 0}), Batch({"value": 1, "fail": "bad world at line 3"})]
    batches += [Batch({"value": k, "sleep": 5}) for k in range(2, 6)]
    t0 = time.monotonic()
    with Executor(jobs=2, progress=False) as ex, pytest.raises(InputError, match="bad world"):
        ex.map("execute.echo", batches)
    assert time.monotonic() - t0 < 4.5  # the 5-second batches were cancelled, not awaited


def test_only_plain_data_crosses_to_a_worker():
    with pytest.raises(TypeError, match="not plain data"):
        check_plain({"policy": object()})
    with pytest.raises(TypeError, match="non-finite"):
        check_plain([1.0, float("nan")])
    check_plain({"a": [1, 2.5, "x", b"\0", None, True, {"b": (1,)}]})
    with Executor(progress=False) as ex, pytest.raises(TypeError):
        ex.map("execute.echo", [Batch({"value": np.int64(3)})])


def test_fingerprints_tell_plain_values_apart():
    values = [1, 1.0, True, "1", b"1", [1], (1,), {"1": 1}, None, [[1]], ["1", 1]]
    prints = [fingerprint(v) for v in values]
    assert len(set(prints) - {fingerprint([1])}) == len(values) - 2  # [1] and (1,) agree
    assert fingerprint({"a": 1, "b": 2}) == fingerprint({"b": 2, "a": 1})


def test_only_registered_project_functions_run():
    with pytest.raises(InputError, match=r"no task 'os\.system'"):
        lookup_task("os.system")
    with pytest.raises(InputError, match="no task"):
        lookup_task("execute.echo", "os")  # not the module that registered it
    with pytest.raises(ValueError, match="only xain_verify modules"):
        task("x.y")(lambda shared: None).__module__  # noqa: B018
    envelope = {"task": "x.y", "module": "json", "versions": versions(), "run": "r"}
    out = run_batch(envelope, {"specs": {}}, {})
    assert "no task 'x.y'" in out["error"] and out["exit_code"] == 2


def test_a_batch_planned_twice_is_refused():
    with Executor(progress=False) as ex, pytest.raises(ValueError, match="counted twice"):
        ex.map("execute.echo", [Batch({"value": 1}), Batch({"value": 1})])


def test_a_worker_with_other_versions_refuses(monkeypatch):
    theirs = versions() | {"xain-verify": "0.0.1"}
    line = version_mismatch(theirs)
    assert "refused" in line and "'0.0.1'" in line and "install the driver's xain-verify" in line
    assert version_mismatch(versions()) is None
    # The driver claims another version; its forked workers compute their own.
    monkeypatch.setattr("xain_verify.execute._executor.versions", lambda: theirs)
    with Executor(jobs=2, progress=False) as ex, pytest.raises(InputError, match="refused"):
        ex.map("execute.echo", BATCHES)


def test_each_batch_logs_one_json_line():
    lines = []
    with Executor(jobs=2, progress=False, log=lines.append) as ex:
        ex.map("execute.echo", BATCHES)
    recs = [json.loads(x) for x in lines]
    assert sorted(r["batch"] for r in recs) == list(range(7))
    assert {r["event"] for r in recs} == {"batch"} and all(r["episodes"] == 2 for r in recs)
    assert all(":" in r["worker"] and r["seconds"] >= 0 for r in recs)


def _children() -> list[int]:
    me = str(os.getpid())
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
            except OSError:
                continue
            if stat.rsplit(")", 1)[1].split()[1] == me:
                out.append(int(d))
    return out


def test_a_killed_pool_worker_has_its_batches_rerun_once():
    batches = [Batch({"value": k, "sleep": 0.4}) for k in range(6)]
    killed = []

    def kill_one():
        time.sleep(0.6)
        pids = _children()
        if pids:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    threading.Thread(target=kill_one).start()
    lines = []
    with Executor(jobs=2, progress=False, log=lines.append) as ex:
        out = ex.map("execute.echo", batches, shared={"salt": "s"})
    assert killed
    assert out == [[k, "s"] for k in range(6)]  # none lost
    assert sorted(json.loads(x)["batch"] for x in lines) == list(range(6))  # none twice


def test_the_journal_resumes_only_the_missing_batches(tmp_path):
    journal = tmp_path / "run.batches.jsonl"
    with Executor(progress=False) as ex:
        full = ex.map("execute.echo", BATCHES, shared={"salt": "s"}, journal=journal)
    assert full == EXPECTED
    lines = journal.read_text().splitlines()
    assert len(lines) == 1 + len(BATCHES)
    # Interrupted after three batches, the fourth line cut short.
    journal.write_text("\n".join(lines[:4]) + "\n" + lines[4][:10])
    ran = []
    with Executor(progress=False, log=ran.append) as ex:
        again = ex.map("execute.echo", BATCHES, shared={"salt": "s"}, journal=journal, resume=True)
    assert again == full
    assert sorted(json.loads(x)["batch"] for x in ran) == [3, 4, 5, 6]
    assert len(journal.read_text().splitlines()) == 1 + len(BATCHES)
    # Another run's journal (other shared values) is refused, not mixed in.
    with Executor(progress=False) as ex, pytest.raises(InputError, match="another run"):
        ex.map("execute.echo", BATCHES, shared={"salt": "t"}, journal=journal, resume=True)


def test_a_malformed_journal_is_one_line_naming_it(tmp_path):
    journal = tmp_path / "j.jsonl"
    with Executor(progress=False) as ex:
        ex.map("execute.echo", BATCHES[:2], journal=journal)
    head = journal.read_text().splitlines()[0]
    journal.write_text(head + "\n{not json\n")
    with Executor(progress=False) as ex, pytest.raises(InputError) as info:
        ex.map("execute.echo", BATCHES[:2], journal=journal, resume=True)
    assert str(journal) in str(info.value) and "line 2" in str(info.value)
    journal.write_text(head + '\n{"key": "sha256:00", "result": 1}\n')
    with Executor(progress=False) as ex, pytest.raises(InputError, match="does not plan"):
        ex.map("execute.echo", BATCHES[:2], journal=journal, resume=True)


def test_without_ray_the_executor_says_which_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(InputError, match=r"install `xain-verify\[ray\]`"):
        Executor("ray")


def test_options_are_checked_at_the_boundary():
    with pytest.raises(InputError, match="unknown executor"):
        Executor("dask")
    with pytest.raises(InputError, match="jobs"):
        Executor(jobs=0)
    with pytest.raises(InputError, match="needs the Ray executor"):
        Executor(address="10.0.0.1:6379")


def test_shared_values_load_once_per_worker_from_data():
    # A Load without its object is rebuilt by its loader; with it, this process uses it.
    out = Executor(progress=False).map(
        "sim.episodes",
        [Batch({"policy": "p", "world": "w", "seed": 0, "episodes": 1})],
        shared={
            "p": Load("sim.policy", {"kind": "baseline", "schema": "crowdnav"}),
            "w": Load("sim.world", {"name": "stage1"}),
        },
    )
    assert len(out) == 1 and len(out[0]) == 1 and out[0][0].seed == 0


def test_trajectories_read_back_from_the_journal_are_the_same_bits(tmp_path):
    from xain_verify.sim import load_world
    from xain_verify.sim.tasks import encode_trajectories, evaluate_all

    env, world = load_world("stage2")
    policies = {"baseline": env.baseline()}
    run = dict(episodes=12, seed=64_200, journal=tmp_path / "j.jsonl")
    fresh = evaluate_all(policies, [world], **run)
    ran = []
    with Executor(progress=False, log=ran.append) as ex:
        again = evaluate_all(policies, [world], executor=ex, resume=True, **run)
    assert not ran  # every batch came from the journal
    a, b = (r[world.name]["baseline"] for r in (fresh, again))
    assert json.dumps(encode_trajectories(a.trajectories)) == json.dumps(
        encode_trajectories(b.trajectories)
    )
    assert repr(a.summary) == repr(b.summary)
    for x, y in zip(a.trajectories, b.trajectories, strict=True):
        assert x.poses.dtype == y.poses.dtype and np.array_equal(x.poses, y.poses)
        assert np.array_equal(x.layout.boxes, y.layout.boxes)
