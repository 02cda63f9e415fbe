"""The project configuration: which specs, parameters, trees and reports a project gates on.

``xain-verify.toml``, or a ``[tool.xain-verify]`` table in ``pyproject.toml``,
found from the current folder upwards (:func:`find_config`); ``check``,
``fix``, ``verify-certificate`` and the pre-commit hook read it, and
``--config FILE`` / ``--no-config`` override the search. Every path in it is
relative to its folder. The keys (all optional)::

    specs = ["specs/moving-ahead.toml", "more-specs/"]   # files, and folders of *.toml
    [parameters]
    "freezing.m_A" = 2                                  # as --param freezing.m_A=2
    [[trees]]
    glob = "policies/**/*.json"                         # tree files, for check and the hook
    schema = "crowdnav"                                  # optional: a name or a schema file
    [reports]
    junit = "reports/xain.junit.xml"                     # written by check, as --format junit -o

Examples
--------
>>> from xain_verify.config import load_config
>>> cfg = load_config(None)          # no configuration: nothing added
>>> cfg.specs, cfg.parameters, cfg.trees
((), {}, ())
"""

from ._project import (
    REPORT_FORMATS,
    ProjectConfig,
    TreeGlob,
    find_config,
    is_tree_file,
    load_config,
)

__all__ = [
    "REPORT_FORMATS",
    "ProjectConfig",
    "TreeGlob",
    "find_config",
    "is_tree_file",
    "load_config",
]
