"""The shared file helpers: atomic writes, output-path checks, terminal-safe text."""

import os

import pytest

from xain_verify._io import atomic_write_text, check_output_path, printable
from xain_verify.exceptions import InputError


def test_atomic_write_mode_follows_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        os.umask(0o077)
        atomic_write_text(tmp_path / "b.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o600


def test_atomic_write_keeps_an_existing_files_mode(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    target.chmod(0o640)
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temp file left


@pytest.mark.parametrize("make", ["same", "symlink", "hardlink", "dotted"])
def test_output_path_that_is_an_input_is_refused(tmp_path, make):
    src = tmp_path / "tree.json"
    src.write_text("{}")
    out = {
        "same": lambda: src,
        "symlink": lambda: (tmp_path / "l.json").symlink_to(src) or tmp_path / "l.json",
        "hardlink": lambda: (tmp_path / "h.json").hardlink_to(src) or tmp_path / "h.json",
        "dotted": lambda: tmp_path / "." / "tree.json",
    }[make]()
    with pytest.raises(InputError, match="would overwrite the input"):
        check_output_path(out, inputs=[src])
    assert src.read_text() == "{}"


@pytest.mark.parametrize("bad", ["", "missing_dir/x.json", "a_dir", "/proc/self"])
def test_unusable_output_paths_are_refused(tmp_path, monkeypatch, bad):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_dir").mkdir()
    with pytest.raises(InputError):
        check_output_path(bad)


def test_a_new_file_in_an_existing_folder_is_fine(tmp_path):
    assert (
        check_output_path(tmp_path / "new.json", inputs=[tmp_path / "other.json"]).name
        == "new.json"
    )


def test_printable_escapes_control_and_format_characters():
    assert printable("plain name-1.5") == "plain name-1.5"
    assert printable("a\x1b[2Jb") == "a\\x1b[2Jb"
    assert printable("x\ny\rz") == "x\\ny\\rz"
    assert printable("\u202eevil") == "\\u202eevil"  # right-to-left override
    assert "\x1b" not in printable("\x9b31m")  # C1 CSI


def test_read_toml_refuses_an_integer_too_long_to_convert(tmp_path):
    from xain_verify._io import read_toml

    p = tmp_path / "big.toml"
    p.write_text("k = " + "9" * 5000 + "\n")
    with pytest.raises(InputError, match="4300 digits"):
        read_toml(p, kind="spec")


def test_output_folder_that_is_a_file_is_refused_and_a_new_one_is_made(tmp_path):
    from xain_verify._io import check_output_dir

    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="--plot exists and is not a folder"):
        check_output_dir(tmp_path / "f", option="--plot", create=True)
    assert (tmp_path / "f").read_text() == "x"
    assert check_output_dir(tmp_path / "new/deep", option="--plot", create=True).is_dir()
    assert not check_output_dir(tmp_path / "later", option="--out").exists()


# ----------------------------------------------------------------------------- bounded reads


def test_read_input_refuses_what_is_not_a_regular_file_at_once(tmp_path):
    import os

    from xain_verify._io import read_input

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # no writer: a blocking open would hang here
    for path, words in [(fifo, "not a regular file"), ("/dev/zero", "not a regular file"),
                        (tmp_path, "is a folder"), (tmp_path / "nope", "cannot read")]:  # fmt: skip
        with pytest.raises(InputError, match=words):
            read_input(path, kind="report", max_bytes=1024)


def test_read_input_caps_the_size_before_reading(tmp_path):
    from xain_verify._io import read_input

    big = tmp_path / "big.json"
    big.write_bytes(b" " * 2049)
    with pytest.raises(
        InputError, match=r"big\.json: the report file is 2,049 bytes, over the limit"
    ):
        read_input(big, kind="report", max_bytes=2048)
    assert read_input(big, kind="report", max_bytes=4096) == b" " * 2049


def test_json_numbers_beyond_float64_are_refused_with_their_place():
    from xain_verify._io import parse_json

    with pytest.raises(InputError, match=r"2:3: number 1e400 is out of range"):
        parse_json('{"a":\n  1e400}')
    assert parse_json("[1e308, -1e-400]") == [1e308, -0.0]


def test_named_files_stay_under_their_roots(tmp_path):
    from xain_verify._io import document_roots, named_file

    doc = tmp_path / "certs" / "c.json"
    doc.parent.mkdir()
    inside = doc.parent / "t.json"
    inside.write_text("{}")
    roots = document_roots(doc)
    assert named_file(inside, roots=roots, kind="tree", document=doc) == inside
    with pytest.raises(InputError, match="outside the folders it may name"):
        named_file(tmp_path / "t.json", roots=roots, kind="tree", document=doc)
    with pytest.raises(InputError, match="outside"):
        named_file(doc.parent / ".." / "t.json", roots=roots, kind="tree", document=doc)
    assert named_file(tmp_path / "t.json", roots=document_roots(doc, [tmp_path]), kind="tree")


def test_every_file_is_read_through_io():
    # One reader path (issue 23.11): outside xain_verify/_io, no module opens or reads a
    # file itself; parsing bytes already read (json.loads, tomllib.loads, ZipFile of a
    # BytesIO) is fine.
    import re
    from pathlib import Path

    import xain_verify

    package = Path(xain_verify.__file__).parent
    pattern = re.compile(
        r"(?<![\w.])open\(|\.read_text\(|\.read_bytes\(|json\.load\(|tomllib\.load\("
        r"|ZipFile\((?!io\.BytesIO|buf)|np\.load\(|joblib\.load\((?!io\.BytesIO)"
    )
    found = []
    for path in package.rglob("*.py"):
        if path.parent.name == "_io":
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if pattern.search(code) and ">>>" not in code and "``" not in code:
                found.append(f"{path.relative_to(package)}:{n}: {line.strip()}")
    assert not found, "\n".join(found)
