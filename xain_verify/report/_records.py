"""The files the report reads besides the check report: eval results and replays.

Both are untrusted input: regular files only, size-capped, every field
checked before use (errors name the file and the dotted place), nothing in
them names code. Their scenes share one encoding, the *scene record*,
written by :func:`~xain_verify.sim.scene.scene_record` and read back by :class:`Scene`.

Scene record: see :mod:`xain_verify.sim.scene` (``scene_record``).

Eval file (``xain-verify eval --json``, format ``xain-eval`` version 1)
    ``results``: one entry per world and policy with ``policy`` (the
    argument), ``content_hash`` (a tree's, else null), ``scenario``,
    ``summary`` (the Table-I keys) and ``episodes`` (``seed``, ``event`` and
    the episode's ``scene``); for a suite also ``pooled``.

Replay file (``xain-verify replay --save DIR``, format ``xain-replay`` version 1)
    One witness replayed: ``tree`` (content hash), ``spec``, ``index``,
    ``leaf``, ``action`` (the reported one), ``realisable``, ``reason``,
    ``searched`` (a state of the leaf replayed instead of the witness),
    ``observation_equal``, ``tree_action`` (the tree's choice in the scene),
    ``consequence`` (a sentence), ``forbidden_steps`` (steps at which the
    spec's condition holds and the tree takes a forbidden action; step 0 is
    the witness) and ``scene`` (null when not realisable).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import atomic_write_text, read_json
from .._limits import MAX_RECORD_BYTES, MAX_RECORD_FILES
from ..exceptions import InputError
from ..sim.scene import EVAL_FORMAT, EVAL_VERSION, scene_record

REPLAY_FORMAT, REPLAY_VERSION = "xain-replay", 1
#: Largest eval or replay file read, and most replay files in a folder.
#: Caps on a scene record (an episode is at most a few thousand steps).
MAX_STEPS, MAX_SHAPES, MAX_PEDESTRIANS = 100_000, 10_000, 1_000


# ----------------------------------------------------------------------------- writing


def replay_record(
    out: dict, *, tree, spec: str, index: int, leaf: int, action: str, bound=None, footprint=None
):
    """One witness's replay (what :func:`~xain_verify.simtest._replay.replay` returns) as a
    replay file's document (see the module docstring).

    ``bound`` (the spec bound to the tree's schema) marks the steps at which
    the condition holds and the tree's action is forbidden; without it only
    step 0, the witness, is marked.
    """
    doc = {
        "format": REPLAY_FORMAT,
        "format_version": REPLAY_VERSION,
        "tree": tree.content_hash,
        "spec": spec,
        "index": int(index),
        "leaf": int(leaf),
        "action": action,
        "realisable": bool(out["realisable"]),
        "reason": out.get("reason", ""),
        "searched": bool(out.get("searched", False)),
        "witness_reason": out.get("witness_reason", ""),
        "observation_equal": bool(out.get("observation_equal", False)),
        "tree_action": out.get("action"),
        "consequence": out.get("consequence", ""),
        "forbidden_steps": [],
        "scene": None,
    }
    if not out["realisable"]:
        return doc
    traj = out["trajectory"]
    r = out["realisation"]
    doc["scene"] = scene_record(traj, layout=r.layout, footprint=footprint)
    actions = np.asarray(traj.actions, dtype=np.int64)
    if bound is not None and traj.states is not None and len(actions):
        from ..verify import lang

        holds = lang.evaluate_batch(bound.condition, np.asarray(traj.states, np.float32))
        bad = np.isin(actions, sorted(bound.forbidden)) & np.asarray(holds, bool)
        doc["forbidden_steps"] = np.flatnonzero(bad).tolist()
    elif len(actions) and doc["tree_action"] == action:
        doc["forbidden_steps"] = [0]
    return doc


def save_replay(
    folder, out: dict, *, tree, spec: str, index: int, leaf: int, action: str, bound=None
):
    """Write ``folder/SPEC-INDEX.json``: :func:`replay_record` of one witness's replay, the
    footprint the simulator's, the spec's name made safe for a file name; returns its path."""
    import re

    from ..sim.scene import ROBOT_LENGTH, ROBOT_WIDTH

    doc = replay_record(
        out,
        tree=tree,
        spec=spec,
        index=index,
        leaf=leaf,
        action=action,
        bound=bound,
        footprint=(ROBOT_LENGTH, ROBOT_WIDTH),
    )
    path = Path(folder) / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', spec)}-{index}.json"
    atomic_write_text(path, json.dumps(doc) + "\n")
    return path


# ----------------------------------------------------------------------------- reading


class _Reader:
    """Field checks with errors that name the file and the dotted place."""

    def __init__(self, path) -> None:
        self.path = os.fspath(path)

    def error(self, where: str, problem: str, fix: str | None = None) -> InputError:
        return InputError(problem, path=self.path, where=where or None, fix=fix)

    def get(self, d, key, kinds, where, *, optional=False):
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        if key not in d:
            if optional:
                return None
            raise self.error(where, f"missing key {key!r}")
        v = d[key]
        if v is None and optional:
            return None
        bad_bool = isinstance(v, bool) and bool not in (
            kinds if isinstance(kinds, tuple) else (kinds,)
        )
        if not isinstance(v, kinds) or bad_bool:
            raise self.error(f"{where}.{key}".strip("."), f"expected {_kind(kinds)}")
        return v

    def numbers(self, value, where, *, shape_tail=(), cap=MAX_STEPS) -> np.ndarray:
        """A nested list of finite numbers as an array of shape ``(n, *shape_tail)``."""
        if not isinstance(value, list) or len(value) > cap:
            raise self.error(where, f"expected a list of at most {cap:,} items")
        flat = value
        for _ in shape_tail:
            if not all(isinstance(row, list) for row in flat):
                raise self.error(where, "expected a list of lists")
            flat = [x for row in flat for x in row]
        ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in flat)
        if not ok:
            raise self.error(where, "expected numbers")
        arr = np.asarray(flat, dtype=np.float64)
        if not np.isfinite(arr).all():
            raise self.error(where, "expected finite numbers")
        try:
            return arr.reshape(len(value), *shape_tail)
        except ValueError:
            tail = " x ".join(map(str, shape_tail))
            raise self.error(where, f"expected rows of {tail} numbers") from None


def _kind(kinds) -> str:
    names = {str: "a string", int: "an integer", float: "a number", bool: "true or false"}
    names |= {list: "a list", dict: "an object"}
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _read_json(path) -> object:
    return read_json(path, kind="record", max_bytes=MAX_RECORD_BYTES)


def _check_format(rd: _Reader, doc, fmt: str, version: int, fix: str) -> None:
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise rd.error("format", f"not a {fmt} file (format {found!r}, expected {fmt!r})", fix=fix)
    v = doc.get("format_version")
    if v != version or isinstance(v, bool):
        raise rd.error(
            "format_version",
            f"unknown {fmt} format version {v!r}; this xain-verify reads {version}",
            fix=fix,
        )


@dataclass(frozen=True)
class Scene:
    """A scene record read back and checked (arrays in metres and radians)."""

    view: tuple
    goal: np.ndarray
    boxes: np.ndarray
    circles: np.ndarray
    poses: np.ndarray
    actions: np.ndarray
    event: str | None
    pedestrians: np.ndarray
    radii: np.ndarray
    footprint: tuple | None = None

    @classmethod
    def read(cls, rd: _Reader, d, where: str) -> Scene:
        g = rd.get
        view = rd.numbers(g(d, "view", list, where), f"{where}.view", cap=4)
        if view.shape != (4,) or not (view[0] < view[2] and view[1] < view[3]):
            raise rd.error(f"{where}.view", "expected [xmin, ymin, xmax, ymax], min below max")
        poses = rd.numbers(g(d, "poses", list, where), f"{where}.poses", shape_tail=(3,))
        if not len(poses):
            raise rd.error(f"{where}.poses", "expected at least the start pose")
        actions = rd.numbers(g(d, "actions", list, where), f"{where}.actions")
        if len(actions) != len(poses) - 1 or not np.array_equal(actions, np.round(actions)):
            raise rd.error(f"{where}.actions", "expected one integer action per step")
        peds = g(d, "pedestrians", list, where)
        n_ped = len(peds[0]) if peds and isinstance(peds[0], list) else 0
        if n_ped > MAX_PEDESTRIANS:
            raise rd.error(f"{where}.pedestrians", f"more than {MAX_PEDESTRIANS} pedestrians")
        ped = rd.numbers(peds, f"{where}.pedestrians", shape_tail=(n_ped, 2))
        every = g(d, "pedestrian_every", int, where)
        if not 1 <= every <= MAX_STEPS:
            raise rd.error(f"{where}.pedestrian_every", f"expected 1..{MAX_STEPS}")
        if len(ped) not in (0, len(range(0, len(poses), every))):
            raise rd.error(f"{where}.pedestrians", "expected a row every pedestrian_every poses")
        radii = rd.numbers(g(d, "radii", list, where), f"{where}.radii", cap=MAX_PEDESTRIANS)
        if len(ped) and len(radii) != n_ped:
            raise rd.error(f"{where}.radii", "expected one radius per pedestrian")
        goal = rd.numbers(g(d, "goal", list, where), f"{where}.goal", cap=2)
        if goal.shape != (2,):
            raise rd.error(f"{where}.goal", "expected [x, y]")
        fp = g(d, "footprint", list, where, optional=True)
        if fp is not None:
            fp = rd.numbers(fp, f"{where}.footprint", cap=2)
            if fp.shape != (2,) or (fp <= 0).any() or (fp > 10).any():
                raise rd.error(f"{where}.footprint", "expected [length, width] in (0, 10] m")
            fp = tuple(fp.tolist())
        return cls(
            view=tuple(view.tolist()),
            goal=goal,
            boxes=rd.numbers(
                g(d, "boxes", list, where), f"{where}.boxes", shape_tail=(5,), cap=MAX_SHAPES
            ),
            circles=rd.numbers(
                g(d, "circles", list, where), f"{where}.circles", shape_tail=(3,), cap=MAX_SHAPES
            ),
            poses=poses,
            actions=actions.astype(np.int64),
            event=g(d, "event", str, where, optional=True),
            pedestrians=ped,
            radii=radii,
            footprint=fp,
        )


@dataclass(frozen=True)
class Episode:
    seed: int | None
    event: str | None
    scene: Scene | None

    @property
    def failed(self) -> bool:
        return self.event != "goal"


@dataclass(frozen=True)
class EvalRun:
    """One policy in one world of an eval file."""

    policy: str
    content_hash: str | None
    scenario: str
    summary: dict
    episodes: list


@dataclass(frozen=True)
class EvalFile:
    """An ``eval --json`` file read back and checked."""

    path: str
    what: str
    seed: int | None
    backend: str
    runs: list
    pooled: list

    @property
    def trees(self) -> set:
        return {r.content_hash for r in self.runs if r.content_hash}


def load_eval(path) -> EvalFile:
    """Read and check an ``xain-verify eval --json`` file; see the module docstring.

    Raises
    ------
    InputError
        Not JSON, not an eval file of a known version, or a field of the wrong
        kind (the place named).
    """
    rd = _Reader(path)
    doc = _read_json(path)
    _check_format(
        rd, doc, EVAL_FORMAT, EVAL_VERSION, "write it with `xain-verify eval ... --json FILE`"
    )
    g = rd.get
    runs = []
    results = g(doc, "results", list, "")
    for i, entry in enumerate(results):
        where = f"results[{i}]"
        summary = g(entry, "summary", dict, where)
        episodes = []
        eps = g(entry, "episodes", list, where)
        for k, e in enumerate(eps):
            w = f"{where}.episodes[{k}]"
            scene = g(e, "scene", dict, w, optional=True)
            episodes.append(
                Episode(
                    seed=g(e, "seed", int, w, optional=True),
                    event=g(e, "event", str, w, optional=True),
                    scene=None if scene is None else Scene.read(rd, scene, f"{w}.scene"),
                )
            )
        runs.append(
            EvalRun(
                policy=g(entry, "policy", str, where),
                content_hash=g(entry, "content_hash", str, where, optional=True),
                scenario=g(entry, "scenario", str, where),
                summary=_summary(rd, summary, f"{where}.summary"),
                episodes=episodes,
            )
        )
    pooled = []
    for i, entry in enumerate(g(doc, "pooled", list, "", optional=True) or []):
        where = f"pooled[{i}]"
        pooled.append(
            (
                g(entry, "policy", str, where),
                _summary(rd, g(entry, "summary", dict, where), f"{where}.summary"),
            )
        )
    suite = g(doc, "suite", str, "", optional=True)
    what = f"suite {suite}" if suite else f"scenario {g(doc, 'scenario', str, '')}"
    return EvalFile(
        path=os.fspath(path),
        what=what,
        seed=g(doc, "seed", int, "", optional=True),
        backend=g(doc, "backend", str, "", optional=True) or "?",
        runs=runs,
        pooled=pooled,
    )


def _summary(rd: _Reader, d: dict, where: str) -> dict:
    """Numbers, nulls (a mean over nothing: NaN) and [lo, hi] intervals only."""
    out = {}
    for k, v in d.items():
        if isinstance(v, bool) or v is None:
            out[k] = math.nan if v is None else v
        elif isinstance(v, (int, float)):
            out[k] = v
        elif (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        ):
            out[k] = v
        # Anything else (event counts, task extras) is not drawn; ignored.
    if "episodes" not in out:
        raise rd.error(where, "missing key 'episodes'")
    return out


@dataclass(frozen=True)
class Replay:
    """A replay file read back and checked."""

    path: str
    tree: str
    spec: str
    index: int
    leaf: int
    action: str
    realisable: bool
    reason: str
    searched: bool
    witness_reason: str
    observation_equal: bool
    tree_action: str | None
    consequence: str
    forbidden_steps: list
    scene: Scene | None


def load_replay(path) -> Replay:
    """Read and check one ``replay --save`` file; see the module docstring."""
    return _replay(path, _read_json(path))


def _replay(path, doc) -> Replay:
    rd = _Reader(path)
    _check_format(
        rd, doc, REPLAY_FORMAT, REPLAY_VERSION, "write it with `xain-verify replay ... --save DIR`"
    )
    g = rd.get
    scene = g(doc, "scene", dict, "", optional=True)
    scene = None if scene is None else Scene.read(rd, scene, "scene")
    steps = rd.numbers(g(doc, "forbidden_steps", list, ""), "forbidden_steps")
    n = 0 if scene is None else len(scene.actions)
    if not np.array_equal(steps, np.round(steps)) or ((steps < 0) | (steps >= max(n, 1))).any():
        raise rd.error("forbidden_steps", "expected step indices of the scene")
    realisable = g(doc, "realisable", bool, "")
    if realisable and scene is None:
        raise rd.error("scene", "a realisable replay needs its scene")
    return Replay(
        path=os.fspath(path),
        tree=g(doc, "tree", str, ""),
        spec=g(doc, "spec", str, ""),
        index=g(doc, "index", int, ""),
        leaf=g(doc, "leaf", int, ""),
        action=g(doc, "action", str, ""),
        realisable=realisable,
        reason=g(doc, "reason", str, ""),
        searched=g(doc, "searched", bool, ""),
        witness_reason=g(doc, "witness_reason", str, ""),
        observation_equal=g(doc, "observation_equal", bool, ""),
        tree_action=g(doc, "tree_action", str, "", optional=True),
        consequence=g(doc, "consequence", str, ""),
        forbidden_steps=steps.astype(int).tolist(),
        scene=scene,
    )


def load_replays(folder) -> list[Replay]:
    """Every replay file (``*.json`` of format ``xain-replay``) in ``folder``, by name.

    Raises
    ------
    InputError
        ``folder`` is not a folder, holds no replay file, or more than
        :data:`MAX_RECORD_FILES`; or a ``.json`` file in it is a broken replay file
        (JSON files of other formats are skipped).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("not a folder", path=folder, fix="give the folder of `replay --save`")
    files = sorted(p for p in folder.glob("*.json") if p.is_file())
    if len(files) > MAX_RECORD_FILES:
        raise InputError(f"more than {MAX_RECORD_FILES:,} .json files", path=folder)
    out = []
    for p in files:
        doc = _read_json(p)
        if isinstance(doc, dict) and doc.get("format") == REPLAY_FORMAT:
            out.append(_replay(p, doc))
    if not out:
        raise InputError(
            "the folder holds no replay file (.json of format xain-replay)",
            path=folder,
            fix="write replays with `xain-verify replay TREE --report REPORT.json --all --save DIR`",
        )
    return out
