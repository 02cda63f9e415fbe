"""Every ``cli/*.py`` module stays argument parsing plus printing: at most 250 lines.

The logic of a command belongs in the library (ARCHITECTURE.md, "Where results
are made"); a CLI module that grows past this is a sign that some of it did not.
"""

from support import REPO

MAX_LINES = 250
#: CLI modules allowed past MAX_LINES, with the issue that shrinks them. Keep it empty.
EXEMPT: dict[str, str] = {}


def test_every_cli_module_is_at_most_250_lines():
    sizes = {
        p.name: len(p.read_text().splitlines()) for p in (REPO / "xain_verify" / "cli").glob("*.py")
    }
    over = {name: n for name, n in sizes.items() if n > MAX_LINES and name not in EXEMPT}
    assert not over, (
        f"cli modules over {MAX_LINES} lines (move their logic into the library): {over}"
    )


def test_the_exemptions_are_still_needed():
    cli = REPO / "xain_verify" / "cli"
    for name in EXEMPT:
        n = len((cli / name).read_text().splitlines())
        assert n > MAX_LINES, f"{name} is {n} lines: drop it from EXEMPT"
