"""Spec generation: specs derived from the robot's geometry instead of hand-picked cells.

>>> from xain_verify.model import load_schema
>>> from xain_verify.specgen import footprint_cells
>>> [s.action for s in footprint_cells(load_schema("crowdnav"), touched=False)][:3]
['forward-left', 'rotate-left', 'forward']
"""

from ._footprint import TOLERANCE_M, SweptCells, beam_angles, footprint_cells
from ._write import cells_expression, footprint_specs

__all__ = [
    "TOLERANCE_M",
    "SweptCells",
    "beam_angles",
    "cells_expression",
    "footprint_cells",
    "footprint_specs",
]
