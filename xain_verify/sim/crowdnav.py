"""The XAI-N crowd-navigation environment."""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from ._core import COLLISION_RULES, LIDAR_COLLISION_RANGE, NavEnv
from ._pedestrians import Crowd
from ._scenario import load_scenario, scene_from_options

__all__ = ["COLLISION_RULES", "LIDAR_COLLISION_RANGE", "CrowdNavEnv"]


class CrowdNavEnv(NavEnv):
    """A differential-drive robot with a 2-D lidar navigates to a goal among
    static obstacles and walking pedestrians (the XAI-N paper's crowd
    navigation task, after its public JackalCrowdEnv).

    The robot, lidar, grid, observation and bookkeeping are the navigation
    core's (:class:`xain_verify.sim._core.NavEnv`); this class adds the
    scenario, the crowd, the goal reward and the episode end.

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
    emits (``tests/verify/test_domain.py``), with two caveats: ``prev_action`` stays
    within 0..5 with ``action_set=6``, and the policy never sees ``goal_dist``
    at or below ``goal_tolerance``: an episode ends there, and ``reset``
    refuses a start within it (scenarios draw goals more than 0.3 m away).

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

    ``reset(options={"layout": ..., "previous_action": ..., "history": ...})``
    injects a full scene instead, as gymnasium envs take options: a
    :class:`~xain_verify.sim.Layout`, the previous action, and up to two
    earlier poses at which the t-1 and t-2 frames are sensed (see
    :func:`~xain_verify.sim._scenario.scene_from_options`). Both backends
    build the injected scene the same way.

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

    schema_name = "crowdnav"
    world_key = "scenario"

    @classmethod
    def find_world(cls, spec):
        """A scenario by shipped name or path (any other name is an InputError)."""
        return load_scenario(spec)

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
            positive={"goal_tolerance": goal_tolerance},
            finite={
                "progress_reward": progress_reward,
                "goal_reward": goal_reward,
                "collision_reward": collision_reward,
            },
        )
        self.scenario = load_scenario(scenario)
        self.max_steps = self.scenario.max_steps if max_steps is None else int(max_steps)
        self.goal_tolerance = goal_tolerance
        self.progress_reward = progress_reward
        self.goal_reward = goal_reward
        self.collision_reward = collision_reward

    @property
    def arena(self):
        return self.scenario.arena

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        scene = scene_from_options(options, n_actions=self.action_space.n)
        layout = self.scenario.sample(self.np_random) if scene.layout is None else scene.layout
        self._crowd = Crowd(
            routes=layout.routes,
            speeds=layout.speeds,
            radii=layout.radii,
            boxes=layout.boxes,
            circles=layout.circles,
        )
        self._begin(
            layout,
            self._crowd.pos,
            previous_action=scene.previous_action,
            history=scene.history,
        )
        if self._dist <= self.goal_tolerance:
            # An episode over before it starts; the specs assume the policy never acts here.
            raise InputError(
                f"the start is within the goal tolerance ({self.goal_tolerance} m) of the goal",
                fix="place the goal farther from the start",
            )
        return self._observation(), self._info(None)

    # step() in parts (_move_robot, then the crowd and sensing, then _conclude), so that a
    # vector env can move crowds and sense for many envs at once.
    def step(self, action):
        before = self._move_robot(action)
        self._crowd.step(before, self.dt)
        scan, collided = self._world.sense(self._pose, self._crowd.pos)
        return self._conclude(scan, collided)

    def _conclude(self, scan: np.ndarray, collided: bool):
        """The ``step`` result, given the scan and the collision verdict at the new pose."""
        collided = self._sensed(scan, collided)
        dist = self._target_distance()
        reward = self.progress_reward * (self._dist - dist)
        self._dist = dist
        reward = self._shaping(reward, scan)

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

    def _pedestrian_poses(self) -> np.ndarray:
        return self._crowd.poses
