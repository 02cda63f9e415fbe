"""Attributes of a package that import their module on first use (PEP 562)."""

from __future__ import annotations

import importlib

__all__ = ["lazy_attributes"]


def lazy_attributes(package: str, table: dict[str, str]):
    """A module ``__getattr__`` for ``package``: ``table`` maps a name to the (relative)
    module that defines it, imported when the name is first read.

    Used where a module is slow to import and most users never need it (the
    scikit-learn conversions of ``model``, matplotlib behind ``sim``'s plots).
    """

    def __getattr__(name: str):
        if name in table:
            return getattr(importlib.import_module(table[name], package), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
