"""Property tests in the simulator: drawn worlds, episode properties, shrinking.

Public surface:

- :mod:`xain_verify.simtest.strategies`: hypothesis strategies for worlds
  (``worlds()``, ``scenario_worlds("utrap")``);
- :class:`World`: one fixed world, written as a scenario file with
  :meth:`World.to_toml`;
- :data:`PROPERTIES`, :func:`check_world`, :func:`run_world`: episode
  properties and how a policy is run in a world;
- :func:`search`: the generate / run in parallel / shrink loop of
  ``xain-verify simtest``;
- :func:`replay`: a check witness realised as a scene and rolled out.
"""

from ._properties import PROPERTIES, Property, PropertyFailure, check_world, run_world
from ._replay import replay
from ._search import SearchResult, search
from ._world import World

__all__ = [
    "PROPERTIES",
    "Property",
    "PropertyFailure",
    "SearchResult",
    "World",
    "check_world",
    "replay",
    "run_world",
    "search",
]
