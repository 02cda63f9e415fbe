"""``eval`` and ``table``: roll policies out in simulated worlds; the paper's Tables I and II.

Evaluation seeds: episode ``k`` of a run uses seed ``SEED + k``. Seeds from
``EVAL_SEED`` (10000) up are reserved for evaluation: no training, extraction
or tuning run in this repository uses them on a held-out world, and
``table`` uses them by default.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

from .._io import atomic_write_text, check_output_dir, check_output_path
from ..exceptions import ExitCode, InputError
from . import int_option

#: The shipped suites (xain_verify.sim._scenario.SUITES; spelt out so the parser needs no sim extra).
SUITE_NAMES = ("heldout", "heldout2")

#: First seed reserved for evaluation (see the module docstring).
EVAL_SEED = 10_000
#: Per world and policy; the same cap as ``xain_verify.sim.evaluate.MAX_EPISODES``
#: (not imported: the CLI starts without the sim extra's modules).
MAX_EPISODES = 10_000
MAX_SEED = 2**62

_DEFINITIONS = (
    "Definitions (xain_verify.sim.metrics): freeze = at least 20 consecutive steps (2 s) "
    "without moving 1 mm or turning 1 mrad, away from the goal; freezing (public) = "
    "neither goal nor collision within the step limit (what the paper's public env calls "
    "freezing); stuck = no goal, and in the last 10 s the robot stays within 0.5 m "
    "(rotation allowed); oscillation = share of episodes with a flagged window-5 action "
    "pattern, its extent in metres, seconds and radians reversed averaged over the "
    "episodes that oscillate; reversals/min = turns opposite to the previous turn; "
    "dither = 3 or more reversals in a row (LRLRL). Rates show a 95% Wilson interval: "
    "86% [78, 91]."
)


def _common(p, *, episodes: int, seed: int) -> None:
    p.add_argument(
        "--episodes",
        type=int_option(low=1, high=MAX_EPISODES),
        default=episodes,
        help=f"episodes per world and policy (default {episodes}, at most {MAX_EPISODES})",
    )
    p.add_argument(
        "--seed",
        type=int_option(low=0, high=MAX_SEED),
        default=seed,
        help="episode k uses seed SEED + k (default "
        + (str(seed) if seed is not None else f"{EVAL_SEED}; warehouse {WAREHOUSE_EVAL_SEED}")
        + ")",
    )
    p.add_argument(
        "--backend",
        choices=["pybullet", "fast"],
        default="fast",
        help="lidar and collision backend (default fast; pybullet is the reference)",
    )
    p.add_argument(
        "--collision",
        choices=["footprint", "lidar"],
        default="footprint",
        help="collision rule: the robot footprint overlaps a shape (default), or the "
        "paper's public env: the nearest lidar range is under 0.22 m",
    )


def register(sub) -> None:
    p = sub.add_parser(
        "eval",
        help="evaluate policies in a simulated scenario or suite (Table-I metrics)",
        description="Run each POLICY for N episodes in a scenario, or in every world of a "
        "suite, and print average reward per step, % crash, % freeze, % freezing (public "
        "env), % stuck, oscillation % and its extent, reversals per minute, % dither, path "
        "length and time to goal over successful runs, and success rate: one row per world "
        "and policy, plus a pooled row per policy for a suite (all on the same episode "
        "seeds). POLICY is a tree .json, an expert .zip (needs the train extra) or "
        "'baseline' (a built-in reactive controller).",
        epilog=_DEFINITIONS,
    )
    p.add_argument(
        "policy",
        nargs="+",
        help="tree .json, expert .zip, or 'baseline'; several give one row each",
    )
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema of tree files made over a schema file that is not shipped "
        "(its features and actions must be those of the world's env schema)",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--scenario",
        help="a world: a shipped CrowdNav scenario name or .toml path, or a warehouse stage "
        "(warehouse-leave, warehouse-find, warehouse-follow)",
    )
    where.add_argument(
        "--suite",
        choices=SUITE_NAMES,
        help="every world of a suite: heldout = sim/scenarios/heldout/* and heldout_plus; "
        "heldout2 = sim/scenarios/heldout2/*",
    )
    _common(p, episodes=20, seed=0)
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    p.add_argument(
        "--wide",
        action="store_true",
        help="print every metric (about 300 columns; default: a table that fits 100)",
    )
    p.add_argument("--plot", type=Path, metavar="DIR", help="save trajectory plot PNGs here")
    p.set_defaults(func=_eval)

    t = sub.add_parser(
        "table",
        help="reproduce the paper's Tables I and II (crowdnav) or III (warehouse)",
        description="Evaluate the expert, the M-VIPER tree and, when given, the tree with "
        "the oscillation fix and the tree with every fix on every world of the held-out "
        "suite, on evaluation seeds (10000 up by default, never used in tuning). Writes "
        "OUT/table.md (Table I pooled over the suite and per world, Table II: freezing "
        "before and after), OUT/table.json, and OUT/figures/WORLD.png: the same episodes "
        "under every policy side by side, in the style of the paper's Figure 4. "
        "With --task warehouse: Table III instead, blocking before and after the "
        "blocking fix (--xain) on warehouse-follow, with path length, success, crashes, "
        "following distance, the leaves the blocking spec flags and the leaves the fix "
        "changed, success per stage, and figures with the person's track and the "
        "blocking spots (seeds 9500000 up by default: never used in training, "
        "extraction or tuning of the warehouse).",
        epilog=_DEFINITIONS,
    )
    t.add_argument(
        "--task",
        choices=["crowdnav", "warehouse"],
        default="crowdnav",
        help="crowdnav: Tables I and II (default); warehouse: Table III",
    )
    t.add_argument("--expert", type=Path, help="default: trees/TASK/expert.zip")
    t.add_argument("--mviper", type=Path, help="default: trees/TASK/mviper.json")
    t.add_argument(
        "--oscillation-fix", type=Path, metavar="TREE", help="the oscillation-fixed tree"
    )
    t.add_argument(
        "--xain", type=Path, metavar="TREE", help="the tree with every fix (warehouse: blocking)"
    )
    t.add_argument("--baseline", action="store_true", help="add the built-in reactive controller")
    t.add_argument("--suite", choices=SUITE_NAMES, default="heldout")
    _common(t, episodes=50, seed=None)
    t.add_argument("-o", "--out", type=Path, required=True, metavar="DIR", help="output folder")
    t.set_defaults(func=_table)


def _check_outputs(*, inputs, files=(), dirs=(), option: str) -> None:
    """Refuse unusable outputs before any work; create the output folders.

    Files go through :func:`~xain_verify._io.check_output_path` (a missing
    folder, a directory, an output that is an input); a folder that exists
    as something else, or cannot be created, is refused here.
    """
    for d in dirs:
        if d is not None:
            check_output_dir(d, option=option, create=True, fix="choose another folder")
    sources = [p for p in inputs if p is not None and os.path.exists(p)]
    for f in files:
        if f is not None:
            check_output_path(f, inputs=sources, option=option)


def _labels(specs) -> list[str]:
    names = [spec if spec == "baseline" else Path(spec).name for spec in specs]
    return names if len(set(names)) == len(names) else [str(s) for s in specs]


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def _run(policies: dict, scenarios, args) -> dict:
    """world name -> policy label -> EvalResult, every policy on the same seeds."""
    import sys

    from tqdm import tqdm

    from ..sim.evaluate import evaluate

    out: dict = {}
    # One step per (world, policy) on stderr; tqdm leaves it out when stderr is no terminal.
    with tqdm(
        total=len(scenarios) * len(policies), unit="run", file=sys.stderr, disable=None
    ) as bar:
        for s in scenarios:
            out[s.name] = {}
            for label, policy in policies.items():
                bar.set_description(f"{s.name}: {label}")
                out[s.name][label] = evaluate(
                    policy,
                    scenario=s,
                    episodes=args.episodes,
                    seed=args.seed,
                    backend=args.backend,
                    collision=args.collision,
                )
                bar.update()
    return out


def _pooled(results: dict, env) -> dict:
    """Policy label -> summary over the episodes of every world."""
    from ..model import load_schema
    from ..sim.metrics import summarize

    labels = next(iter(results.values()))
    schema = load_schema(env.schema_name)
    out = {}
    for label in labels:
        trajs = [t for r in results.values() for t in r[label].trajectories]
        out[label] = summarize(trajs, schema) | env.task_summary(trajs)
    return out


def _worlds(names) -> tuple:
    """The env class and the worlds of ``names`` (one task: the worlds of a suite share it)."""
    from ..sim import load_world

    pairs = [load_world(n) for n in names]
    env = pairs[0][0]
    if any(e is not env for e, _ in pairs):
        raise InputError("the worlds belong to different tasks", fix="evaluate them separately")
    return env, [w for _, w in pairs]


def _eval(args) -> ExitCode:
    from ..model import load_schema
    from ..sim._render import plot_trajectories
    from ..sim._scenario import suite
    from ..sim.evaluate import load_policy
    from ..sim.metrics import (
        COLUMNS,
        COLUMNS_NARROW,
        NARROW_FOOTNOTE,
        episode_metrics,
        format_table,
    )

    env, scenarios = _worlds(suite(args.suite) if args.suite else [args.scenario])
    inputs = [*args.policy, *(s.path for s in scenarios)]
    _check_outputs(inputs=inputs, dirs=[args.plot], option="--plot")
    _check_outputs(inputs=inputs, files=[args.json], option="--json")
    # Every policy is loaded before any is run, so that a bad file fails fast.
    labels = _labels(args.policy)
    policies = {
        label: _tree_over(spec, args.schema, env)
        if args.schema and spec.endswith(".json")
        else load_policy(spec, env=env)
        for label, spec in zip(labels, args.policy, strict=True)
    }
    seeds = f"seeds {args.seed}..{args.seed + args.episodes - 1}"
    rule = "" if args.collision == "footprint" else f", collision {args.collision}"
    if args.suite:
        names = ", ".join(s.name for s in scenarios)
        print(
            f"suite {args.suite}: {args.episodes} episodes per world, {seeds}, "
            f"backend {args.backend}{rule}\nworlds: {names}"
        )
    else:
        (s,) = scenarios
        heldout = " (held out)" if s.heldout else ""
        print(
            f"scenario {s.name}{heldout}, {args.episodes} episodes, {seeds}, "
            f"backend {args.backend}{rule}"
        )
    schema = load_schema(env.schema_name)
    columns = COLUMNS + env.task_columns if args.wide else COLUMNS_NARROW + env.task_columns[:1]
    results = _run(policies, scenarios, args)
    if args.suite:
        rows = {(w, label): r.summary for w, by in results.items() for label, r in by.items()}
        rows.update({("pooled", label): s for label, s in _pooled(results, env).items()})
        print(format_table(rows, columns=columns, first="world / policy"))
    else:
        rows = {label: r.summary for label, r in results[scenarios[0].name].items()}
        print(format_table(rows, columns=columns))
    if not args.wide:
        print(NARROW_FOOTNOTE)
    if args.json is not None:
        from ..report import EVAL_FORMAT, EVAL_VERSION, scene_record

        arenas = {s.name: s.arena for s in scenarios}
        entries = [
            {
                "policy": spec,
                "content_hash": getattr(policies[label], "content_hash", None),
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
            for spec, (label, r) in zip(args.policy, by.items(), strict=True)
        ]
        doc = {
            "format": EVAL_FORMAT,
            "format_version": EVAL_VERSION,
            "backend": args.backend,
            "collision": args.collision,
            "seed": args.seed,
        }
        if args.suite:
            doc |= {
                "suite": args.suite,
                "scenarios": [s.name for s in scenarios],
                "results": entries,
                "pooled": [
                    {"policy": spec, "summary": s}
                    for spec, s in zip(args.policy, _pooled(results, env).values(), strict=True)
                ],
            }
        else:
            doc |= {
                "scenario": scenarios[0].name,
                "heldout": scenarios[0].heldout,
                "results": entries,
            }
        atomic_write_text(args.json, json.dumps(_finite(doc), indent=1) + "\n")
    if args.plot is not None:
        by_name = {s.name: s for s in scenarios}
        for world, by in results.items():
            for label, r in by.items():
                out = args.plot / f"{_safe(world)}_{_safe(label)}.png"
                s = r.summary
                plot_trajectories(
                    out,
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
                print(f"plot: {out}")
    return ExitCode.OK


#: Table I: the paper's columns, then stuck and success. Its "% freeze" is the
#: public env's count (every episode ending at neither goal nor collision), as in
#: the paper's evaluation; Table II adds the stricter measures next to it.
TABLE_I = [
    ("reward_per_step", "reward/step", "{:.3f}"),
    ("crash_pct", "% crash", "rate"),
    ("freezing_public_pct", "% freeze (public env)", "rate"),
    ("oscillation_pct", "oscillation %", "rate"),
    ("oscillation_length_m", "avg osc. length (m)", "{:.2f}"),
    ("path_length_m", "path length (m)", "{:.2f}"),
    ("stuck_pct", "% stuck", "rate"),
    ("success_pct", "% success", "rate"),
]
TABLE_II = [
    ("freezing_public_pct", "% freezing (public env)", "rate"),
    ("freeze_pct", "% freeze (still for 2 s)", "rate"),
    ("stuck_pct", "% stuck", "rate"),
    ("dither_pct", "% dither", "rate"),
    ("reversals_per_min", "reversals/min", "{:.0f}"),
]
_ROWS = [
    ("expert", "Expert (PPO)"),
    ("mviper", "M-VIPER"),
    ("oscillation_fix", "M-VIPER + oscillation fix"),
    ("xain", "XAI-N (every fix)"),
]


def _table(args) -> ExitCode:
    from ..model import load_schema
    from ..sim._render import plot_comparison
    from ..sim._scenario import suite
    from ..sim.evaluate import load_policy

    for key, name in (("expert", "expert.zip"), ("mviper", "mviper.json")):
        if getattr(args, key) is None:
            setattr(args, key, Path("trees") / args.task / name)
    if args.task == "warehouse":
        return _table_iii(args)
    if args.seed is None:
        args.seed = EVAL_SEED
    env, scenarios = _worlds(suite(args.suite))
    specs = {title: getattr(args, key) for key, title in _ROWS if getattr(args, key) is not None}
    if args.baseline:
        specs["baseline (reactive)"] = "baseline"
    figures = args.out / "figures"
    inputs = [*(str(p) for p in specs.values()), *(s.path for s in scenarios)]
    _check_outputs(
        inputs=inputs,
        files=[args.out / "table.md", args.out / "table.json"],
        dirs=[args.out, figures],
        option="-o",
    )
    policies = {title: load_policy(spec, env=env) for title, spec in specs.items()}
    schema = load_schema(env.schema_name)
    last = args.seed + args.episodes - 1
    print(
        f"suite {args.suite}: {len(scenarios)} worlds x {args.episodes} episodes, seeds "
        f"{args.seed}..{last}, backend {args.backend}, collision {args.collision}"
    )
    results = _run(policies, scenarios, args)
    pooled = _pooled(results, env)

    command = _command(args, f"--suite {args.suite}", _ROWS)
    worlds = ", ".join(f"`{s.name}`" for s in scenarios)
    per_world = {f"{w}: {label}": r.summary for w, by in results.items() for label, r in by.items()}
    md = "\n\n".join(
        [
            f"# Tables I and II on the `{args.suite}` suite",
            f"Worlds: {worlds}; {args.episodes} episodes each, seeds {args.seed}..{last} "
            f"(reserved for evaluation), backend `{args.backend}`, collision rule "
            f"`{args.collision}`. Rates: percent of episodes with a 95% Wilson interval. "
            f"Regenerate with:\n\n```\n{command}\n```",
            "## Table I (pooled over the suite)",
            _markdown(pooled, TABLE_I, "policy"),
            "## Table II: freezing",
            _markdown(pooled, TABLE_II, "policy"),
            "## Table I per world",
            _markdown(per_world, TABLE_I, "world: policy"),
            "## Figures",
            "\n".join(f"- `figures/{_safe(s.name)}.png`" for s in scenarios),
        ]
    )
    for s in scenarios:
        plot_comparison(
            figures / f"{_safe(s.name)}.png",
            scenario=s,
            runs={label: r.trajectories for label, r in results[s.name].items()},
            schema=schema,
            title=f"{s.name}: the same episodes under each policy",
        )
    doc = {
        "command": command,
        "suite": args.suite,
        "scenarios": [s.name for s in scenarios],
        "episodes": args.episodes,
        "seeds": [args.seed, last],
        "backend": args.backend,
        "collision": args.collision,
        "rows": [
            {
                "policy": title,
                "file": str(specs[title]),
                "file_sha256": _policy_hash(specs[title]),
                "pooled": pooled[title],
                "worlds": {w: by[title].summary for w, by in results.items()},
            }
            for title in policies
        ],
    }
    return _write_table(args.out, md, doc)


def _policy_hash(spec) -> str | None:
    """The measured file's identity (``file_sha256``), None for the built-in baseline."""
    from .._io import file_sha256

    return None if str(spec) == "baseline" else file_sha256(spec)


def _command(args, what: str, rows) -> str:
    """The ``table`` command line that regenerates a table (recorded in its files)."""
    return (
        f"xain-verify table {what} --episodes {args.episodes} --seed {args.seed} "
        f"--backend {args.backend} --collision {args.collision}"
        + "".join(
            f" --{k.replace('_', '-')} {getattr(args, k)}" for k, _ in rows if getattr(args, k)
        )
        + (" --baseline" if args.baseline else "")
        + f" -o {args.out}"
    )


def _write_table(out: Path, md: str, doc: dict) -> ExitCode:
    """Write OUT/table.json and OUT/table.md (atomically) and print the markdown."""
    atomic_write_text(out / "table.json", json.dumps(_finite(doc), indent=1) + "\n")
    atomic_write_text(out / "table.md", md + "\n")
    print(md)
    return ExitCode.OK


def _markdown(rows: dict, columns, first: str) -> str:
    """A markdown table: one row per name, ``episodes``, then ``columns`` (key, title, format)."""
    from ..sim.metrics import format_cell

    head = [first, "episodes", *(title for _, title, _ in columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, s in rows.items():
        cells = [name, str(s["episodes"]), *(format_cell(s, k, f) for k, _, f in columns)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: First seed of Table III: the warehouse's training (seeds up to ~3.2 million and
#: 1,000,000.. for evaluations), extraction (up to ~7,000,050) and pretraining never reach
#: it. Seeds 9,000,000..9,000,099 were looked at while choosing the shipped repair's
#: parameter (trees/warehouse/README.md), so the reported table starts past them.
WAREHOUSE_EVAL_SEED = 9_500_000
#: Table III: the paper's "Avg % blocking", then the trade-off it states, then ours.
TABLE_III = [
    ("blocking_pct", "avg % time blocking", "{:.2f}"),
    ("blocking_episodes_pct", "% episodes with blocking", "rate"),
    ("path_all_m", "path length (m)", "{:.2f}"),
    ("success_pct", "% success", "rate"),
    ("crash_pct", "% crash", "rate"),
    ("follow_distance_m", "follow distance (m)", "{:.2f}"),
    ("in_band_pct", "% in band", "{:.0f}"),
]
STAGE_COLUMNS = [
    ("success_pct", "% success", "rate"),
    ("crash_pct", "% crash", "rate"),
    ("path_all_m", "path length (m)", "{:.2f}"),
    ("blocking_pct", "avg % time blocking", "{:.2f}"),
]
_ROWS_III = [
    ("expert", "Expert (PPO)"),
    ("mviper", "M-VIPER"),
    ("xain", "M-VIPER + blocking fix"),
]


def _tree_counts(policy) -> dict:
    """Nodes, leaves flagged by ``blocking`` (as shipped and as Algorithm 5 with n_r = 0),
    and the leaves a repair changed (from the tree's provenance), for Table III."""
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


def _table_iii(args) -> ExitCode:
    """Table III: blocking before and after the blocking fix, in the warehouse."""
    from ..model import load_schema
    from ..sim import WarehouseEnv
    from ..sim._render import plot_comparison
    from ..sim.evaluate import load_policy
    from ..sim.warehouse import STAGES, warehouse_stage

    if args.seed is None:
        args.seed = WAREHOUSE_EVAL_SEED
    env = WarehouseEnv
    specs = {
        title: getattr(args, key) for key, title in _ROWS_III if getattr(args, key) is not None
    }
    if args.baseline:
        specs["baseline (reactive)"] = "baseline"
    figures = args.out / "figures"
    inputs = [str(p) for p in specs.values()]
    _check_outputs(
        inputs=inputs,
        files=[args.out / "table.md", args.out / "table.json"],
        dirs=[args.out, figures],
        option="-o",
    )
    policies = {title: load_policy(spec, env=env) for title, spec in specs.items()}
    stages = [warehouse_stage(k) for k in STAGES]
    last = args.seed + args.episodes - 1
    print(
        f"warehouse: {len(stages)} stages x {args.episodes} episodes, seeds {args.seed}..{last}, "
        f"backend {args.backend}, collision {args.collision}"
    )
    results = _run(policies, stages, args)
    follow = results["warehouse-follow"]
    counts = {title: _tree_counts(p) for title, p in policies.items()}
    rows = {}
    for title, r in follow.items():
        c = counts[title]
        rows[title] = r.summary | {
            "nodes": c.get("nodes"),
            "flagged": c.get("flagged"),
            "flagged_alg5": c.get("flagged_alg5"),
            "changed": c.get("changed"),
        }
    tree_columns = [
        ("nodes", "nodes", "{}"),
        ("flagged_alg5", "leaves flagged (Alg. 5)", "{}"),
        ("flagged", "leaves violating `blocking`", "{}"),
        ("changed", "leaves changed", "{}"),
    ]
    per_stage = {f"{w}: {label}": r.summary for w, by in results.items() for label, r in by.items()}
    command = _command(args, "--task warehouse", _ROWS_III)
    md = "\n\n".join(
        [
            "# Table III: blocking in the warehouse",
            f"World `warehouse-follow` (the person walks a route; the robot starts 1.2-2.5 m "
            f"from them and follows), {args.episodes} episodes, seeds {args.seed}..{last} "
            + (
                "(never used in training, extraction or tuning), "
                if args.seed >= WAREHOUSE_EVAL_SEED
                else "(below the reserved 9500000: may overlap seeds used in tuning), "
            )
            + f"backend `{args.backend}`, "
            f"collision rule `{args.collision}`. Blocking: the person waits because the robot "
            f"stands in their path (xain_verify/sim/_warehouse_metrics.py); avg % time "
            f"blocking is the mean over episodes of the share of steps the person waited. "
            f"Path length: the mean over all episodes of the distance driven in the "
            f"episode's 30 s. Rates: percent of episodes with a 95% Wilson interval. Leaves "
            f"flagged: `xain-verify check --spec blocking` with `--param blocking.n_r=0 "
            f"--param blocking.bearing_max=4` (Algorithm 5 as written: stationary leaves "
            f"without a forward action) and with the shipped parameters; leaves changed: "
            f"the repair's recorded changes. "
            f"Regenerate with:\n\n```\n{command}\n```",
            "## Table III",
            _markdown(rows, TABLE_III + tree_columns, "policy"),
            "## Success per stage",
            _markdown(per_stage, STAGE_COLUMNS, "stage: policy"),
            "## Figures",
            "- `figures/warehouse-follow.png`: the same episodes under each policy; the "
            "person's track in orange, blocking spots (the robot where the person waited) "
            "as red dots",
        ]
    )
    schema = load_schema(env.schema_name)
    plot_comparison(
        figures / "warehouse-follow.png",
        scenario=warehouse_stage("follow"),
        runs={label: r.trajectories for label, r in follow.items()},
        schema=schema,
        rows=4,
        title="warehouse-follow: the same episodes under each policy",
        marks=env.plot_marks,
    )
    doc = {
        "command": command,
        "world": "warehouse-follow",
        "episodes": args.episodes,
        "seeds": [args.seed, last],
        "backend": args.backend,
        "collision": args.collision,
        "rows": [
            {
                "policy": title,
                "file": str(specs[title]),
                "file_sha256": _policy_hash(specs[title]),
                "tree": counts[title],
                "follow": follow[title].summary,
                "stages": {w: by[title].summary for w, by in results.items()},
            }
            for title in policies
        ],
    }
    return _write_table(args.out, md, doc)


def _tree_over(path: str, schema: str, env):
    """A tree over a custom schema, if it is laid out like the env's (features and actions)."""
    from ..model import TreePolicy
    from ..sim.evaluate import check_policy

    tree = TreePolicy.load(path, schema=schema)
    try:
        check_policy(tree, env)
    except InputError as exc:
        raise exc.located(path=path) from None
    return tree


def _finite(obj):
    """NaN (a mean over no episode) as JSON null."""
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj
