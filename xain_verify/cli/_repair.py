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
from ._check import _parse_params, _spec_files, add_spec_options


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
    p.add_argument(
        "--report", type=Path, metavar="FILE", help="write the final check's JSON report"
    )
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
        help="at most F times the input's nodes: leaves whose exact patch does not fit are "
        "relabelled whole where one action suits every spec on them (z3 Optimize, fewest "
        "such leaves); still too large exits 1",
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
    g.add_argument(
        "--window",
        type=int_option(low=1, high=1000),
        default=5,
        metavar="L",
        help="history length (5)",
    )
    g.add_argument(
        "--whole-leaves",
        action="store_true",
        help="slow every flagged leaf whole, never split (the paper's z)",
    )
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
    from ..sim import load_scenario

    if not args.scenario:
        raise InputError("--oscillation needs a --scenario", fix="e.g. --scenario stage5")
    from ..sim.metrics import DITHER_MIN_REVERSALS, OSCILLATION_WINDOW

    # The shortest history a flagged pattern fits in: five steps, or a dither's turns.
    shortest = OSCILLATION_WINDOW if args.detector != "dither" else DITHER_MIN_REVERSALS + 1
    if args.window < shortest:
        raise InputError(
            f"--window {args.window} is too short for the {args.detector} detector",
            fix=f"use --window {shortest} or more",
        )
    out = []
    for name in args.scenario:
        s = load_scenario(name)
        if s.heldout:
            raise InputError(
                f"--scenario {name}: a held-out world",
                fix="observe the tree on training worlds (stage1..stage5) so the held-out "
                "suite stays unseen",
            )
        out.append(s)
    return out


def _fix(args) -> ExitCode:
    from ..model import TreePolicy
    from ..repair import fix, fix_oscillation
    from ..verify import ParameterError, certificate, write_json

    params, written = _parse_params(args.param)
    # Outputs are checked before any work: never an input (the tree, a spec file), never
    # each other.
    inputs = [args.tree, *_spec_files(args)]
    for option in ("-o", "--certificate", "--report"):
        path = {"-o": args.output, "--certificate": args.certificate, "--report": args.report}[
            option
        ]
        if path is not None:
            check_output_path(path, inputs=inputs, option=option)
            inputs.append(path)
    observe = _oscillation_scenarios(args)
    tree = TreePolicy.load(args.tree, schema=args.schema)
    scenarios = []
    if args.eval:
        from ..sim import load_scenario

        scenarios = [load_scenario(s) for s in args.eval]
    try:
        if args.oscillation:
            result = fix_oscillation(
                tree,
                scenarios=observe,
                episodes=args.episodes,
                window=args.window,
                z=args.whole_leaves,
                seed=args.seed,
                detector=args.detector,
                specs=args.spec,
                params=params,
                timeout=args.timeout,
                split_moving=args.split_moving,
            )
        else:
            result = fix(
                tree,
                args.spec,
                params=params,
                timeout=args.timeout,
                split_moving=args.split_moving,
                max_growth=args.max_growth,
            )
    except ParameterError as exc:
        raise InputError(exc.problem, where=f"--param {written[exc.key]}", fix=exc.fix) from None

    doc = _result_dict(result, args)
    evals = []
    if result.exit_code == ExitCode.OK:
        result.tree.save(args.output)
        if args.certificate is not None:
            atomic_write_text(
                args.certificate, json.dumps(certificate(result.report), indent=1) + "\n"
            )
        if scenarios:
            from ..repair import compare

            evals = compare(
                result.original, result.tree, scenarios, episodes=args.episodes, seed=args.seed
            )
        doc["eval"] = evals
    if args.report is not None:
        write_json(result.report, args.report)
    if args.format == "json":
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
    else:
        sys.stdout.write(_text(result, args, doc))
    return result.exit_code


def _result_dict(result, args) -> dict:
    tr = result.report.trees[0]
    doc = {
        "tree": str(args.tree),
        "output": str(args.output) if result.exit_code == ExitCode.OK else None,
        "exit_code": int(result.exit_code),
        "verdict": "certified" if result.exit_code == ExitCode.OK else tr.verdict,
        "rounds": result.rounds,
        "time_s": result.time_s,
        "parent_hash": result.original.content_hash,
        "content_hash": result.tree.content_hash,
        "summary": {**result.summary, "line": result.summary_line},
        "specs": [r.name for r in tr.results],
        "changes": result.changes,
        "check": result.report.to_dict(),
    }
    if getattr(result, "oscillation", None) is not None:
        doc["oscillation"] = result.oscillation
    if result.conflict is not None:
        c = result.conflict
        doc["conflict"] = {
            "kind": c.kind,
            "reason": c.reason,
            "leaf": c.leaf,
            "specs": list(c.specs),
            "forbidders": c.forbidders,
            "leaves": list(c.leaves),
            "witness": None if c.witness is None else c.witness.tolist(),
            "nonzero": None if c.witness is None else _nonzero(result.tree.schema, c.witness),
        }
    return doc


def _nonzero(schema, x) -> dict:
    grid = schema.grid.offset if schema.grid is not None else schema.n_features
    names = schema.feature_names
    return {
        names[i]: float(v) for i, v in enumerate(x.tolist()) if i < grid or (v != 0 and i >= grid)
    }


def _text(result, args, doc) -> str:
    from ..sim.metrics import format_table

    tr = result.report.trees[0]
    names = ", ".join(r.name for r in tr.results)
    lines = []
    if result.exit_code == ExitCode.OK:
        lines.append(
            f"{args.tree} -> {args.output}: certified against {names} "
            f"({result.rounds} rounds, {result.time_s:.2f} s)"
        )
    else:
        verdict = doc["verdict"]
        lines.append(
            f"{args.tree}: not repaired ({verdict}, exit {int(result.exit_code)}); no tree written"
        )
    lines.append(result.summary_line)
    if "oscillation" in doc:
        o = doc["oscillation"]
        lines.append(
            f"oscillation: {len(o['flagged'])} leaves flagged by {o['detector']} (L={o['window']}) "
            f"in {o['episodes']} episodes x {', '.join(o['scenarios'])} ({o['steps']} steps); "
            f"{len(o['skipped'])} left alone (why: --format json)"
        )
    by_spec: dict[str, list] = {}
    for c in result.changes:
        for spec in c["specs"]:
            by_spec.setdefault(spec, []).append(c)
    for spec, cs in sorted(by_spec.items()):
        how = {k: sum(c["how"] == k for c in cs) for k in ("split", "shared", "whole leaf")}
        approx = sum(any(a.startswith(f"{spec}:") for a in c["decided_over_box"]) for c in cs)
        lines.append(
            f"  {spec}: {len(cs)} leaves rewritten ({how['split']} split, {how['shared']} "
            f"sharing a patch, {how['whole leaf']} whole leaf; {approx} partly decided over "
            "the box)"
        )
    for c in result.changes[: args.show]:
        new = c["new"] if isinstance(c["new"], str) else f"subtree ({_actions(c['new'])})"
        lines.append(f"    leaf {c['leaf']} [{', '.join(c['rules'])}]: {c['old_action']} -> {new}")
        for a in c["decided_over_box"]:
            lines.append(f"      decided over the box: {a}")
    if len(result.changes) > args.show:
        lines.append(f"    ... {len(result.changes) - args.show} more (--format json lists all)")
    if result.conflict is not None:
        c = doc["conflict"]
        label = "conflict" if c["kind"] == "conflict" else c["kind"]
        lines.append(f"{label} at leaf {c['leaf']}: {c['reason']}")
        if c["leaves"]:
            lines.append(f"  leaves still violating: {', '.join(map(str, c['leaves'][:20]))}")
        if c["nonzero"] is not None:
            shown = ", ".join(f"{k}={v:g}" for k, v in c["nonzero"].items())
            lines.append(f"  witness (non-grid features and occupied cells): {shown}")
    elif result.exit_code != ExitCode.OK:
        for r in tr.results:
            if r.violations or r.undecided:
                lines.append(
                    f"  {r.name}: {len(r.violations)} violating, {len(r.undecided)} undecided "
                    "leaves remain"
                )
    for e in doc.get("eval", []):
        held = " (held out)" if e["heldout"] else ""
        lines.append(
            f"eval {e['scenario']}{held}, {e['episodes']} episodes, seeds "
            f"{e['seed']}..{e['seed'] + e['episodes'] - 1}, same seeds for both trees:"
        )
        lines.append(format_table({"original": e["original"], "fixed": e["fixed"]}))
        for w in e["worse"]:
            lines.append(f"WORSE after repair on {e['scenario']}: {w}")
    return "\n".join(lines) + "\n"


def _actions(sub) -> str:
    out: list[str] = []

    def walk(n):
        if isinstance(n, str):
            if n not in out:
                out.append(n)
        else:
            walk(n["left"])
            walk(n["right"])

    walk(sub)
    return ", ".join(out)
