"""``eval`` and ``table``: the options and the printing; the work is :mod:`xain_verify.tables`.

Evaluation seeds: episode ``k`` of a run uses seed ``SEED + k``. Seeds from
``EVAL_SEED`` (10000) up are reserved for evaluation (``xain_verify.tables``),
and ``table`` uses them by default.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._io import atomic_write_text, check_output_dir, check_output_path, nan_to_null
from .._limits import MAX_EVAL_EPISODES, MAX_EVAL_SEED
from ..exceptions import ExitCode
from ..tables import EVAL_SEED, WAREHOUSE_EVAL_SEED
from . import int_option
from ._execute import execution, executor_from, executor_options
from ._gate import add_deployment_options, check_deployment, env_config

#: The shipped suites (xain_verify.sim._scenario.SUITES; spelt out so the parser needs no sim extra).
SUITE_NAMES = ("heldout", "heldout2")

_DEFINITIONS = (
    "Definitions (xain_verify.sim.metrics): still 2 s = at least 20 consecutive steps "
    "(2 s) without moving 1 mm or turning 1 mrad, away from the goal; timeouts = neither "
    "goal nor collision within the step limit (what the paper counts as freezing; not the "
    "freezing spec, see docs/metrics.md); stuck = no goal, and in the last 10 s the robot stays within 0.5 m "
    "(rotation allowed); oscillation = share of episodes with a flagged window-5 action "
    "pattern, its extent in metres, seconds and radians reversed averaged over the "
    "episodes that oscillate; reversals/min = turns opposite to the previous turn; "
    "dither = 3 or more reversals in a row (LRLRL). Rates show a 95% Wilson interval: "
    "86% [78, 91]."
)


def _common(p, *, episodes: int, seed: int) -> None:
    p.add_argument(
        "--episodes",
        type=int_option(low=1, high=MAX_EVAL_EPISODES),
        default=episodes,
        help=f"episodes per world and policy (default {episodes}, at most {MAX_EVAL_EPISODES})",
    )
    p.add_argument(
        "--seed",
        type=int_option(low=0, high=MAX_EVAL_SEED),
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
        "suite, and print average reward per step, % crash, % standing still 2 s, % timeouts "
        "(the paper's freezing count), % stuck, oscillation % and its extent, reversals per minute, % dither, path "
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
    executor_options(p)
    add_deployment_options(p)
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
    executor_options(t)
    t.set_defaults(func=_table)


def _check_outputs(*, inputs, files=(), dirs=(), option: str) -> None:
    """Refuse unusable outputs (an input, a folder as a file) before any work; make the folders."""
    for d in dirs:
        if d is not None:
            check_output_dir(d, option=option, create=True, fix="choose another folder")
    sources = [p for p in inputs if p is not None and os.path.exists(p)]
    for f in files:
        if f is not None:
            check_output_path(f, inputs=sources, option=option)


def _eval(args) -> ExitCode:
    from ..sim import suite
    from ..sim.metrics import COLUMNS, COLUMNS_NARROW, NARROW_FOOTNOTE, format_table
    from ..tables import (
        evaluate_worlds,
        evaluation_document,
        evaluation_header,
        load_policies,
        plot_evaluation,
        summary_rows,
        worlds_of,
    )

    env, scenarios = worlds_of(suite(args.suite) if args.suite else [args.scenario])
    config, given = env_config(args, env)
    check_deployment(args, config)  # a certified tree outside its assumptions: said
    inputs = [*args.policy, *(s.path for s in scenarios)]
    _check_outputs(inputs=inputs, dirs=[args.plot], option="--plot")
    _check_outputs(inputs=inputs, files=[args.json], option="--json")
    policies = load_policies(args.policy, env=env, schema=args.schema)
    # How every episode runs: the same for every policy and world.
    run = dict(seed=args.seed, backend=args.backend, collision=args.collision)
    print(evaluation_header(scenarios, suite=args.suite, episodes=args.episodes, **run))
    columns = COLUMNS + env.task_columns if args.wide else COLUMNS_NARROW + env.task_columns[:1]
    with executor_from(args) as executor:
        how = execution(args, executor, args.json, option="--json")
        results = evaluate_worlds(
            policies, scenarios, episodes=args.episodes, env_kwargs=given, **run, **how
        )
    rows = summary_rows(results, env, pool=bool(args.suite))
    print(format_table(rows, columns=columns, first="world / policy" if args.suite else "policy"))
    if not args.wide:
        print(NARROW_FOOTNOTE)
    if args.json is not None:
        doc = evaluation_document(
            results, env, args.policy, policies=policies, worlds=scenarios, suite=args.suite, **run
        )
        atomic_write_text(args.json, json.dumps(nan_to_null(doc), indent=1) + "\n")
    if args.plot is not None:
        for out in plot_evaluation(results, scenarios, env, args.plot):
            print(f"plot: {out}")
    return ExitCode.OK


def _table(args) -> ExitCode:
    from .. import tables
    from ..sim import suite

    crowdnav = args.task == "crowdnav"
    files = tables.table_files(
        args.task,
        expert=args.expert,
        mviper=args.mviper,
        oscillation_fix=args.oscillation_fix,
        xain=args.xain,
        baseline=args.baseline,
    )
    inputs = [str(p) for p in files.values()]
    if crowdnav:
        inputs += [s.path for s in suite(args.suite)]
    if args.seed is None:
        args.seed = EVAL_SEED if crowdnav else WAREHOUSE_EVAL_SEED
    _check_outputs(
        inputs=inputs,
        files=[args.out / "table.md", args.out / "table.json"],
        dirs=[args.out, args.out / "figures"],
        option="-o",
    )
    run = dict(
        episodes=args.episodes, seed=args.seed, backend=args.backend, collision=args.collision
    )
    command = tables.table_command(args.task, files, suite=args.suite, out=args.out, **run)
    with executor_from(args) as executor:
        run.update(execution(args, executor, args.out, option="-o"), command=command, log=print)
        if crowdnav:
            table = tables.crowdnav_tables(files, suite=args.suite, **run)
        else:
            table = tables.warehouse_table(files, **run)
    table.save(args.out)
    print(table.to_markdown())
    return ExitCode.OK
