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
- :func:`replay`: a check witness realised as a scene and rolled out;
  :func:`report_witnesses`, :func:`bound_specs`, :func:`witness_conditions`, :func:`reproduced`,
  :func:`replay_failure`, :func:`plot_replay`: the rest of ``xain-verify replay``.
"""

from ._files import save_search, search_key
from ._properties import PROPERTIES, Property, PropertyFailure, check_world, run_world
from ._replay import replay
from ._search import SearchResult, search
from ._witnesses import (
    ReplayCount,
    bound_specs,
    failure_kind,
    plot_replay,
    replay_failure,
    replay_outcome,
    report_witnesses,
    reproduced,
    witness_conditions,
)
from ._world import World

__all__ = [
    "PROPERTIES",
    "Property",
    "PropertyFailure",
    "ReplayCount",
    "SearchResult",
    "World",
    "bound_specs",
    "check_world",
    "failure_kind",
    "plot_replay",
    "replay",
    "replay_failure",
    "replay_outcome",
    "report_witnesses",
    "reproduced",
    "run_world",
    "save_search",
    "search",
    "search_key",
    "witness_conditions",
]
