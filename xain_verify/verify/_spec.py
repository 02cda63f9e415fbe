"""Spec files: one failure mode a TOML file, with parameters and a condition.

A spec says which states are dangerous (``condition``) and which actions the
tree must not take in them (``forbidden``). The tree violates the spec when
some state of the schema's domain satisfies the condition and the tree's
action for it is in the forbidden set.

An optional ``assume`` is a domain constraint: an expression like the
condition that holds in every state the policy can act in (for example
``goal_dist > 0.3``: while the episode runs the goal is farther than the
goal tolerance). It is conjoined with the condition, so no witness lies
outside it; it says which states can occur, the condition which ones are
dangerous.

Errors in a spec file carry ``file:line:column``; for an expression, the
line and column are those of the offending character inside the TOML file.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from .._io import read_toml, repo_data_dir, resolve_data_file, sha256_hex
from .._limits import MAX_CONSTANT_MAGNITUDE, MAX_EXPRESSION_LENGTH, MAX_LIST
from ..exceptions import InputError, ParameterError
from . import lang

__all__ = [
    "BoundSpec",
    "RepairRule",
    "Spec",
    "available_specs",
    "bind_repair",
    "domain_assumptions",
    "load_spec",
    "specs_dir",
]

_KEYS = {
    "name",
    "description",
    "source",
    "schemas",
    "condition",
    "forbidden",
    "parameters",
    "repair",
    "assume",
    "horizon",
}
_PARAM_KEYS = {"default", "description", "env", "covers"}
#: A domain parameter (``env = KEY``) covers an env whose KEY is at least / at most / equal
#: to the assumed value (``covers``); see :func:`domain_assumptions`.
_COVERS = ("larger", "smaller", "equal")
_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def specs_dir() -> Path:
    """The folder of the shipped specs (``specs/`` at the top of the repository)."""
    return repo_data_dir("specs")


def available_specs() -> list[str]:
    """Names of the shipped spec files."""
    return sorted(p.stem for p in specs_dir().glob("*.toml"))


@dataclass(frozen=True)
class Spec:
    """A parsed spec file (syntax checked; names are resolved by :meth:`bind`).

    Attributes
    ----------
    name, description, source : str
    schemas : tuple of str
        Names of the schemas the spec applies to.
    parameters : dict
        Effective parameter values (defaults, then overrides).
    defaults : dict
        The file's default values.
    path : Path
    file_hash : str
        ``sha256:`` of the file's bytes.
    """

    name: str
    description: str
    source: str
    schemas: tuple
    parameters: dict
    defaults: dict
    path: Path
    file_hash: str
    _condition: tuple = field(repr=False, default=())
    _forbidden: tuple = field(repr=False, default=())
    _schemas_where: str = field(repr=False, default="")
    #: Parsed ``[repair]`` rules (see :func:`bind_repair`); None without a ``[repair]`` table.
    repair: tuple | None = field(repr=False, default=None)
    #: ``assume``: a domain constraint (states that can occur while the policy acts),
    #: conjoined with the condition at bind time; None when the file has none.
    _assume: tuple | None = field(repr=False, default=None)
    #: ``[horizon]``: the table of a K-step spec (``check --horizon K``, :mod:`._horizon`),
    #: as read; None for a one-step spec.
    horizon: dict | None = field(repr=False, default=None)
    #: Domain parameters: ``{param: (env key, covers)}``; see :func:`domain_assumptions`.
    domain: dict = field(repr=False, default_factory=dict)

    @property
    def text(self) -> dict[str, str]:
        """The spec as written: ``condition``, ``forbidden`` and (when the file has one)
        ``assume``, the expressions' source text (what reports show a reader)."""
        parts = {"condition": self._condition, "forbidden": self._forbidden}
        if self._assume is not None:
            parts["assume"] = self._assume
        return {k: v[1].text for k, v in parts.items()}

    def bind(self, schema) -> BoundSpec:
        """Resolve names against ``schema`` and type-check; see :class:`BoundSpec`.

        Raises
        ------
        InputError
            If the spec does not apply to the schema, or a name or type is wrong.
        """
        if schema.name not in self.schemas:
            raise InputError(
                f"spec {self.name!r} applies to schemas {', '.join(self.schemas)}, "
                f"not {schema.name!r}",
                path=self.path,
                where=self._schemas_where,
                fix="choose a spec written for the tree's schema",
            )
        clash = [p for p in self.parameters if p in schema.feature_names]
        if clash:
            raise InputError(f"parameter {clash[0]!r} has the name of a feature", path=self.path)
        node, src = self._condition
        core = condition = lang.bind(node, src, schema, self.parameters, kind="condition")
        assume = lang.TRUE
        if self._assume is not None:
            node, src = self._assume
            assume = lang.bind(node, src, schema, self.parameters, kind="condition")
            condition = lang.And((assume, condition))
        node, src = self._forbidden
        forbidden = lang.bind(node, src, schema, self.parameters, kind="actions")
        return BoundSpec(
            spec=self,
            schema=schema,
            condition=condition,
            forbidden=forbidden,
            assume=assume,
            core=core,
        )


@dataclass(frozen=True)
class BoundSpec:
    """A spec bound to a schema: the condition as IR and the forbidden action indices.

    ``condition`` is ``assume and core`` (just ``core`` without an ``assume``):
    the two parts are kept apart for what needs them (repair cuts a leaf only on
    ``core``; outside ``assume`` no state occurs)."""

    spec: Spec
    schema: object
    condition: object
    forbidden: frozenset
    #: The ``assume`` (domain constraint) alone, ``lang.TRUE`` when the file has none.
    assume: object = lang.TRUE
    #: The condition proper, without ``assume``: ``condition`` is their conjunction.
    #: A repair cuts only on it (no state outside the domain occurs).
    core: object = None

    @property
    def name(self) -> str:
        return self.spec.name


def _locator(text: str, key: str):
    """Line (0-based) and column of the first character of top-level string ``key``."""
    lines = text.split("\n")
    pat = re.compile(rf"^[ \t]*{re.escape(key)}[ \t]*=[ \t]*")
    for n, line in enumerate(lines):
        m = pat.match(line)
        if not m:
            continue
        rest = line[m.end() :]
        for quote in ('"""', "'''", '"', "'"):
            if rest.startswith(quote):
                break
        else:
            return None
        start_col = m.end() + len(quote)  # 0-based column of the first character
        if len(quote) == 3 and line[start_col:].strip() == "":
            # A newline right after the opening delimiter is trimmed by TOML.
            first_line, start_col = n + 1, 0
        else:
            first_line = n

        return first_line, start_col
    return None


def _make_locate(text: str, key: str, value: str):
    found = _locator(text, key)
    if found is None:
        return None
    first_line, start_col = found

    def locate(pos: int):
        before = value[:pos]
        nl = before.count("\n")
        if nl == 0:
            return first_line + 1, start_col + pos + 1
        return first_line + 1 + nl, pos - before.rfind("\n")

    return locate


def _key_where(text: str, key: str) -> str:
    pat = re.compile(rf"^[ \t]*{re.escape(key)}[ \t]*=")
    for n, line in enumerate(text.split("\n")):
        if pat.match(line):
            return f"{n + 1}:{line.index(key) + 1}"
    return key


def load_spec(name_or_path: str | os.PathLike[str], *, params: dict | None = None) -> Spec:
    """Load a spec by shipped name (e.g. ``"freezing"``) or from a TOML file.

    Parameters
    ----------
    name_or_path : str or path-like
    params : dict, optional
        Parameter overrides; each must name a parameter of the spec and have
        the default's type (an integer is accepted for a real parameter).

    Raises
    ------
    InputError
        Unknown spec, malformed file, expression syntax errors (with
        file:line:column), unknown or mistyped parameter overrides.
    """
    path = resolve_data_file(name_or_path, folder=specs_dir(), kind="spec")
    data, text = read_toml(path, kind="spec")

    def err(key: str, problem: str, fix: str | None = None) -> InputError:
        return InputError(problem, path=path, where=_key_where(text, key), fix=fix)

    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise err(
            unknown[0], f"unknown key {unknown[0]!r}", fix=f"keys are {', '.join(sorted(_KEYS))}"
        )
    for key in ("name", "description", "condition", "forbidden"):
        if key not in data:
            raise InputError(f"missing key {key!r}", path=path)
        if not isinstance(data[key], str):
            raise err(key, f"{key!r} must be a string")
    schemas = data.get("schemas")
    if not isinstance(schemas, list) or not schemas or not all(isinstance(s, str) for s in schemas):
        raise err("schemas", "'schemas' must be a non-empty list of schema names")
    source = data.get("source", "")
    if not isinstance(source, str):
        raise err("source", "'source' must be a string")

    defaults, domain = {}, {}
    ptable = data.get("parameters", {})
    if not isinstance(ptable, dict):
        raise err("parameters", "'parameters' must be a table")
    for pname, entry in ptable.items():
        where = f"parameters.{pname}"
        if (
            not _IDENT.match(pname)
            or pname in lang.KEYWORDS
            or pname in ("actions", "moving_cells")
        ):
            raise InputError(f"bad parameter name {pname!r}", path=path, where=where)
        if not isinstance(entry, dict) or "default" not in entry:
            raise InputError("a parameter needs a 'default'", path=path, where=where)
        extra = sorted(set(entry) - _PARAM_KEYS)
        if extra:
            raise InputError(f"unknown key {extra[0]!r}", path=path, where=where)
        value = entry["default"]
        _check_param_value(value, path=path, where=where)
        defaults[pname] = value
        if "env" in entry or "covers" in entry:
            env, covers = entry.get("env"), entry.get("covers", "equal")
            if not isinstance(env, str) or not _IDENT.match(env):
                raise InputError(
                    "'env' names the env configuration key this parameter stands for",
                    path=path, where=f"{where}.env", fix='e.g. env = "goal_tolerance"',
                )  # fmt: skip
            if covers not in _COVERS or isinstance(value, (bool, list)):
                raise InputError(
                    f"'covers' is one of {', '.join(_COVERS)}, for a number parameter",
                    path=path, where=f"{where}.covers",
                )  # fmt: skip
            domain[pname] = (env, covers)

    effective = dict(defaults)
    for pname, value in (params or {}).items():
        # Override errors are placed at the override (SPEC.NAME=VALUE), where the caller wrote it.
        key = f"{data['name']}.{pname}"
        if pname not in defaults:
            known = ", ".join(sorted(defaults)) or "none"
            raise ParameterError(
                f"spec {data['name']!r} has no parameter {pname!r}",
                key=key,
                value=value,
                fix=f"its parameters are: {known}",
            )
        try:
            v = _coerce_override(
                value, defaults[pname], pname, path, _table_where(text, f"parameters.{pname}")
            )
        except ParameterError:
            raise
        except InputError as exc:
            raise ParameterError(exc.problem, key=key, value=value, fix=exc.fix) from None
        effective[pname] = v  # finite and within the limits: see _check_param_value

    if "assume" in data and not isinstance(data["assume"], str):
        raise err("assume", "'assume' must be a string")
    parsed = {"assume": None}
    for key in ("condition", "forbidden", "assume"):
        if key not in data:
            continue
        value = data[key]
        node, src = lang.parse(value, path=path, locate=_make_locate(text, key, value))
        parsed[key] = (node, src)
    return Spec(
        name=data["name"],
        description=data["description"],
        source=source,
        schemas=tuple(schemas),
        parameters=effective,
        defaults=defaults,
        path=path.resolve(),
        file_hash=sha256_hex(text.encode("utf-8")),
        _condition=parsed["condition"],
        _forbidden=parsed["forbidden"],
        _assume=parsed["assume"],
        _schemas_where=_key_where(text, "schemas"),
        repair=_parse_repair(data.get("repair"), text, path),
        horizon=_horizon_table(data.get("horizon"), text, path),
        domain=domain,
    )


def _horizon_table(table, text: str, path: Path) -> dict | None:
    """The ``[horizon]`` table as read (checked by :mod:`._horizon`), or None."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise InputError("'horizon' must be a table", path=path, where=_key_where(text, "horizon"))
    return dict(table)


def domain_assumptions(spec: Spec) -> dict:
    """The spec's domain parameters: ``{param: {"env": KEY, "value": V, "covers": HOW}}``.

    A parameter with ``env = "goal_tolerance"`` stands for that key of the env's
    configuration (``CrowdNavEnv(goal_tolerance=...)``); its effective value is what
    the spec assumed. ``covers`` says which deployments the assumption still holds
    in: ``"larger"`` (an env value >= V: with ``assume = "goal_dist > goal_tolerance"``
    a larger tolerance ends episodes sooner), ``"smaller"`` or ``"equal"``.
    """
    return {
        p: {"env": env, "value": spec.parameters[p], "covers": covers}
        for p, (env, covers) in sorted(spec.domain.items())
    }


def _check_param_value(value, *, path, where) -> None:
    """Types and the spec language's limits on constants (see :mod:`.lang`)."""
    ok = isinstance(value, (bool, int, float)) or (
        isinstance(value, list)
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    )
    if not ok:
        raise InputError(
            "a parameter is a number, true/false or a list of integers", path=path, where=where
        )
    if isinstance(value, bool):
        return
    if isinstance(value, list):
        if len(value) > MAX_LIST:
            raise InputError(
                f"a list parameter has at most {MAX_LIST} elements", path=path, where=where
            )
        numbers = value
    else:
        numbers = [value]
    for v in numbers:
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"parameter value {v} is not a finite number", path=path, where=where)
        # Integers first by size (cheap), so that no huge exact value is compared.
        problem = (
            lang.magnitude_problem(MAX_CONSTANT_MAGNITUDE * 2)
            if isinstance(v, int) and v.bit_length() > 140
            else lang.magnitude_problem(Fraction(v))
        )
        if problem:
            shown = repr(v) if len(repr(v)) <= 24 else repr(v)[:20] + "..."
            raise InputError(f"parameter value {shown} {problem}", path=path, where=where)


def _table_where(text: str, table: str) -> str:
    """``line:1`` of the first ``[table`` header (or ``1:1``), for errors about it."""
    for n, line in enumerate(text.split("\n")):
        if line.strip().startswith(f"[{table}"):
            return f"{n + 1}:1"
    return "1:1"


def _coerce_override(value, default, pname: str, path, where: str):
    if isinstance(value, str):
        try:
            if len(value) > MAX_EXPRESSION_LENGTH:
                raise ValueError("too long")
            value = tomllib.loads(f"v = {value}")["v"]
        except (tomllib.TOMLDecodeError, ValueError, KeyError):
            # ValueError: e.g. an integer of more than 4300 digits; KeyError: `1\nw = 2`.
            raise InputError(
                f"cannot read the value {value!r} of parameter {pname!r}",
                path=path,
                where=where,
                fix="write a number, true/false or a list such as [4, 5]",
            ) from None
    want = type(default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    same = isinstance(value, want) and (isinstance(value, bool) == isinstance(default, bool))
    if not same:
        raise InputError(
            f"parameter {pname!r} is {_kind(default)}, got {value!r}", path=path, where=where
        )
    _check_param_value(value, path=path, where=where)
    return value


def _kind(v) -> str:
    if isinstance(v, bool):
        return "true/false"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    return "a list of integers"


# ----------------------------------------------------------------------------- [repair]
# The repair table: ordered rules, each a guard (a condition in the spec language)
# and an action set. Parsed here with the spec's own parser; bound and type-checked
# against a schema by bind_repair. Grammar and semantics: specs/README.md.

_REPAIR_KEYS = {"description", "rules"}
_RULE_KEYS = {"when", "action", "note"}
_ACTION_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(?:-[A-Za-z0-9_]+)*$")


@dataclass(frozen=True)
class RepairRule:
    """One bound repair rule: where ``guard`` holds, use an action of ``actions``.

    Attributes
    ----------
    index : int
        1-based position in the file.
    when : str
        The guard as written.
    guard : IR
        The bound guard (bool).
    actions : tuple of int
        The allowed actions, in schema order; the fixer uses the first that
        no other applicable spec forbids there (see ``xain_verify.repair``).
    note : str
    """

    index: int
    when: str
    guard: object
    actions: tuple
    note: str = ""


def _parse_repair(table, text: str, path: Path):
    """Parse ``[repair]``: ``(description, rules)`` with each rule's ASTs, or None."""
    if table is None:
        return None
    where = _table_where(text, "repair")
    if not isinstance(table, dict):
        raise InputError("'repair' must be a table", path=path, where=where)
    extra = sorted(set(table) - _REPAIR_KEYS)
    if extra:
        raise InputError(
            f"unknown key {extra[0]!r} in [repair]",
            path=path,
            where=where,
            fix="[repair] has 'description' and [[repair.rules]] tables",
        )
    rules = table.get("rules")
    if not isinstance(rules, list) or not rules or not all(isinstance(r, dict) for r in rules):
        raise InputError(
            "[repair] needs at least one [[repair.rules]] table",
            path=path,
            where=where,
            fix='add [[repair.rules]] with action = "..." (and when = "...")',
        )
    starts = [n for n, line in enumerate(text.split("\n")) if line.strip() == "[[repair.rules]]"]
    out = []
    for k, rule in enumerate(rules):
        # Lines of this rule's table, so that errors point into it.
        first = starts[k] if k < len(starts) else 0
        last = starts[k + 1] if k + 1 < len(starts) else len(text.split("\n"))
        body = "\n".join(text.split("\n")[first:last])
        rwhere = f"{first + 1}:1"
        extra = sorted(set(rule) - _RULE_KEYS)
        if extra:
            raise InputError(
                f"unknown key {extra[0]!r} in repair rule {k + 1}",
                path=path,
                where=rwhere,
                fix="a rule has 'when', 'action' and 'note'",
            )
        for key in ("when", "action", "note"):
            if key in rule and not isinstance(rule[key], str):
                raise InputError(f"{key!r} must be a string", path=path, where=rwhere)
        if "action" not in rule:
            raise InputError(f"repair rule {k + 1} has no 'action'", path=path, where=rwhere)
        parsed = {}
        for key, default in (("when", "true"), ("action", None)):
            value = rule.get(key, default)
            expr = value
            if key == "action" and _ACTION_NAME.match(value.strip()):
                # A bare action name is the one-action set {name}.
                expr = "{" + value.strip() + "}"
            found = _make_locate(body, key, value) if key in rule else None
            locate = None
            if found is not None:

                def locate(pos, _f=found, _first=first, _bare=expr is not value):
                    line, col = _f(max(pos - 1, 0) if _bare else pos)
                    return line + _first, col

            parsed[key] = (*lang.parse(expr, path=path, locate=locate), value)
        out.append((parsed["when"], parsed["action"], rule.get("note", ""), rwhere))
    return (table.get("description", ""), tuple(out))


def bind_repair(spec: Spec, schema) -> tuple[RepairRule, ...]:
    """Bind and type-check a spec's repair rules against ``schema``.

    Raises
    ------
    InputError
        No ``[repair]`` table; a guard that is not a condition or names what
        the schema lacks (a tag, a feature, an action); an empty action set;
        or an action that the spec itself forbids (a rule must repair).
    """
    if spec.repair is None:
        raise InputError(
            f"spec {spec.name!r} has no [repair] table, so it cannot be repaired",
            path=spec.path,
            fix="add [[repair.rules]] (specs/README.md, 'Repair'), or check it with "
            "'xain-verify check' only",
        )
    forbidden = spec.bind(schema).forbidden
    names = schema.action_names
    out = []
    for k, (when, action, note, where) in enumerate(spec.repair[1]):
        guard = lang.bind(when[0], when[1], schema, spec.parameters, kind="condition")
        actions = lang.bind(action[0], action[1], schema, spec.parameters, kind="actions")
        if not actions:
            raise InputError(
                f"repair rule {k + 1}: the action set is empty", path=spec.path, where=where
            )
        bad = sorted(actions & forbidden)
        if bad:
            raise InputError(
                f"repair rule {k + 1}: action {names[bad[0]]!r} is forbidden by the spec itself",
                path=spec.path,
                where=where,
                fix=f"the spec forbids {', '.join(names[a] for a in sorted(forbidden))}",
            )
        out.append(RepairRule(k + 1, when[2], guard, tuple(sorted(actions)), note))
    return tuple(out)
