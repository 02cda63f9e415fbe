"""The project configuration: found like ruff's and pytest's, checked like every untrusted file."""

import os

import pytest

from xain_verify.config import find_config, is_tree_file, load_config
from xain_verify.exceptions import InputError

TREE = '{"format": "xain-tree", "format_version": 1}'


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_found_from_a_subfolder_upwards_own_file_before_pyproject(tmp_path):
    sub = tmp_path / "a" / "b"
    sub.mkdir(parents=True)
    assert find_config(sub) is None  # nothing anywhere above (tmp is outside any project)
    _write(tmp_path / "pyproject.toml", '[project]\nname = "x"\n')
    assert find_config(sub) is None  # a pyproject.toml without the table is passed over
    _write(tmp_path / "pyproject.toml", '[project]\nname = "x"\n[tool.xain-verify]\n')
    assert find_config(sub) == (tmp_path / "pyproject.toml").resolve()
    _write(tmp_path / "a" / "xain-verify.toml", "")
    assert find_config(sub) == (tmp_path / "a" / "xain-verify.toml").resolve()
    _write(tmp_path / "a" / "pyproject.toml", "[tool.xain-verify]\n")
    assert find_config(tmp_path / "a") == (tmp_path / "a" / "xain-verify.toml").resolve()


def test_paths_are_relative_to_the_configuration_folder(tmp_path):
    _write(tmp_path / "my-specs" / "b.toml", "")
    _write(tmp_path / "my-specs" / "a.toml", "")
    _write(tmp_path / "one.toml", "")
    _write(tmp_path / "policies" / "deep" / "t.json", TREE)
    cfg = load_config(
        _write(
            tmp_path / "xain-verify.toml",
            'specs = ["one.toml", "my-specs/", "my-specs/a.toml"]\n'
            '[parameters]\n"freezing.m_A" = 2\n'
            '[[trees]]\nglob = "policies/**/*.json"\nschema = "crowdnav"\n'
            '[reports]\njunit = "out/x.xml"\n',
        )
    )
    assert [p.name for p in cfg.specs] == ["one.toml", "a.toml", "b.toml"]  # no repeats
    assert cfg.parameters == {"freezing.m_A": 2}
    assert cfg.tree_files() == [tmp_path / "policies" / "deep" / "t.json"]
    assert cfg.schema_for(tmp_path / "policies" / "deep" / "t.json") == "crowdnav"
    assert cfg.schema_for(tmp_path / "one.toml") is None
    assert cfg.reports == {"junit": tmp_path / "out" / "x.xml"}
    assert cfg.relative(tmp_path / "policies" / "deep" / "t.json") == "policies/deep/t.json"


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("spec = []\n", "2:1: tool.xain-verify.spec: unknown key"),
        ('specs = ["nope.toml"]\n', "2:1: tool.xain-verify.specs[0]: spec file or folder nope"),
        ("specs = 3\n", "tool.xain-verify.specs: expected an array"),
        ('[[tool.xain-verify.trees]]\nglob = "../x/*.json"\n', "trees[0].glob: a glob is relative"),
        (
            '[[tool.xain-verify.trees]]\nschema = "crowdnav"\n',
            "trees[0].glob: expected a non-empty",
        ),
        ("[tool.xain-verify.parameters]\nm_A = 2\n", 'parameters."m_A": a parameter is named'),
        ('[tool.xain-verify.reports]\npdf = "x.pdf"\n', "reports.pdf: unknown format"),
        ("specs = [\n", "not valid TOML"),
    ],
)
def test_a_bad_configuration_is_one_located_line(tmp_path, text, words):
    head = '[project]\nname = "x"\n' if text.startswith("[") else ""
    body = text if text.startswith("[") else "[tool.xain-verify]\n" + text
    path = _write(tmp_path / "pyproject.toml", head + body)
    with pytest.raises(InputError) as e:
        load_config(path)
    line = str(e.value)
    assert words in line and "\n" not in line and str(path) in line


def test_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "xain-verify.toml"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        load_config(fifo)


def test_tree_files_are_known_by_their_content(tmp_path):
    assert is_tree_file(_write(tmp_path / "t.json", TREE))
    assert not is_tree_file(_write(tmp_path / "table.json", '{"format": "xain-table"}'))
    assert not is_tree_file(_write(tmp_path / "t.toml", TREE))
    assert not is_tree_file(_write(tmp_path / "x.json", "not json"))
    # A broken tree is still a tree: checking it fails loudly instead of skipping it.
    assert is_tree_file(_write(tmp_path / "broken.json", '{"format": "xain-tree", '))
