"""``fix``: repair a tree against its specs, re-verify it, and (optionally) measure it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .._io import atomic_write_text, check_output_path
from .._limits import MAX_EPISODES, MAX_SEED
from ..exceptions import ExitCode, InputError
from . import float_option, int_option
from ._execute import executor_from, executor_options
from ._gate import Specs, add_spec_options, project_config


def register(sub) -> None:
    p = sub.add_parser(
        "fix",
        help="repair a tree by its specs' [repair] rules; exit 0 only when certified",
        description="Check TREE against each spec, rewrite every violating leaf by the spec's "
        "[repair] rules (splitting it exactly where the rules' tests are axis-aligned, "
        "deciding over the leaf's box where they are not), re-verify every spec and repeat "
        "until none is violated. Leaves no spec flags keep their actions. The output "
        "tree's provenance records the parent's hash and every change. Default specs: "
        "every shipped spec for the tree's schema; each needs a [repair] table.",
        epilog="Exit codes: 0 repaired and certified against every spec (only then are -o "
        "and --certificate written), 1 specs demand contradictory actions (a witness "
        "state is printed) or no fixed point, 2 bad input (nothing written), 3 undecided.",
    )
    p.add_argument("tree", type=Path, metavar="TREE", help="tree file (.json)")
    add_spec_options(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FIXED.json")
    p.add_argument(
        "--certificate", type=Path, metavar="FILE", help="write a JSON certificate (exit 0 only)"
    )
    p.add_argument("--report", type=Path, metavar="FILE", help="the final check's JSON report")
    p.add_argument("--format", choices=["text", "json"], default="text")
    p.add_argument(
        "--timeout",
        type=float_option(low=0, low_open=True),
        default=10.0,
        metavar="S",
        help="z3 timeout per leaf query in seconds (default 10); a timeout exits 3",
    )
    p.add_argument(
        "--max-growth",
        type=float_option(low=1),
        default=None,
        metavar="F",
        help="at most F times the input's nodes: the fewest leaves get a coarse patch (cut "
        "only where the specs or rules need it) or one action for the whole leaf, recorded "
        "per leaf; still too large exits 1",
    )
    p.add_argument(
        "--split-moving",
        action="store_true",
        help="also split stillness terms (moving_cells) exactly on the frames of the "
        "leaf's known obstacles, instead of deciding them over the leaf's part: a known "
        "obstacle that moved keeps the leaf's action (larger trees, slower)",
    )
    p.add_argument(
        "--eval",
        action="append",
        default=[],
        metavar="SCENARIO",
        help="after a certified repair, run the original and the fixed tree on the same "
        "seeds in SCENARIO and print both Table-I rows (repeatable)",
    )
    p.add_argument(
        "--episodes",
        type=int_option(low=1, high=MAX_EPISODES),
        default=100,
        help="--eval episodes, and --oscillation episodes per --scenario (default 100)",
    )
    p.add_argument(
        "--seed",
        type=int_option(low=0, high=MAX_SEED),
        default=0,
        help="--eval, --oscillation: episode k uses seed SEED + k",
    )
    _oscillation_options(p)
    executor_options(p, resume=False)  # where --eval's and --oscillation's episodes run
    p.add_argument(
        "--show",
        type=int_option(low=0, high=1_000_000),
        default=10,
        metavar="N",
        help="text: changed leaves listed (10)",
    )
    p.set_defaults(func=_fix)


def _oscillation_options(p) -> None:
    g = p.add_argument_group(
        "oscillation fix (the paper's Algorithms 3 and 4; xain_verify.repair.fix_oscillation)",
        "Run TREE in each --scenario, slow down (or split and slow down) every leaf that "
        "oscillates, then repair and re-verify every spec as above.",
    )
    g.add_argument("--oscillation", action="store_true", help="apply the oscillation fix first")
    g.add_argument(
        "--scenario",
        action="append",
        default=[],
        metavar="S",
        help="a training world to observe the tree in (repeatable; held-out worlds refused)",
    )
    window = int_option(low=1, high=1000)
    g.add_argument("--window", type=window, default=5, metavar="L", help="history length (5)")
    whole = "slow every flagged leaf whole, never split (the paper's z)"
    g.add_argument("--whole-leaves", action="store_true", help=whole)
    # The option's first name; kept, hidden, so that scripts using it still run.
    g.add_argument("--z", dest="whole_leaves", action="store_true", help=argparse.SUPPRESS)
    g.add_argument(
        "--detector",
        choices=["window5", "dither", "both"],
        default="window5",
        help="window5: the paper's rule; dither: in-place left/right alternation; both",
    )


def _oscillation_scenarios(args) -> list:
    """The --oscillation arguments checked before any work; the scenarios loaded."""
    if not args.oscillation:
        for option, given in (("--scenario", args.scenario), ("--whole-leaves", args.whole_leaves)):
            if given:
                raise InputError(f"{option} needs --oscillation", fix="add --oscillation")
        return []
    from ..repair import observation_worlds

    return observation_worlds(args.scenario, window=args.window, detector=args.detector)


def _fix(args) -> ExitCode:
    from ..model import TreePolicy
    from ..repair import compare, fix, fix_document, fix_oscillation, fix_text
    from ..verify import ParameterError, certificate, write_json

    tree = TreePolicy.load(args.tree, schema=args.schema)
    cfg = project_config(args)
    specs = Specs(args, cfg, [tree.schema.name])  # shipped + configured + --spec
    # Outputs are checked before any work: never an input (the tree, a spec file), never
    # each other.
    inputs = [args.tree, *specs.files()]
    outputs = {"-o": args.output, "--certificate": args.certificate, "--report": args.report}
    for option, path in outputs.items():
        if path is not None:
            check_output_path(path, inputs=inputs, option=option)
            inputs.append(path)
    observe = _oscillation_scenarios(args)
    if args.eval:  # the sim only when asked for
        from ..sim import load_scenario
    scenarios = [load_scenario(s) for s in args.eval]
    common = dict(specs=specs.selection, params=specs.params, timeout=args.timeout)
    common.update(split_moving=args.split_moving)
    # Made before any work, so that a bad --ray-address fails first.
    executor = executor_from(args) if scenarios or args.oscillation else None
    try:
        if args.oscillation:
            o = dict(episodes=args.episodes, window=args.window, seed=args.seed)
            result = fix_oscillation(
                tree,
                scenarios=observe,
                detector=args.detector,
                z=args.whole_leaves,
                **o,
                **common,
                executor=executor,
            )
        else:
            result = fix(tree, max_growth=args.max_growth, **common)
    except ParameterError as exc:
        raise specs.error(exc) from None

    doc = fix_document(result, tree=str(args.tree), output=str(args.output))
    if result.exit_code == ExitCode.OK:
        result.tree.save(args.output)
        if args.certificate is not None:
            cert = certificate(result.report, paths=[str(args.output)], root=cfg.root)
            atomic_write_text(args.certificate, json.dumps(cert, indent=1) + "\n")
        runs = dict(episodes=args.episodes, seed=args.seed, executor=executor)
        doc["eval"] = compare(result.original, result.tree, scenarios, **runs) if scenarios else []
    if args.report is not None:
        write_json(result.report, args.report)
    if args.format == "json":
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
    else:
        sys.stdout.write(fix_text(result, doc, tree=args.tree, output=args.output, show=args.show))
    if specs.selection.only:
        skipped = specs.selection.not_checked(tree.schema.name)
        print(f"shipped specs NOT checked: {', '.join(skipped) or 'none'} (--only-spec)")
    return result.exit_code
