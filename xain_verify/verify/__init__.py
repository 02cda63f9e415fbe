"""Verification of tree policies against spec files (SMT with interval pre-decision).

Examples (from the repository's top folder, as ``make test`` runs them)
--------
>>> from xain_verify import TreePolicy
>>> from xain_verify.verify import check, load_spec
>>> tree = TreePolicy.load("trees/examples/handbuilt.json")
>>> report = check([tree], [load_spec("freezing")])
>>> report.verdict, report.trees[0].results[0].violating_leaves
('violated', [18])
>>> int(report.exit_code)
1

A certified report gives a certificate, which anyone can re-verify from the
tree and the spec files alone:

>>> import json, os, tempfile
>>> from xain_verify.verify import certificate, verify_certificate
>>> repaired = "trees/examples/handbuilt_repaired.json"
>>> report = check([TreePolicy.load(repaired)], ["freezing"])
>>> report.verdict
'certified'
>>> path = os.path.join(tempfile.mkdtemp(), "cert.json")
>>> with open(path, "w") as fh:
...     json.dump(certificate(report), fh)
>>> result = verify_certificate(path, repaired)
>>> result.verified, result.changes
(True, [])
"""

from __future__ import annotations

from ..exceptions import InternalCheckError, ParameterError, ParseError
from ._certificate import certificate, env_coverage, load_certificate, verify_certificate
from ._check import check, default_specs
from ._crosscheck import cross_check, require_solver
from ._engine import domain_bounds
from ._horizon import HorizonSpec, check_horizon, horizon_specs_dir, load_horizon_spec
from ._report import Report, TreeReport, load_report, load_trees, to_json, write_json
from ._report_formats import to_junit, to_sarif, to_text
from ._select import select_specs, shipped_specs
from ._smtlib import prepare_smt2_folder, write_smt2
from ._spec import BoundSpec, Spec, available_specs, load_spec, specs_dir

__all__ = [
    "BoundSpec",
    "HorizonSpec",
    "InternalCheckError",
    "ParameterError",
    "ParseError",
    "Report",
    "Spec",
    "TreeReport",
    "available_specs",
    "certificate",
    "check",
    "check_horizon",
    "cross_check",
    "default_specs",
    "domain_bounds",
    "env_coverage",
    "horizon_specs_dir",
    "load_certificate",
    "load_horizon_spec",
    "load_report",
    "load_spec",
    "load_trees",
    "prepare_smt2_folder",
    "require_solver",
    "select_specs",
    "shipped_specs",
    "specs_dir",
    "to_json",
    "to_junit",
    "to_sarif",
    "to_text",
    "verify_certificate",
    "write_json",
    "write_smt2",
]
