"""``simtest``: property search in drawn worlds; ``replay``: witnesses as physical scenes."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._io import atomic_write_text, file_sha256
from ..exceptions import ExitCode, InputError

# Listed here, not imported: registering a command must not import the sim extra.
# tests/test_simtest_cli.py checks the list against xain_verify.simtest.PROPERTIES.
_PROPERTY_NAMES = ("no-collision", "no-freeze", "no-oscillation", "reaches-goal")


def register(sub) -> None:
    p = sub.add_parser(
        "simtest",
        help="search simulated worlds for an episode that breaks a property, and shrink it",
        description="Draw worlds with hypothesis (random walled arenas, or a scenario's random "
        "parts with --scenario), run POLICY in each, and check episode properties. On a "
        "failure, hypothesis shrinks the world to a minimal one, which is written under "
        "--out as a scenario file (re-run it with `xain-verify eval POLICY --scenario "
        "FILE`) with a trajectory plot. The example database under --out makes a rerun "
        "try the last failure first. POLICY is a tree .json, an expert .zip or 'baseline'.",
        epilog="Properties are defined in xain_verify.simtest.PROPERTIES. "
        "Exit codes: 0 nothing failed, 1 a property failed, 2 bad input.",
    )
    p.add_argument("policy", help="tree .json, expert .zip, or 'baseline'")
    p.add_argument(
        "--property",
        action="append",
        choices=_PROPERTY_NAMES,
        metavar="P",
        help=f"property to check (repeatable; default all: {', '.join(_PROPERTY_NAMES)})",
    )
    p.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        help="draw the random parts of this scenario (e.g. utrap, stage3, a .toml); "
        "default: random walled 8 x 8 m arenas",
    )
    p.add_argument("--examples", type=int, default=100, help="worlds to draw (default 100)")
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    p.add_argument(
        "--out", type=Path, default=Path("simtest-out"), help="output folder (default simtest-out)"
    )
    p.add_argument("--jobs", type=int, default=1, help="episode processes (default 1)")
    p.add_argument("--backend", choices=["fast", "pybullet"], default="fast")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_simtest)


def _simtest(args) -> ExitCode:
    from ..model import load_schema
    from ..sim._render import plot_trajectories
    from ..sim.evaluate import load_policy
    from ..simtest import search
    from ..simtest.strategies import InvalidArgument, scenario_worlds, worlds

    if args.examples < 1:
        raise InputError(f"--examples must be at least 1, got {args.examples}")
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError("--out exists and is not a folder", path=args.out)
    policy = load_policy(args.policy)
    try:
        strategy = worlds() if args.scenario is None else scenario_worlds(args.scenario)
    except InvalidArgument as exc:
        raise InputError(str(exc)) from None
    names = args.property or []
    where = "random arenas" if args.scenario is None else f"scenario {args.scenario}"
    ident = args.policy if args.policy == "baseline" else file_sha256(args.policy)
    key = f"{ident}|{where}|{','.join(names)}".encode()
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"simtest {args.policy}: {args.examples} worlds ({where}), seed {args.seed}")
    result = search(
        policy,
        strategy,
        properties=names,
        examples=args.examples,
        seed=args.seed,
        database=args.out / "hypothesis",
        jobs=args.jobs,
        backend=args.backend,
        key=key,
        progress=not args.no_progress,
    )
    for name, n in result.failing.items():
        print(f"  {name:15s} {n} of {result.examples} worlds fail")
    doc = {
        "policy": args.policy,
        "worlds": where,
        "seed": args.seed,
        "examples": result.examples,
        "failing": result.failing,
        "time_s": result.time_s,
    }
    if result.property is None:
        print("PASS: no world breaks a property")
        atomic_write_text(args.out / "report.json", json.dumps(doc, indent=1) + "\n")
        return ExitCode.OK
    w, first = result.world, result.first_world
    stem = result.property
    toml_path, png_path = args.out / f"{stem}.toml", args.out / f"{stem}.png"
    header = (
        f"# xain-verify simtest: {os.path.basename(args.policy)} breaks {stem}: "
        f"{result.reason}\n# re-run: xain-verify eval {args.policy} --scenario {toml_path} "
        "--episodes 1\n"
    )
    atomic_write_text(toml_path, header + w.to_toml())
    plot_trajectories(
        png_path,
        scenario=w.to_scenario(),
        layouts=[result.layout],
        trajectories=[result.trajectory],
        schema=load_schema("crowdnav"),
        title=f"{os.path.basename(args.policy)}: {stem}: {result.reason}",
    )
    doc.update(
        property=stem,
        reason=result.reason,
        scenario=str(toml_path),
        plot=str(png_path),
        shrunk={"obstacles": w.n_obstacles, "pedestrians": w.n_pedestrians},
        first={"obstacles": first.n_obstacles, "pedestrians": first.n_pedestrians},
        shrink_episodes=result.shrink_episodes,
        event=result.trajectory.event,
        steps=result.trajectory.steps,
    )
    atomic_write_text(args.out / "report.json", json.dumps(doc, indent=1) + "\n")
    print(f"FAIL {stem}: {result.reason}")
    print(
        f"  shrunk world: {w.n_obstacles} obstacles, {w.n_pedestrians} pedestrians "
        f"(first failure: {first.n_obstacles} obstacles, {first.n_pedestrians} pedestrians; "
        f"{result.shrink_episodes} episodes of shrinking)"
    )
    print(f"  scenario: {toml_path}")
    print(f"  plot: {png_path}")
    print(f"  re-run: xain-verify eval {args.policy} --scenario {toml_path} --episodes 1")
    return ExitCode.VIOLATED
