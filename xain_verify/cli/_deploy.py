"""``export --to c|onnx`` and ``verify-export``: the artifacts a robot runs, tied to the tree.

The library (:mod:`xain_verify.deploy`) makes and checks the artifacts; this
module parses options and prints.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .._io import atomic_write_bytes, atomic_write_text, printable
from ..exceptions import ExitCode, InputError
from . import int_option

#: `export --to` formats this module writes.
FORMATS = ("c", "onnx")


def add_export_options(p) -> None:
    """The options ``export`` takes for ``--to c`` and ``--to onnx``."""
    p.add_argument(
        "--certificate",
        type=Path,
        metavar="CERT",
        help="c/onnx: bind the export to this certificate of the tree (its hash is recorded)",
    )
    p.add_argument(
        "--c-style",
        choices=["walk", "nested"],
        default=None,
        help="c: nested if-else (default, the faster on the shipped trees) or a branch-free, constant-time table walk",
    )


def export_inputs(args) -> list[Path]:
    """Inputs an export's output must not overwrite, besides the tree and the schema."""
    return [args.certificate] if getattr(args, "certificate", None) else []


def check_export_options(args) -> None:
    """Usage errors of the c/onnx options, before any work."""
    if args.to not in FORMATS and args.certificate is not None:
        raise InputError("--certificate applies to --to c and --to onnx only")
    if args.to != "c" and args.c_style is not None:
        raise InputError("--c-style applies to --to c only")
    if args.to == "onnx" and args.output is None:
        raise InputError("--to onnx writes a binary model", fix="give -o FILE.onnx")


def export(args, policy, output) -> ExitCode:
    """Write the C header or ONNX model of ``policy`` (to stdout for a header without -o)."""
    from ..deploy import export_c, export_onnx

    if args.to == "onnx":
        atomic_write_bytes(output, export_onnx(policy, certificate=args.certificate))
    else:
        text = export_c(policy, certificate=args.certificate, style=args.c_style or "nested")
        if output is None:
            sys.stdout.write(text)
            return ExitCode.OK
        atomic_write_text(output, text)
    bound = f", bound to {printable(args.certificate)}" if args.certificate else ""
    print(f"wrote {printable(output)}: {policy.node_count} nodes, {policy.content_hash}{bound}")
    return ExitCode.OK


def register(sub) -> None:
    p = sub.add_parser(
        "verify-export",
        help="check that a C header or ONNX model routes exactly like a tree",
        description="Read ARTIFACT (written by `export --to c|onnx`) back into node arrays and "
        "compare them with TREE node by node, check the tree, schema and certificate hashes "
        "it records, and run it (the header compiled by $CC or cc, the model in onnxruntime) "
        "on a state inside every leaf, both float32 neighbours of every threshold and random "
        "states. Exit 0 only if all agree, 1 if anything differs (each difference named), "
        "2 for a file that is not an export or a certificate of another tree.",
    )
    p.add_argument("artifact", type=Path, help="the .h or .onnx file")
    p.add_argument("tree", type=Path, help="the tree file it should be an export of")
    p.add_argument(
        "--certificate", type=Path, metavar="CERT", help="the certificate it should be bound to"
    )
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema for trees over a schema file that is not shipped",
    )
    p.add_argument(
        "--random",
        type=int_option(low=0, high=10_000_000),
        default=100_000,
        metavar="N",
        help="random domain states to run besides the leaf and threshold states (default 100,000)",
    )
    p.add_argument("--seed", type=int_option(low=0, high=2**32 - 1), default=0, metavar="K")
    p.set_defaults(func=_verify_export)


def _verify_export(args) -> ExitCode:
    from ..deploy import verify_export
    from ..model import TreePolicy

    tree = TreePolicy.load(args.tree, schema=args.schema)
    result = verify_export(
        args.artifact, tree, certificate=args.certificate, n_random=args.random, seed=args.seed
    )
    ident = result.identity
    kind = "C header" if result.kind == "c" else "ONNX model"
    style = f" ({result.style})" if result.style else ""
    print(
        f"artifact     {printable(args.artifact)}: {kind}{style}, xain-verify {printable(ident.tool_version)}"
    )
    print(f"tree         {printable(ident.tree_hash)}")
    print(f"schema       {printable(ident.schema_name)} {printable(ident.schema_hash)}")
    cert = ident.certificate_hash or "none"
    checked = " (checked)" if args.certificate else ""
    print(f"certificate  {printable(cert)}{checked}")
    if result.states:
        counts = ", ".join(f"{v:,} {k}" for k, v in result.states.items())
        print(
            f"ran          {printable(result.runner)} on {sum(result.states.values()):,} states ({counts})"
        )
    for line in result.warnings:
        print(f"warning: {printable(line)}")
    if result.verified:
        print(f"verified: {printable(args.artifact)} routes exactly like {printable(args.tree)}")
        return ExitCode.OK
    for line in result.changes:
        print(f"differs: {printable(line)}")
    print(
        f"NOT verified: {printable(args.artifact)} is not an export of {printable(args.tree)} as given"
    )
    return ExitCode.VIOLATED
