"""The XAI-N warehouse environment: leave the room, find the person, follow without blocking."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..exceptions import InputError
from ._core import NavEnv
from ._scenario import ROBOT_MAX_SPEED, Layout
from ._warehouse_metrics import (
    COLUMNS,
    FOLLOW_MAX,
    FOLLOW_MIN,
    FOLLOW_SUCCESS_SHARE,
    IN_FRONT_M,
    blocking_steps,
    warehouse_episode_metrics,
    warehouse_summary,
)
from ._warehouse_world import (
    ARENA,
    Person,
    sample_near_person,
    sample_person,
    sample_room_pose,
    warehouse_map,
)

__all__ = ["IN_FRONT_M", "STAGES", "WarehouseEnv", "WarehouseStage", "warehouse_stage"]

#: Stage number -> (name, default step limit).
STAGES = {1: ("leave", 300), 2: ("find", 500), 3: ("follow", 300)}


@dataclass(frozen=True)
class WarehouseStage:
    """A warehouse stage as a world to evaluate in (what a scenario is to ``CrowdNavEnv``).

    ``name`` is ``warehouse-leave``, ``warehouse-find`` or ``warehouse-follow``.
    """

    number: int
    name: str
    max_steps: int
    arena: tuple = ARENA
    heldout: bool = False
    path: None = None


def warehouse_stage(spec) -> WarehouseStage | None:
    """The stage named by ``spec`` (1-3, ``"leave"``/``"find"``/``"follow"``, with or without
    the ``warehouse-`` prefix, or a :class:`WarehouseStage`), or None."""
    if isinstance(spec, WarehouseStage):
        return spec
    if isinstance(spec, str):
        text = spec.removeprefix("warehouse-")
        names = {name: k for k, (name, _) in STAGES.items()}
        spec = int(text) if text.isdigit() else names.get(text)
    if isinstance(spec, int) and not isinstance(spec, bool) and spec in STAGES:
        name, steps = STAGES[spec]
        return WarehouseStage(spec, f"warehouse-{name}", steps)
    return None


class WarehouseEnv(NavEnv):
    """A differential-drive robot with a 2-D lidar in a multi-room warehouse
    leaves its room, finds a person and follows them (the XAI-N paper's
    warehouse task, its second environment and the home of the blocking failure).

    The world (:mod:`xain_verify.sim._warehouse_world`): a 16 x 12 m arena,
    four 4 x 4 m rooms with a 1.2 m door each, a hall with two blocks of
    0.9 m shelf pods. A person walks a closed route round the shelves at
    0.4-0.8 m/s and *waits while the robot stands in its path* (the rule of
    :func:`xain_verify.sim._warehouse_metrics.in_path`).

    ## Stages

    ``stage=1`` **leave**: the robot starts in a random room at a random
    pose; the target is the point 2 m out of the room's door. ``stage=2``
    **find**: the same start; the target is the exit point until the robot
    has left the room, then the walking person (the room's way out is handed to
    the robot like a route from a building map; from the person's position
    alone a reactive policy rarely finds the door in the step budget). ``stage=3``
    **follow**: the robot starts in the hall 1.2-2.5 m from the person, facing
    them within 45 degrees (also in front of them, in their way); the target is
    the person, to be followed at 0.8-2.0 m.

    ## Action Space

    ``Discrete(6)`` (default) or ``Discrete(10)`` with ``action_set=10``: the
    actions of the ``warehouse`` schema (those of ``crowdnav``: forward-left,
    rotate-left, forward, stop, forward-right, rotate-right, then the slow
    variants), each a constant ``(v, w)`` held for one 0.1 s step; the robot is
    kinematic (the unicycle model integrated exactly).

    ## Observation Space

    ``Box(213,)`` of float32 with the bounds of the ``warehouse`` schema: the
    target's distance (m, clipped to 20) and bearing (rad, + = left) relative
    to the robot, the previous action (3 = stop at the first step), and the
    10 x 7 radial occupancy grid of the 512-beam lidar at t, t-1 and t-2 (as
    in :class:`~xain_verify.sim.CrowdNavEnv`). The person's position reaches
    the policy only through the target features (the paper's UWB localisation)
    and the lidar, which sees the person as a 0.25 m cylinder.

    ## Rewards

    ``r = r_g + r_c + r_o`` at every step:

    - ``r_g``, stages 1 and 2: ``progress_reward`` (0.2) per metre of progress
      towards the target, and ``goal_reward`` (+20) on success. Stage 3:
      ``follow_reward`` (+0.05) for a step in the following band while the
      person walks, else ``progress_reward`` per metre of progress towards the
      band; ``lost_reward`` (-10) on losing the person.
    - ``r_c``: ``collision_reward`` (-20) on a collision (walls, shelves or the
      person) and the proximity penalty of ``CrowdNavEnv`` (-0.1 at contact,
      0 beyond 0.5 m).
    - ``r_o``: ``oscillation_reward`` (-0.1) on a flagged oscillation window.

    There is no blocking term: a person made to wait does not walk, so a step
    spent blocking earns no follow reward, but nothing else discourages it,
    which is the situation in which the paper found blocking after extraction.

    ## Starting State

    Drawn with ``np_random`` at every ``reset(seed=...)``: the room and pose
    (stages 1-2) or the pose near the person (stage 3), the person's route, its
    starting point on the route and its speed. The previous action is 3 (stop).

    ## Episode End

    - Termination with ``event = "goal"``: stage 1 when the robot centre is in
      the hall 0.5 m past the rooms' wall; stage 2 when, in the hall, it is
      within ``find_distance`` (1.5 m) of the person.
    - Termination with ``event = "collision"`` when the footprint overlaps a
      wall, a shelf or the person (the rule of :mod:`xain_verify.sim._scene`).
    - Stage 3: termination with ``event = "lost"`` when the person is more than
      ``lose_distance`` (5 m) away; at the step limit, truncation with
      ``event = "goal"`` if at least half the steps were in the band, else
      ``"timeout"``.
    - Stages 1-2: truncation with ``event = "timeout"`` at the step limit
      (300, 500; stage 3: 300 steps = 30 s).

    ``info`` at every step: ``scan``, ``pose``, ``goal`` (the target), ``pedestrians``
    (``(1, 3)``: the person's x, y and walking direction, also while waiting),
    ``person_waiting`` (the robot made the person wait this step), ``stage``,
    ``event``.

    ## Arguments

    ``gymnasium.make("xain/Warehouse-v0", stage=3)`` with keyword arguments
    ``stage`` (1, 2, 3 or the names ``"leave"``, ``"find"``, ``"follow"``; as
    worlds for ``xain-verify eval --scenario``: ``warehouse-leave``,
    ``warehouse-find``, ``warehouse-follow``),
    ``backend`` (``"fast"`` or ``"pybullet"``), ``action_set`` (6 or 10),
    ``render_mode`` (None or ``"rgb_array"``), ``max_steps``, ``collision``
    (``"footprint"`` or ``"lidar"``, as for ``CrowdNavEnv``), and the reward
    and distance constants above.
    """

    schema_name = "warehouse"
    #: The baseline follows: it stops within 1.2 m of the target, inside the band
    #: (0.8-2.0 m). Stage 1's target lies beyond the exit line, so it still leaves
    #: the room; following, it stops behind the person, and also in front of them
    #: when the person walks towards it: it blocks (the failure this task is for).
    baseline_kwargs: ClassVar[dict] = {"stop_within": 1.2}
    world_key = "stage"
    task_columns = COLUMNS
    plot_marks = (("blocking", blocking_steps),)
    find_world = staticmethod(warehouse_stage)
    task_metrics = staticmethod(warehouse_episode_metrics)
    task_summary = staticmethod(warehouse_summary)

    def __init__(
        self,
        *,
        stage=1,
        backend: str = "fast",
        action_set: int = 6,
        render_mode: str | None = None,
        max_steps: int | None = None,
        collision: str = "footprint",
        person_speed: tuple[float, float] = (0.4, 0.8),
        find_distance: float = 1.5,
        lose_distance: float = 5.0,
        progress_reward: float = 0.2,
        goal_reward: float = 20.0,
        follow_reward: float = 0.05,
        lost_reward: float = -10.0,
        collision_reward: float = -20.0,
        proximity_reward: float = -0.1,
        proximity_range: float = 0.5,
        oscillation_reward: float = -0.1,
    ) -> None:
        world = warehouse_stage(stage)
        if world is None:
            raise InputError(
                f"unknown warehouse stage {stage!r}", fix="use 1, 2, 3, 'leave', 'find' or 'follow'"
            )
        super().__init__(
            backend=backend,
            action_set=action_set,
            render_mode=render_mode,
            collision=collision,
            proximity_reward=proximity_reward,
            proximity_range=proximity_range,
            oscillation_reward=oscillation_reward,
        )
        self._check_numbers(
            max_steps=max_steps,
            positive={
                "find_distance": find_distance,
                "lose_distance": lose_distance,
                "person_speed[0]": person_speed[0],
            },
            finite={
                "person_speed[1]": person_speed[1],
                "progress_reward": progress_reward,
                "goal_reward": goal_reward,
                "follow_reward": follow_reward,
                "lost_reward": lost_reward,
                "collision_reward": collision_reward,
            },
        )
        if not person_speed[0] <= person_speed[1] <= ROBOT_MAX_SPEED:
            raise InputError(
                f"person_speed must be [low, high] with low <= high <= {ROBOT_MAX_SPEED:g} m/s "
                f"(the robot's top speed), got {person_speed!r}"
            )
        self.scenario = world
        self.stage = world.number
        self.world = warehouse_map()
        self.max_steps = world.max_steps if max_steps is None else int(max_steps)
        self.person_speed = tuple(person_speed)
        self.find_distance = find_distance
        self.lose_distance = lose_distance
        self.progress_reward = progress_reward
        self.goal_reward = goal_reward
        self.follow_reward = follow_reward
        self.lost_reward = lost_reward
        self.collision_reward = collision_reward
        self._person: Person | None = None

    @property
    def arena(self):
        return self.world.arena

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise InputError(
                f"WarehouseEnv.reset takes no options, got {sorted(options)!r}",
                fix="scene injection is CrowdNavEnv's; the warehouse draws its episodes",
            )
        super().reset(seed=seed)
        rng, world = self.np_random, self.world
        room = int(rng.integers(len(world.rooms)))
        person = sample_person(rng, world, self.person_speed)
        if self.stage == 3:
            pose = sample_near_person(rng, world, person, (1.2, 2.5))
            while pose is None:  # rare: the person stands where no free pose is near
                person = sample_person(rng, world, self.person_speed)
                pose = sample_near_person(rng, world, person, (1.2, 2.5))
        else:
            pose = sample_room_pose(rng, world, room)
        self._person = person
        self._room = room
        self._exit = world.exit_point(room)
        self._was_out = world.left_room(pose)
        target = person.pos.copy() if self.stage == 3 else self._exit.copy()
        layout = Layout(
            start=pose,
            goal=target,
            boxes=world.boxes,
            circles=np.zeros((0, 3)),
            routes=[person.route],
            speeds=np.array([person.speed]),
            radii=np.array([person.radius]),
        )
        self._begin(layout, person.pos[None])
        self._in_band = 0
        return self._observation(), self._info(None)

    def step(self, action):
        self._move_robot(action)
        person = self._person
        person.step(self._pose[:2], self.dt)
        scan, collided = self._world.sense(self._pose, person.pos[None])
        return self._conclude(scan, collided)

    def _band_gap(self, d: float) -> float:
        return max(FOLLOW_MIN - d, d - FOLLOW_MAX, 0.0)

    def _conclude(self, scan: np.ndarray, collided: bool):
        collided = self._sensed(scan, collided)
        person = self._person
        out = self.world.left_room(self._pose)
        if self.stage == 3 or (self.stage == 2 and out):
            self._target = person.pos.copy()
        elif self.stage == 2:
            self._target = self._exit.copy()
        dist = self._target_distance()
        if self.stage == 2 and out != self._was_out:
            self._dist = dist  # the target switched: no progress reward for the jump
        self._was_out = out
        if self.stage == 3:
            in_band = self._band_gap(dist) == 0.0
            self._in_band += in_band
            if in_band and not person.waiting:
                reward = self.follow_reward
            else:
                reward = self.progress_reward * (self._band_gap(self._dist) - self._band_gap(dist))
        else:
            reward = self.progress_reward * (self._dist - dist)
        self._dist = dist
        reward = self._shaping(reward, scan)

        event = None
        if collided:
            event = "collision"
            reward += self.collision_reward
        elif self.stage == 1 and out:
            event = "goal"
        elif self.stage == 2 and out and dist <= self.find_distance:
            event = "goal"
        elif self.stage == 3 and dist > self.lose_distance:
            event = "lost"
            reward += self.lost_reward
        if event == "goal":
            reward += self.goal_reward
        terminated = event is not None
        truncated = not terminated and self._steps >= self.max_steps
        if truncated:
            share = self._in_band / self._steps
            event = "goal" if self.stage == 3 and share >= FOLLOW_SUCCESS_SHARE else "timeout"
        return self._observation(), float(reward), terminated, truncated, self._info(event)

    def _pedestrian_poses(self) -> np.ndarray:
        return self._person.poses

    def _info(self, event) -> dict:
        info = super()._info(event)
        info["person_waiting"] = self._person.waiting
        info["stage"] = self.stage
        return info
