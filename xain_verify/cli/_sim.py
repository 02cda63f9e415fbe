"""``eval``: roll a policy out in a simulated scenario and print the paper's Table I."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from .._io import atomic_write_text
from ..exceptions import ExitCode, InputError


def register(sub) -> None:
    p = sub.add_parser(
        "eval",
        help="evaluate a policy in a simulated scenario (Table-I metrics)",
        description="Run each POLICY for N episodes in a scenario and print average reward "
        "per step, % crash, % freeze, % timeout, oscillation %, average oscillation "
        "length, path length and time to goal over successful runs, and success rate, "
        "one row per policy (all on the same episode seeds). "
        "POLICY is a tree .json, an expert .zip (needs the train extra) or 'baseline' "
        "(a built-in reactive controller).",
        epilog="Definitions: freeze = at least 20 consecutive steps (2 s) without moving "
        "1 mm or turning 1 mrad, away from the goal; timeout = neither goal nor "
        "collision within the step limit (what the paper's public env calls freezing); "
        "oscillation % = share of episodes with a flagged window-5 action pattern; "
        "oscillation length = metres driven inside flagged windows, averaged over the "
        "episodes that oscillate.",
    )
    p.add_argument(
        "policy",
        nargs="+",
        help="tree .json, expert .zip, or 'baseline'; several give one row each",
    )
    p.add_argument("--scenario", required=True, help="shipped scenario name or .toml path")
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema of tree files made over a schema file that is not shipped "
        "(its features and actions must be those of crowdnav, which the simulator speaks)",
    )
    p.add_argument("--episodes", type=int, default=20, help="number of episodes (default 20)")
    p.add_argument("--seed", type=int, default=0, help="episode k uses seed SEED + k (default 0)")
    p.add_argument(
        "--backend",
        choices=["pybullet", "fast"],
        default="fast",
        help="lidar and collision backend (default fast; pybullet is the reference)",
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--plot", type=Path, metavar="DIR", help="save a trajectory plot PNG here")
    p.set_defaults(func=_eval)


def _eval(args) -> ExitCode:
    from ..model import load_schema
    from ..sim import load_scenario
    from ..sim._render import plot_trajectories
    from ..sim.evaluate import evaluate, load_policy
    from ..sim.metrics import episode_metrics, format_table

    if args.episodes < 1:
        raise InputError(f"--episodes must be at least 1, got {args.episodes}")
    scenario = load_scenario(args.scenario)
    # Every policy is loaded before any is run, so that a bad file fails fast.
    policies = [
        _tree_over(spec, args.schema)
        if args.schema and spec.endswith(".json")
        else load_policy(spec)
        for spec in args.policy
    ]
    names = [spec if spec == "baseline" else Path(spec).name for spec in args.policy]
    labels = names if len(set(names)) == len(names) else list(args.policy)
    heldout = " (held out)" if scenario.heldout else ""
    print(
        f"scenario {scenario.name}{heldout}, {args.episodes} episodes, seeds "
        f"{args.seed}..{args.seed + args.episodes - 1}, backend {args.backend}"
    )
    schema = load_schema("crowdnav")
    results = {}
    for label, policy in zip(labels, policies, strict=True):
        results[label] = evaluate(
            policy, scenario=scenario, episodes=args.episodes, seed=args.seed, backend=args.backend
        )
    print(format_table({label: r.summary for label, r in results.items()}))
    if args.json is not None:
        doc = {
            "scenario": scenario.name,
            "heldout": scenario.heldout,
            "backend": args.backend,
            "seed": args.seed,
            "results": [
                {
                    "policy": spec,
                    "summary": r.summary,
                    "episodes": [
                        {"seed": t.seed, **episode_metrics(t, schema)} for t in r.trajectories
                    ],
                }
                for spec, r in zip(args.policy, results.values(), strict=True)
            ],
        }
        atomic_write_text(args.json, json.dumps(_finite(doc), indent=1) + "\n")
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)
        for label, r in results.items():
            out = args.plot / f"{scenario.name}_{re.sub(r'[^A-Za-z0-9_.-]+', '_', label)}.png"
            s = r.summary
            plot_trajectories(
                out,
                scenario=scenario,
                layouts=r.layouts,
                trajectories=r.trajectories,
                schema=schema,
                title=f"{label} on {scenario.name}: {s['success_pct']:.0f}% success, "
                f"{s['crash_pct']:.0f}% crash, {s['oscillation_pct']:.0f}% oscillation",
            )
            print(f"plot: {out}")
    return ExitCode.OK


def _tree_over(path: str, schema: str):
    """A tree over a custom schema, if it is laid out like crowdnav (features and actions)."""
    from ..model import TreePolicy, load_schema

    tree, sim = TreePolicy.load(path, schema=schema), load_schema("crowdnav")
    if (tree.schema.feature_names, tree.schema.action_names) != (
        sim.feature_names,
        sim.action_names,
    ):
        raise InputError(
            f"schema {tree.schema.name!r} does not have crowdnav's features and actions",
            path=path,
            fix="the simulator produces crowdnav states",
        )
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
