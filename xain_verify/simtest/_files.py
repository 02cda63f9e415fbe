"""What ``xain-verify simtest`` keeps of a search: the shrunk world, its plot, the report.

A failure is written as a scenario file (its header says how to re-run it), a
PNG of its episode and ``report.json``; a pass as ``report.json`` alone. The
example database's key names the policy's content, the worlds and the
properties, so that different searches keep their failures apart.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._io import atomic_write_text, file_sha256

__all__ = ["save_search", "search_key"]


def search_key(policy: str, worlds: str, properties=()) -> bytes:
    """The example-database key of a search of ``policy`` (a file or ``"baseline"``, keyed
    by its content) over ``worlds`` (a description) for ``properties`` (names)."""
    ident = policy if policy == "baseline" else file_sha256(policy)
    return f"{ident}|{worlds}|{','.join(properties)}".encode()


def save_search(result, out, *, policy: str, worlds: str, seed: int) -> dict:
    """Write ``result`` (what :func:`~xain_verify.simtest.search` returns) under ``out``.

    Always ``out/report.json``; when a property failed, also ``out/PROPERTY.toml``
    (the shrunk world as a scenario file, re-run with ``xain-verify eval POLICY
    --scenario FILE``) and ``out/PROPERTY.png`` (its episode). Returns the report's
    document (``scenario`` and ``plot`` name the two files).
    """
    out = Path(out)
    doc = {
        "policy": policy,
        "worlds": worlds,
        "seed": seed,
        "examples": result.examples,
        "failing": result.failing,
        "time_s": result.time_s,
    }
    if result.property is not None:
        doc.update(_save_failure(result, out, policy))
    atomic_write_text(out / "report.json", json.dumps(doc, indent=1) + "\n")
    return doc


def _save_failure(result, out: Path, policy: str) -> dict:
    from ..model import load_schema
    from ..sim import plot_trajectories

    w, first, stem = result.world, result.first_world, result.property
    toml_path, png_path = out / f"{stem}.toml", out / f"{stem}.png"
    header = (
        f"# xain-verify simtest: {os.path.basename(policy)} breaks {stem}: "
        f"{result.reason}\n# re-run: xain-verify eval {policy} --scenario {toml_path} "
        "--episodes 1\n"
    )
    atomic_write_text(toml_path, header + w.to_toml())
    plot_trajectories(
        png_path,
        scenario=w.to_scenario(),
        layouts=[result.layout],
        trajectories=[result.trajectory],
        schema=load_schema("crowdnav"),
        title=f"{os.path.basename(policy)}: {stem}: {result.reason}",
    )
    return dict(
        property=stem,
        reason=result.reason,
        scenario=str(toml_path),
        plot=str(png_path),
        shrunk={"obstacles": w.n_obstacles, "pedestrians": w.n_pedestrians},
        first={"obstacles": first.n_obstacles, "pedestrians": first.n_pedestrians},
        shrink_episodes=result.shrink_episodes,
        event=result.trajectory.event,
        steps=result.trajectory.length,
    )
