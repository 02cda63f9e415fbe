"""Registered project functions: the only code a worker runs.

A worker never receives a callable. It receives a task's *name* and the name of
the xain_verify module that registers it; it imports that module (only a module
of this package) and looks the name up here. By convention the tasks of a
package ``PKG`` are registered by its public module ``xain_verify.PKG.tasks``
(``sim.episodes``: :mod:`xain_verify.sim.tasks`), which a lookup imports. Loaders, which rebuild the
objects a task shares (a policy from its file's bytes, a world from its TOML),
are registered and looked up the same way.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from ..exceptions import InputError

__all__ = ["Loader", "Task", "loader", "lookup_loader", "lookup_task", "task"]

_PACKAGE = "xain_verify."


@dataclass(frozen=True)
class Task:
    """A registered task: ``fn(shared, **args)`` over one batch.

    ``encode`` turns its result into JSON data and ``decode`` back, exactly
    (the journal that ``resume`` reads holds results as JSON, never pickles).
    """

    name: str
    fn: Callable
    module: str
    encode: Callable = lambda result: result
    decode: Callable = lambda data: data


@dataclass(frozen=True)
class Loader:
    """A registered loader: ``fn(data) -> object``, run once per worker and shared value."""

    name: str
    fn: Callable
    module: str


_TASKS: dict[str, Task] = {}
_LOADERS: dict[str, Loader] = {}


def _register(table: dict, name: str, entry) -> None:
    if not entry.module.startswith(_PACKAGE):
        raise ValueError(f"only xain_verify modules register tasks, not {entry.module!r}")
    old = table.get(name)
    if old is not None and old.module != entry.module:
        raise ValueError(f"{name!r} is already registered by {old.module}")
    table[name] = entry


def task(name: str, *, encode: Callable | None = None, decode: Callable | None = None):
    """Register the decorated function as the task ``name``.

    The function is called as ``fn(shared, **args)``: ``shared`` maps each
    shared key of the run to its loaded object, ``args`` are one batch's
    plain arguments. It returns the batch's result; ``encode``/``decode``
    (default: the result is JSON data already) convert it for the journal.
    """

    def register(fn):
        extra = {k: v for k, v in (("encode", encode), ("decode", decode)) if v is not None}
        _register(_TASKS, name, Task(name, fn, fn.__module__, **extra))
        return fn

    return register


def loader(name: str):
    """Register the decorated ``fn(data) -> object`` as the loader ``name``."""

    def register(fn):
        _register(_LOADERS, name, Loader(name, fn, fn.__module__))
        return fn

    return register


def _lookup(table: dict, kind: str, name: str, module: str | None):
    entry = table.get(name)
    if entry is None:
        # Registered on import of its module; by default the one of its package's
        # name: task "sim.episodes" is xain_verify.sim.tasks's.
        where = module or f"{_PACKAGE}{name.partition('.')[0]}.tasks"
        if where.startswith(_PACKAGE):
            try:
                importlib.import_module(where)
            except ModuleNotFoundError as exc:
                if not where.startswith(exc.name or "\0"):
                    raise
        entry = table.get(name)
    if entry is None or (module is not None and entry.module != module):
        raise InputError(
            f"no {kind} {name!r} is registered" + (f" by {module}" if module else ""),
            fix="the driver and the workers must run the same xain-verify",
        )
    return entry


def lookup_task(name: str, module: str | None = None) -> Task:
    """The task ``name`` (importing ``module``, a xain_verify module, to register it)."""
    return _lookup(_TASKS, "task", name, module)


def lookup_loader(name: str, module: str | None = None) -> Loader:
    """The loader ``name`` (importing ``module`` to register it)."""
    return _lookup(_LOADERS, "loader", name, module)
