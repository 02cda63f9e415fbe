"""The navigation core shared by the envs: robot, lidar, grid, frames, bookkeeping.

:class:`NavEnv` is a gymnasium env without a task. It owns what every XAI-N
navigation task has in common:

- the schema the env speaks (``schema_name``, a class attribute of the task)
  and the spaces derived from it;
- the kinematic differential-drive robot (the unicycle model integrated exactly
  over the 0.1 s step);
- the world backend (``fast`` or ``pybullet``), the 512-beam lidar and the
  radial occupancy grid, and the three-frame history;
- the collision rule (``collision="footprint"``, the default, or ``"lidar"``,
  the paper's public env: nearest range under ``LIDAR_COLLISION_RANGE``);
- the observation: target distance and bearing, the previous action, the three
  grid frames;
- the episode bookkeeping: step count, previous action, the oscillation window,
  the proximity and oscillation reward terms, ``info`` and rendering.

A task subclass (:class:`~xain_verify.sim.CrowdNavEnv`,
:class:`~xain_verify.sim.WarehouseEnv`) samples its episode in ``reset``, moves
its pedestrians, and decides rewards and episode ends in ``_conclude``. The
subclass sets ``self._target`` (the point the observation's first two features
describe) and ``self._dist`` (the robot's distance to it).
"""

from __future__ import annotations

import math
from collections import deque
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .._limits import MAX_EPISODE_STEPS
from ..exceptions import InputError
from ..model import load_schema
from ._lidar import MAX_RANGE, GridFolder, make_world
from .metrics import OSCILLATION_WINDOW, turn_signs, window_oscillates

__all__ = ["COLLISION_RULES", "LIDAR_COLLISION_RANGE", "NavEnv"]

#: ``collision=`` values: the footprint overlap (default) or the paper's lidar rule.
COLLISION_RULES = ("footprint", "lidar")
#: The paper's public env flags a collision when the nearest lidar range is under this (m).
LIDAR_COLLISION_RANGE = 0.22


class NavEnv(gym.Env):
    """Robot, sensing, observation and bookkeeping; a task subclass adds the rest.

    Parameters
    ----------
    backend : {"fast", "pybullet"}
    action_set : {6, 10}
        The schema's first 6 or all 10 actions.
    render_mode : None or "rgb_array"
    collision : {"footprint", "lidar"}
        The collision rule (see the module docstring).
    proximity_reward, proximity_range, oscillation_reward : float
        The shared reward terms (see :meth:`_shaping`).

    Notes
    -----
    The schema must start with the target's distance and bearing and the
    previous action, followed by the grid at offset 3 (the XAI-N 213-feature
    layout); ``target_features`` names the first two for the task's schema.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    dt = 0.1
    #: The policy schema of the task's observations and actions.
    schema_name: ClassVar[str]
    #: Schema names of the target distance and bearing features.
    target_features: ClassVar[tuple[str, str]] = ("goal_dist", "goal_bearing")
    #: Keyword arguments of the task's :meth:`baseline` controller.
    baseline_kwargs: ClassVar[dict] = {}
    #: The constructor keyword that selects a world (a scenario, a stage).
    world_key: ClassVar[str]
    #: The task's own columns for :func:`~xain_verify.sim.metrics.format_table`.
    task_columns: ClassVar[list] = []
    #: The task's own plot marks: ``(name, flags(trajectory) -> bool (T,))`` pairs.
    plot_marks: ClassVar[tuple] = ()

    def __init__(
        self,
        *,
        backend: str = "fast",
        action_set: int = 6,
        render_mode: str | None = None,
        collision: str = "footprint",
        proximity_reward: float = -0.1,
        proximity_range: float = 0.5,
        oscillation_reward: float = -0.1,
    ) -> None:
        if action_set not in (6, 10):
            raise InputError(f"action_set must be 6 or 10, got {action_set!r}")
        if backend not in ("fast", "pybullet"):
            raise InputError(f"unknown backend {backend!r}", fix="use 'fast' or 'pybullet'")
        if collision not in COLLISION_RULES:
            raise InputError(
                f"unknown collision rule {collision!r}", fix="use 'footprint' or 'lidar'"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(f"unknown render_mode {render_mode!r}", fix="use 'rgb_array'")
        self._check_numbers(
            positive={"proximity_range": proximity_range},
            finite={"proximity_reward": proximity_reward, "oscillation_reward": oscillation_reward},
        )
        self.schema = load_schema(self.schema_name)
        self.backend = backend
        self.collision = collision
        self.render_mode = render_mode
        self.proximity_reward = proximity_reward
        self.proximity_range = proximity_range
        self.oscillation_reward = oscillation_reward

        schema = self.schema
        layout = [schema.feature_index(n) for n in (*self.target_features, "prev_action")]
        if layout != [0, 1, 2] or schema.grid.offset != 3:
            raise InputError(
                f"schema {schema.name!r} does not have the XAI-N layout "
                f"({', '.join(self.target_features)}, prev_action, then the grid)"
            )
        actions = schema.actions[:action_set]
        self._v = np.array([a.v for a in actions])
        self._w = np.array([a.w for a in actions])
        self._signs = turn_signs(range(action_set), schema).tolist()
        self._stop = schema.action_index("stop")
        self._grid = GridFolder(schema.grid)
        self._d_max = float(schema.high[0])
        self._obs_size = len(schema.low)
        self.action_space = spaces.Discrete(action_set)
        # The checker's domain, by construction (one definition: Schema.observation_bounds).
        self.observation_space = spaces.Box(*schema.observation_bounds(), dtype=np.float32)
        self._world = make_world(backend)
        self._layout = None

    # -- for subclasses -------------------------------------------------------------------------

    @staticmethod
    def _check_numbers(*, max_steps=None, positive=(), finite=()) -> None:
        """Refuse a step limit outside ``1..MAX_EPISODE_STEPS`` and constants that are not
        (positive) finite numbers, naming the argument."""
        if max_steps is not None and (
            isinstance(max_steps, bool)
            or not isinstance(max_steps, int)
            or not 1 <= max_steps <= MAX_EPISODE_STEPS
        ):
            raise InputError(
                f"max_steps must be an integer in 1..{MAX_EPISODE_STEPS}, got {max_steps!r}"
            )
        for names, must_be_positive in ((positive, True), (finite, False)):
            for name, value in dict(names).items():
                if (
                    isinstance(value, bool)
                    or not isinstance(value, int | float)
                    or not math.isfinite(value)
                    or (must_be_positive and value <= 0)
                ):
                    kind = "a positive finite number" if must_be_positive else "a finite number"
                    raise InputError(f"{name} must be {kind}, got {value!r}")

    def _begin(
        self, layout, pedestrians_xy: np.ndarray, *, previous_action=None, history=()
    ) -> None:
        """Build the world of ``layout`` and start the bookkeeping of a new episode.

        Sets the pose, the first scan and frames, and ``_target`` (``layout.goal``)
        and ``_dist``. An injected scene (``reset(options=...)``) may give the
        previous action and up to two earlier robot poses (newest first) whose
        scans fill the t-1 and t-2 frames; by default they repeat the first frame.
        """
        self._layout = layout
        self._world.build(layout.boxes, layout.circles, layout.radii)
        self._pose = layout.start.astype(float).copy()
        self._target = layout.goal.astype(float).copy()
        self._steps = 0
        self._prev_action = self._stop if previous_action is None else previous_action
        self._recent = deque([0] * OSCILLATION_WINDOW, maxlen=OSCILLATION_WINDOW)
        self._scan, _ = self._world.sense(self._pose, pedestrians_xy)
        frames = [self._grid(self._scan)]
        for pose in history:
            frames.append(self._grid(self._world.sense(pose, pedestrians_xy)[0]))
        self._frames = deque(frames + frames[-1:] * (3 - len(frames)), maxlen=3)
        self._dist = self._target_distance()

    def _move_robot(self, action) -> np.ndarray:
        """Apply ``action`` for one step; return the robot's position before it."""
        if self._layout is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a < self.action_space.n:
            raise InputError(f"action {action!r} is outside Discrete({self.action_space.n})")
        v, w = self._v[a], self._w[a]
        x, y, th = self._pose
        if w == 0.0:
            x, y = x + v * self.dt * math.cos(th), y + v * self.dt * math.sin(th)
        else:
            th1 = th + w * self.dt
            x += v / w * (math.sin(th1) - math.sin(th))
            y -= v / w * (math.cos(th1) - math.cos(th))
            th = th1
        th = (th + math.pi) % (2 * math.pi) - math.pi
        before = self._pose[:2]
        self._pose = np.array([x, y, th])
        self._steps += 1
        self._prev_action = a
        self._recent.append(self._signs[a])
        return before

    def _sensed(self, scan: np.ndarray, collided: bool) -> bool:
        """Take the scan at the new pose (the newest grid frame); return the collision verdict.

        ``collided`` is the backend's footprint verdict; under ``collision="lidar"``
        the verdict is the scan's instead.
        """
        self._scan = scan
        self._frames.appendleft(self._grid(scan))
        if self.collision == "lidar":
            return float(scan.min()) < LIDAR_COLLISION_RANGE
        return collided

    def _shaping(self, reward: float, scan: np.ndarray) -> float:
        """``reward`` plus the proximity penalty and the oscillation penalty of this step.

        Proximity: ``proximity_reward * (1 - d / proximity_range)`` when the nearest
        lidar range ``d`` is under ``proximity_range``; oscillation:
        ``oscillation_reward`` when the last five actions form an oscillation.
        """
        nearest = float(scan.min())
        if nearest < self.proximity_range:
            reward += self.proximity_reward * (1.0 - nearest / self.proximity_range)
        s0, s1, _, s3, s4 = self._recent
        if self._steps >= OSCILLATION_WINDOW and window_oscillates(s0, s1, s3, s4):
            reward += self.oscillation_reward
        return reward

    def _target_distance(self) -> float:
        return math.hypot(self._target[0] - self._pose[0], self._target[1] - self._pose[1])

    def _observation(self) -> np.ndarray:
        dx, dy = self._target[0] - self._pose[0], self._target[1] - self._pose[1]
        bearing = (math.atan2(dy, dx) - self._pose[2] + math.pi) % (2 * math.pi) - math.pi
        # In bounds by construction: float32 rounding keeps |bearing| <= float32(pi).
        obs = np.empty(self._obs_size, np.float32)
        obs[:3] = min(self._dist, self._d_max), bearing, self._prev_action
        n = len(self._frames[0])
        for i, frame in enumerate(self._frames):
            obs[3 + i * n : 3 + (i + 1) * n] = frame
        return obs

    def _pedestrian_poses(self) -> np.ndarray:
        """``(n, 3)`` x, y, direction of the pedestrians; the task overrides it."""
        return np.zeros((0, 3))

    def _pedestrian_radii(self) -> np.ndarray:
        return np.asarray(self._layout.radii, float)

    def _info(self, event) -> dict:
        return {
            "scan": self._scan.copy(),
            "pose": self._pose.copy(),
            "goal": self._target.copy(),
            "pedestrians": self._pedestrian_poses(),
            "event": event,
        }

    # -- public ---------------------------------------------------------------------------------

    @classmethod
    def find_world(cls, spec):
        """The task's world named by ``spec`` (an object with ``name``, ``arena``,
        ``heldout`` and ``path``), or None if ``spec`` names no world of this task."""
        raise NotImplementedError

    @classmethod
    def task_metrics(cls, traj) -> dict:
        """The task's own per-episode metrics (beyond Table I's); none by default."""
        return {}

    @classmethod
    def task_summary(cls, trajectories) -> dict:
        """The task's own summary keys (beyond Table I's); none by default."""
        return {}

    @classmethod
    def baseline(cls):
        """The task's built-in reactive controller (``eval``'s ``baseline``, a pretraining teacher).

        A :class:`~xain_verify.sim.ReactiveController` over the task's schema
        with the task's ``baseline_kwargs``.
        """
        from .baseline import ReactiveController

        controller = ReactiveController(schema=cls.schema_name, **cls.baseline_kwargs)
        controller.baseline_of = cls.schema_name  # sent to executor workers by this name
        return controller

    @property
    def layout(self):
        """The current episode's :class:`~xain_verify.sim.Layout` (None before reset)."""
        return self._layout

    @property
    def arena(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the world's free interior."""
        raise NotImplementedError

    def render(self):
        if self.render_mode != "rgb_array" or self._layout is None:
            return None
        from ._render import top_down

        return top_down(
            layout=self._layout,
            arena=self.arena,
            pose=self._pose,
            pedestrians=self._pedestrian_poses(),
            radii=self._pedestrian_radii(),
            scan=self._scan,
            max_range=MAX_RANGE,
        )

    def close(self) -> None:
        self._world.close()
        super().close()
