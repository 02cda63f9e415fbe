"""Every policy on every world, on the same seeds; the summaries pooled over the worlds."""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "evaluate_worlds",
    "evaluation_document",
    "evaluation_header",
    "plot_evaluation",
    "pooled",
    "summary_rows",
    "worlds_of",
]


def worlds_of(names) -> tuple:
    """The env class and the worlds of ``names`` (one task: the worlds of a suite share it).

    Raises
    ------
    InputError
        An unknown world, or worlds of different tasks.
    """
    from ..exceptions import InputError
    from ..sim import load_world

    pairs = [load_world(n) for n in names]
    env = pairs[0][0]
    if any(e is not env for e, _ in pairs):
        raise InputError("the worlds belong to different tasks", fix="evaluate them separately")
    return env, [w for _, w in pairs]


def evaluate_worlds(
    policies: dict,
    worlds,
    *,
    episodes: int,
    seed: int,
    backend: str,
    collision: str,
    executor=None,
    journal=None,
    resume: bool = False,
    env_kwargs: dict | None = None,
) -> dict:
    """world name -> policy label -> :class:`~xain_verify.sim.evaluate.EvalResult`.

    :func:`~xain_verify.sim.tasks.evaluate_all` of the policies (an
    expert among them travels to workers as its file's bytes,
    :func:`~xain_verify.train.policy_data`): episode ``k`` of every run uses
    seed ``seed + k``, every policy meets the same episodes, and the results do
    not depend on ``executor`` (default: this process). A progress bar over
    episodes goes to stderr when it is a terminal. ``env_kwargs`` configure the
    env (``goal_tolerance=0.1``).
    """
    from ..sim.tasks import evaluate_all
    from ..train import policy_data

    return evaluate_all(
        {label: policy_data(p) for label, p in policies.items()},
        worlds,
        episodes=episodes,
        seed=seed,
        backend=backend,
        collision=collision,
        executor=executor,
        journal=journal,
        resume=resume,
        **(env_kwargs or {}),
    )


def evaluation_header(
    worlds, *, suite=None, episodes: int, seed: int, backend: str, collision: str
) -> str:
    """What ``xain-verify eval`` says before it runs: the world(s), episodes, seeds, backend
    and (when not the footprint) the collision rule."""
    seeds = f"seeds {seed}..{seed + episodes - 1}"
    rule = "" if collision == "footprint" else f", collision {collision}"
    if suite:
        names = ", ".join(s.name for s in worlds)
        return (
            f"suite {suite}: {episodes} episodes per world, {seeds}, "
            f"backend {backend}{rule}\nworlds: {names}"
        )
    (s,) = worlds
    heldout = " (held out)" if s.heldout else ""
    return f"scenario {s.name}{heldout}, {episodes} episodes, {seeds}, backend {backend}{rule}"


def summary_rows(results: dict, env, *, pool: bool) -> dict:
    """The rows of an evaluation's table: with ``pool``, ``(world, label)`` -> summary and
    ``("pooled", label)`` -> the pooled summary; else (one world) label -> summary."""
    if not pool:
        (by,) = results.values()
        return {label: r.summary for label, r in by.items()}
    rows = {(w, label): r.summary for w, by in results.items() for label, r in by.items()}
    rows.update({("pooled", label): s for label, s in pooled(results, env).items()})
    return rows


def pooled(results: dict, env) -> dict:
    """Policy label -> summary over the episodes of every world of ``results``."""
    from ..model import load_schema
    from ..sim.metrics import summarize

    labels = next(iter(results.values()))
    schema = load_schema(env.schema_name)
    out = {}
    for label in labels:
        trajs = [t for r in results.values() for t in r[label].trajectories]
        out[label] = summarize(trajs, schema) | env.task_summary(trajs)
    return out


def evaluation_document(
    results: dict,
    env,
    files,
    *,
    worlds,
    suite=None,
    seed: int,
    backend: str,
    collision: str,
    policies: dict | None = None,
) -> dict:
    """The JSON document of ``xain-verify eval`` (format ``xain-eval``, read back by
    :func:`xain_verify.report.load_eval`): per world and policy its summary, the
    policy's content hash (a tree's, else null) and every episode's metrics and scene
    record (and, for a suite, the pooled summaries).

    ``files`` are the policy arguments (paths or ``"baseline"``), in the order of the
    policies of ``results``; ``worlds`` the worlds evaluated; ``policies`` the
    policies by label, as given to :func:`evaluate_worlds` (for the content hashes).
    """
    from ..model import load_schema
    from ..sim.metrics import episode_metrics
    from ..sim.scene import EVAL_FORMAT, EVAL_VERSION, scene_record

    schema = load_schema(env.schema_name)
    arenas = {s.name: s.arena for s in worlds}
    policies = policies or {}
    entries = [
        {
            "policy": arg,
            "content_hash": getattr(policies.get(label), "content_hash", None),
            "scenario": world,
            "summary": r.summary,
            "episodes": [
                {
                    "seed": t.seed,
                    **episode_metrics(t, schema),
                    **env.task_metrics(t),
                    "scene": scene_record(t, layout=lay, view=arenas[world]),
                }
                for t, lay in zip(r.trajectories, r.layouts, strict=True)
            ],
        }
        for world, by in results.items()
        for arg, (label, r) in zip(files, by.items(), strict=True)
    ]
    doc = {
        "format": EVAL_FORMAT,
        "format_version": EVAL_VERSION,
        "backend": backend,
        "collision": collision,
        "seed": seed,
    }
    if suite:
        return doc | {
            "suite": suite,
            "scenarios": [s.name for s in worlds],
            "results": entries,
            "pooled": [
                {"policy": arg, "summary": s}
                for arg, s in zip(files, pooled(results, env).values(), strict=True)
            ],
        }
    return doc | {"scenario": worlds[0].name, "heldout": worlds[0].heldout, "results": entries}


def plot_evaluation(results: dict, worlds, env, folder) -> list:
    """One PNG per world and policy in ``folder`` (its trajectories, with the headline
    rates in the title); returns their paths, in order."""
    from .._io import safe_filename
    from ..model import load_schema
    from ..sim import plot_trajectories

    schema = load_schema(env.schema_name)
    by_name = {s.name: s for s in worlds}
    out = []
    for world, by in results.items():
        for label, r in by.items():
            path = Path(folder) / f"{safe_filename(world)}_{safe_filename(label)}.png"
            s = r.summary
            plot_trajectories(
                path,
                scenario=by_name[world],
                layouts=r.layouts,
                trajectories=r.trajectories,
                schema=schema,
                title=f"{label} on {world}: {s['success_pct']:.0f}% success, "
                f"{s['crash_pct']:.0f}% crash, {s['stuck_pct']:.0f}% stuck, "
                f"{s['oscillation_pct']:.0f}% oscillation"
                + (f", {s['blocking_pct']:.2f}% blocking" if "blocking_pct" in s else ""),
                marks=env.plot_marks,
            )
            out.append(path)
    return out
