"""Property tests in the simulator: drawn worlds, episode properties, shrinking.

Public surface:

- :mod:`xain_verify.simtest.strategies`: hypothesis strategies for worlds
  (``worlds()``, ``scenario_worlds("utrap")``);
- :class:`World`: one fixed world, written as a scenario file with
  :meth:`World.to_toml`;
- :data:`PROPERTIES`, :func:`check_world`: episode properties, checked on a
  policy run in a world;
- :func:`search`: the generate / run in parallel / shrink loop of
  ``xain-verify simtest``;
- :func:`replay`: a check witness realised as a scene and rolled out;
  :func:`report_witnesses`, :func:`bound_specs`, :func:`reproduced`,
  :func:`replay_outcome`, :class:`ReplayCount`, :func:`plot_replay`: the rest of
  ``xain-verify replay``; :func:`save_search`, :func:`search_key`: what ``simtest`` keeps.
"""

from ._files import save_search, search_key
from ._properties import PROPERTIES, PropertyFailure, check_world
from ._replay import replay
from ._search import search
from ._witnesses import (
    ReplayCount,
    bound_specs,
    plot_replay,
    replay_outcome,
    replay_summary,
    report_witnesses,
    reproduced,
)
from ._world import World
from .tasks import WORLDS_PER_BATCH, replay_witnesses

__all__ = [
    "PROPERTIES",
    "WORLDS_PER_BATCH",
    "PropertyFailure",
    "ReplayCount",
    "World",
    "bound_specs",
    "check_world",
    "plot_replay",
    "replay",
    "replay_outcome",
    "replay_summary",
    "replay_witnesses",
    "report_witnesses",
    "reproduced",
    "save_search",
    "search",
    "search_key",
]
