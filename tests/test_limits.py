"""Caps on inputs live in xain_verify/_limits.py only, one name each (issue 20.6)."""

from __future__ import annotations

import ast
from pathlib import Path

import xain_verify
from xain_verify import _limits

PACKAGE = Path(xain_verify.__file__).parent

#: Module-level MAX_/MIN_ constants that are not caps on an input: an algorithm's own work
#: bounds, output sizes, physics. They stay beside the code they belong to.
WORK_BOUNDS = {
    "execute/_ray.py": {"MAX_RETRIES"},  # Ray's retries of a lost task (not an input)
    "report/_page.py": {"MAX_THUMBNAILS"},  # thumbnails shown on one page
    "sim/_lidar.py": {"MAX_RANGE"},  # the sensor's range (physics, not a cap)
    "sim/_generate.py": {"MAX_ATTEMPTS", "_MAX_STEPS"},  # redraws; generated worlds' length
    "sim/_scenario.py": {"MIN_GOAL_DISTANCE"},  # the goal tolerance (physics)
    "sim/_render.py": {"MAX_PANELS"},  # panels of one figure
    "repair/_realize.py": {"MAX_SPLITS", "MAX_COMBOS", "MAX_TABLE"},  # realiser's search
    "repair/_points.py": {"MAX_ATOM_CELLS", "MAX_CHAIN_CELLS"},  # cells one rule may split
    "repair/_fix.py": {"MAX_ROUNDS"},  # repair rounds before giving up
    "verify/_smt.py": {"MAX_SEGMENTS"},  # z3 encoding chunks
    "verify/_prune.py": {"MAX_BOXES"},  # boxes kept per leaf
    "verify/_crosscheck.py": {"MAX_DISAGREEMENTS", "MAX_EXACT"},  # what a cross-check shows
    "verify/_lowering.py": {"MAX_DISJUNCTS"},  # DNF size before the z3 fallback
}


def _module_constants(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        for t in targets:
            if isinstance(t, ast.Name) and t.id.lstrip("_").startswith(("MAX_", "MIN_")):
                names.add(t.id)
    return names


def test_caps_are_defined_in_limits_only():
    found = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "_limits.py":
            continue
        extra = _module_constants(path) - WORK_BOUNDS.get(rel, set())
        if extra:
            found[rel] = sorted(extra)
    assert not found, f"caps outside _limits.py: {found}"


def test_work_bounds_listed_still_exist():
    for rel, names in WORK_BOUNDS.items():
        assert names <= _module_constants(PACKAGE / rel), rel


def test_each_cap_has_one_name():
    values = {k: v for k, v in vars(_limits).items() if k.startswith(("MAX_", "MIN_"))}
    assert len(values) > 30
    # No alias: a cap is not re-bound under a second name anywhere in the package.
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith("_limits"):
                for alias in node.names:
                    assert alias.asname is None, f"{path}: {alias.name} as {alias.asname}"
