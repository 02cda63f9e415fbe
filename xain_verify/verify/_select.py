"""Which specs a run checks: the shipped ones for the schema, plus the project's, plus added.

The one place ``check`` and ``fix`` (and ``verify-certificate``, which
re-derives the set a certificate must cover) choose specs. Naming a spec
*adds* it; nothing is dropped unless the caller asks to replace the set
(``only``), and then the shipped specs left out are named, so the report and
the certificate can say so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import InputError
from ._spec import Spec, available_specs, load_spec, specs_dir

__all__ = ["SpecSelection", "is_shipped", "select_specs", "shipped_specs"]


def shipped_specs(schema_name: str) -> list[Spec]:
    """Every shipped spec (``specs/*.toml`` of the installed package) listing ``schema_name``."""
    return [s for s in (load_spec(n) for n in available_specs()) if schema_name in s.schemas]


def is_shipped(spec: Spec) -> bool:
    """True for a spec loaded from the installed package's top spec folder."""
    try:
        return Path(spec.path).resolve().parent == specs_dir().resolve()
    except OSError:
        return False


@dataclass(frozen=True)
class SpecSelection:
    """The specs of a run, per schema: see :func:`select_specs`.

    Attributes
    ----------
    added : tuple of Spec
        Configured and named specs, checked for every schema they list.
    only : bool
        True when ``added`` replaces the set: shipped specs are not checked.
    """

    added: tuple = ()
    only: bool = False

    def for_schema(self, schema_name: str) -> list[Spec]:
        """The specs a tree over ``schema_name`` is checked against, shipped first."""
        if self.only:
            _unique_names(self.added)
            return list(self.added)
        shipped = shipped_specs(schema_name)
        if not shipped and not any(schema_name in s.schemas for s in self.added):
            raise InputError(
                f"no shipped or configured spec applies to schema {schema_name!r}",
                fix="pass --spec FILE",
            )
        names = {s.name: s for s in shipped}
        out = list(shipped)
        for s in self.added:
            if schema_name not in s.schemas:
                continue
            same = names.get(s.name)
            if same is not None and Path(same.path).resolve() == Path(s.path).resolve():
                continue  # the shipped spec named again
            if same is not None:
                raise InputError(
                    f"spec {s.name!r} has the name of a shipped spec: checking both would "
                    "report two results under one name",
                    path=s.path,
                    fix="rename it, or replace the shipped set with --only-spec",
                )
            names[s.name] = s
            out.append(s)
        return out

    def not_checked(self, schema_name: str) -> list[str]:
        """Names of the shipped specs for ``schema_name`` that this selection leaves out."""
        checked = {Path(s.path).resolve() for s in self.for_schema(schema_name)}
        return [s.name for s in shipped_specs(schema_name) if Path(s.path).resolve() not in checked]

    def names(self, schema_names) -> set[str]:
        """Names of every spec checked for any of ``schema_names``."""
        return {s.name for n in set(schema_names) for s in self.for_schema(n)}

    def parameters(self, configured: dict, given: dict, schema_names) -> dict:
        """``SPEC.NAME`` overrides: the configured ones for specs being checked, then
        ``given`` (the command line's), which win and must name a spec being checked."""
        names = self.names(schema_names)
        out = {k: v for k, v in configured.items() if str(k).partition(".")[0] in names}
        return {**out, **given}


def select_specs(
    *,
    add=(),
    configured=(),
    only=None,
) -> SpecSelection:
    """Choose a run's specs; every spec file is loaded (and checked) here.

    Parameters
    ----------
    add : iterable of str or path
        Shipped names or spec files named on the command line (``--spec``): checked
        in addition to the shipped specs for each tree's schema.
    configured : iterable of path
        The project configuration's spec files, likewise added.
    only : iterable of str or path, optional
        Replace the whole set (``--only-spec``): exactly these are checked, the
        shipped and configured ones are not, and :meth:`SpecSelection.not_checked`
        names the shipped ones left out. Not together with ``add``.

    Examples
    --------
    >>> from xain_verify.verify import select_specs
    >>> sel = select_specs()
    >>> [s.name for s in sel.for_schema("crowdnav")]
    ['blocking', 'collision', 'freezing', 'goal-ahead-idle']
    >>> sel = select_specs(only=["freezing"])
    >>> sel.not_checked("crowdnav")
    ['blocking', 'collision', 'goal-ahead-idle']
    """
    add, configured = list(add or ()), list(configured or ())
    if only is not None:
        only = list(only)
        if add:
            raise InputError(
                "--spec adds to the shipped specs and --only-spec replaces them",
                fix="use one of them",
            )
        if not only:
            raise InputError("--only-spec needs at least one spec")
        return SpecSelection(added=_dedup(load_spec(s) for s in only), only=True)
    return SpecSelection(added=_dedup(load_spec(s) for s in [*configured, *add]))


def _unique_names(specs) -> None:
    seen: dict[str, Spec] = {}
    for s in specs:
        if s.name in seen:
            raise InputError(
                f"two specs are named {s.name!r} ({seen[s.name].path} and {s.path})",
                path=s.path,
                fix="give each spec its own name",
            )
        seen[s.name] = s


def _dedup(specs) -> tuple:
    out: dict[str, Spec] = {}
    for s in specs:
        key = os.path.realpath(s.path)
        out.setdefault(key, s)
    return tuple(out.values())
