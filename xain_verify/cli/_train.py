"""``train`` and ``extract``: the PPO expert and its decision tree (XAI-N stages 1 and 2)."""

from __future__ import annotations

import sys
from pathlib import Path

from .._io import atomic_write_text, check_output_dir, check_output_path, printable
from .._limits import (
    MAX_DEPTH,
    MAX_EPISODES,
    MAX_NODES,
    MAX_ROUNDS,
    MAX_SAMPLES,
    MAX_SEED,
    MAX_TIMESTEPS,
)
from ..exceptions import ExitCode
from . import int_option

_SEED = int_option(low=0, high=MAX_SEED)
_EPISODES = int_option(low=1, high=MAX_EPISODES)


def register(sub) -> None:
    p = sub.add_parser(
        "train",
        help="train a PPO expert over a curriculum",
        description="Train a PPO expert (stable-baselines3) over the curriculum stages of a "
        "training configuration, evaluating every `eval.every` steps and advancing on the "
        "success rate. Writes an expert file (JSON + weights, no pickle).",
    )
    p.add_argument(
        "--env", default="crowdnav", help="shipped configuration name (default: crowdnav)"
    )
    p.add_argument("--config", type=Path, help="a training configuration file instead of --env")
    p.add_argument(
        "--timesteps",
        type=int_option(low=1, high=MAX_TIMESTEPS),
        metavar="N",
        help="override total_timesteps",
    )
    p.add_argument("--seed", type=_SEED, metavar="K", help="override the seed")
    p.add_argument(
        "--quick", action="store_true", help="the config's quick profile (CI smoke test)"
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint")
    p.add_argument(
        "--checkpoint-dir",
        type=Path,
        help="checkpoints and train.log (default: runs/train-CONFIG[-quick])",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--select",
        choices=["best", "last"],
        default="best",
        help="the output: the best evaluation on the final stage (default) or the last checkpoint",
    )
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="expert .zip to write")
    p.set_defaults(func=_train)

    p = sub.add_parser(
        "extract",
        help="extract a decision tree from an expert (VIPER, M-VIPER, DAgger)",
        description="Imitate an expert with a CART tree. Round 1 rolls out the expert, later "
        "rounds the current tree relabelled by the expert; viper and mviper resample the "
        "aggregate with weights max_a log pi - min_a log pi, dagger fits it unweighted. mviper "
        "rolls out on every curriculum stage, viper and dagger on the final one (or --stage). "
        "The round with the highest mean evaluation return is written.",
    )
    p.add_argument("expert", type=Path, help="expert file from `xain-verify train`")
    p.add_argument("--method", choices=["viper", "mviper", "dagger"], default="mviper")
    p.add_argument(
        "--iterations",
        type=int_option(low=1, high=MAX_ROUNDS),
        default=10,
        metavar="N",
        help="rounds (default: 10)",
    )
    p.add_argument(
        "--episodes", type=_EPISODES, default=40, metavar="N", help="rollout episodes per round"
    )
    p.add_argument(
        "--eval-episodes",
        type=_EPISODES,
        default=40,
        metavar="N",
        help="evaluation episodes per round",
    )
    p.add_argument(
        "--max-samples",
        type=int_option(low=1, high=MAX_SAMPLES),
        default=200_000,
        metavar="N",
        help="states resampled per fit (viper, mviper)",
    )
    size = p.add_mutually_exclusive_group()
    size.add_argument(
        "--max-leaves",
        type=int_option(low=2, high=MAX_NODES // 2),
        metavar="L",
        help="CART max_leaf_nodes (at least 2)",
    )
    size.add_argument(
        "--max-depth",
        type=int_option(low=1, high=MAX_DEPTH),
        metavar="D",
        help=f"CART max_depth (default and at most {MAX_DEPTH}, the tree file limit)",
    )
    p.add_argument(
        "--stage",
        action="append",
        help="stage(s) to roll out in (repeatable; default: see above)",
    )
    p.add_argument(
        "--report-on",
        metavar="SCENARIO",
        help="after extraction, compare tree and expert on this (held-out) scenario; "
        "recorded in the provenance, never used for selection",
    )
    p.add_argument(
        "--report-episodes",
        type=_EPISODES,
        default=30,
        metavar="N",
        help="episodes of the --report-on comparison (default: 30)",
    )
    p.add_argument(
        "--teacher",
        choices=["expert", "planner"],
        default="expert",
        help="who labels the visited states: the expert (default) or the privileged "
        "planner (xain_verify/sim/planner.py), which reads the world; round 1 rolls out "
        "the expert either way",
    )
    p.add_argument("--seed", type=_SEED, default=0, metavar="K")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quick", action="store_true", help="a tiny run for CI smoke tests")
    p.add_argument("--log", metavar="FILE", help="also write the round-by-round log to this file")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="tree .json to write")
    p.set_defaults(func=_extract)


def _train(args) -> ExitCode:
    from ..train import checkpoint_files, load_config, train

    overrides = {}
    if args.timesteps is not None:
        overrides["total_timesteps"] = args.timesteps
    if args.seed is not None:
        overrides["seed"] = args.seed
    config = load_config(
        args.config if args.config is not None else args.env,
        profile="quick" if args.quick else None,
        overrides=overrides,
    )
    ckdir = args.checkpoint_dir or Path("runs") / (
        f"train-{config.name}" + ("-quick" if args.quick else "")
    )
    check_output_dir(ckdir, option="--checkpoint-dir")
    # Checked before minutes of training: the output is none of the files read or written.
    output = check_output_path(args.output, inputs=[config.source, *checkpoint_files(ckdir)])
    summary = train(
        config,
        output=output,
        checkpoint_dir=ckdir,
        resume=args.resume,
        progress=not args.no_progress,
        select=args.select,
    )
    last = summary["selected_evaluation"] or {}
    print(
        f"wrote {printable(output)}: {summary['timesteps']:,} steps in "
        f"{summary['wall_seconds']:.0f} s ({summary['stop_reason']}), stage {last.get('stage')}, "
        f"eval success {last.get('eval_success_rate', 0.0):.2f}, {summary['sha256']}"
    )
    return ExitCode.OK


def _extract(args) -> ExitCode:
    from tqdm import tqdm

    from ..extract import extract_expert

    # Outputs are checked before any work: neither may be the expert or each other.
    output = check_output_path(args.output, inputs=[args.expert])
    log_path = None
    if args.log is not None:
        log_path = check_output_path(args.log, inputs=[args.expert, output], option="--log")
    lines: list[str] = []

    def log(line: str) -> None:
        lines.append(line)
        tqdm.write(printable(line), file=sys.stderr)  # through the progress bar
        if log_path is not None:
            atomic_write_text(log_path, "\n".join(lines) + "\n")

    policy = extract_expert(
        args.expert,
        method=args.method,
        stages=args.stage,
        iterations=args.iterations,
        episodes=args.episodes,
        eval_episodes=args.eval_episodes,
        max_samples=args.max_samples,
        max_leaves=args.max_leaves,
        max_depth=args.max_depth,
        seed=args.seed,
        quick=args.quick,
        report_on=args.report_on,
        report_episodes=args.report_episodes,
        log=log,
        progress=not args.no_progress,
        teacher=args.teacher,
    )
    policy.save(output)
    prov = policy.provenance
    best = prov["iterations"][prov["best_iteration"] - 1]
    log(
        f"wrote {output}: round {prov['best_iteration']} of {args.iterations}, "
        f"{policy.node_count} nodes, {policy.n_leaves} leaves, depth {policy.max_depth}, "
        f"eval return {best['eval_mean_return']:.2f} success {best['eval_success_rate']:.2f} "
        f"in {prov['seconds']:.0f} s"
    )
    return ExitCode.OK
