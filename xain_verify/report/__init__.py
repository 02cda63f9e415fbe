"""See a violation: one self-contained HTML page per check report.

The page (no network access: inline CSS, JS and SVG) shows the verdict per
tree and spec with the spec's text, and per violation the leaf's path as
readable rules, the witness drawn as the robot's polar occupancy grid in
every frame (moving cells marked), the goal, the tree's action against the
forbidden ones, and the minimal tree view (the path, other branches
collapsed with their sizes). With replays (``xain-verify replay --save``)
it draws the replayed scene; with eval results (``xain-verify eval
--json``) it adds Table-I rows and per-world trajectory thumbnails.

This package sits over :mod:`xain_verify.model`, :mod:`xain_verify.verify`
and (for eval tables) :mod:`xain_verify.sim`; nothing below imports it.

>>> from xain_verify.report import render_report
>>> html = render_report("report.json", evals=["eval.json"])  # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import InputError
from ._records import (
    EVAL_FORMAT,
    EVAL_VERSION,
    EvalFile,
    Scene,
    load_eval,
    load_replays,
    replay_record,
    save_replay,
    scene_record,
)

__all__ = [
    "EVAL_FORMAT",
    "EVAL_VERSION",
    "Scene",
    "load_eval",
    "render_report",
    "replay_record",
    "save_replay",
    "scene_record",
]


def render_report(
    report,
    *,
    trees=(),
    evals=(),
    replays=None,
    schema=None,
    title: str | None = None,
    root=None,
) -> str:
    """The HTML page for a check report.

    Parameters
    ----------
    report : Report or path-like
        A :class:`~xain_verify.verify.Report` from ``check`` or a JSON report
        file (``check --format json``).
    trees : sequence of TreePolicy or path-like
        The checked trees, matched to the report by content hash. A tree the
        report holds (from ``check``) or whose recorded path still holds it
        need not be given.
    evals : sequence of EvalFile or path-like
        ``eval --json`` files; each must evaluate a tree of the report.
    replays : path-like or sequence of Replay, optional
        A ``replay --save`` folder, or replays; each must be of a violation
        of the report.
    schema : Schema or str, optional
        For trees over a schema file that is not shipped.
    title : str, optional

    Raises
    ------
    InputError
        A report of another format or version, a tree that cannot be found
        or differs from the checked one, an eval file that evaluates no tree
        of the report, a replay folder without replays, a replay of another
        tree or of a leaf the report does not list as violating.
    """
    from .._io import document_roots
    from ..model import TreePolicy
    from ..verify import Report, load_report

    source = roots = None
    if not isinstance(report, Report):
        source = Path(report)
        report = load_report(source)
        roots = document_roots(source, root)  # where the files it names may be
    given = {}
    for t in trees:
        tree = t if isinstance(t, TreePolicy) else TreePolicy.load(t, schema=schema)
        given[tree.content_hash] = tree
    resolved = {}
    for ti, t in enumerate(report.trees):
        resolved[t.content_hash] = _find_tree(t, given, source, schema, roots)
        if t.tree is None:  # read from a file: untrusted until it fits the tree
            t.validate_for(resolved[t.content_hash], path=source, where=f"trees[{ti}]")
    specs = {}
    for ti, t in enumerate(report.trees):
        for si, r in enumerate(t.results):
            where = f"trees[{ti}].specs[{si}].path"
            specs[(ti, si)] = _bound_spec(r, resolved[t.content_hash].schema, roots, source, where)
    evals = [e if isinstance(e, EvalFile) else load_eval(e) for e in evals]
    for e in evals:
        if not e.trees & set(resolved):
            raise InputError(
                "the eval results are of no tree of the report (no matching content hash)",
                path=e.path,
                fix="evaluate the checked tree: xain-verify eval TREE ... --json FILE",
            )
    if replays is None:
        replays = []
    elif isinstance(replays, (str, os.PathLike)):
        replays = load_replays(replays)
    _check_replays(report, replays)
    from ._page import render

    n = sum(len(r.violations) for t in report.trees for r in t.results)
    title = title or f"xain-verify check: {report.verdict}, {n:,} violations"
    return render(report, trees=resolved, specs=specs, evals=evals, replays=replays, title=title)


def _find_tree(t, given: dict, source, schema, roots=None):
    """The checked tree of a tree report: held, given, or at its recorded path (same hash,
    under ``roots`` when the report came from a file)."""
    from .._io import named_file
    from ..model import TreePolicy

    if t.tree is not None:
        return t.tree
    if t.content_hash in given:
        return given[t.content_hash]
    recorded = t.path
    fix = "give the checked tree with --tree FILE"
    if recorded:
        candidates = [Path(recorded)]
        if source is not None and not Path(recorded).is_absolute():
            candidates.append(source.parent / recorded)
        for p in candidates:
            if p.is_file():
                if roots is not None:
                    named_file(p, roots=roots, kind="tree", document=source, where="path")
                tree = TreePolicy.load(p, schema=schema)
                if tree.content_hash == t.content_hash:
                    return tree
                raise InputError(
                    f"the tree at {recorded} has changed since the check (content hash "
                    f"{tree.content_hash[:19]}, the report's {t.content_hash[:19]})",
                    path=source,
                    fix=fix,
                )
    raise InputError(
        f"the report's tree {recorded or t.content_hash[:19]} is not found",
        path=source,
        fix=fix,
    )


def _bound_spec(r, schema, roots=None, source=None, where=None):
    """The spec of a result bound to the schema, when its file (by path, else the shipped
    spec of that name) still has the hash the report records; else None."""
    from ..verify import load_spec

    # The name is tried only as a shipped name: a report is untrusted, and a "name"
    # with a folder in it would be read as a path.
    shipped = r.name if r.name.replace("-", "_").isidentifier() else None
    from .._io import named_file

    if r.path and roots is not None and Path(r.path).exists():
        named_file(r.path, roots=roots, kind="spec", document=source, where=where)
    for name in (r.path, shipped):
        if not name:
            continue
        try:
            spec = load_spec(name, params=r.parameters)
        except (InputError, OSError, ValueError):
            continue
        if spec.file_hash == r.file_hash:
            try:
                return spec.bind(schema)
            except InputError:
                return None
    return None


def _check_replays(report, replays) -> None:
    violating = {
        (t.content_hash, r.name, v.leaf)
        for t in report.trees
        for r in t.results
        for v in r.violations
    }
    trees = {t.content_hash for t in report.trees}
    for rep in replays:
        if rep.tree not in trees:
            raise InputError(
                "a replay of another tree (no matching content hash)",
                path=rep.path,
                fix="replay witnesses of the report's tree: xain-verify replay TREE --report ...",
            )
        if (rep.tree, rep.spec, rep.leaf) not in violating:
            raise InputError(
                f"leaf {rep.leaf} is not a violation of spec {rep.spec!r} in the report",
                path=rep.path,
                fix="replay witnesses of this report",
            )
