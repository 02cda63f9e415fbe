"""Witness replay: a formal counterexample as a physical scene, and what happens next.

A witness of ``check`` is one state: goal distance and bearing, the previous
action, and three occupancy frames (t, t-1, t-2). :func:`realise` looks for
a scene whose lidar produces exactly that state, and :func:`replay` runs the
tree on from it.

The scene
---------
The robot stands at the origin facing +x at time t. Its poses at t-1 and
t-2 follow from the motion model run backwards: the previous action (the
witness's) leads from t-1 to t, and some action, tried in turn (the
previous action first, then stop, then the rest), from t-2 to t-1. Each
frame is sensed at its own pose (``reset(options={"history": ...})``).
Obstacles are thin pillars (2 cm radius), each centred on a beam inside
one occupied cell of one frame. A pillar is *safe* when, from each of the
three poses, every beam that could meet it ends in an occupied cell of that
frame (or it is out of range or out of view), and it does not touch the
robot's footprint at any of the poses. Safe pillars are picked greedily
until every occupied cell of every frame is lit; the scene is then sensed
with the ray caster, and cells left dark by a nearer pillar get another
pillar. The goal is placed at the witness's distance and bearing. The scene
is finally built in pybullet through ``CrowdNavEnv.reset(options=...)`` and
the observation is compared with the witness cell for cell.

Not realisable
--------------
A witness is reported as not realisable, with the reason, when: the goal is
already within the goal tolerance (the episode has ended); the previous
action is not an action index; an occupied cell admits no pillar that
stays clear of the footprint; every pillar in an occupied cell would also
light a free cell of another frame (the frames are inconsistent with the
motion and a still world); or a cell stays dark behind nearer hits on every
beam through it. The search is sound for "realisable" (the scene is built
and checked) but not complete for "not realisable": a scene with moving
pedestrians or larger shapes might realise a witness that pillars cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..sim.scene import BEAM_ANGLES, MAX_RANGE, GridFolder, Layout, cast_rays, footprint_clearance

__all__ = ["Realisation", "realise", "realise_in_box", "replay"]

PILLAR_RADIUS = 0.02
_STEP = float(BEAM_ANGLES[1] - BEAM_ANGLES[0])
_DT = 0.1
_ROUNDS = 6


@dataclass
class Realisation:
    """A witness turned into a scene, or the reason it cannot be.

    Attributes
    ----------
    realisable : bool
    reason : str
        Why not (empty when realisable).
    layout : Layout or None
        The scene at t (pillars, goal, the robot at the origin).
    previous_action : int
    history : list of ndarray
        Robot poses at t-1 and t-2.
    state : ndarray or None
        The observation the scene produces (float32): the witness itself, or,
        from :func:`realise_in_box`, the state found in the box.
    """

    realisable: bool
    reason: str = ""
    layout: Layout | None = None
    previous_action: int = 3
    history: list = field(default_factory=list)
    state: np.ndarray | None = None

    @property
    def options(self) -> dict:
        """The ``reset(options=...)`` of :class:`~xain_verify.sim.CrowdNavEnv` that builds it."""
        return {
            "layout": self.layout,
            "previous_action": self.previous_action,
            "history": self.history,
        }

    def describe(self, schema) -> str:
        """The scene in one line: pillars, goal, the previous action, the robot's poses."""
        g = self.layout.goal
        poses = [f"t-{k + 1} {_pose_text(p)}" for k, p in enumerate(self.history[:2])]
        return (
            f"{len(self.layout.circles)} pillars, goal at ({g[0]:.3f}, {g[1]:.3f}) m, previous "
            f"action {schema.actions[self.previous_action].name}, robot at " + ", ".join(poses)
        )


def _pose_text(p) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f} rad)"


def _unwrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _before(pose, v, w):
    """The pose from which the command ``(v, w)`` held for one step reaches ``pose``."""
    x, y, th = pose
    if w == 0.0:
        return np.array([x - v * _DT * math.cos(th), y - v * _DT * math.sin(th), th])
    th0 = th - w * _DT
    return np.array(
        [
            x - v / w * (math.sin(th) - math.sin(th0)),
            y + v / w * (math.cos(th) - math.cos(th0)),
            _unwrap(th0),
        ]
    )


class _Geometry:
    """Which cells of a frame a pillar can light, seen from one pose."""

    def __init__(self, grid) -> None:
        self.edges = np.asarray(grid.row_edges_m, float)
        self.rows, self.cols = grid.rows, grid.cols
        self.beam_col = GridFolder(grid).beam_col

    def rows_of(self, lo, hi):
        """Rows whose ranges meet ``[lo, hi]`` (below the first edge or past the range: none)."""
        e = self.edges
        return [r for r in range(self.rows) if lo < e[r + 1] and hi >= e[r] and e[r] < MAX_RANGE]

    def seen(self, pose, cx, cy, rho):
        """``(cells, hit)``: cells a pillar may light from ``pose`` and whether a beam surely
        meets it; ``cells`` is None when the pillar covers the lidar."""
        dx, dy = cx - pose[0], cy - pose[1]
        d = math.hypot(dx, dy)
        if d <= rho:
            return None, True
        if d - rho >= MAX_RANGE:
            return set(), False
        theta = _unwrap(math.atan2(dy, dx) - pose[2])
        half = math.asin(rho / d)
        off = np.abs(_unwrap(BEAM_ANGLES - theta))
        beams = np.flatnonzero(off <= half + _STEP)
        if not len(beams):
            return set(), False
        rows = self.rows_of(d - rho, min(d, MAX_RANGE))
        cols = set(self.beam_col[beams].tolist())
        hit = bool((off < 0.8 * half).any()) and d < MAX_RANGE
        return {(r, c) for r in rows for c in cols}, hit


def realise(witness, *, schema, goal_tolerance: float = 0.3) -> Realisation:
    """Find a scene whose observation is ``witness``, or say why there is none.

    Parameters
    ----------
    witness : ndarray of shape (n_features,)
        A state of the ``crowdnav`` schema.
    schema : Schema
    goal_tolerance : float
        The env's goal tolerance (m).
    """
    w = np.asarray(witness, np.float64)
    frames = _frames(w, schema)
    return _realise(w, schema, goal_tolerance, [w[schema.feature_index("prev_action")]], frames)


def realise_in_box(
    witness, lo, hi, *, schema, goal_tolerance: float = 0.3, accept=None
) -> Realisation:
    """A scene whose observation lies in the box ``lo..hi`` and equals ``witness`` at t.

    For a witness :func:`realise` finds inconsistent with the motion (an
    obstacle at t and an empty frame t-1 in front of a robot that drove): the
    goal and the occupied cells at t stay the witness's, the earlier frames
    are what a still world shows from the earlier poses, constrained only by
    the box (its cells fixed at 1 are lit, its cells fixed at 0 stay dark),
    and the previous action is any the box allows (the witness's first).
    Frame t is tried as the witness has it first, then with more cells lit
    where the box allows them. The
    returned :attr:`Realisation.state` is the observation the scene gives;
    it lies in the box. ``accept(state) -> bool`` (e.g. the spec's condition,
    exactly) rejects a scene and the search goes on.
    """
    w = np.asarray(witness, np.float64)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    grid = schema.grid
    t_frame = _frames(w, schema)[0]
    n = len(grid.frames)
    allow = [hi[grid.indices(k)] >= 1 for k in range(n)]
    want = [t_frame | (lo[grid.indices(0)] >= 1)] + [lo[grid.indices(k)] >= 1 for k in range(1, n)]
    i = schema.feature_index("prev_action")
    first = w[i]
    previous = [
        first,
        *(a for a in range(len(schema.actions)) if lo[i] <= a <= hi[i] and a != first),
    ]
    # Frame t as the witness has it first; then also lit wherever the box allows (an
    # obstacle the box requires earlier may show at t too), ``accept`` judging the result.
    strict = _realise(w, schema, goal_tolerance, previous, want, [t_frame, *allow[1:]], accept)
    if strict.realisable:
        return strict
    loose = _realise(w, schema, goal_tolerance, previous, want, allow, accept)
    return loose if loose.realisable else strict


def _frames(w, schema) -> list[np.ndarray]:
    grid = schema.grid
    return [w[grid.indices(k)].reshape(grid.rows, grid.cols) > 0.5 for k in range(len(grid.frames))]


def _realise(w, schema, goal_tolerance, previous, want, allow=None, accept=None) -> Realisation:
    """The first scene, over the previous actions ``previous`` and every action from t-2
    to t-1, whose frames light every ``want`` cell and only ``allow`` cells (default:
    exactly ``want``) and whose state ``accept`` takes (default: any)."""
    dist = w[schema.feature_index("goal_dist")]
    bearing = w[schema.feature_index("goal_bearing")]
    if dist <= goal_tolerance:
        return Realisation(
            False,
            f"goal already reached: goal_dist = {dist:g} m is within the {goal_tolerance:g} m "
            "goal tolerance, so the episode has ended before the policy acts",
        )
    bad = [p for p in previous if not float(p).is_integer() or not 0 <= p < len(schema.actions)]
    if bad:
        return Realisation(False, f"prev_action = {bad[0]:g} is not an action index")
    allow = want if allow is None else allow
    b = float(np.clip(bearing, -math.pi, math.pi))
    goal = np.array([dist * math.cos(b), dist * math.sin(b)])
    p0 = np.zeros(3)
    first_reason = None
    for prev in (int(p) for p in previous):
        a = schema.actions[prev]
        p1 = _before(p0, a.v, a.w)
        order = [prev, schema.action_index("stop"), *range(len(schema.actions))]
        for a2 in dict.fromkeys(order):
            act = schema.actions[a2]
            poses = [p0, p1, _before(p1, act.v, act.w)][: len(want)]
            placed = _place(poses, want, allow, schema)
            if placed.circles is not None:
                circles, got = placed.circles, placed.frames
                layout = Layout(
                    start=p0,
                    goal=goal,
                    boxes=np.zeros((0, 5)),
                    circles=circles,
                    routes=[],
                    speeds=np.zeros(0),
                    radii=np.zeros(0),
                )
                state = w.astype(np.float32)
                state[schema.feature_index("prev_action")] = prev
                grid = schema.grid
                for k, frame in enumerate(got):
                    state[grid.indices(k)] = frame
                if accept is not None and not accept(state):
                    first_reason = first_reason or "no scene found satisfies the condition"
                    continue
                return Realisation(
                    True, "", layout, prev, [p.copy() for p in poses[1:]], state=state
                )
            first_reason = first_reason or placed.reason
    return Realisation(False, first_reason + " (tried every action from t-2 to t-1)")


@dataclass(frozen=True)
class _Placement:
    """Pillars that light the wanted cells (``circles``, ``frames``: what each pose
    senses), or the ``reason`` there are none (``circles`` None)."""

    circles: np.ndarray | None
    frames: list | None = None
    reason: str = ""

    @classmethod
    def failed(cls, reason: str) -> _Placement:
        return cls(None, None, reason)


@dataclass
class _Candidates:
    """Pillar positions that light cells without spilling outside ``allow``.

    ``covers[i]``: the cells (frame, row, col) candidate ``i`` lights alone;
    ``trouble[cell]``: for each wanted cell, how many spots failed by hitting
    the robot's footprint, and which free cells of other frames they spilled into.
    """

    centres: list = field(default_factory=list)
    covers: list = field(default_factory=list)
    trouble: dict = field(default_factory=dict)


def _candidates(poses, wanted, allow, geo) -> _Candidates:
    """Candidates centred on every other beam of each wanted cell, at a few ranges."""
    rho = PILLAR_RADIUS
    out = _Candidates()
    for k, r, c in sorted(wanted):
        lo, hi = geo.edges[r] + rho + 1e-3, min(geo.edges[r + 1], MAX_RANGE) - 1e-3
        beams = np.flatnonzero(geo.beam_col == c)[1:-1:2]
        why = {"footprint": 0, "spill": {}}
        for d in np.linspace(lo, hi, 4) if hi > lo else []:
            for beam in beams:
                ang = poses[k][2] + BEAM_ANGLES[beam]
                cx, cy = poses[k][0] + d * math.cos(ang), poses[k][1] + d * math.sin(ang)
                pillar = np.array([[cx, cy, rho]])
                if any(footprint_clearance(p, np.zeros((0, 5)), pillar)[0] <= 0 for p in poses):
                    why["footprint"] += 1
                    continue
                cov = _lit_alone(poses, k, cx, cy, allow, geo, why)
                if cov is not None:
                    out.centres.append((cx, cy))
                    out.covers.append(cov)
        out.trouble[(k, r, c)] = why
    return out


def _lit_alone(poses, k, cx, cy, allow, geo, why) -> set | None:
    """The cells a pillar at ``(cx, cy)`` lights alone from each pose; None if it
    lights a cell outside ``allow`` (a spill into another frame counts in ``why``)."""
    cov = set()
    for j, p in enumerate(poses):
        cells, hit = geo.seen(p, cx, cy, PILLAR_RADIUS)
        bad = [] if cells is None else [x for x in cells if not allow[j][x]]
        if cells is None or bad:
            if bad and j != k:  # spilling within its own frame is a bad spot, not a reason
                key = (j, bad[0])
                why["spill"][key] = why["spill"].get(key, 0) + 1
            return None
        if hit and len(cells) == 1:
            cov.add((j, *next(iter(cells))))
    return cov


def _why_dark(cell, why: dict, grid) -> str:
    """Why no candidate lights ``cell``: a spill, the footprint, or no spot at all."""
    k, r, c = cell
    if why["spill"]:
        j, other = max(why["spill"], key=why["spill"].get)
        return (
            f"frames inconsistent with the motion: every obstacle in {grid.cell_name(k, r, c)} "
            f"would also show in {grid.cell_name(j, *other)}, which is free"
        )
    if why["footprint"]:
        return (
            f"{grid.cell_name(k, r, c)} lies inside the robot's footprint: no "
            f"{PILLAR_RADIUS * 100:g} cm pillar fits in its part outside (a collision)"
        )
    return f"no obstacle can light {grid.cell_name(k, r, c)} alone"


def _place(poses, want, allow, schema) -> _Placement:
    """Pillars that, from ``poses``, light every cell of ``want`` and no cell outside
    ``allow`` (per frame, rows x cols bool).

    A greedy cover of the wanted cells by :func:`_candidates`, then the frames the
    chosen pillars really give (a pillar can shadow another's cell or light a free
    one); up to ``_ROUNDS`` rounds add pillars for what is still dark.
    """
    grid = schema.grid
    wanted = {(k, r, c) for k, f in enumerate(want) for r, c in zip(*np.nonzero(f), strict=True)}
    cand = _candidates(poses, wanted, allow, _Geometry(grid))
    chosen: list[int] = []
    lit: set = set()
    for _ in range(_ROUNDS):
        missing = wanted - lit
        if not missing:
            break
        # Greedy cover of what is still dark, skipping pillars already placed.
        todo = set(missing)
        while todo:
            best = max(
                (i for i in range(len(cand.centres)) if i not in chosen),
                key=lambda i: len(cand.covers[i] & todo),
                default=None,
            )
            if best is None or not cand.covers[best] & todo:
                break
            chosen.append(best)
            todo -= cand.covers[best]
        if todo:
            cell = sorted(todo)[0]
            return _Placement.failed(_why_dark(cell, cand.trouble[cell], grid))
        circles = np.array([[*cand.centres[i], PILLAR_RADIUS] for i in chosen])
        lit, sensed = set(), []
        for j, p in enumerate(poses):
            got = _frame_at(schema, p, circles)
            extra = got & ~allow[j]
            if extra.any():
                r, c = map(int, np.argwhere(extra)[0])
                return _Placement.failed(
                    f"a free cell {grid.cell_name(j, r, c)} is lit by the obstacles of other cells"
                )
            lit |= {(j, int(r), int(c)) for r, c in np.argwhere(got)}
            sensed.append(got)
    missing = wanted - lit
    if missing:
        k, r, c = sorted(missing)[0]
        return _Placement.failed(
            f"{grid.cell_name(k, r, c)} is hidden behind nearer hits on every beam through it"
        )
    circles = np.array([[*cand.centres[i], PILLAR_RADIUS] for i in chosen]).reshape(-1, 3)
    if not chosen:  # no pillar: every frame is empty
        sensed = [np.zeros((grid.rows, grid.cols), dtype=bool) for _ in poses]
    return _Placement(circles, sensed)


def _frame_at(schema, pose, circles) -> np.ndarray:
    """The occupancy frame (rows x cols, bool) the ray caster gives at ``pose``."""
    grid = schema.grid
    ranges = cast_rays(pose, np.zeros((0, 5)), circles)
    return GridFolder(grid)(ranges).reshape(grid.rows, grid.cols) > 0.5


def replay(
    tree,
    witness,
    action: str,
    *,
    steps: int = 50,
    backend: str = "pybullet",
    leaf: int | None = None,
    condition=None,
    spec=None,
):
    """Realise a witness, check it in the simulator, and run the tree on from it.

    With ``spec`` (the report's spec bound to the schema), the run is judged
    against it: ``situation`` says whether the spec's condition (its
    ``assume`` included) holds on the simulator's own observation at step 0,
    ``forbidden_taken`` whether the tree's action there is one the spec
    forbids, and ``forbidden_steps`` lists every step at which both hold.
    :func:`~xain_verify.simtest.reproduced` needs both at step 0.

    With ``leaf`` and ``condition`` (the violation's leaf and the bound spec's
    condition), a witness that is not realisable is not the end: the leaf's
    box is searched (:func:`realise_in_box`) for a realisable state with the
    witness's frame t on which the condition holds exactly, and that state is
    replayed instead (``searched``; ``witness_reason`` says why the witness
    itself was not realisable).

    Returns
    -------
    dict
        ``realisable``, ``reason``, ``searched``; when realisable also
        ``state`` (what was replayed), ``observation_equal`` (every grid cell
        and the previous action equal, goal distance and bearing within
        float32 rounding), ``mismatch`` (feature names that differ),
        ``action`` (the tree's choice in the scene), ``reported`` (the
        witness's action), ``consequence`` (a sentence), ``trajectory``,
        ``realisation``, and ``situation``, ``forbidden_taken``,
        ``forbidden_steps`` (None without ``spec``).
    """
    from ..sim import CrowdNavEnv
    from ..sim.metrics import Trajectory, freeze_events, step_lengths
    from ..verify import lang

    schema = tree.schema
    r = realise(witness, schema=schema)
    out = {"realisable": r.realisable, "reason": r.reason, "realisation": r, "searched": False}
    if not r.realisable and leaf is not None and condition is not None:
        box = tree.leaf_boxes(domain=True, leaves=[int(leaf)])

        def violates(state):
            x = state[None]
            return bool(tree.apply(x)[0] == leaf and lang.evaluate_batch(condition, x)[0])

        found = realise_in_box(witness, box.low[0], box.high[0], schema=schema, accept=violates)
        if found.realisable:
            out.update(
                realisable=True,
                searched=True,
                witness_reason=r.reason,
                reason="",
                realisation=found,
            )
            r = found
    if not r.realisable:
        return out
    witness = r.state
    out["state"] = witness
    env = CrowdNavEnv(
        scenario=_empty_scenario(r.layout.goal), backend=backend, action_set=10, max_steps=steps
    )
    try:
        obs, info = env.reset(options=r.options)
        w = np.asarray(witness, np.float32)
        names = schema.feature_names
        diff = np.flatnonzero(obs != w)
        real = [schema.feature_index("goal_dist"), schema.feature_index("goal_bearing")]
        close = np.isclose(obs[real], w[real], rtol=1e-6, atol=1e-6)
        mismatch = [int(i) for i in diff if i not in real] + [
            int(i) for i, ok in zip(real, close, strict=True) if not ok
        ]
        out["observation_equal"] = not mismatch
        out["mismatch"] = [names[i] for i in mismatch]
        first = int(np.asarray(tree.predict(obs[None]))[0])
        out["action"] = schema.actions[first].name
        out["reported"] = action
        poses, actions, rewards, states = [info["pose"]], [], [], []
        a, event = first, None
        for _ in range(steps):
            states.append(obs)
            obs, reward, term, trunc, info = env.step(a)
            poses.append(info["pose"])
            actions.append(a)
            rewards.append(reward)
            if term or trunc:
                event = info["event"]
                break
            a = int(np.asarray(tree.predict(obs[None]))[0])
    finally:
        env.close()
    traj = Trajectory(
        actions=actions,
        rewards=rewards,
        event=event,
        poses=poses,
        goal=r.layout.goal,
        states=np.asarray(states, np.float32).reshape(len(states), -1),
    )
    out["trajectory"] = traj
    out.update(situation=None, forbidden_taken=None, forbidden_steps=None)
    if spec is not None and traj.length:
        holds = np.asarray(lang.evaluate_batch(spec.condition, traj.states), bool)
        taken = np.isin(np.asarray(actions), sorted(spec.forbidden))
        out.update(
            situation=bool(holds[0]),
            forbidden_taken=bool(taken[0]),
            forbidden_steps=np.flatnonzero(holds & taken).tolist(),
        )
    moved = float(step_lengths(traj.poses).sum())
    turned = float(np.abs(np.diff(np.unwrap(traj.poses[:, 2]))).sum())
    n = traj.length
    if event == "collision":
        text = f"collides at step {n}"
    elif event == "goal":
        text = f"reaches the goal at step {n}"
    elif moved < 1e-3 and turned < 1e-3:
        text = f"stays frozen for {n} steps (moves {moved:.3f} m, turns {turned:.3f} rad)"
    else:
        frozen = freeze_events(traj)
        text = f"moves {moved:.2f} m and turns {turned:.2f} rad in {n} steps"
        if frozen:
            s, e = frozen[0]
            text += f", standing still from step {s} for {e - s} steps"
    out["consequence"] = text
    return out


def _empty_scenario(goal):
    """An open 60 x 60 m arena around the origin: walls far beyond the 4 m lidar."""
    from ._world import World

    return World(
        {
            "name": "replay",
            "description": "witness replay",
            "arena": {"size": [60.0, 60.0]},
            "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
            "goal": {"x": float(goal[0]), "y": float(goal[1])},
        }
    ).to_scenario()
