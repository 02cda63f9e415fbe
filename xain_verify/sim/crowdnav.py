"""The XAI-N crowd-navigation environment."""

from __future__ import annotations

import math
from collections import deque
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..exceptions import InputError
from ..model import load_schema
from ._lidar import MAX_RANGE, GridFolder, make_world
from ._pedestrians import Crowd
from ._scenario import load_scenario
from .metrics import OSCILLATION_WINDOW, turn_signs, window_oscillates

__all__ = ["COLLISION_RULES", "LIDAR_COLLISION_RANGE", "CrowdNavEnv"]

#: ``collision=`` values: the footprint overlap (default) or the paper's lidar rule.
COLLISION_RULES = ("footprint", "lidar")
#: The paper's public env flags a collision when the nearest lidar range is under this (m).
LIDAR_COLLISION_RANGE = 0.22


class CrowdNavEnv(gym.Env):
    """A differential-drive robot with a 2-D lidar navigates to a goal among
    static obstacles and walking pedestrians (the XAI-N paper's crowd
    navigation task, after its public JackalCrowdEnv).

    ## Action Space

    ``Discrete(6)`` (default) or ``Discrete(10)`` with ``action_set=10``: the
    actions of the ``crowdnav`` schema in its order, each a constant
    ``(v, w)`` command (m/s, rad/s; + turns left) held for one 0.1 s step.

    | Num | Action             | v   | w    |
    |-----|--------------------|-----|------|
    | 0   | forward-left       | 1   | +1   |
    | 1   | rotate-left        | 0   | +1   |
    | 2   | forward            | 1   | 0    |
    | 3   | stop               | 0   | 0    |
    | 4   | forward-right      | 1   | -1   |
    | 5   | rotate-right       | 0   | -1   |
    | 6-9 | slow variants of 0, 1, 4, 5 at half speed (``action_set=10``) |

    The robot is kinematic: the unicycle model is integrated exactly over the
    step (an arc of radius ``v / w``).

    ## Observation Space

    ``Box(213,)`` of float32, ``Box(*schema.observation_bounds())`` for the
    ``crowdnav`` schema: exactly the domain ``xain-verify check`` certifies
    over (see specs/README.md, "The domain"). In the schema's order:

    | Index    | Observation                                      | Min         | Max        |
    |----------|--------------------------------------------------|-------------|------------|
    | 0        | goal distance (m), clipped                        | 0           | 20         |
    | 1        | goal bearing (rad) from the heading, + = left     | float32(-pi) | float32(pi) |
    | 2        | previous action (3 = stop at the first step)      | 0           | 9          |
    | 3-72     | occupancy grid at t (row * 10 + col)              | 0           | 1          |
    | 73-142   | occupancy grid at t-1                             | 0           | 1          |
    | 143-212  | occupancy grid at t-2                             | 0           | 1          |

    Each value is computed in float64 and cast to float32, so the bearing's
    bounds are ``float32(±pi)`` = ±3.1415927, just outside ±pi: the goal
    straight behind reads -3.1415927. Every bound is an observation the env
    emits (``tests/test_domain.py``), with two caveats: ``prev_action`` stays
    within 0..5 with ``action_set=6``, and ``goal_dist`` reads 0 only when the
    robot stands exactly on the goal (an episode ends within
    ``goal_tolerance``).

    The lidar has 512 beams, beam ``i`` at ``-120 + i * 240 / 511`` degrees,
    4 m range. The grid has 7 rings (edges 0.1, 0.3, 0.5, 0.7, 1, 2, 3, 4 m)
    and 10 sectors of 24 degrees, column 0 the rightmost; a cell is 1 when
    some beam ends inside it. At reset the t-1 and t-2 frames repeat the t frame.

    ## Rewards

    ``r = r_g + r_c + r_o`` at every step:

    - ``r_g``: ``progress_reward`` (0.2) per metre of progress towards the
      goal (negative when moving away), plus ``goal_reward`` (+20) on reaching it;
    - ``r_c``: ``collision_reward`` (-20) on a collision, and a proximity
      penalty ``proximity_reward * (1 - d / proximity_range)`` (-0.1 at
      contact, 0 beyond ``proximity_range`` = 0.5 m) where ``d`` is the
      nearest lidar range;
    - ``r_o``: ``oscillation_reward`` (-0.1) when the last five actions form
      an oscillation (left-left-?-right-right or the mirror image; the
      detector of :func:`~xain_verify.sim.metrics.oscillation_flags`).

    ## Starting State

    Drawn from the scenario (fixed values or uniform ranges) with the env's
    ``np_random``: robot pose, goal, randomly placed obstacles and
    pedestrian routes. The previous action is 3 (stop).

    ## Episode End

    - Termination with ``event = "goal"`` when the robot centre is within
      ``goal_tolerance`` (0.3 m) of the goal.
    - Termination with ``event = "collision"`` when the robot footprint
      (0.51 x 0.43 m, a rectangle along the heading) overlaps an obstacle or
      a pedestrian (see :mod:`xain_verify.sim._scene`; both backends apply
      the same geometric rule). This deviates from the paper's public env,
      which flags a collision when the nearest lidar range is under
      ``LIDAR_COLLISION_RANGE`` (0.22 m); ``collision="lidar"`` applies that
      rule instead, on both backends. The two differ: the footprint reaches
      0.255 m ahead of the lidar and 0.215 m to the sides, and the lidar sees
      nothing behind +-120 degrees, so under the paper's rule a pedestrian
      walking into the robot's back is never a collision, and a shape
      0.22-0.255 m straight ahead touches the footprint before the lidar
      rule fires.
    - Truncation with ``event = "timeout"`` after the scenario's
      ``max_steps`` (500 unless the scenario says otherwise).

    A step that collides is a collision even if it also ends within the goal tolerance.

    ``info`` at every step: ``scan`` (the 512 ranges in beam order),
    ``pose`` (x, y, heading), ``goal`` (x, y), ``pedestrians`` (n x 3: x, y,
    walking direction), ``event`` (None until the episode ends).

    ## Arguments

    ``gymnasium.make("xain/CrowdNav-v0", scenario="stage1")`` with keyword
    arguments:

    - ``scenario``: a shipped scenario name or the path of a TOML file.
    - ``backend``: ``"fast"`` (numpy ray casting, default) or ``"pybullet"``
      (the reference; ``rayTestBatch`` in a DIRECT client).
    - ``action_set``: 6 or 10.
    - ``render_mode``: None or ``"rgb_array"`` (a top-down picture).
    - ``max_steps``: override the scenario's step limit.
    - ``collision``: ``"footprint"`` (default) or ``"lidar"`` (the paper's
      public env: nearest range under 0.22 m), see Episode End.
    - ``goal_tolerance``, ``progress_reward``, ``goal_reward``,
      ``collision_reward``, ``proximity_reward``, ``proximity_range``,
      ``oscillation_reward``: the constants above.

    For training, :class:`~xain_verify.sim.vector.CrowdNavVectorEnv` steps
    several of these envs with one batched sensing call.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    dt = 0.1

    def __init__(
        self,
        *,
        scenario="stage1",
        backend: str = "fast",
        action_set: int = 6,
        render_mode: str | None = None,
        max_steps: int | None = None,
        collision: str = "footprint",
        goal_tolerance: float = 0.3,
        progress_reward: float = 0.2,
        goal_reward: float = 20.0,
        collision_reward: float = -20.0,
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
        self.scenario = load_scenario(scenario)
        self.schema = load_schema("crowdnav")
        self.backend = backend
        self.collision = collision
        self.render_mode = render_mode
        self.max_steps = self.scenario.max_steps if max_steps is None else int(max_steps)
        self.goal_tolerance = goal_tolerance
        self.progress_reward = progress_reward
        self.goal_reward = goal_reward
        self.collision_reward = collision_reward
        self.proximity_reward = proximity_reward
        self.proximity_range = proximity_range
        self.oscillation_reward = oscillation_reward

        actions = self.schema.actions[:action_set]
        self._v = np.array([a.v for a in actions])
        self._w = np.array([a.w for a in actions])
        self._signs = turn_signs(range(action_set), self.schema).tolist()
        self._stop = self.schema.action_index("stop")
        self._grid = GridFolder(self.schema.grid)
        self._d_max = float(self.schema.high[self.schema.feature_index("goal_dist")])
        self._obs_size = len(self.schema.low)
        self.action_space = spaces.Discrete(action_set)
        # The checker's domain, by construction (one definition: Schema.observation_bounds).
        self.observation_space = spaces.Box(*self.schema.observation_bounds(), dtype=np.float32)
        self._world = make_world(backend)
        self._layout = None

    # The episode state lives in a few plain attributes so that step() stays cheap.
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        layout = self.scenario.sample(self.np_random)
        self._layout = layout
        self._world.build(layout.boxes, layout.circles, layout.radii)
        self._crowd = Crowd(
            routes=layout.routes,
            speeds=layout.speeds,
            radii=layout.radii,
            boxes=layout.boxes,
            circles=layout.circles,
        )
        self._pose = layout.start.astype(float).copy()
        self._goal = layout.goal.astype(float).copy()
        self._steps = 0
        self._prev_action = self._stop
        self._recent = deque([0] * OSCILLATION_WINDOW, maxlen=OSCILLATION_WINDOW)
        self._scan, _ = self._world.sense(self._pose, self._crowd.pos)
        frame = self._grid(self._scan)
        self._frames = deque([frame, frame, frame], maxlen=3)
        self._dist = self._goal_distance()
        return self._observation(), self._info(None)

    def step(self, action):
        before = self._move_robot(action)
        self._crowd.step(before, self.dt)
        scan, collided = self._world.sense(self._pose, self._crowd.pos)
        return self._conclude(scan, collided)

    # step() in parts, so that a vector env can move crowds and sense for many envs at once.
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

    def _conclude(self, scan: np.ndarray, collided: bool):
        """The ``step`` result, given the scan and the collision verdict at the new pose."""
        self._scan = scan
        self._frames.appendleft(self._grid(scan))
        dist = self._goal_distance()
        reward = self.progress_reward * (self._dist - dist)
        self._dist = dist
        nearest = float(scan.min())
        if self.collision == "lidar":
            collided = nearest < LIDAR_COLLISION_RANGE
        if nearest < self.proximity_range:
            reward += self.proximity_reward * (1.0 - nearest / self.proximity_range)
        s0, s1, _, s3, s4 = self._recent
        if self._steps >= OSCILLATION_WINDOW and window_oscillates(s0, s1, s3, s4):
            reward += self.oscillation_reward

        event = None
        if collided:
            event = "collision"
            reward += self.collision_reward
        elif dist <= self.goal_tolerance:
            event = "goal"
            reward += self.goal_reward
        terminated = event is not None
        truncated = not terminated and self._steps >= self.max_steps
        if truncated:
            event = "timeout"
        return self._observation(), float(reward), terminated, truncated, self._info(event)

    def _goal_distance(self) -> float:
        return math.hypot(self._goal[0] - self._pose[0], self._goal[1] - self._pose[1])

    def _observation(self) -> np.ndarray:
        dx, dy = self._goal[0] - self._pose[0], self._goal[1] - self._pose[1]
        bearing = (math.atan2(dy, dx) - self._pose[2] + math.pi) % (2 * math.pi) - math.pi
        # In bounds by construction: float32 rounding keeps |bearing| <= float32(pi).
        obs = np.empty(self._obs_size, np.float32)
        obs[:3] = min(self._dist, self._d_max), bearing, self._prev_action
        n = len(self._frames[0])
        for i, frame in enumerate(self._frames):
            obs[3 + i * n : 3 + (i + 1) * n] = frame
        return obs

    def _info(self, event) -> dict:
        return {
            "scan": self._scan.copy(),
            "pose": self._pose.copy(),
            "goal": self._goal.copy(),
            "pedestrians": self._crowd.poses,
            "event": event,
        }

    @property
    def layout(self):
        """The current episode's :class:`~xain_verify.sim.Layout` (None before reset)."""
        return self._layout

    def render(self):
        if self.render_mode != "rgb_array" or self._layout is None:
            return None
        from ._render import top_down

        return top_down(
            layout=self._layout,
            arena=self.scenario.arena,
            pose=self._pose,
            pedestrians=self._crowd.poses,
            radii=self._crowd.radii,
            scan=self._scan,
            max_range=MAX_RANGE,
        )

    def close(self) -> None:
        self._world.close()
        super().close()
