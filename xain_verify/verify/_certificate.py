"""Certificates: written for a report whose every spec is certified, re-verified later.

The format (``xain-certificate``, version 2) is documented in ``specs/README.md``.
:func:`verify_certificate` recomputes what a certificate claims: the tree's
content hash, every spec file's hash, the effective parameters, and then the
check itself. Tool and solver versions that differ are reported as warnings
(errors with ``strict``).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._io import document_roots, named_file, read_json
from .._limits import MAX_CERTIFICATE_BYTES
from ..exceptions import ExitCode, InputError
from ._report import Report, _tree_identity, versions

__all__ = [
    "CERTIFICATE_FORMAT",
    "CERTIFICATE_VERSION",
    "CertificateCheck",
    "certificate",
    "load_certificate",
    "verify_certificate",
]

CERTIFICATE_FORMAT = "xain-certificate"
#: Version 2 adds ``non_vacuous`` per spec; version 1 is still read.
CERTIFICATE_VERSION = 2
#: Largest certificate file read (one is a few kB per tree).


def certificate(report: Report, *, cross_check=None) -> dict:
    """The certificate document; only for a report whose every spec is certified.

    Each spec records ``non_vacuous``: true when its condition was shown
    satisfiable over the schema's domain with a non-empty forbidden set (so the
    certificate says something), null when that check was undecided.
    ``solvers`` lists the solvers that decided or re-decided the leaves, with
    their versions: z3 (with the interval engine), and the second solver of a
    passed :func:`~xain_verify.verify._crosscheck.cross_check`, which must agree.
    """
    if report.verdict != "certified":
        raise ValueError("a certificate needs every spec certified")
    if cross_check is not None and not cross_check.agreed:
        raise ValueError("a certificate needs the cross-check to agree on every leaf")
    solvers = [{"name": "z3", "version": versions()["z3"], "role": "decided"}]
    if cross_check is not None:
        solvers.append(
            {**cross_check.to_dict(), "name": cross_check.solver, "role": "re-decided every leaf"}
        )
    return {
        "format": CERTIFICATE_FORMAT,
        "format_version": CERTIFICATE_VERSION,
        "statement": "every leaf query (leaf box, schema domain, spec condition, forbidden "
        "action) was answered UNSAT: no state of the domain makes the tree take a "
        "forbidden action in a state satisfying the condition",
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions(),
        "solvers": solvers,
        "time_s": report.time_s,
        "trees": [
            {
                **_tree_identity(t),
                "specs": [
                    {
                        "name": r.name,
                        "path": r.path,
                        "file_hash": r.file_hash,
                        "parameters": r.parameters,
                        "solver_only": r.solver_only,
                        "non_vacuous": r.non_vacuous,
                        "queries": {
                            "leaves": r.leaves,
                            "unreachable": r.unreachable,
                            "allowed_action": r.allowed,
                            "inherited": r.inherited,
                            "by_intervals": r.by_intervals,
                            "z3": r.z3_queries,
                            "unsat": r.leaves,
                        },
                        "time_s": r.time_s,
                    }
                    for r in t.results
                ],
            }
            for t in report.trees
        ],
    }


def load_certificate(path: str | os.PathLike[str]) -> dict:
    """Read and check a certificate file (versions 1 and 2); errors name the place.

    Raises
    ------
    InputError
        A file that cannot be read, is too large, is not JSON (a truncated file),
        or is not a certificate of a known version.
    """
    doc = read_json(path, kind="certificate", max_bytes=MAX_CERTIFICATE_BYTES)

    def bad(where: str, problem: str) -> InputError:
        return InputError(problem, path=path, where=where or None)

    if not isinstance(doc, dict) or doc.get("format") != CERTIFICATE_FORMAT:
        raise bad("format", f"not a certificate (format {CERTIFICATE_FORMAT!r} expected)")
    version = doc.get("format_version")
    if version not in (1, 2) or isinstance(version, bool):
        raise bad(
            "format_version",
            f"unknown certificate format version {version!r}; this xain-verify reads 1 and 2",
        )
    if not isinstance(doc.get("versions"), dict):
        raise bad("versions", "expected an object")
    trees = doc.get("trees")
    if not isinstance(trees, list) or not trees:
        raise bad("trees", "expected a non-empty list")
    for i, t in enumerate(trees):
        w = f"trees[{i}]"
        if not isinstance(t, dict):
            raise bad(w, "expected an object")
        for key in ("content_hash", "schema", "schema_hash"):
            if not isinstance(t.get(key), str):
                raise bad(f"{w}.{key}", "expected a string")
        if t.get("path") is not None and not isinstance(t["path"], str):
            raise bad(f"{w}.path", "expected a string or null")
        specs = t.get("specs")
        if not isinstance(specs, list) or not specs:
            raise bad(f"{w}.specs", "expected a non-empty list")
        for j, s in enumerate(specs):
            ws = f"{w}.specs[{j}]"
            if not isinstance(s, dict):
                raise bad(ws, "expected an object")
            for key in ("name", "path", "file_hash"):
                if not isinstance(s.get(key), str):
                    raise bad(f"{ws}.{key}", "expected a string")
            if not isinstance(s.get("parameters"), dict):
                raise bad(f"{ws}.parameters", "expected an object")
            if not isinstance(s.get("solver_only", False), bool):
                raise bad(f"{ws}.solver_only", "expected true or false")
    return doc


@dataclass
class CertificateCheck:
    """The outcome of :func:`verify_certificate`.

    Attributes
    ----------
    changes : list of str
        What differs from the certificate: the tree, a spec file, a parameter;
        the tool or solver version too when ``strict``.
    warnings : list of str
        Version differences when not ``strict``.
    report : Report or None
        The re-run check (None when a tree or spec changed: nothing to re-run).
    """

    changes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    report: Report | None = None
    cross_check: object = None

    @property
    def verified(self) -> bool:
        agreed = self.cross_check is None or self.cross_check.agreed
        return (
            agreed
            and not self.changes
            and self.report is not None
            and self.report.verdict == "certified"
        )

    @property
    def exit_code(self) -> ExitCode:
        """0 when everything matches and still holds, 1 otherwise (3 if the re-check is
        undecided or a cross-check disagrees)."""
        if self.verified:
            return ExitCode.OK
        if self.cross_check is not None and not self.cross_check.agreed and not self.changes:
            return ExitCode.UNDECIDED
        if not self.changes and self.report is not None and self.report.verdict == "undecided":
            return ExitCode.UNDECIDED
        return ExitCode.VIOLATED


def verify_certificate(
    cert: str | os.PathLike[str],
    tree=None,
    *,
    specs_dir: str | os.PathLike[str] | None = None,
    strict: bool = False,
    timeout: float | None = 10.0,
    schema=None,
    cross_check: str | None = None,
    root=None,
) -> CertificateCheck:
    """Re-verify a certificate: same tree, same spec files and parameters, still certified.

    Parameters
    ----------
    cert : path
        The certificate file.
    tree : path, optional
        The tree to verify it for. Default: the path the certificate records
        (relative paths are taken from the current folder, as ``check`` wrote
        them). A tree given here must be the certified one (same content hash),
        else the certificate is the wrong one: an error. A tree found at the
        recorded path that differs is a change.
    specs_dir : path, optional
        Where to find the spec files (by their recorded file names). Default:
        the recorded path, else the shipped spec of that name.
    strict : bool, default=False
        Count different xain-verify or z3 versions as changes, not warnings.
    timeout : float or None
        z3 timeout per query for the re-check.
    schema : str or path, optional
        Schema for trees over a schema file that is not shipped.
    cross_check : {"cvc5"}, optional
        Re-decide every leaf of the re-check with this second solver
        (:attr:`CertificateCheck.cross_check`); a disagreement fails (exit 3).
        A different version than the certificate records is a warning (a
        change with ``strict``).
    root : path or sequence of paths, optional
        Where the files the certificate names (its tree and spec paths) may be
        opened; default: the certificate's folder. The installed package is
        always allowed; anything else is refused (``_io.named_file``).

    Raises
    ------
    InputError
        A certificate that does not load; a tree given that is not the
        certified one; a certificate for several trees with ``tree`` given and
        none matching; a spec file that cannot be found or does not load.
    """
    from ..model import TreePolicy
    from ._check import check
    from ._spec import available_specs, load_spec
    from ._spec import specs_dir as shipped_dir

    if cross_check is not None:
        from ._crosscheck import require_solver

        require_solver(cross_check)  # not installed: InputError before any work
    doc = load_certificate(cert)
    roots = document_roots(cert, root)
    out = CertificateCheck()
    entries = doc["trees"]
    if tree is not None:
        loaded = TreePolicy.load(tree, schema=schema)
        match = [t for t in entries if t["content_hash"] == loaded.content_hash]
        if not match:
            raise InputError(
                f"this certificate is for {_hashes(entries)}, not for {tree} "
                f"({loaded.content_hash[:19]})",
                path=cert,
                fix="give the certified tree, or check this one and write a new certificate",
            )
        pairs = [(entries.index(match[0]), match[0], loaded, os.fspath(tree))]
    else:
        pairs = []
        for i, t in enumerate(entries):
            if not t.get("path"):
                raise InputError(
                    "the certificate records no tree path", path=cert, where=f"trees[{i}]",
                    fix="give the tree: verify-certificate CERT TREE",
                )  # fmt: skip
            named_file(t["path"], roots=roots, kind="tree", document=cert, where=f"trees[{i}].path")
            current = TreePolicy.load(t["path"], schema=schema)
            if current.content_hash != t["content_hash"]:
                out.changes.append(
                    f"tree {t['path']} changed: {current.content_hash[:19]}, certified "
                    f"{t['content_hash'][:19]}"
                )
            pairs.append((i, t, current, t["path"]))
    now = versions()
    for key in ("xain_verify", "z3"):
        was = doc["versions"].get(key)
        if was != now[key]:
            note = f"{key} version {now[key]}, certified with {was}"
            (out.changes if strict else out.warnings).append(note)
    if cross_check is not None:
        recorded = {s.get("name"): s.get("version") for s in doc.get("solvers") or []
                    if isinstance(s, dict)}  # fmt: skip
        now_v = require_solver(cross_check)
        if cross_check in recorded and recorded[cross_check] != now_v:
            note = f"{cross_check} version {now_v}, cross-checked with {recorded[cross_check]}"
            (out.changes if strict else out.warnings).append(note)
    shipped = set(available_specs())
    for i, entry, loaded, tree_path in pairs:
        if loaded.schema.hash != entry["schema_hash"]:
            out.changes.append(
                f"schema {loaded.schema.name!r} of {tree_path} changed: "
                f"{loaded.schema.hash[:19]}, certified {entry['schema_hash'][:19]}"
            )
        specs = []
        for j, s in enumerate(entry["specs"]):
            path = _spec_path(s, specs_dir, shipped, shipped_dir())
            if path is None:
                raise InputError(
                    f"spec file {Path(s['path']).name} of spec {s['name']!r} not found",
                    path=cert,
                    where=f"trees[{i}].specs[{j}].path",
                    fix="pass --specs DIR, the folder that holds it",
                )
            if specs_dir is None:  # a file the certificate names, not one the user gave
                named_file(
                    path,
                    roots=roots,
                    kind="spec",
                    document=cert,
                    where=f"trees[{i}].specs[{j}].path",
                )
            spec = load_spec(path)
            if spec.file_hash != s["file_hash"]:
                out.changes.append(
                    f"spec file {path} changed: {spec.file_hash[:19]}, certified "
                    f"{s['file_hash'][:19]}"
                )
                continue
            try:
                spec = load_spec(path, params=s["parameters"])
            except InputError as exc:
                out.changes.append(f"parameters of spec {s['name']!r}: {exc.problem}")
                continue
            if spec.parameters != s["parameters"]:
                out.changes.append(
                    f"parameters of spec {s['name']!r} are {spec.parameters}, certified "
                    f"{s['parameters']}"
                )
                continue
            specs.append((spec, bool(s.get("solver_only", False))))
        if out.changes:
            continue
        for solver_only in sorted({so for _, so in specs}):
            chosen = [sp for sp, so in specs if so == solver_only]
            report = check(
                loaded, chosen, timeout=timeout, solver_only=solver_only, paths=[tree_path]
            )
            out.report = report if out.report is None else _merge(out.report, report)
    if out.changes:
        out.report = None
    elif cross_check is not None and out.report is not None:
        from ._crosscheck import cross_check as run_cross_check

        out.cross_check = run_cross_check(out.report, solver=cross_check, timeout=timeout)
    return out


def _merge(a: Report, b: Report) -> Report:
    return Report(trees=[*a.trees, *b.trees], time_s=a.time_s + b.time_s)


def _hashes(entries) -> str:
    return ", ".join(f"{t.get('path') or 'a tree'} ({t['content_hash'][:19]})" for t in entries)


def _spec_path(s: dict, specs_dir, shipped: set, shipped_dir: Path) -> Path | None:
    recorded = Path(s["path"])
    if specs_dir is not None:
        candidate = Path(specs_dir) / recorded.name
        return candidate if candidate.is_file() else None
    if recorded.is_file():
        return recorded
    if s["name"] in shipped:
        return shipped_dir / f"{s['name']}.toml"
    return None
