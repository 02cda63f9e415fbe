"""Witnesses of a check report, replayed: which to replay, their conditions, the verdict.

What ``xain-verify replay`` does around :func:`~xain_verify.simtest.replay`, as
library functions: the CLI only parses its options and prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..exceptions import InputError

__all__ = [
    "ReplayCount",
    "bound_specs",
    "plot_replay",
    "replay_failure",
    "replay_outcome",
    "replay_summary",
    "report_witnesses",
    "reproduced",
]


def report_witnesses(report_path, tree, *, spec: str | None = None, tree_path=None):
    """The check report at ``report_path`` for ``tree``, and its witnesses
    ``(spec name, index, violation)`` (only ``spec``'s, when given).

    Raises
    ------
    InputError
        A report that is not one, holds no results for this tree, or no witness;
        or results that do not fit the tree (see ``TreeReport.validate_for``).
    """
    from ..verify import load_report

    report = load_report(report_path)
    mine = [(i, t) for i, t in enumerate(report.trees) if t.content_hash == tree.content_hash]
    if not mine:
        raise InputError(
            "the report holds no results for this tree (no matching content hash)",
            path=report_path,
            fix=f"run `xain-verify check {tree_path or 'TREE'} --format json -o REPORT.json`",
        )
    for i, t in mine:
        t.validate_for(tree, path=report_path, where=f"trees[{i}]")
    mine = [t for _, t in mine]
    found = [
        (r.name, k, v)
        for t in mine
        for r in t.results
        if spec is None or r.name == spec
        for k, v in enumerate(r.violations)
    ]
    if not found:
        what = f"of spec {spec!r} " if spec else ""
        raise InputError(f"the report has no witness {what}for this tree", path=report_path)
    return mine[0], found


def bound_specs(treport, schema, *, roots=None, report_path=None) -> dict:
    """Per spec of the report: the spec bound to the schema, re-read from the spec file the
    report names (with the report's parameters), or None when that file is gone or changed.

    With ``roots`` (``_io.document_roots``), a spec file outside them is refused: the
    report is untrusted and names the file.

    Raises
    ------
    InputError
        A spec file outside ``roots``.
    """
    from .._io import named_file
    from ..verify import load_spec

    out = {}
    for j, r in enumerate(treport.results):
        if roots is not None:
            named_file(r.path, roots=roots, kind="spec", document=report_path,
                       where=f"specs[{j}].path")  # fmt: skip
        try:
            spec = load_spec(r.path, params=r.parameters)
        except InputError:
            out[r.name] = None
            continue
        out[r.name] = spec.bind(schema) if spec.file_hash == r.file_hash else None
    return out


def reproduced(out) -> bool:
    """Did a :func:`replay` reproduce its violation in the simulator?

    Only when the scene is realised with the same observation, the tree picks
    the reported action there, the spec's situation occurs in the simulator
    (its condition, ``assume`` included, holds on the simulated observation),
    the action taken is one the spec forbids, and the run does not end at the
    goal. A run that reaches the goal is a success, whatever the tree did on
    the way (a witness on the edge of ``goal_dist > 0.3`` reaches it in one
    step forward), so it never counts. Without the spec (``spec=None`` in
    :func:`replay`: its file is gone or changed) nothing is reproduced.
    """
    return (
        out["realisable"]
        and out["observation_equal"]
        and out["action"] == out["reported"]
        and bool(out.get("situation"))
        and bool(out.get("forbidden_taken"))
        and out["trajectory"].event != "goal"
    )


def replay_failure(out) -> str:
    """Why a :func:`replay` did not reproduce its violation, in one line."""
    if not out["realisable"]:
        return f"not realisable: {out['reason']}"
    if not out["observation_equal"]:
        return f"not reproduced: observation differs in {', '.join(out['mismatch'])}"
    if out["action"] != out["reported"]:
        return f"not reproduced: the tree picks {out['action']}, not {out['reported']}"
    if out.get("situation") is None:
        return (
            "not reproduced: the spec file the report names is gone or changed, so the "
            "spec's situation cannot be checked in the simulator"
        )
    if not out["situation"]:
        return "not reproduced: the spec's condition does not hold on the simulated observation"
    if not out["forbidden_taken"]:
        return f"not reproduced: {out['action']} is not an action the spec forbids"
    return f"not reproduced: the robot {out['consequence']} (the episode ends as a success)"


def replay_summary(out) -> dict:
    """What ``replay --all`` counts and prints of a :func:`~xain_verify.simtest.replay`, as
    plain data: the same whether the replay ran here or on a worker (``execute``)."""
    ok = bool(reproduced(out))
    return {
        "reproduced": ok,
        "realisable": bool(out["realisable"]),
        "searched": bool(out["searched"]),
        "reason": out["reason"],
        "witness_reason": out.get("witness_reason", ""),
        "consequence": out.get("consequence", ""),
        "failure": "" if ok else replay_failure(out),
    }


def replay_outcome(summary) -> str:
    """One line on a :func:`replay_summary`: what the robot did (saying so when a state of
    the witness's leaf was replayed instead), or why the witness was not reproduced."""
    if not summary["reproduced"]:
        return summary["failure"]
    if summary["searched"]:
        kind = summary["witness_reason"].split(":")[0]
        return (
            f"[witness not realisable ({kind}); a state of its leaf replayed] "
            + summary["consequence"]
        )
    return summary["consequence"]


def _failure_kind(summary) -> str:
    """What kind of failure a replay that did not reproduce its witness is: the reason's
    first clause when not realisable, else its failure line."""
    return summary["reason"].split(":")[0] if not summary["realisable"] else summary["failure"]


@dataclass
class ReplayCount:
    """Replays of many witnesses (``replay --all``), counted as they come (:meth:`add`).

    Attributes
    ----------
    total, reproduced : int
        Replays, and those that reproduced their witness.
    searched : int
        Of those reproduced, how many by a state of the witness's leaf.
    failures : dict
        Kind of failure (:func:`_failure_kind`) -> replays that failed so.
    """

    total: int = 0
    reproduced: int = 0
    searched: int = 0
    failures: dict = field(default_factory=dict)

    def add(self, summary) -> None:
        """Count one :func:`replay_summary`."""
        self.total += 1
        if summary["reproduced"]:
            self.reproduced += 1
            self.searched += summary["searched"]
        else:
            kind = _failure_kind(summary)
            self.failures[kind] = self.failures.get(kind, 0) + 1

    def summary(self) -> str:
        """The count, then one line per kind of failure, the most frequent first."""
        lines = [
            f"realisable and reproduced: {self.reproduced} of {self.total} witnesses"
            + (f" ({self.searched} by a state of the witness's leaf)" if self.searched else "")
        ]
        for kind, n in sorted(self.failures.items(), key=lambda kv: -kv[1]):
            lines.append(f"  {n:4d}  {kind}")
        return "\n".join(lines)


def plot_replay(path, tree, out, *, title, highlight=()) -> None:
    """A PNG of a :func:`replay`: the scene, the robot's run (its footprint at every pose)
    and the goal; the steps in ``highlight`` marked."""
    from types import SimpleNamespace

    import numpy as np

    from ..sim import plot_trajectories

    r, t = out["realisation"], out["trajectory"]
    pts = np.vstack([t.poses[:, :2], r.layout.goal[None], r.layout.circles[:, :2].reshape(-1, 2)])
    lo, hi = pts.min(0) - 0.6, pts.max(0) + 0.6
    view = SimpleNamespace(arena=(lo[0], lo[1], hi[0], hi[1]), name="replay")
    plot_trajectories(
        path,
        scenario=view,
        layouts=[r.layout],
        trajectories=[t],
        schema=tree.schema,
        title=title,
        footprints=True,
        highlight=highlight,
    )
