"""The worlds ``search`` draws for a seed depend on the seed, the strategy and hypothesis only.

Not on what was imported first, the install mode (editable or wheel) or literals
elsewhere in the code: hypothesis's "local constants" are kept out (see
``xain_verify/simtest/_constants.py``). The collect pass alone is run (no episodes).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st
from hypothesis.internal.conjecture import providers

import xain_verify
from xain_verify.simtest._constants import (
    HypothesisInternalsChanged,
    check_internals,
    no_local_constants,
)

# Prints the collected worlds of two searches as JSON; argv[1:] are modules to import first.
_DRAWS = """
import importlib, json, sys
for name in sys.argv[1:]:
    importlib.import_module(name)
import xain_verify
import xain_verify.simtest._search as S
from xain_verify.simtest.strategies import scenario_worlds, worlds

def draws(strategy, seed):
    seen = []
    def collect_only(policy, data, ws, *args):
        seen.extend(w.to_toml() for w in ws)
        return [{} for _ in ws]
    S._run_all = collect_only
    S.search(None, strategy, examples=8, seed=seed)
    return seen

result = {
    "file": xain_verify.__file__,
    "random": draws(worlds(obstacles=(0, 4), max_steps=150), 0),
    "stage3": draws(scenario_worlds("stage3"), 2),
}
if __name__ == "__main__":
    print(json.dumps(result))
"""

_EXTRA = ["xain_verify.sim._render", "xain_verify.cli", "xain_verify.tables"]


def _draws(*imports, pythonpath=None, cwd=None):
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    out = subprocess.run(
        [sys.executable, "-c", _DRAWS, *imports],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=600,
    ).stdout
    return json.loads(out)


@pytest.fixture(scope="module")
def plain():
    return _draws()


def test_same_seed_same_worlds_whatever_was_imported_first(plain):
    extra = _draws(*_EXTRA)
    assert len(plain["random"]) == len(plain["stage3"]) == 8
    assert extra["random"] == plain["random"] and extra["stage3"] == plain["stage3"]


def test_same_seed_same_worlds_in_this_process(plain, monkeypatch):
    # pytest has imported much more of xain_verify (and the tests) by now.
    import xain_verify.simtest._search as search_module

    monkeypatch.setattr(search_module, "_run_all", search_module._run_all)  # restored after
    monkeypatch.setattr(sys, "argv", ["-c"])
    namespace = {"__name__": "draws"}
    exec(_DRAWS, namespace)
    assert namespace["result"]["random"] == plain["random"]
    assert namespace["result"]["stage3"] == plain["stage3"]


def test_same_seed_same_worlds_from_a_wheel_like_install(plain, tmp_path):
    # A copy of the package under a site-packages folder, as pip would install a
    # wheel (hypothesis skips such paths); its data folder points at the checkout.
    site = tmp_path / "lib" / "site-packages"
    package = Path(xain_verify.__file__).parent
    shutil.copytree(package, site / "xain_verify", ignore=shutil.ignore_patterns("__pycache__"))
    (site / "xain_verify" / "_data").symlink_to(package.parent, target_is_directory=True)
    wheel = _draws(*_EXTRA, pythonpath=site, cwd=tmp_path)
    assert "/site-packages/" in wheel["file"] and "/site-packages/" not in plain["file"]
    assert wheel["random"] == plain["random"] and wheel["stage3"] == plain["stage3"]


def test_the_override_still_keeps_local_constants_out(tmp_path, monkeypatch):
    # Fails loudly if a hypothesis upgrade changes how local constants are drawn:
    # without the override the module's literal shows up, with it never.  The range
    # admits no other constant, so the result holds whatever else is imported.
    (tmp_path / "xv_local_literal.py").write_text("MAGIC = 4321.125\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    __import__("xv_local_literal")

    def drawn(override):
        values = []

        @hypothesis_seed(0)
        @settings(max_examples=100, database=None, deadline=None)
        @given(st.floats(4321.0, 4321.25))  # no other literal of any module lies in here
        def body(x):
            values.append(x)

        if override:
            with no_local_constants():
                body()
        else:
            providers.CONSTANTS_CACHE.cache.clear()
            body()
        return values

    assert 4321.125 in drawn(override=False), "hypothesis no longer draws local constants"
    assert 4321.125 not in drawn(override=True)
    assert 4321.125 in drawn(override=False), "the override did not restore the pool"


def test_changed_internals_raise_the_named_error(monkeypatch):
    check_internals()
    monkeypatch.delattr(providers, "_get_local_constants")
    with pytest.raises(HypothesisInternalsChanged, match=r"pyproject\.toml"):
        with no_local_constants():
            pass
