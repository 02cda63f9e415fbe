"""A repair's outcome as a document: ``fix --format json`` and the text summary's parts."""

from __future__ import annotations

from ..exceptions import ExitCode


def fix_document(result, *, tree: str, output: str) -> dict:
    """The JSON document of a :class:`~._fix.FixResult` (or an oscillation fix's result).

    ``tree`` and ``output`` are the paths as given; ``output`` is reported only
    for a certified repair (nothing is written otherwise). ``changes_by_spec``
    is :func:`changes_by_spec` of the changes; ``conflict`` has the witness's
    non-grid features and occupied cells under ``nonzero``.
    """
    tr = result.report.trees[0]
    ok = result.exit_code == ExitCode.OK
    doc = {
        "tree": tree,
        "output": output if ok else None,
        "exit_code": int(result.exit_code),
        "verdict": "certified" if ok else tr.verdict,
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
    """The non-grid features of ``x`` and its occupied cells, by name."""
    grid = schema.grid.offset if schema.grid is not None else schema.n_features
    names = schema.feature_names
    return {
        names[i]: float(v) for i, v in enumerate(x.tolist()) if i < grid or (v != 0 and i >= grid)
    }


def changes_by_spec(changes: list) -> dict:
    """Per spec (sorted by name): how many leaves it had rewritten, ``split``,
    ``shared``, ``whole leaf``, and ``decided`` (partly decided over the box for it)."""
    by_spec: dict[str, list] = {}
    for c in changes:
        for spec in c["specs"]:
            by_spec.setdefault(spec, []).append(c)
    out = {}
    for spec, cs in sorted(by_spec.items()):
        how = {k: sum(c["how"] == k for c in cs) for k in ("split", "shared", "whole leaf")}
        decided = sum(any(a.startswith(f"{spec}:") for a in c["decided_over_box"]) for c in cs)
        out[spec] = {"leaves": len(cs), **how, "decided": decided}
    return out


def patch_actions(sub) -> list[str]:
    """The actions of a change record's ``new`` subtree (JSON), in first-seen order."""
    out: list[str] = []
    stack = [sub]
    while stack:
        n = stack.pop()
        if isinstance(n, str):
            if n not in out:
                out.append(n)
        else:
            stack += [n["right"], n["left"]]
    return out


def fix_text(result, doc: dict, *, tree, output, show: int = 10) -> str:
    """``fix``'s text report of a :class:`FixResult` and its :func:`fix_document`: the
    verdict, rewritten leaves per spec, the first ``show`` changes, a conflict's witness and
    the ``--eval`` comparison (``tree``, ``output``: the paths, as the user gave them)."""
    from ..sim.metrics import format_table

    tr = result.report.trees[0]
    names = ", ".join(r.name for r in tr.results)
    lines = []
    if result.exit_code == ExitCode.OK:
        lines.append(
            f"{tree} -> {output}: certified against {names} "
            f"({result.rounds} rounds, {result.time_s:.2f} s)"
        )
    else:
        verdict = doc["verdict"]
        lines.append(
            f"{tree}: not repaired ({verdict}, exit {int(result.exit_code)}); no tree written"
        )
    lines.append(result.summary_line)
    if "oscillation" in doc:
        o = doc["oscillation"]
        lines.append(
            f"oscillation: {len(o['flagged'])} leaves flagged by {o['detector']} (L={o['window']}) "
            f"in {o['episodes']} episodes x {', '.join(o['scenarios'])} ({o['steps']} steps); "
            f"{len(o['skipped'])} left alone (why: --format json)"
        )
    for spec, n in changes_by_spec(result.changes).items():
        lines.append(
            f"  {spec}: {n['leaves']} leaves rewritten ({n['split']} split, {n['shared']} "
            f"sharing a patch, {n['whole leaf']} whole leaf; {n['decided']} partly decided "
            "over the box)"
        )
    for c in result.changes[:show]:
        new = c["new"]
        new = new if isinstance(new, str) else f"subtree ({', '.join(patch_actions(new))})"
        lines.append(f"    leaf {c['leaf']} [{', '.join(c['rules'])}]: {c['old_action']} -> {new}")
        for a in c["decided_over_box"]:
            lines.append(f"      decided over the box: {a}")
    if len(result.changes) > show:
        lines.append(f"    ... {len(result.changes) - show} more (--format json lists all)")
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
        lines += [
            f"  {r.name}: {len(r.violations)} violating, {len(r.undecided)} undecided leaves remain"
            for r in tr.results
            if r.violations or r.undecided
        ]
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
