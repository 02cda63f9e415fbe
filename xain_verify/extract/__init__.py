"""Policy extraction (XAI-N stage 2): VIPER, M-VIPER and DAgger to CART trees.

See :func:`extract` for the algorithm and :func:`extract_expert` for the
expert-file-to-tree-file path behind ``xain-verify extract``.
"""

from ._expert import extract_expert
from ._viper import extract, resample

__all__ = [
    "extract",
    "extract_expert",
    "resample",
]
