"""docs/api.md lists exactly the public names of every public module (each ``__all__``)."""

import importlib
import re
import runpy

from support import REPO

GEN = runpy.run_path(str(REPO / "docs" / "gen_api.py"))
PAGE = (REPO / "docs" / "api.md").read_text()


def _listed() -> dict[str, list[str]]:
    out, current = {}, None
    for line in PAGE.splitlines():
        if m := re.fullmatch(r"## `([\w.]+)`", line):
            current = out.setdefault(m.group(1), [])
        elif (m := re.match(r"- `(\w+)`:", line)) and current is not None:
            current.append(m.group(1))
    return out


def test_the_page_lists_exactly_each_modules_all():
    listed = _listed()
    assert list(listed) == GEN["MODULES"]
    for name, names in listed.items():
        assert names == list(importlib.import_module(name).__all__), name


def test_every_public_name_exists_and_the_page_is_current():
    for name in GEN["MODULES"]:
        module = importlib.import_module(name)
        missing = [n for n in module.__all__ if not hasattr(module, n)]
        assert not missing, (name, missing)
    assert GEN["page"]() == PAGE, "docs/api.md is out of date: run python docs/gen_api.py"
