"""Fixtures of the HTML report tests: the shipped mviper.json check, one collision
witness replayed, one held-out eval, and a headless Chromium driven by Playwright.

The browser is Debian's ``chromium`` (``.ci/run`` installs it); tests that need it skip,
saying why, only when neither it nor Playwright's Python package is there.
"""

import json
import shutil

import pytest
from support import REPO, run_cli

MVIPER = REPO / "trees" / "crowdnav" / "mviper.json"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@pytest.fixture(scope="session")
def browser():
    """A headless Chromium (Playwright drives the system's browser; nothing is downloaded;
    every launch gets a fresh temporary profile, its --user-data-dir)."""
    exe = chromium_path()
    if exe is None:
        pytest.skip("no Chromium on this machine (apt-get install chromium; .ci/run does)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright is not installed (pip install playwright)"
    )
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def mviper_check(tmp_path_factory):
    """The shipped M-VIPER tree's JSON check report: (path, document)."""
    out = tmp_path_factory.mktemp("check") / "report.json"
    code, _, err = run_cli("check", MVIPER, "--format", "json", "-o", out)
    assert code == 1, err  # violated
    return out, json.loads(out.read_text())


@pytest.fixture(scope="session")
def collision_replay(tmp_path_factory, mviper_check):
    """The first collision witness of the check, replayed in pybullet and saved."""
    folder = tmp_path_factory.mktemp("replays")
    report, _ = mviper_check
    code, out, err = run_cli(
        "replay", MVIPER, "--report", report, "--spec", "collision", "--save", folder
    )
    assert code == 0, out + err
    (path,) = folder.glob("*.json")
    return folder, json.loads(path.read_text())


@pytest.fixture(scope="session")
def heldout_eval(tmp_path_factory):
    """The tree and the baseline on the held-out world heldout_plus, 3 episodes from seed
    10000 (reserved for evaluation; nothing is tuned on them here)."""
    out = tmp_path_factory.mktemp("eval") / "eval.json"
    code, _, err = run_cli(
        "eval", MVIPER, "baseline", "--scenario", "heldout_plus", "--episodes", "3",
        "--seed", "10000", "--json", out,
    )  # fmt: skip
    assert code == 0, err
    return out, json.loads(out.read_text())
