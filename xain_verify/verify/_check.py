"""``check``: choose and bind the specs, test them for vacuity, check every tree.

The library form of ``xain-verify check``. :func:`specs_for` is the same
choice of specs for one tree (repair uses it, through :mod:`.engine`).
"""

from __future__ import annotations

import dataclasses
import time

from ..exceptions import InputError, ParameterError
from ._engine import bind, check_tree, non_vacuous
from ._report import Report
from ._select import SpecSelection
from ._spec import BoundSpec, Spec, available_specs, load_spec

__all__ = ["check", "default_specs", "specs_for"]


def default_specs(schema_name: str) -> list[Spec]:
    """Every shipped spec that applies to the schema ``schema_name``."""
    specs = [load_spec(name) for name in available_specs()]
    return [s for s in specs if schema_name in s.schemas]


def check(
    trees,
    specs=None,
    *,
    params: dict | None = None,
    timeout: float | None = 10.0,
    solver_only: bool = False,
    first: bool = False,
    paths=None,
    vacuous: str = "flag",
    proven=None,
) -> Report:
    """Check tree policies against specs: the library form of ``xain-verify check``.

    Every spec is loaded, given its parameters and bound to every tree's schema
    before any tree is checked, so a bad spec or parameter fails before any
    work. So is the vacuity test: a spec that cannot be violated at all (its
    condition holds in no state of the schema's domain, or its forbidden set
    is empty) would certify every tree while saying nothing. It is never
    certified: see ``vacuous``.

    Parameters
    ----------
    trees : TreePolicy or list of TreePolicy
    specs : Spec, BoundSpec, str, a list of them, or SpecSelection, optional
        Specs, shipped spec names or spec file paths: exactly these. Default:
        every shipped spec that lists the tree's schema, chosen per tree. A
        :class:`~xain_verify.verify.SpecSelection` (:func:`select_specs`, what
        the command line uses) chooses per tree's schema, and each tree's
        report names the shipped specs it leaves out (``not_checked``).
    params : dict, optional
        Parameter overrides keyed ``"SPEC.NAME"`` (e.g. ``{"freezing.m_A": 2}``).
        A string value is read as a TOML value (``"[3, 4]"``, ``"0.5"``), as on
        the command line; other values are used as they are. Every ``SPEC``
        must be a spec being checked.
    timeout : float or None, default=10.0
        Per-query z3 timeout in seconds; a timeout makes the spec undecided
        (never certified). None waits as long as z3 takes.
    solver_only : bool, default=False
        Send every leaf's query to z3, with no interval reasoning.
    first : bool, default=False
        Stop each spec at its first violating leaf.
    paths : list of str, optional
        The trees' file names, for the report.
    vacuous : {"flag", "error"}, default="flag"
        ``"flag"``: check a vacuous spec anyway; its result has
        ``non_vacuous=False`` (no violation, yet nothing shown), which makes the
        report's verdict ``"vacuous"`` and its exit code 2, and no certificate
        can be made. ``"error"``: raise :class:`InputError` before any work
        (what ``xain-verify check`` does).
    proven : list, optional
        Incremental re-checks (what :func:`xain_verify.repair.fix` does after
        each edit): per tree, a list with one entry per checked spec, None or
        a boolean array over the tree's node ids marking leaves whose query is
        already known UNSAT for that spec. They are counted as ``inherited``
        and not queried again. The caller vouches for them: mark a leaf only
        when its box lies inside a leaf of an earlier check that this spec
        (same parameters) certified, with the same action (a sub-box of an
        UNSAT box is UNSAT).

    Returns
    -------
    Report
        One :class:`TreeReport` per tree, in order; ``report.exit_code`` is 0
        (all certified), 1 (a violation), 3 (undecided) or 2 (a vacuous spec).

    Raises
    ------
    InputError
        A spec that does not load, parse, bind, or apply to a tree's schema;
        no shipped spec for a tree's schema; a vacuous spec with ``vacuous="error"``.
    ParameterError
        A bad override (an :class:`InputError` placed at ``SPEC.NAME=VALUE``).
    InternalCheckError
        A witness that does not replay (a bug; never reported as a pass).
    KeyboardInterrupt
        Also when SIGINT stopped a z3 query (z3 catches the signal itself).
    """
    from ..model import TreePolicy

    if isinstance(trees, TreePolicy):
        trees = [trees]
    trees = list(trees)
    bad = [type(t).__name__ for t in trees if not isinstance(t, TreePolicy)]
    if bad:
        raise TypeError(f"trees must be TreePolicy objects, got {bad[0]}")
    if paths is not None and len(paths) != len(trees):
        raise ValueError(f"{len(paths)} paths for {len(trees)} trees")
    if timeout is not None and not 0 < timeout < float("inf"):
        raise ValueError("timeout must be a positive, finite number of seconds (or None)")
    if vacuous not in ("flag", "error"):
        raise ValueError(f"vacuous must be 'flag' or 'error', got {vacuous!r}")
    t0 = time.perf_counter()
    chosen = _choose(trees, specs)
    chosen = _route_params(chosen, params or {})
    # Bind and test for vacuity up front, once per schema: errors before any work.
    bound: dict[tuple[str, int], tuple] = {}
    for tree in trees:
        for spec in chosen[_key(tree, specs)]:
            key = (tree.schema.hash, id(spec))
            if key not in bound:
                b = bind(spec, tree.schema)
                verdict = non_vacuous(b, timeout=timeout)
                if verdict is False and vacuous == "error":
                    raise _vacuous(b)
                bound[key] = (b, verdict)
    out = []
    for i, tree in enumerate(trees):
        pairs = [bound[(tree.schema.hash, id(s))] for s in chosen[_key(tree, specs)]]
        out.append(
            check_tree(
                tree,
                [b for b, _ in pairs],
                timeout=timeout,
                solver_only=solver_only,
                first=first,
                tree_path=None if paths is None else str(paths[i]),
                vacuity=[v for _, v in pairs],
                proven=None if proven is None else proven[i],
            )
        )
        if isinstance(specs, SpecSelection):
            out[-1] = dataclasses.replace(
                out[-1], not_checked=tuple(specs.not_checked(tree.schema.name))
            )
    return Report(trees=out, time_s=time.perf_counter() - t0)


def _key(tree, specs):
    """Which spec list a tree is checked against: the given one, or its schema's defaults."""
    return None if specs is not None and not isinstance(specs, SpecSelection) else tree.schema.name


def _choose(trees, specs) -> dict:
    if isinstance(specs, SpecSelection):
        return {t.schema.name: specs.for_schema(t.schema.name) for t in trees}
    if specs is not None:
        if isinstance(specs, (str, Spec, BoundSpec)) or hasattr(specs, "__fspath__"):
            specs = [specs]
        loaded = [s if isinstance(s, (Spec, BoundSpec)) else load_spec(s) for s in specs]
        for s in loaded:
            if _spec_of(s).horizon is not None:  # a K-step spec: one step would misread it
                raise InputError(
                    f"spec {_spec_of(s).name!r} is a K-step spec (it has a [horizon] table)",
                    path=_spec_of(s).path,
                    fix="check it with `check --horizon K` (xain_verify.verify.check_horizon)",
                )
        return {None: loaded}
    shipped = None
    out = {}
    for t in trees:
        if t.schema.name in out:
            continue
        if shipped is None:
            shipped = [load_spec(n) for n in available_specs()]
        found = [s for s in shipped if t.schema.name in s.schemas]
        if not found:
            raise InputError(
                f"no shipped spec applies to schema {t.schema.name!r}", fix="pass --spec FILE"
            )
        out[t.schema.name] = found
    return out


def _route_params(chosen: dict, params: dict) -> dict:
    """Give each spec its ``SPEC.NAME`` overrides (the spec is reloaded with them)."""
    if not params:
        return chosen
    by_spec: dict[str, dict] = {}
    names = {_spec_of(s).name for specs in chosen.values() for s in specs}
    for key, value in params.items():
        spec, dot, name = str(key).partition(".")
        if not dot or not spec or not name:
            raise ParameterError(
                "a parameter is named SPEC.NAME",
                key=str(key),
                value=value,
                fix="e.g. freezing.m_A=2",
            )
        if spec not in names:
            raise ParameterError(
                f"names spec {spec!r}, which is not being checked",
                key=str(key),
                value=value,
                fix=f"specs being checked: {', '.join(sorted(names))}",
            )
        by_spec.setdefault(spec, {})[name] = value
    reloaded: dict[int, Spec] = {}

    def with_params(s):
        spec = _spec_of(s)
        if spec.name not in by_spec:
            return s
        if id(s) not in reloaded:
            reloaded[id(s)] = load_spec(spec.path, params={**spec.parameters, **by_spec[spec.name]})
        return reloaded[id(s)]

    return {k: [with_params(s) for s in specs] for k, specs in chosen.items()}


def _spec_of(s) -> Spec:
    return s.spec if isinstance(s, BoundSpec) else s


def _vacuous(b: BoundSpec) -> InputError:
    spec = b.spec
    why = (
        "its forbidden set is empty"
        if not b.forbidden
        else f"no state of schema {b.schema.name!r} satisfies its condition"
    )
    changed = {k: v for k, v in spec.parameters.items() if spec.defaults.get(k) != v}
    with_params = f" with {', '.join(f'{k}={v}' for k, v in changed.items())}" if changed else ""
    return InputError(
        f"spec {spec.name!r}{with_params} is vacuous: {why}, so no tree can violate it "
        "and a pass would certify nothing",
        path=spec.path,
        fix="check the spec's condition and parameters",
    )


def specs_for(tree, specs=None, params: dict | None = None) -> list:
    """The specs (with their parameters) that :func:`check` checks ``tree`` against.

    ``specs`` and ``params`` as for :func:`check`: None picks every shipped spec
    listing the tree's schema; ``params`` overrides are routed by spec name.
    """
    return _route_params(_choose([tree], specs), params or {})[_key(tree, specs)]
