"""``import``, ``show`` and ``export``: moving trees in and out of the toolkit."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._io import atomic_write_bytes, atomic_write_text, check_output_path, file_sha256, printable
from ..exceptions import ExitCode, InputError
from ..model import TreePolicy, load_schema
from . import _deploy, int_option


def register(sub) -> None:
    p = sub.add_parser(
        "import",
        help="convert a scikit-learn DecisionTreeClassifier into a tree file",
        description="Convert a fitted scikit-learn DecisionTreeClassifier (.skops; "
        ".joblib/.pkl only with --trust-pickle) into an xain-tree JSON file.",
    )
    p.add_argument("model", type=Path, help="the model file")
    p.add_argument("-s", "--schema", required=True, help="schema name (e.g. crowdnav) or file")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="tree file to write")
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="allow joblib/pickle model files (they run code when loaded)",
    )
    p.set_defaults(func=_import)

    p = sub.add_parser(
        "show",
        help="summarise a tree file",
        description="Print a tree's size, depth, action histogram and provenance.",
    )
    p.add_argument("tree", type=Path)
    _schema_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_show)

    p = sub.add_parser(
        "export",
        help="export a tree as text, Graphviz DOT, a scikit-learn model, C or ONNX",
        description="Export a tree file. text: indented rules with feature and action "
        "names; dot: Graphviz (render with `dot -Tpng`); sklearn: a .skops "
        "DecisionTreeClassifier that predicts identically (needs --output); c: a C99 "
        "header defining int xain_policy(const float obs[N]); onnx: an ONNX model "
        "(needs --output). c and onnx route exactly like the tree: check with verify-export.",
    )
    p.add_argument("tree", type=Path)
    _schema_option(p)
    p.add_argument(
        "--to", choices=["text", "dot", "svg", "sklearn", *_deploy.FORMATS], default="text"
    )
    p.add_argument(
        "-o", "--output", metavar="FILE", help="file to write (default: standard output)"
    )
    p.add_argument(
        "--decimals",
        type=int_option(low=0, high=17),
        metavar="N",
        help="round thresholds in text output to N (0-17) decimals (default: exact values)",
    )
    _view_options(p)
    _deploy.add_export_options(p)
    p.set_defaults(func=_export)


def _view_options(p) -> None:
    """``--leaf``, ``--max-depth``, ``--around``, ``--radius``: which part dot/svg draw."""
    g = p.add_argument_group("views (dot and svg)")
    g.add_argument(
        "--leaf", type=int_option(low=0), metavar="N", help="the path to node N, siblings collapsed"
    )
    g.add_argument(
        "--max-depth",
        type=int_option(low=0),
        metavar="D",
        help="nodes down to depth D; deeper subtrees collapsed",
    )
    g.add_argument("--around", type=int_option(low=0), metavar="N", help="the nodes near node N")
    g.add_argument(
        "--radius",
        type=int_option(low=0, high=64),
        default=2,
        metavar="R",
        help="with --around: nodes within R edges (default 2)",
    )


#: ``--to svg`` of a larger tree with no view option draws the top levels only.
SVG_DEFAULT_DEPTH = 5
SVG_FULL_LEAVES = 64


def _schema_option(p) -> None:
    # The only way to a custom schema: a tree file names a registered schema, never a path.
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema for trees made over a schema file that is not shipped",
    )


def _schema_inputs(args) -> list[Path]:
    """The schema file an option names, as an input outputs must not overwrite."""
    text = getattr(args, "schema", None)
    return [Path(text)] if text and (Path(text).suffix or "/" in text) else []


def _load_tree(args) -> TreePolicy:
    return TreePolicy.load(args.tree, schema=args.schema)


def _import(args) -> ExitCode:
    from ..model import from_sklearn, load_sklearn_model

    output = check_output_path(args.output, inputs=[args.model, *_schema_inputs(args)])
    schema = load_schema(args.schema)
    model = load_sklearn_model(args.model, trust_pickle=args.trust_pickle)
    try:
        policy = from_sklearn(
            model,
            schema=schema,
            provenance={"model_file": args.model.name, "model_sha256": file_sha256(args.model)},
        )
    except InputError as exc:
        raise exc.located(path=args.model) from None
    policy.save(output)
    print(
        f"wrote {printable(output)}: {policy.node_count} nodes, {policy.n_leaves} leaves, "
        f"depth {policy.max_depth}, schema {printable(schema.name)}"
    )
    return ExitCode.OK


def summary(policy: TreePolicy) -> dict:
    """The facts ``show`` prints, as plain data."""
    return {
        "schema": policy.schema.name,
        "schema_hash": policy.schema.hash,
        "content_hash": policy.content_hash,
        "nodes": policy.node_count,
        "leaves": policy.n_leaves,
        "depth": policy.max_depth,
        "features_used": sorted(
            {policy.schema.feature_names[f] for f in policy.feature[~policy.is_leaf]}
        ),
        "actions": policy.action_histogram(),
        "provenance": policy.provenance,
    }


def _show(args) -> ExitCode:
    info = summary(_load_tree(args))
    if args.json:
        print(json.dumps(info, indent=2))  # ensure_ascii: control characters are escaped
        return ExitCode.OK
    # Every string from the file goes through printable: a crafted tree cannot
    # move the cursor or print a fake verdict.
    p = printable
    print(f"tree       {p(args.tree)}")
    print(f"schema     {p(info['schema'])} ({p(info['schema_hash'])})")
    print(f"content    {info['content_hash']}")
    print(f"nodes      {info['nodes']} ({info['leaves']} leaves), depth {info['depth']}")
    print(f"features   {len(info['features_used'])} used")
    print("actions    leaves per action:")
    width = max(len(p(a)) for a in info["actions"])
    for name, count in info["actions"].items():
        print(f"  {p(name):<{width}}  {count}")
    print("provenance")
    for key, value in info["provenance"].items():
        text = value if isinstance(value, str) else json.dumps(value)
        print(f"  {p(key)}: {p(text)}")
    return ExitCode.OK


def _draw(args, policy) -> str:
    from ..model import export_dot, export_svg, tree_view

    views = {"leaf": args.leaf, "max_depth": args.max_depth, "around": args.around}
    if args.to == "svg" and all(v is None for v in views.values()):
        if policy.n_leaves > SVG_FULL_LEAVES:
            views["max_depth"] = SVG_DEFAULT_DEPTH
            print(
                f"xain-verify export: {policy.node_count} nodes: drawing depth <= "
                f"{SVG_DEFAULT_DEPTH} (--max-depth D, --leaf N or --around N for another view)",
                file=sys.stderr,
            )
    view = tree_view(policy, **views, radius=args.radius)
    return (export_svg if args.to == "svg" else export_dot)(policy, view=view)


def _export(args) -> ExitCode:
    from ..model import export_text, to_sklearn

    _deploy.check_export_options(args)
    views = (args.leaf, args.max_depth, args.around)
    if args.to not in ("dot", "svg") and any(v is not None for v in views):
        raise InputError("--leaf, --max-depth and --around are views of --to dot or svg")
    output = None
    if args.output is not None:
        inputs = [args.tree, *_schema_inputs(args), *_deploy.export_inputs(args)]
        output = check_output_path(args.output, inputs=inputs)
    elif args.to == "sklearn":
        raise InputError("--to sklearn writes a binary .skops file", fix="give -o FILE.skops")
    policy = _load_tree(args)
    if args.to in _deploy.FORMATS:
        return _deploy.export(args, policy, output)
    if args.to == "sklearn":
        import skops.io as sio

        atomic_write_bytes(output, sio.dumps(to_sklearn(policy)))
        print(f"wrote {printable(output)}")
        return ExitCode.OK
    if args.to in ("dot", "svg"):
        text = _draw(args, policy)
    else:
        text = export_text(policy, decimals=args.decimals)
    if output is None:
        sys.stdout.write(text)
    else:
        atomic_write_text(output, text)
        print(f"wrote {printable(output)}")
    return ExitCode.OK
