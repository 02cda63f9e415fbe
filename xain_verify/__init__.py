"""xain-verify: formally verified decision-tree policies for robot navigation.

The pipeline, one subpackage a stage: ``model`` (schemas, tree artifact),
``sim`` (simulated worlds), ``train`` (PPO expert), ``extract`` (VIPER),
``verify`` (SMT checks against spec files), ``repair`` (tree fixes),
``simtest`` (property tests in simulation), ``tables`` (the paper's tables);
``cli`` ties them together. ARCHITECTURE.md draws how they depend on each other.
"""

from ._version import __version__
from .exceptions import ExitCode, InputError, UndecidedError, XainError
from .model import Schema, TreePolicy, load_schema

__all__ = [
    "ExitCode",
    "InputError",
    "Schema",
    "TreePolicy",
    "UndecidedError",
    "XainError",
    "__version__",
    "load_schema",
]
