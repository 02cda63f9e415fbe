"""The property search behind ``xain-verify simtest``: generate, run in parallel, shrink.

Hypothesis runs a test function one example at a time, which leaves no room
for parallel episodes. The search therefore runs hypothesis twice over one
test function (one database key):

1. **Collect**: hypothesis generates ``examples`` worlds (saved failures
   from the example database first) and the test body only records them;
   the database is read, never written, in this pass.
2. **Run**: the recorded worlds run as episodes, in batches of
   ``WORLDS_PER_BATCH`` mapped over an executor (:mod:`xain_verify.execute`:
   this process, a process pool or Ray); the results come back in generation
   order.
3. **Shrink** (only if a world fails): hypothesis runs again with the same
   seed. It draws the same worlds, in the same order, up to the first
   failing one (their results are looked up, not re-run), then shrinks that
   failure one episode at a time and saves it to the database, so that the
   next run tries it first.

The target of shrinking is the first property (in ``PROPERTIES`` order) broken
by the first failing world; a world counts as failing while it breaks that
property. Every step but (2) is sequential and (2) returns results in order,
so the outcome does not depend on the executor or its workers.

**What the draws depend on.** The worlds drawn for a seed are a function of
the seed, the strategy's own definition and the hypothesis version only.
Hypothesis by default also draws "local constants", literals harvested from
the source of every imported module outside site-packages (so from
xain-verify itself in an editable install, and from whatever the caller
happened to import first); both hypothesis passes therefore run inside
:func:`~._constants.no_local_constants`, which empties that pool for the
search. We chose this scoped override over the alternatives:

- a registered provider without local constants (``settings(backend=...)``):
  hypothesis treats any non-default backend as foreign, so it would generate
  without its DataTree (no novel prefixes, duplicates, no mutation) and
  re-run failures on the default backend, a worse and different search;
- world parameters from a numpy generator seeded by one drawn integer:
  shrinking that integer jumps between unrelated worlds, so failures would no
  longer shrink to fewer obstacles or slower pedestrians.

The override touches hypothesis internals: ``pyproject.toml`` pins the
hypothesis range it was checked on, :func:`~._constants.check_internals`
raises before a search if they changed, and
``tests/simtest/test_simtest_determinism.py`` checks that it still works.
Tests of your own with ``@given(worlds())`` keep hypothesis's default.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from hypothesis import HealthCheck, Phase, Verbosity, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis.database import DirectoryBasedExampleDatabase, ReadOnlyDatabase

from ._constants import no_local_constants
from ._properties import PropertyFailure, failures, resolve_properties, run_world
from ._world import World
from .tasks import WORLDS_PER_BATCH

__all__ = ["SearchResult", "search"]

_HEALTH = [HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large]


@dataclass
class SearchResult:
    """What :func:`search` found.

    Attributes
    ----------
    examples : int
        Worlds run in the generation pass.
    failing : dict
        ``{property: number of those worlds that break it}``.
    property : str or None
        The property that was shrunk (None when nothing failed).
    world, first_world : World or None
        The shrunk failing world, and the first failing world before shrinking.
    reason : str
        How the shrunk world breaks the property.
    trajectory, layout
        Its episode.
    shrink_episodes : int
        Episodes run while shrinking.
    time_s : dict
        Seconds spent collecting, running and shrinking.
    """

    examples: int
    failing: dict
    property: str | None = None
    world: World | None = None
    first_world: World | None = None
    reason: str = ""
    trajectory: object = None
    layout: object = None
    shrink_episodes: int = 0
    time_s: dict = field(default_factory=dict)


def search(
    policy,
    strategy,
    *,
    properties=None,
    examples: int = 100,
    seed: int = 0,
    database=None,
    jobs: int = 1,
    executor=None,
    backend: str = "fast",
    key: bytes = b"",
    progress: bool = False,
    journal=None,
    resume: bool = False,
) -> SearchResult:
    """Search ``strategy``'s worlds for one where ``policy`` breaks a property; shrink it.

    Parameters
    ----------
    policy : Policy or Load
        The policy (a tree or a baseline travels to workers as data by
        itself), or its data: :func:`xain_verify.train.policy_data` of an
        expert, to run its episodes in worker processes or on Ray.
    strategy : SearchStrategy of World
    properties : list of str, optional
        Property names (default: all of ``PROPERTIES``).
    examples : int
        Worlds to generate.
    seed : int
        Hypothesis seed: the same seed draws the same worlds.
    database : path, optional
        Folder of the hypothesis example database (None: no database).
    jobs : int
        Local processes for the episodes of the generation pass, when no
        ``executor`` is given.
    executor : Executor, optional
        Where the generation pass's episodes run (:mod:`xain_verify.execute`).
    key : bytes
        Extra database key (e.g. the policy's hash), so that different
        policies and strategies keep separate failures.
    progress : bool
        Show tqdm progress bars on stderr.
    journal, resume
        :meth:`~xain_verify.execute.Executor.map`'s: the generation pass's
        batches appended as they finish, and a resumed search skips them.
    """
    from ..execute import Load

    data = policy if isinstance(policy, Load) else None
    policy = data.local if data is not None else policy
    props = resolve_properties(properties)
    names = [p.name for p in props]
    db = None if database is None else DirectoryBasedExampleDatabase(str(database))
    state = {"collect": True, "seen": [], "cache": {}, "target": None, "last": None, "runs": 0}

    def simtest_body(world):
        if state["collect"]:
            state["seen"].append(world)
            return
        text = world.to_toml()
        broken = state["cache"].get(text)
        if broken is None:
            trajectory, _ = run_world(policy, world, backend=backend)
            broken = state["cache"][text] = failures(trajectory, props)
            state["runs"] += 1
            if bar is not None:
                bar.update()
        if state["target"] in broken:
            state["last"] = world
            raise PropertyFailure(broken[state["target"]])

    simtest_body._hypothesis_internal_add_digest = b"xain-simtest:" + key

    def run_pass(database_, phases):
        s = settings(
            max_examples=examples,
            database=database_,
            phases=phases,
            deadline=None,
            suppress_health_check=_HEALTH,
            print_blob=False,
            report_multiple_bugs=False,
            verbosity=Verbosity.quiet,
        )
        test = s(hypothesis_seed(seed)(given(strategy)(simtest_body)))
        with no_local_constants():
            test()

    bar = None
    t0 = time.perf_counter()
    run_pass(
        None if db is None else ReadOnlyDatabase(db), [Phase.explicit, Phase.reuse, Phase.generate]
    )
    worlds = list(dict.fromkeys(state["seen"]))  # a replayed world may come twice
    t1 = time.perf_counter()
    results = _run_all(
        policy, data, worlds, names, backend, executor, jobs, progress, journal, resume
    )
    t2 = time.perf_counter()
    failing = {n: sum(n in r for r in results) for n in names}
    out = SearchResult(
        examples=len(worlds), failing=failing, time_s={"collect": t1 - t0, "run": t2 - t1}
    )
    first = next((i for i, r in enumerate(results) if r), None)
    if first is None:
        return out
    state["cache"] = {w.to_toml(): r for w, r in zip(worlds, results, strict=True)}
    state["target"] = next(n for n in names if n in results[first])
    state["collect"] = False
    out.property, out.first_world = state["target"], worlds[first]
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc=f"shrinking ({state['target']})", unit=" episodes")
    try:
        run_pass(db, [Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink])
    except PropertyFailure:
        pass
    finally:
        if bar is not None:
            bar.close()
    # Hypothesis replays the minimal example last; should it have drawn other
    # worlds than the collect pass (it never has), the unshrunk failure stands.
    out.world = state["last"] or worlds[first]
    out.shrink_episodes = state["runs"]
    out.trajectory, out.layout = run_world(policy, out.world, backend=backend)
    out.reason = failures(out.trajectory, props).get(out.property, "")
    out.time_s["shrink"] = time.perf_counter() - t2
    return out


def _run_all(policy, data, worlds, names, backend, executor, jobs, progress, journal, resume):
    from ..execute import Batch, Executor, Load
    from ..sim.tasks import policy_data

    texts = [w.to_toml() for w in worlds]
    batches = [
        Batch(
            {"worlds": texts[i : i + WORLDS_PER_BATCH], "properties": names, "backend": backend},
            episodes=len(texts[i : i + WORLDS_PER_BATCH]),
        )
        for i in range(0, len(texts), WORLDS_PER_BATCH)
    ]
    own = executor is None
    executor = Executor(jobs=jobs, progress=progress or False) if own else executor
    if data is None:
        try:
            data = policy_data(policy)  # a tree or a baseline
        except TypeError:
            if not executor.in_process:
                raise TypeError(
                    "send an expert to workers as data: search(train.policy_data(expert), ...)"
                ) from None
            data = Load("sim.policy", None, local=policy)
    try:
        done = executor.map(
            "simtest.worlds",
            batches,
            shared={"policy": data},
            journal=journal,
            resume=resume,
            desc="worlds",
        )
    finally:
        if own:
            executor.close()
    return [r for batch in done for r in batch]
