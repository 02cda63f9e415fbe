"""Terminal-safe text: strings from files never drive the terminal."""

from __future__ import annotations

__all__ = ["printable"]


def printable(text: object) -> str:
    """``text`` with every non-printable character escaped, for terminal output.

    Strings from files (names, provenance) go through this before they are
    printed, so that a crafted file cannot move the cursor, recolour the
    screen or print a fake verdict: ``"a\x1b[2Jb"`` prints as ``a\\x1b[2Jb``.
    """
    text = str(text)
    if text.isprintable():
        return text
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )
