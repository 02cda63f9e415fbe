"""Certificates: written for a report whose every spec is certified, re-verified later.

The format (``xain-certificate``, version 2) is documented in ``specs/README.md``.
:func:`verify_certificate` recomputes what a certificate claims: the tree's
content hash, every spec file's hash, the effective parameters, and then the
check itself. Tool and solver versions that differ are reported as warnings
(errors with ``strict``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._io import document_roots, named_file, read_json
from .._limits import MAX_CERTIFICATE_BYTES
from ..exceptions import ExitCode, InputError
from ._report import Report, _tree_identity, versions
from ._select import is_shipped, shipped_specs
from ._spec import Spec, available_specs, domain_assumptions, load_spec
from ._spec import specs_dir as shipped_dir

__all__ = [
    "CERTIFICATE_FORMAT",
    "CERTIFICATE_VERSION",
    "CertificateCheck",
    "certificate",
    "env_coverage",
    "load_certificate",
    "verify_certificate",
]

CERTIFICATE_FORMAT = "xain-certificate"
#: Version 3: paths relative to a root, ``shipped`` per spec, ``shipped_not_checked`` per
#: tree, ``domain`` per spec. Version 2 added ``non_vacuous``. Versions 1 and 2 are still read.
CERTIFICATE_VERSION = 3
VERSIONS_READ = (1, 2, 3)
#: Largest certificate file read (one is a few kB per tree).
_QUERIES = ("leaves", "unreachable", "allowed_action", "inherited", "by_intervals", "z3", "unsat")


def certificate(report: Report, *, cross_check=None, paths=None, root=None) -> dict:
    """The certificate document; only for a report whose every spec is certified.

    Each spec records ``non_vacuous``: true when its condition was shown
    satisfiable over the schema's domain with a non-empty forbidden set (so the
    certificate says something), null when that check was undecided.
    ``solvers`` lists the solvers that decided or re-decided the leaves, with
    their versions: z3 (with the interval engine), and the second solver of a
    passed :func:`~xain_verify.verify._crosscheck.cross_check`, which must agree.

    Parameters
    ----------
    report : Report
    cross_check : CrossCheck, optional
    paths : list of str, optional
        The trees' file names, when the report has none (``fix`` checks the
        tree it wrote in memory).
    root : path, optional
        Tree and spec paths are recorded relative to it (the project
        configuration's folder, or the current folder) when they lie under it,
        so the certificate verifies in another checkout. Shipped specs are
        recorded by name (``"shipped": true``) and found in the installed
        package. Default: the current folder.
    """
    if report.verdict != "certified":
        raise ValueError("a certificate needs every spec certified")
    if cross_check is not None and not cross_check.agreed:
        raise ValueError("a certificate needs the cross-check to agree on every leaf")
    if paths is not None and len(paths) != len(report.trees):
        raise ValueError(f"{len(paths)} paths for {len(report.trees)} trees")
    root = Path(root if root is not None else Path.cwd())
    solvers = [{"name": "z3", "version": versions()["z3"], "role": "decided"}]
    if cross_check is not None:
        solvers.append(
            {**cross_check.to_dict(), "name": cross_check.solver, "role": "re-decided every leaf"}
        )
    trees = []
    for i, t in enumerate(report.trees):
        path = t.path if paths is None else paths[i]
        specs = [_spec_entry(r, root) for r in t.results]
        covered = {s["name"] for s in specs if s["shipped"]}
        skipped = [s.name for s in shipped_specs(t.schema) if s.name not in covered]
        trees.append(
            {
                **_tree_identity(t),
                "path": None if path is None else _relative(path, root),
                "shipped_not_checked": skipped,
                "specs": specs,
            }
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
        "trees": trees,
    }


def _spec_entry(r, root: Path) -> dict:
    spec = load_spec(r.path)
    shipped = is_shipped(spec)
    return {
        "name": r.name,
        "shipped": shipped,
        "path": Path(r.path).name if shipped else _relative(r.path, root),
        "file_hash": r.file_hash,
        "parameters": r.parameters,
        "domain": domain_assumptions(spec),
        "solver_only": r.solver_only,
        "non_vacuous": r.non_vacuous,
        "queries": _queries(r),
        "time_s": r.time_s,
    }


def _queries(r) -> dict:
    return {
        "leaves": r.leaves,
        "unreachable": r.unreachable,
        "allowed_action": r.allowed,
        "inherited": r.inherited,
        "by_intervals": r.by_intervals,
        "z3": r.z3_queries,
        "unsat": r.leaves,
    }


def _relative(path, root: Path) -> str:
    """``path`` relative to ``root`` (POSIX) when it lies under it, else absolute."""
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(Path(os.path.abspath(root))).as_posix()
    except ValueError:
        return str(p)


def _finite(obj, where: str = "") -> str | None:
    """The place of the first non-finite number in a parsed document (``1e400`` is inf)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return where or "(top)"
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = _finite(v, f"{where}.{k}" if where else str(k))
            if bad:
                return bad
    if isinstance(obj, list):
        for i, v in enumerate(obj):
            bad = _finite(v, f"{where}[{i}]")
            if bad:
                return bad
    return None


def load_certificate(path: str | os.PathLike[str]) -> dict:
    """Read and check a certificate file (versions 1 to 3); errors name the place.

    Raises
    ------
    InputError
        A file that is not a regular file, is too large, is not JSON (a
        truncated file), holds a non-finite number (``NaN``, ``1e400``) or a
        repeated key, or is not a certificate of a known version (an integer:
        ``2.0`` is not a version).
    """
    doc = read_json(path, kind="certificate", max_bytes=MAX_CERTIFICATE_BYTES)

    def bad(where: str, problem: str) -> InputError:
        return InputError(problem, path=path, where=where or None)

    if not isinstance(doc, dict) or doc.get("format") != CERTIFICATE_FORMAT:
        raise bad("format", f"not a certificate (format {CERTIFICATE_FORMAT!r} expected)")
    version = doc.get("format_version")
    if type(version) is not int or version not in VERSIONS_READ:
        raise bad(
            "format_version",
            f"unknown certificate format version {version!r}; this xain-verify reads "
            + ", ".join(map(str, VERSIONS_READ)),
        )
    nonfinite = _finite(doc)
    if nonfinite:
        raise bad(nonfinite, "a non-finite number; a certificate holds finite numbers only")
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
        for key in ("nodes", "leaves"):
            if key in t and type(t[key]) is not int:
                raise bad(f"{w}.{key}", "expected an integer")
        if t.get("path") is not None and not isinstance(t["path"], str):
            raise bad(f"{w}.path", "expected a string or null")
        skipped = t.get("shipped_not_checked", [])
        if not isinstance(skipped, list) or not all(isinstance(n, str) for n in skipped):
            raise bad(f"{w}.shipped_not_checked", "expected a list of spec names")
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
            for key in ("solver_only", "shipped"):
                if not isinstance(s.get(key, False), bool):
                    raise bad(f"{ws}.{key}", "expected true or false")
            if s.get("non_vacuous") not in (True, False, None):
                raise bad(f"{ws}.non_vacuous", "expected true, false or null")
            q = s.get("queries", {})
            if not isinstance(q, dict) or any(type(q.get(k, 0)) is not int for k in _QUERIES):
                raise bad(f"{ws}.queries", "expected an object of integer counts")
            if not isinstance(s.get("domain", {}), dict):
                raise bad(f"{ws}.domain", "expected an object")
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
    #: Shipped specs a tree's certificate openly left out (``check --only-spec``).
    not_checked: list = field(default_factory=list)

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
    root: str | os.PathLike[str] | None = None,
    required=(),
    require_shipped: bool = False,
    env_config: dict | None = None,
    strict: bool = False,
    timeout: float | None = 10.0,
    schema=None,
    cross_check: str | None = None,
    allowed_roots=None,
) -> CertificateCheck:
    """Re-verify a certificate: nothing it states is trusted, everything is recomputed.

    The certificate must cover the *required* set, derived here, not read from
    it: every shipped spec for the tree's schema (from the installed package),
    plus ``required``. A shipped spec the certificate openly leaves out
    (``shipped_not_checked``, a ``check --only-spec`` run) is a warning, a change
    with ``require_shipped``. Each entry's name must be its file's, and every
    stated field (tree nodes and leaves, schema, each spec's query counts and
    non-vacuity) must equal what the re-check finds. Each mismatch is one
    entry of :attr:`CertificateCheck.changes` (exit 1).

    Parameters
    ----------
    cert : path
        The certificate file.
    tree : path, optional
        The tree to verify it for. Default: the path the certificate records,
        under ``root``. A tree given here must be the certified one (same content
        hash), else the certificate is the wrong one: an error. A tree found at
        the recorded path that differs is a change.
    specs_dir : path, optional
        Where to find the project's spec files (by their recorded file names).
        Default: the recorded path under ``root``. Shipped specs are always the
        installed package's, found by name.
    root : path, optional
        The folder recorded paths are relative to: the project configuration's
        folder (what ``check`` recorded them against), default the current folder.
    required : iterable of Spec, str or path
        Specs the certificate must cover besides the shipped ones (the project's
        configured specs, ``--require SPEC``), each for the schemas it lists.
    require_shipped : bool, default=False
        A shipped spec that the certificate says it did not check fails.
    env_config : dict, optional
        A deployment's env configuration (``{"goal_tolerance": 0.1}``): every
        domain parameter a spec assumed must cover it (:func:`env_coverage`).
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
    allowed_roots : path or sequence of paths, optional
        Where the files the certificate names (its tree and spec paths) may be
        opened (``--root``); default: the certificate's folder and ``root``. The
        installed package is always allowed; anything else is refused
        (``_io.named_file``).

    Raises
    ------
    InputError
        A certificate that does not load; a tree given that is not the
        certified one; a certificate for several trees with ``tree`` given and
        none matching; a spec file that cannot be found or does not load.
    """
    from ..model import TreePolicy
    from ._check import check

    if cross_check is not None:
        from ._crosscheck import require_solver

        require_solver(cross_check)  # not installed: InputError before any work
    doc = load_certificate(cert)
    root = Path(root if root is not None else Path.cwd())
    required = [s if isinstance(s, Spec) else load_spec(s) for s in required]
    # Files the certificate names are opened only under these (robust: --root), by
    # default its own folder and the root its paths are relative to.
    roots = document_roots(cert, allowed_roots) if allowed_roots else (*document_roots(cert), root)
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
            where = root / t["path"]
            named_file(where, roots=roots, kind="tree", document=cert, where=f"trees[{i}].path")
            current = TreePolicy.load(where, schema=schema)
            if current.content_hash != t["content_hash"]:
                out.changes.append(
                    f"tree {t['path']} changed: {current.content_hash[:19]}, certified "
                    f"{t['content_hash'][:19]}"
                )
            pairs.append((i, t, current, os.fspath(where)))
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
    checks = []
    for i, entry, loaded, tree_path in pairs:
        specs = _entry_specs(cert, i, entry, loaded, specs_dir, root, out, roots=roots)
        _required(i, entry, loaded, specs, required, require_shipped, out)
        if env_config is not None:
            out.changes += env_coverage([sp for sp, _, _ in specs], env_config)
        checks.append((i, entry, loaded, tree_path, specs))
    if out.changes:
        return out
    for i, _entry, loaded, tree_path, specs in checks:
        for solver_only in sorted({so for _, so, _ in specs}):
            chosen = [sp for sp, so, _ in specs if so == solver_only]
            report = check(
                loaded, chosen, timeout=timeout, solver_only=solver_only, paths=[tree_path]
            )
            out.report = report if out.report is None else _merge(out.report, report)
            stated = [s for _, so, s in specs if so == solver_only]
            out.changes += _restated(i, stated, report.trees[0].results)
    if out.changes:
        out.report = None
    elif cross_check is not None and out.report is not None:
        from ._crosscheck import cross_check as run_cross_check

        out.cross_check = run_cross_check(out.report, solver=cross_check, timeout=timeout)
    return out


def _entry_specs(cert, i, entry, loaded, specs_dir, root, out, *, roots) -> list:
    """Each spec entry's file found, hash- and name-checked, loaded with its parameters:
    ``(spec, solver_only, entry)``; every mismatch is a change. The tree's own stated
    fields (schema, nodes, leaves) are compared here too."""
    w = f"trees[{i}]"
    if loaded.schema.name != entry["schema"]:
        out.changes.append(
            f"{w}.schema: says {entry['schema']!r}, the tree's schema is {loaded.schema.name!r}"
        )
    if loaded.schema.hash != entry["schema_hash"]:
        out.changes.append(
            f"schema {loaded.schema.name!r} changed: {loaded.schema.hash[:19]}, certified "
            f"{entry['schema_hash'][:19]}"
        )
    for key, actual in (("nodes", loaded.node_count), ("leaves", loaded.n_leaves)):
        if key in entry and entry[key] != actual:
            out.changes.append(f"{w}.{key}: says {entry[key]}, the tree has {actual}")
    specs, names = [], set()
    for j, s in enumerate(entry["specs"]):
        ws = f"{w}.specs[{j}]"
        path = _spec_path(s, specs_dir, root)
        if path is None:
            raise InputError(
                f"spec file {Path(s['path']).name} of spec {s['name']!r} not found",
                path=cert,
                where=f"{ws}.path",
                fix="pass --specs DIR, the folder that holds it",
            )
        if specs_dir is None:  # a file the certificate names, not one the user gave
            named_file(path, roots=roots, kind="spec", document=cert, where=f"{ws}.path")
        spec = load_spec(path)
        if spec.file_hash != s["file_hash"]:
            out.changes.append(
                f"spec file {path} changed: {spec.file_hash[:19]}, certified {s['file_hash'][:19]}"
            )
            continue
        if spec.name != s["name"]:
            out.changes.append(
                f"{ws}.name: says {s['name']!r}, but its file {Path(s['path']).name} is spec "
                f"{spec.name!r}"
            )
            continue
        if spec.name in names:
            out.changes.append(f"{ws}: spec {spec.name!r} is listed twice")
            continue
        names.add(spec.name)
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
        if "domain" in s and s["domain"] != domain_assumptions(spec):
            out.changes.append(
                f"{ws}.domain: says {s['domain']}, the spec assumes {domain_assumptions(spec)}"
            )
        specs.append((spec, bool(s.get("solver_only", False)), s))
    return specs


def _required(i, entry, loaded, specs, required, require_shipped, out) -> None:
    """The required set (shipped for the schema + ``required``), derived, never read from
    the certificate; what ``shipped_not_checked`` declares must be exactly what is missing."""
    w = f"trees[{i}]"
    covered = {sp.file_hash for sp, _, _ in specs}
    shipped = shipped_specs(loaded.schema.name)
    missing = [s.name for s in shipped if s.file_hash not in covered]
    declared = entry.get("shipped_not_checked", [])
    if sorted(declared) != sorted(missing):
        out.changes.append(
            f"{w}.shipped_not_checked: says {sorted(declared)}, but the shipped specs for "
            f"schema {loaded.schema.name!r} not covered are {sorted(missing)}"
        )
    elif missing:
        note = f"shipped specs NOT checked: {', '.join(missing)} (tree {entry.get('path')})"
        (out.changes if require_shipped else out.warnings).append(note)
        out.not_checked += [m for m in missing if m not in out.not_checked]
    for r in required:
        if loaded.schema.name in r.schemas and r.file_hash not in covered:
            out.changes.append(
                f"{w}: required spec {r.name!r} ({r.path.name}, {r.file_hash[:19]}) is not covered"
            )


def _restated(i: int, stated: list, results: list) -> list[str]:
    """Every field an entry states that the re-check contradicts."""
    out = []
    for s, r in zip(stated, results, strict=True):
        ws = f"trees[{i}] spec {s['name']!r}"
        if "non_vacuous" in s and s["non_vacuous"] != r.non_vacuous:
            out.append(
                f"{ws}: non_vacuous says {s['non_vacuous']}, the re-check finds {r.non_vacuous}"
            )
        q, now = s.get("queries"), _queries(r)
        if q is None:
            continue
        # A fix's last round inherits proofs (``inherited``), taken from the other parts:
        # then each part is at most the re-check's, and the parts add up to the leaves.
        parts = ("unreachable", "allowed_action", "by_intervals", "z3")
        bad = [k for k in ("leaves", "unsat") if q.get(k, now[k]) != now[k]]
        if q.get("inherited", 0) == 0:
            bad += [k for k in parts if q.get(k, now[k]) != now[k]]
        else:
            bad += [k for k in parts if q.get(k, 0) > now[k]]
            if sum(q.get(k, 0) for k in (*parts, "inherited")) != now["leaves"]:
                bad.append("inherited")
        for k in bad:
            out.append(
                f"{ws}: queries.{k} says {q.get(k, '?')}, the re-check counts {now.get(k, '?')}"
            )
    return out


def env_coverage(specs, env_config: dict) -> list[str]:
    """What a deployment's env configuration breaks of the specs' domain assumptions.

    ``specs`` are loaded specs (with their parameters), or a certificate document
    (its recorded ``domain`` per spec); ``env_config`` maps env configuration keys
    to values. A domain parameter whose key the configuration sets is covered when
    the value is on its ``covers`` side of the assumed one; a key it does not set
    is not judged. One line per assumption not covered.

    Examples
    --------
    >>> from xain_verify.verify import env_coverage
    >>> cert = {"trees": [{"specs": [{"name": "s", "domain": {"tol": {
    ...     "env": "goal_tolerance", "value": 0.3, "covers": "larger"}}}]}]}
    >>> env_coverage(cert, {"goal_tolerance": 0.5})
    []
    >>> env_coverage(cert, {"goal_tolerance": 0.1})  # doctest: +NORMALIZE_WHITESPACE
    ["env goal_tolerance = 0.1 is outside the assumption tol = 0.3 of spec 's' (it covers
    larger values)"]
    """
    if isinstance(specs, dict):
        domains = [(s["name"], s.get("domain") or {}) for t in specs["trees"] for s in t["specs"]]
    else:
        domains = [(s.name, domain_assumptions(s)) for s in specs]
    out = []
    for name, domain in domains:
        for p, d in domain.items():
            if d["env"] not in env_config:
                continue
            v, assumed = env_config[d["env"]], d["value"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                out.append(f"env configuration {d['env']} = {v!r} is not a finite number")
                continue
            ok = {"larger": v >= assumed, "smaller": v <= assumed, "equal": v == assumed}
            if not ok.get(d["covers"], False):
                line = (
                    f"env {d['env']} = {v} is outside the assumption {p} = {assumed} of "
                    f"spec {name!r} (it covers {d['covers']} values)"
                )
                if line not in out:
                    out.append(line)
    return out


def _merge(a: Report, b: Report) -> Report:
    return Report(trees=[*a.trees, *b.trees], time_s=a.time_s + b.time_s)


def _hashes(entries) -> str:
    return ", ".join(f"{t.get('path') or 'a tree'} ({t['content_hash'][:19]})" for t in entries)


def _spec_path(s: dict, specs_dir, root: Path) -> Path | None:
    """A shipped spec by name from the installed package; a project spec in ``specs_dir``
    by file name, else at its recorded path under ``root``."""
    recorded = Path(s["path"])
    shipped = s.get("shipped")
    if shipped is None:  # versions 1 and 2: a shipped spec is one of that name not found
        shipped = not (root / recorded).is_file() and s["name"] in available_specs()
    if shipped:
        if s["name"] not in available_specs():
            return None
        return shipped_dir() / f"{s['name']}.toml"
    if specs_dir is not None:
        candidate = Path(specs_dir) / recorded.name
        return candidate if candidate.is_file() else None
    candidate = root / recorded
    return candidate if candidate.is_file() else None
