"""``simtest``: property search in drawn worlds; ``replay``: witnesses as physical scenes."""

from __future__ import annotations

from pathlib import Path

from .._io import check_output_dir, document_roots
from .._limits import MAX_EPISODE_STEPS, MAX_EXAMPLES, MAX_NODES, MAX_SEED
from ..exceptions import ExitCode, InputError
from . import add_root_option, int_option
from ._execute import executor_from, executor_options
from ._gate import add_deployment_options, check_deployment, env_config

# Listed here, not imported: registering a command must not import the sim extra.
# tests/simtest/test_simtest_cli.py checks the list against xain_verify.simtest.PROPERTIES.
_PROPERTY_NAMES = ("no-collision", "no-freeze", "not-stuck", "no-oscillation", "reaches-goal")


def register(sub) -> None:
    _register_simtest(sub)
    _register_replay(sub)


def _register_simtest(sub) -> None:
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
    p.add_argument(
        "--examples",
        type=int_option(low=1, high=MAX_EXAMPLES),
        default=100,
        help=f"worlds to draw (default 100, at most {MAX_EXAMPLES:,})",
    )
    p.add_argument(
        "--seed",
        type=int_option(low=0, high=MAX_SEED),
        default=0,
        help="hypothesis seed (default 0)",
    )
    p.add_argument(
        "--out", type=Path, default=Path("simtest-out"), help="output folder (default simtest-out)"
    )
    p.add_argument("--backend", choices=["fast", "pybullet"], default="fast")
    executor_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_deployment_options(p, env_config=False)
    p.set_defaults(func=_simtest)


def _simtest(args) -> ExitCode:
    from ..simtest import save_search, search, search_key
    from ..simtest.strategies import InvalidArgument, scenario_worlds, worlds
    from ..train import load_policy, policy_data

    check_output_dir(args.out, option="--out")
    from ..sim import CrowdNavEnv

    policy = load_policy(args.policy, env=CrowdNavEnv)
    check_deployment(args, env_config(args, CrowdNavEnv)[0])  # the env's own defaults
    try:
        strategy = worlds() if args.scenario is None else scenario_worlds(args.scenario)
    except InvalidArgument as exc:
        raise InputError(str(exc)) from None
    names = args.property or []
    where = "random arenas" if args.scenario is None else f"scenario {args.scenario}"
    check_output_dir(args.out, option="--out", create=True)
    print(f"simtest {args.policy}: {args.examples} worlds ({where}), seed {args.seed}")
    with executor_from(args, progress=False if args.no_progress else None) as executor:
        result = search(
            policy_data(policy),
            strategy,
            properties=names,
            examples=args.examples,
            seed=args.seed,
            database=args.out / "hypothesis",
            executor=executor,
            backend=args.backend,
            key=search_key(args.policy, where, names),
            progress=not args.no_progress,
            journal=args.out / "batches.jsonl",
            resume=args.resume,
        )
    for name, n in result.failing.items():
        print(f"  {name:15s} {n} of {result.examples} worlds fail")
    doc = save_search(result, args.out, policy=args.policy, worlds=where, seed=args.seed)
    if result.property is None:
        print("PASS: no world breaks a property")
        return ExitCode.OK
    w, first = result.world, result.first_world
    print(f"FAIL {result.property}: {result.reason}")
    print(
        f"  shrunk world: {w.n_obstacles} obstacles, {w.n_pedestrians} pedestrians "
        f"(first failure: {first.n_obstacles} obstacles, {first.n_pedestrians} pedestrians; "
        f"{result.shrink_episodes} episodes of shrinking)"
    )
    print(f"  scenario: {doc['scenario']}")
    print(f"  plot: {doc['plot']}")
    print(f"  re-run: xain-verify eval {args.policy} --scenario {doc['scenario']} --episodes 1")
    return ExitCode.VIOLATED


def _register_replay(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="turn a check witness into a simulated scene and run the tree on from it",
        description="Build a pybullet scene whose lidar produces exactly a witness's three "
        "occupancy frames (thin pillars inside the occupied cells, frames sensed at the "
        "poses the previous action implies), with the goal at the witness's distance and "
        "bearing; check that the observation equals the witness and that the tree picks "
        "the reported action, then run on for N steps and report what happens. A witness "
        "no such scene can produce is reported as not realisable, with the reason; then "
        "its leaf is searched for a state that is (the witness's frame t, earlier frames as "
        "a still world shows them, the spec's condition true on it), and that state is "
        "replayed instead, said plainly (--exact: the witness only).",
        epilog="Exit codes: 0 the scene reproduces the witness and the tree picks the "
        "reported action (with --all: every witness does), 1 not realisable or not "
        "reproduced, 2 bad input.",
    )
    p.add_argument("tree", type=Path, help="the tree .json the report was made for")
    p.add_argument("--report", type=Path, required=True, help="JSON report of `check`")
    p.add_argument("--spec", help="only witnesses of this spec (its name in the report)")
    add_root_option(p, "report")
    index = int_option(low=0, high=MAX_NODES)
    p.add_argument("--index", type=index, default=0, help="which witness (default 0, the first)")
    p.add_argument(
        "--steps",
        type=int_option(low=1, high=MAX_EPISODE_STEPS),
        default=50,
        help=f"steps to run on (default 50, at most {MAX_EPISODE_STEPS})",
    )
    p.add_argument("--plot", type=Path, metavar="FILE", help="save a PNG of the scene and run")
    p.add_argument("--all", action="store_true", help="replay every witness; count realisable")
    save = "write each replay as DIR/SPEC-INDEX.json, for `xain-verify report --replay DIR`"
    p.add_argument("--save", type=Path, metavar="DIR", help=save)
    p.add_argument("--backend", choices=["pybullet", "fast"], default="pybullet")
    exact = "replay the witness itself only: no search of its leaf when it is not realisable"
    p.add_argument("--exact", action="store_true", help=exact)
    executor_options(p, resume=False)  # --all's witnesses (with --save: in this process)
    p.set_defaults(func=_replay)


def _replay(args) -> ExitCode:
    from .. import simtest
    from ..model import TreePolicy
    from ..report import save_replay

    tree = TreePolicy.load(args.tree)
    if args.save is not None:
        check_output_dir(args.save, option="--save", create=True, fix="choose another folder")
    treport, found = simtest.report_witnesses(
        args.report, tree, spec=args.spec, tree_path=args.tree
    )
    roots = document_roots(args.report, args.root)  # where the spec files it names may be
    spec_of = simtest.bound_specs(treport, tree.schema, roots=roots, report_path=args.report)
    conditions = {} if args.exact else {k: b and b.condition for k, b in spec_of.items()}
    how = dict(steps=args.steps, backend=args.backend)

    def run(name, k, v):
        condition = conditions.get(name)
        how["spec"] = spec_of.get(name)
        out = simtest.replay(tree, v.witness, v.action, leaf=v.leaf, condition=condition, **how)
        which = dict(tree=tree, spec=name, index=k, leaf=v.leaf, action=v.action)
        if args.save is not None:
            save_replay(args.save, out, **which, bound=spec_of.get(name))
        return out, which

    if args.all:
        if args.plot is not None:
            raise InputError("--plot needs a single witness", fix="drop --all or --plot")
        if args.save is None:
            with executor_from(args) as executor:
                summaries = simtest.replay_witnesses(
                    tree, treport, found, **how, exact=args.exact, executor=executor
                )
        else:  # the records need the whole replay: in this process
            summaries = [simtest.replay_summary(run(name, k, v)[0]) for name, k, v in found]
        count = simtest.ReplayCount()
        for (name, k, v), summary in zip(found, summaries, strict=True):
            count.add(summary)
            print(f"{name} #{k} (leaf {v.leaf}, {v.action}): {simtest.replay_outcome(summary)}")
        print(count.summary())
        return ExitCode.OK if count.reproduced == count.total else ExitCode.VIOLATED
    if not 0 <= args.index < len(found):
        raise InputError(
            f"--index {args.index} is out of range: the report has {len(found)} witness(es)"
        )
    name, k, v = found[args.index]
    print(f"witness {k} of {name} (leaf {v.leaf}, action {v.action}): {treport.nonzero(v.witness)}")
    out, which = run(name, k, v)
    if not out["realisable"]:
        print(f"not realisable: {out['reason']}")
        if not args.exact and conditions.get(name) is None:
            print(
                f"(its leaf was not searched: the spec file the report names for {name} "
                "is gone or has changed since)"
            )
        return ExitCode.VIOLATED
    if out["searched"]:
        print(f"the witness is not realisable: {out['witness_reason']}")
        print(
            f"replaying instead a state of leaf {v.leaf} on which {name}'s condition holds: "
            f"{treport.nonzero(out['state'])}"
        )
    print(f"scene ({args.backend}): {out['realisation'].describe(tree.schema)}")
    what = "the searched state" if out["searched"] else "the witness"
    if out["observation_equal"]:
        print(f"observation equals {what} cell for cell")
    else:
        print(f"observation differs from {what} in {', '.join(out['mismatch'])}")
    same = out["action"] == v.action
    print(f"the tree picks {out['action']}" + (", as reported" if same else f", not {v.action}"))
    print(f"then: the robot {out['consequence']}")
    if not simtest.reproduced(out):
        print(simtest.replay_outcome(simtest.replay_summary(out)))
    if args.plot is not None:
        from ..report import replay_record

        steps = replay_record(out, **which, bound=spec_of.get(name))["forbidden_steps"]
        title = f"{name} witness {k}: {out['consequence']}"
        simtest.plot_replay(args.plot, tree, out, title=title, highlight=steps)
        print(f"plot: {args.plot}")
    return ExitCode.OK if simtest.reproduced(out) else ExitCode.VIOLATED
