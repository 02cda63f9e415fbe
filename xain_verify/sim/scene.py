"""The seam for tools that build worlds or replay states in them (:mod:`xain_verify.simtest`).

Scenarios as data (:class:`Scenario`, :class:`Layout`, :func:`parse_scenario`
for tables built in memory), the robot's footprint and top speed, clearances
to obstacles, and the lidar model (beam angles, range, the ray caster and the
grid folding of a scan into occupancy cells). Everything here is what the envs
themselves use, so a world built or a state realised with it is the env's own.
And a run in its world as JSON (:func:`scene_record`, with the eval file's
:data:`EVAL_FORMAT` and :data:`EVAL_VERSION`), for the HTML report.
"""

from ._lidar import BEAM_ANGLES, MAX_RANGE, GridFolder, cast_rays
from ._record import EVAL_FORMAT, EVAL_VERSION, scene_record
from ._scenario import (
    ROBOT_MAX_SPEED,
    SCENARIO_DIR,
    Layout,
    Scenario,
    load_scenario,
    parse_scenario,
)
from ._scene import ROBOT_LENGTH, ROBOT_WIDTH, footprint_clearance, point_clearance

__all__ = [
    "BEAM_ANGLES",
    "EVAL_FORMAT",
    "EVAL_VERSION",
    "MAX_RANGE",
    "ROBOT_LENGTH",
    "ROBOT_MAX_SPEED",
    "ROBOT_WIDTH",
    "SCENARIO_DIR",
    "GridFolder",
    "Layout",
    "Scenario",
    "cast_rays",
    "footprint_clearance",
    "load_scenario",
    "parse_scenario",
    "point_clearance",
    "scene_record",
]
