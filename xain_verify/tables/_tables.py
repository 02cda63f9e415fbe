"""Tables I and II (crowd navigation) and Table III (warehouse) as data.

A :class:`Table` holds what one ``xain-verify table`` run measured: the JSON
document (every row's pooled, per-world and per-stage summaries, the seeds,
the files measured and their hashes), its markdown rendering and the figures.
:func:`crowdnav_tables` and :func:`warehouse_table` build one; the CLI only
parses its options, calls them and writes ``table.md``, ``table.json`` and
``figures/`` with :meth:`Table.save`.

Evaluation seeds: episode ``k`` of a run uses seed ``seed + k``. Seeds from
:data:`EVAL_SEED` (10000) up are reserved for evaluation on held-out worlds,
and :data:`WAREHOUSE_EVAL_SEED` (9,500,000) up for the warehouse.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text, file_sha256, nan_to_null, safe_filename
from ..exceptions import InputError
from ._run import evaluate_worlds, pooled, worlds_of

__all__ = [
    "EVAL_SEED",
    "TABLE_II",
    "TABLE_III",
    "WAREHOUSE_EVAL_SEED",
    "Table",
    "blocking_counts",
    "crowdnav_tables",
    "markdown_table",
    "warehouse_table",
]

#: First seed reserved for evaluation: no training, extraction or tuning run in this
#: repository uses seeds from here up on a held-out world.
EVAL_SEED = 10_000
#: First seed of Table III: the warehouse's training (seeds up to ~3.2 million and
#: 1,000,000.. for evaluations), extraction (up to ~7,000,050) and pretraining never reach
#: it. Seeds 9,000,000..9,000,099 were looked at while choosing the shipped repair's
#: parameter (trees/warehouse/README.md), so the reported table starts past them.
WAREHOUSE_EVAL_SEED = 9_500_000

TABLE_II = [
    ("freezing_public_pct", "% timeouts (the paper's freezing count)", "rate"),
    ("freeze_pct", "% standing still 2 s", "rate"),
    ("stuck_pct", "% stuck", "rate"),
    ("dither_pct", "% dither", "rate"),
    ("reversals_per_min", "reversals/min", "{:.0f}"),
]
#: Table III: the paper's "Avg % blocking", then the trade-off it states, then ours. The
#: 1.08 m is ``sim.warehouse.IN_FRONT_M`` (a test keeps them equal; written out so that
#: importing tables needs no simulator).
TABLE_III = [
    ("blocking_pct", "avg % time within 1.08 m in front of the person", "{:.2f}"),
    ("blocking_episodes_pct", "% episodes ever in front of the person", "rate"),
    ("path_all_m", "path length (m)", "{:.2f}"),
    ("success_pct", "% success", "rate"),
    ("crash_pct", "% crash", "rate"),
    ("follow_distance_m", "follow distance (m)", "{:.2f}"),
    ("in_band_pct", "% in band", "{:.0f}"),
]
_TREE_COLUMNS = [
    ("nodes", "nodes", "{}"),
    ("flagged_alg5", "leaves flagged (Alg. 5)", "{}"),
    ("flagged", "leaves violating `blocking`", "{}"),
    ("changed", "leaves changed", "{}"),
]
_STAGE_COLUMNS = [
    ("success_pct", "% success", "rate"),
    ("crash_pct", "% crash", "rate"),
    ("path_all_m", "path length (m)", "{:.2f}"),
    ("blocking_pct", "avg % time within 1.08 m in front of the person", "{:.2f}"),
]
_API = "(made through the Python API: xain_verify.tables)"


@dataclass(frozen=True)
class Table:
    """One table run: its data, its markdown and its figures.

    Attributes
    ----------
    data : dict
        The JSON document: the command that regenerates it, the worlds, the
        episodes and seeds, and per policy row its file, ``file_sha256`` and
        summaries (see ``README.md``, "Tables").
    markdown : str
        The tables as markdown (``table.md``).
    figures : dict
        File name under ``figures/`` -> a function drawing that figure into a path.
    """

    data: dict
    markdown: str
    figures: dict = field(default_factory=dict, repr=False)

    def to_markdown(self) -> str:
        return self.markdown

    def to_json(self) -> str:
        """The JSON document (NaN, a mean over no episode, as null)."""
        return json.dumps(nan_to_null(self.data), indent=1) + "\n"

    def save(self, out: str | os.PathLike[str]) -> None:
        """Draw ``out/figures/*.png``, then write ``out/table.json`` and ``out/table.md``
        (each atomically). ``out/figures`` must exist."""
        out = Path(out)
        for name, draw in self.figures.items():
            draw(out / "figures" / name)
        atomic_write_text(out / "table.json", self.to_json())
        atomic_write_text(out / "table.md", self.markdown + "\n")


def markdown_table(rows: dict, columns, first: str) -> str:
    """A markdown table: one row per name, ``episodes``, then ``columns`` (key, title, format)."""
    from ..sim.metrics import format_cell

    head = [first, "episodes", *(title for _, title, _ in columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, s in rows.items():
        cells = [name, str(s["episodes"]), *(format_cell(s, k, f) for k, _, f in columns)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _file_hash(source) -> str | None:
    """The measured file's identity (``file_sha256``), None for the built-in baseline."""
    return None if str(source) == "baseline" else file_sha256(source)


def _measure(files: dict, env, worlds, *, header: str, log, **run) -> tuple[dict, dict]:
    """Load every policy (a bad file fails before any episode), log ``header``, run them all."""
    from ..train import load_policy

    policies = {title: load_policy(source, env=env) for title, source in files.items()}
    if log is not None:
        log(header)
    return policies, evaluate_worlds(policies, worlds, **run)


def _row(title: str, files: dict) -> dict:
    """The start of a row of the JSON document: the policy and the file measured."""
    return {"policy": title, "file": str(files[title]), "file_sha256": _file_hash(files[title])}


def crowdnav_tables(
    files: dict,
    *,
    suite: str = "heldout",
    episodes: int = 50,
    seed: int = EVAL_SEED,
    backend: str = "fast",
    collision: str = "footprint",
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    executor=None,
    journal=None,
    resume: bool = False,
) -> Table:
    """Tables I and II: every policy on every world of a held-out suite, same seeds.

    Parameters
    ----------
    files : dict
        Row title -> policy: a tree ``.json``, an expert ``.zip`` or
        ``"baseline"`` (the world's reactive controller), in row order.
    suite, episodes, seed, backend, collision
        As for ``xain-verify table``: episode ``k`` uses seed ``seed + k``.
    command : str, optional
        The command line that regenerates the table, recorded in it.
    log : callable, optional
        Called with a one-line description of the run before it starts.
    executor, journal, resume
        Where the episodes run and where their batches are journaled
        (:func:`~xain_verify.tables.evaluate_worlds`); the table does not
        depend on them.

    Returns
    -------
    Table
        Table I pooled over the suite and per world, Table II (freezing), and
        one figure per world: the same episodes under every policy.
    """
    from ..model import load_schema
    from ..sim import plot_comparison
    from ..sim import suite as suite_worlds

    env, scenarios = worlds_of(suite_worlds(suite))
    schema = load_schema(env.schema_name)
    last = seed + episodes - 1
    policies, results = _measure(
        files,
        env,
        scenarios,
        header=f"suite {suite}: {len(scenarios)} worlds x {episodes} episodes, seeds "
        f"{seed}..{last}, backend {backend}, collision {collision}",
        log=log,
        episodes=episodes,
        seed=seed,
        backend=backend,
        collision=collision,
        executor=executor,
        journal=journal,
        resume=resume,
    )
    pool = pooled(results, env)
    # Table I's columns live with the metrics (the HTML report shows them too); imported
    # here, not at the top: `check` imports this package and must not load the simulator.
    from ..sim.metrics import TABLE_I

    command = _API if command is None else command
    worlds = ", ".join(f"`{s.name}`" for s in scenarios)
    per_world = {f"{w}: {label}": r.summary for w, by in results.items() for label, r in by.items()}
    md = "\n\n".join(
        [
            f"# Tables I and II on the `{suite}` suite",
            f"Worlds: {worlds}; {episodes} episodes each, seeds {seed}..{last} "
            f"(reserved for evaluation), backend `{backend}`, collision rule "
            f"`{collision}`. Rates: percent of episodes with a 95% Wilson interval. "
            f"Regenerate with:\n\n```\n{command}\n```",
            "## Table I (pooled over the suite)",
            markdown_table(pool, TABLE_I, "policy"),
            "## Table II: timeouts and standing still",
            markdown_table(pool, TABLE_II, "policy"),
            "## Table I per world",
            markdown_table(per_world, TABLE_I, "world: policy"),
            "## Figures",
            "\n".join(f"- `figures/{safe_filename(s.name)}.png`" for s in scenarios),
        ]
    )

    def figure(s):
        def draw(path):
            plot_comparison(
                path,
                scenario=s,
                runs={label: r.trajectories for label, r in results[s.name].items()},
                schema=schema,
                title=f"{s.name}: the same episodes under each policy",
            )

        return draw

    data = {
        "command": command,
        "suite": suite,
        "scenarios": [s.name for s in scenarios],
        "episodes": episodes,
        "seeds": [seed, last],
        "backend": backend,
        "collision": collision,
        "rows": [
            {
                **_row(title, files),
                "pooled": pool[title],
                "worlds": {w: by[title].summary for w, by in results.items()},
            }
            for title in policies
        ],
    }
    return Table(data, md, {f"{safe_filename(s.name)}.png": figure(s) for s in scenarios})


def blocking_counts(policy) -> dict:
    """Nodes, leaves flagged by ``blocking`` (as shipped and as Algorithm 5 with n_r = 0),
    and the leaves a repair changed (from the tree's provenance), for Table III.

    Empty for a policy that is not a tree.

    Raises
    ------
    InputError
        If a blocking check is undecided: nothing is reported then.
    """
    from ..verify import check, load_spec

    if not hasattr(policy, "node_count"):
        return {}
    out = {"nodes": policy.node_count, "leaves": policy.n_leaves}
    spec = load_spec("blocking")
    # Algorithm 5 as written: every stationary leaf without a forward action (no front
    # rows required clear, any goal bearing: 4 rad is beyond float32(pi)).
    alg5 = {"blocking.n_r": 0}
    if "bearing_max" in spec.parameters:
        alg5["blocking.bearing_max"] = 4.0
    for key, params in (("flagged", None), ("flagged_alg5", alg5)):
        report = check([policy], [spec], params=params)
        (result,) = report.trees[0].results
        if result.undecided:
            raise InputError(f"the blocking check was undecided ({key}); nothing is reported")
        out[key] = len(result.violations)
    changes = policy.provenance.get("changes")
    if isinstance(changes, list):
        out["changed"] = len(changes)
    return out


def warehouse_table(
    files: dict,
    *,
    episodes: int = 50,
    seed: int = WAREHOUSE_EVAL_SEED,
    backend: str = "fast",
    collision: str = "footprint",
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    executor=None,
    journal=None,
    resume: bool = False,
) -> Table:
    """Table III: blocking before and after the blocking fix, in the warehouse.

    Every policy of ``files`` (as for :func:`crowdnav_tables`) on every
    warehouse stage; the table is on ``warehouse-follow``, with each tree's
    node count, the leaves the ``blocking`` spec flags and the leaves its
    repair changed (:func:`blocking_counts`), and success per stage;
    ``executor``, ``journal`` and ``resume`` as for :func:`crowdnav_tables`.
    """
    from ..model import load_schema
    from ..sim import WarehouseEnv, plot_comparison
    from ..sim.warehouse import STAGES, warehouse_stage

    env = WarehouseEnv
    stages = [warehouse_stage(k) for k in STAGES]
    last = seed + episodes - 1
    policies, results = _measure(
        files,
        env,
        stages,
        header=f"warehouse: {len(stages)} stages x {episodes} episodes, seeds {seed}..{last}, "
        f"backend {backend}, collision {collision}",
        log=log,
        episodes=episodes,
        seed=seed,
        backend=backend,
        collision=collision,
        executor=executor,
        journal=journal,
        resume=resume,
    )
    follow = results["warehouse-follow"]
    counts = {title: blocking_counts(p) for title, p in policies.items()}
    rows = {}
    for title, r in follow.items():
        c = counts[title]
        rows[title] = r.summary | {
            "nodes": c.get("nodes"),
            "flagged": c.get("flagged"),
            "flagged_alg5": c.get("flagged_alg5"),
            "changed": c.get("changed"),
        }
    per_stage = {f"{w}: {label}": r.summary for w, by in results.items() for label, r in by.items()}
    command = _API if command is None else command
    md = "\n\n".join(
        [
            "# Table III: blocking in the warehouse",
            f"World `warehouse-follow` (the person walks a route; the robot starts 1.2-2.5 m "
            f"from them and follows), {episodes} episodes, seeds {seed}..{last} "
            + (
                "(never used in training, extraction or tuning), "
                if seed >= WAREHOUSE_EVAL_SEED
                else "(below the reserved 9500000: may overlap seeds used in tuning), "
            )
            + f"backend `{backend}`, "
            f"collision rule `{collision}`. Time in front of the person (the paper's "
            f"blocking): the person waits because the robot's centre is within 1.08 m in "
            f"front of theirs, in their path (xain_verify/sim/_warehouse_metrics.py); the "
            f"column is the mean over episodes of the share of steps the person waited. It "
            f"is a world metric, not the `blocking` spec (docs/metrics.md). "
            f"Path length: the mean over all episodes of the distance driven in the "
            f"episode's 30 s. Rates: percent of episodes with a 95% Wilson interval. Leaves "
            f"flagged: `xain-verify check --only-spec blocking` with `--param blocking.n_r=0 "
            f"--param blocking.bearing_max=4` (Algorithm 5 as written: stationary leaves "
            f"without a forward action) and with the shipped parameters; leaves changed: "
            f"the repair's recorded changes. "
            f"Regenerate with:\n\n```\n{command}\n```",
            "## Table III",
            markdown_table(rows, TABLE_III + _TREE_COLUMNS, "policy"),
            "## Success per stage",
            markdown_table(per_stage, _STAGE_COLUMNS, "stage: policy"),
            "## Figures",
            "- `figures/warehouse-follow.png`: the same episodes under each policy; the "
            "person's track in orange, blocking spots (the robot where the person waited) "
            "as red dots",
        ]
    )
    schema = load_schema(env.schema_name)

    def draw(path):
        plot_comparison(
            path,
            scenario=warehouse_stage("follow"),
            runs={label: r.trajectories for label, r in follow.items()},
            schema=schema,
            rows=4,
            title="warehouse-follow: the same episodes under each policy",
            marks=env.plot_marks,
        )

    data = {
        "command": command,
        "world": "warehouse-follow",
        "episodes": episodes,
        "seeds": [seed, last],
        "backend": backend,
        "collision": collision,
        "rows": [
            {
                **_row(title, files),
                "tree": counts[title],
                "follow": follow[title].summary,
                "stages": {w: by[title].summary for w, by in results.items()},
            }
            for title in policies
        ],
    }
    return Table(data, md, {"warehouse-follow.png": draw})
