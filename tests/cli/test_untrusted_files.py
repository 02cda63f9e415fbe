"""Untrusted files are inert: nothing they name is imported or evaluated.

Each crafted file names a module that, if imported, would create a sentinel
file. The module is put on ``sys.path`` so that an import would succeed: the
test proves the name is refused, not merely unresolvable.
"""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from support import REPO

from xain_verify.cli import main

EVIL = "xain_evil_probe"


@pytest.fixture
def evil(tmp_path, monkeypatch):
    """A module on sys.path whose import writes ``sentinel``; yields the sentinel path."""
    sentinel = tmp_path / "sentinel"
    code = f"open({str(sentinel)!r}, 'w').write('imported')\nclass Env: pass\nclass T: pass\n"
    (tmp_path / f"{EVIL}.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop(EVIL, None)
    yield sentinel
    sys.modules.pop(EVIL, None)


def _run(argv, capsys):
    before = set(sys.modules)
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err, set(sys.modules) - before


def _crafted_expert(tmp_path, **env):
    src = REPO / "trees" / "crowdnav" / "expert.zip"
    dst = tmp_path / "crafted.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name == "expert.json":
                meta = json.loads(data)
                meta["env"].update(env)
                data = json.dumps(meta).encode()
            zout.writestr(name, data)
    return dst


@pytest.mark.parametrize(
    "env",
    [{"import": EVIL}, {"id": f"{EVIL}:Env", "import": ""}, {"id": f"{EVIL}:Env"}],
    ids=["env.import", "module:Env id", "module:Env id with import"],
)
def test_crafted_expert_zip_imports_nothing(tmp_path, evil, capsys, env):
    expert = _crafted_expert(tmp_path, **env)
    before = expert.read_bytes()
    code, err, imported = _run(["extract", expert, "--quick", "-o", tmp_path / "t.json"], capsys)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "expert.json:env" in err
    assert EVIL not in imported and EVIL not in sys.modules
    assert not evil.exists()
    assert expert.read_bytes() == before
    assert not (tmp_path / "t.json").exists()


CONFIG = """total_timesteps = 10
[env]
id = "CartPole-v1"
{extra}
"""


@pytest.mark.parametrize(
    ("extra", "where"),
    [
        (f'import = "{EVIL}"', "env.import"),
        (f'[pretrain]\nteacher = "{EVIL}:T"', "pretrain.teacher"),
    ],
)
def test_crafted_training_config_imports_nothing(tmp_path, evil, capsys, extra, where):
    config = tmp_path / "crafted.toml"
    config.write_text(CONFIG.format(extra=extra))
    code, err, imported = _run(
        ["train", "--config", config, "-o", tmp_path / "e.zip", "--checkpoint-dir", tmp_path],
        capsys,
    )
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and where in err
    assert EVIL not in imported and EVIL not in sys.modules
    assert not evil.exists()


def test_crafted_config_with_module_env_id_imports_nothing(tmp_path, evil, capsys):
    config = tmp_path / "crafted.toml"
    config.write_text(f'total_timesteps = 10\n[env]\nid = "{EVIL}:Env"\n')
    code, err, imported = _run(["train", "--config", config, "-o", tmp_path / "e.zip"], capsys)
    assert code == 2 and "env.id: unknown env id" in err
    assert EVIL not in imported and not evil.exists()


def test_schema_name_format_evaluates_no_attribute(tmp_path, capsys):
    text = (REPO / "xain_verify" / "model" / "schemas" / "crowdnav.toml").read_text()
    fmt = next(line for line in text.splitlines() if line.startswith("name_format"))
    crafted = tmp_path / "s.toml"
    crafted.write_text(text.replace(fmt, 'name_format = "{row.__class__.__mro__}"'))
    code, err, _ = _run(
        ["import", tmp_path / "m.skops", "-s", crafted, "-o", tmp_path / "t"], capsys
    )
    assert code == 2 and "grid.name_format: field {row.__class__.__mro__} is not allowed" in err


def test_python_dash_P_does_not_run_a_module_in_the_working_directory(tmp_path):
    """The Makefile runs `python -P -m xain_verify`: a stray numpy.py in cwd never runs."""
    sentinel = tmp_path / "sentinel"
    (tmp_path / "numpy.py").write_text(f"open({str(sentinel)!r}, 'w').write('ran')\n")
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "xain_verify", "--version"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert not sentinel.exists()


def test_makefile_runs_the_tool_with_dash_P():
    lines = [
        line
        for line in (REPO / "Makefile").read_text().splitlines()
        if "-m xain_verify" in line and not line.lstrip().startswith("#")
    ]  # every line that runs the tool (pytest's --doctest-modules xain_verify only names it)
    assert lines and all("-P -m xain_verify" in line for line in lines), lines


def test_docs_run_the_console_script():
    for doc in [REPO / "README.md", *Path(REPO, "trees").rglob("README.md")]:
        assert "python -m xain_verify" not in doc.read_text(), doc


def test_readme_lists_the_registry():
    from xain_verify.train._registry import ENVS, TEACHERS

    readme = (REPO / "README.md").read_text()
    for name in [*ENVS, *(t for t in TEACHERS if ":" not in t)]:
        assert f"`{name}`" in readme, name
