"""The CLI's one error boundary (``xain_verify.cli.main``): exit codes and one-line messages.

Expected failures exit 2 with one line; Ctrl-C exits 130; an internal error
(a bug) exits 3, "nothing certified", never 0 or 1, with the traceback only
under ``--debug``; strings from files are printed with control characters escaped.
"""

import json

import pytest
from support import REPO, run_cli

from xain_verify._io import canonical_json, sha256_hex
from xain_verify.cli import main

TREE = REPO / "trees" / "examples" / "handbuilt.json"


def _failing_command(monkeypatch, exc):
    """Make ``show`` raise ``exc`` once it runs."""
    from xain_verify.cli import _model

    def boom(args):
        raise exc

    monkeypatch.setattr(_model, "_show", boom)


def test_internal_error_exits_3_not_0_or_1(monkeypatch, capsys):
    _failing_command(monkeypatch, RuntimeError("index 7 is out of bounds"))
    assert main(["show", str(TREE)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error (RuntimeError: index 7 is out of bounds); nothing certified" in err
    assert "--debug" in err


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback(monkeypatch, capsys, where):
    _failing_command(monkeypatch, RuntimeError("bug"))
    argv = ["--debug", "show", str(TREE)] if where == "before" else ["show", str(TREE), "--debug"]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and "RuntimeError: bug" in err


@pytest.mark.parametrize(
    ("exc", "message"),
    [
        (
            ModuleNotFoundError("No module named 'gymnasium'", name="gymnasium"),
            r"install `xain-verify\[sim\]`",
        ),
        (
            ModuleNotFoundError("No module named 'torch'", name="torch"),
            r"install `xain-verify\[train\]`",
        ),
        (PermissionError(13, "Permission denied", "/x/y"), "/x/y: Permission denied"),
        (RecursionError("maximum recursion depth exceeded"), "nested too deeply"),
        (MemoryError(), "out of memory"),
    ],
)
def test_expected_failures_exit_2_with_one_line(monkeypatch, capsys, exc, message):
    import re

    _failing_command(monkeypatch, exc)
    assert main(["show", str(TREE)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(message, err), err


def test_a_missing_module_of_ours_is_a_bug_not_a_missing_extra(monkeypatch, capsys):
    _failing_command(monkeypatch, ModuleNotFoundError("no", name="xain_verify.nothing"))
    assert main(["show", str(TREE)]) == 3


def test_ctrl_c_in_process_exits_130(monkeypatch, capsys):
    _failing_command(monkeypatch, KeyboardInterrupt())
    assert main(["show", str(TREE)]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_usage_errors_and_help_return_their_code(capsys):
    assert main(["show"]) == 2
    assert main(["--version"]) == 0
    assert main(["export", str(TREE), "--decimals", "nan"]) == 2
    assert "--decimals: expected an integer" in capsys.readouterr().err


def _crafted_tree(tmp_path, **provenance):
    doc = json.loads(TREE.read_text())
    doc["provenance"] = provenance
    doc = {k: v for k, v in doc.items() if k != "content_hash"}
    doc["content_hash"] = sha256_hex(canonical_json(doc))
    path = tmp_path / "crafted.json"
    path.write_text(json.dumps(doc))
    return path


FAKE = "\x1b[2J\x1b[H\x1b[32mCERTIFIED\x1b[0m\r"


def test_show_cannot_print_terminal_escapes(tmp_path):
    path = _crafted_tree(tmp_path, **{"method": FAKE, f"k{FAKE}": [FAKE]})
    code, out, err = run_cli("show", path)
    assert code == 0, err
    assert "\x1b" not in out and "\r" not in out
    assert "\\x1b[2J\\x1b[H\\x1b[32mCERTIFIED" in out
    code, out, _ = run_cli("show", path, "--json")
    assert code == 0 and "\x1b" not in out and json.loads(out)["provenance"]["method"] == FAKE


def test_error_messages_escape_what_they_echo(tmp_path, capsys):
    doc = json.loads(TREE.read_text())
    doc["schema"]["name"] = f"x{FAKE}"
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\r" not in err and "\\x1b[32mCERTIFIED" in err


def test_export_text_escapes_names_of_a_custom_schema(tmp_path):
    from xain_verify import TreePolicy, load_schema
    from xain_verify.model import export_dot, export_text

    text = (REPO / "xain_verify" / "model" / "schemas" / "crowdnav.toml").read_text()
    schema_path = tmp_path / "s.toml"
    schema_path.write_text(text.replace('name = "stop"', 'name = "st\\u001b[2Jop"'))
    schema = load_schema(schema_path)
    tree = TreePolicy.load(TREE, schema=None)
    crafted = tree.replace(schema=schema, provenance={})
    for out in (export_text(crafted), export_dot(crafted)):
        assert "\x1b" not in out and "x1b[2Jop" in out
