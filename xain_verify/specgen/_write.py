"""Footprint spec files: one spec per distinct swept-cell set, with its repair.

A spec file states one failure mode with one condition and one forbidden set,
and the footprint's condition differs per action. So the generator writes one
spec per group of actions whose footprints sweep the same cells (crowdnav at
one control period: forward; forward-left and slow-forward-left; rotate-left
and slow-rotate-left; and their mirror images), named ``footprint-<first
action>``. Standing still sweeps nothing: no spec forbids it.

Each spec's ``[repair]`` lists the other actions whose swept set is clear,
in order: forward actions first (nearest in (v, w) to the forbidden one: a
straighter or slower action), then turning on the spot away from the swept
obstacle (left when at least as many of the swept cells occupied are on the
right), then the other way, and finally stopping, which sweeps nothing and is
always allowed. Every rule's guard says its action's own swept set is clear,
so a rule never demands what another footprint spec forbids.
"""

from __future__ import annotations

import math

from ..exceptions import InputError
from ._footprint import footprint_cells

__all__ = ["cells_expression", "footprint_specs"]


def cells_expression(cells, frame: str = "t") -> str:
    """``any(...) or any(...)`` over ``cells`` ((row, col) pairs), one term per row's run."""
    terms = [f"any(occ[{frame}][{r}][{span}])" for r, span in _runs(cells)]
    return " or ".join(terms) if terms else "false"


def _clear(cells) -> str:
    return f"not ({cells_expression(cells)})"


def _actions(names) -> str:
    return "{" + ", ".join(names) + "}"


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def footprint_specs(
    schema, *, horizon: float | None = None, margin: float = 0.0, tags=(), actions=()
) -> tuple[dict, list]:
    """The footprint spec files for one schema, or for several whose specs agree.

    ``schema`` is a :class:`~xain_verify.model.Schema` or a sequence of them;
    several schemas give one set of files listing them all, and must have the
    same robot, grid and actions (else :class:`InputError`). See
    :func:`_footprint_specs` for the rest.
    """
    if not isinstance(schema, list | tuple):
        return _footprint_specs(schema, horizon=horizon, margin=margin, tags=tags, actions=actions)
    first, swept = _footprint_specs(
        schema[0], horizon=horizon, margin=margin, tags=tags, actions=actions
    )
    line = f"schemas = [{_toml_string(schema[0].name)}]"
    names = ", ".join(_toml_string(x.name) for x in schema)
    for other in schema[1:]:
        files, _ = _footprint_specs(
            other, horizon=horizon, margin=margin, tags=tags, actions=actions
        )
        mine = {
            k: v.replace(f"schemas = [{_toml_string(other.name)}]", line) for k, v in files.items()
        }
        if mine != first:
            raise InputError(
                f"schemas {schema[0].name!r} and {other.name!r} give different footprint specs "
                "(robot, grid or actions differ)",
                fix="generate them into separate folders",
            )
    return {k: v.replace(line, f"schemas = [{names}]") for k, v in first.items()}, swept


def _footprint_specs(
    schema, *, horizon: float | None = None, margin: float = 0.0, tags=(), actions=()
) -> tuple[dict, list]:
    """The footprint spec files for ``schema``: ``({file name: TOML text}, swept)``.

    ``horizon`` and ``margin`` are those of :func:`footprint_cells`; ``swept``
    is its result. One file per group of actions with the same non-empty swept
    set, in schema order; with ``tags``, only for actions carrying one of them
    (``("forward",)``: the other actions are forbidden nowhere, so the repairs
    may turn on the spot without a guard); with ``actions`` (names), only for the
    groups holding one of them (``("forward",)``: the one file of ``forward``'s group).
    """
    swept = footprint_cells(schema, horizon=horizon, margin=margin)
    unknown = [t for t in tags if not schema.actions_with_tag(t)]
    if unknown:
        raise InputError(
            f"no action of schema {schema.name!r} has the tag {unknown[0]!r}",
            fix=f"use one of {', '.join(sorted({t for a in schema.actions for t in a.tags}))}",
        )
    missing = [a for a in actions if a not in schema.action_names]
    if missing:
        raise InputError(
            f"schema {schema.name!r} has no action {missing[0]!r}",
            fix=f"use one of {', '.join(schema.action_names)}",
        )
    robot = schema.robot
    period = robot.control_period_s
    H = period if horizon is None else float(horizon)
    groups: dict[frozenset, list] = {}
    for a, s in zip(schema.actions, swept, strict=True):
        if s.cells:
            groups.setdefault(s.cells, []).append(a)
    # The groups that get a spec; an action outside them is forbidden by none.
    specced = {
        c
        for c, m in groups.items()
        if (not tags or any(t in m[0].tags for t in tags))
        and (not actions or any(a.name in actions for a in m))
    }
    stops = [a.name for a in schema.actions if "stop" in a.tags]
    cols = schema.grid.cols
    files = {}
    for cells, members in groups.items():
        if cells not in specced:
            continue
        lead = members[0]
        name = f"footprint-{lead.name}"
        others = [(c, m) for c, m in groups.items() if c is not cells and not c >= cells]

        def dist(item, lead=lead):
            m = item[1][0]
            return (math.hypot(m.v - lead.v, m.w - lead.w), m.index)

        forward = sorted((g for g in others if "forward" in g[1][0].tags), key=dist)
        turning = sorted((g for g in others if "forward" not in g[1][0].tags), key=dist)
        right = [(r, c) for r, c in cells if c < cols / 2]
        left = [(r, c) for r, c in cells if c >= cols / 2]
        away = f"count({_cell_list(right)}) >= count({_cell_list(left)})" if right and left else ""
        rules = []  # (guard, action names, note); an empty guard always applies

        def rule(c, m, extra="", note="", rules=rules):
            guard = " and ".join(x for x in (_clear(c) if c in specced else "", extra) if x)
            rules.append(
                (guard, [x.name for x in m], note or f"{m[0].name}: its swept set is clear")
            )
            return not guard  # an unguarded rule ends the list: the rest never apply

        done = any(rule(c, m) for c, m in forward)  # a straighter or slower action
        lefts = [g for g in turning if g[1][0].w > 0]
        rights = [g for g in turning if g[1][0].w < 0]
        # Keep a turn on the spot already begun: choosing the side anew at every step
        # dithers, since the obstacle changes side as the robot turns.
        for side, group in (("rotate-left", lefts), ("rotate-right", rights)):
            if not done and group and schema.actions_with_tag(side):
                c, m = group[0]
                rule(c, m, f"prev_action in tagged({side})", f"keep turning ({side} before)")
        if not done and away and lefts:
            c, m = lefts[0]
            rule(c, m, away, f"turn away (left) from obstacles swept on the right ({m[0].name})")
            # Otherwise away to the right: the right turns come first.
            turning = rights + [g for g in turning if g[1][0].w >= 0]
        done = done or any(rule(c, m) for c, m in turning)
        repair_text = (
            "Take an action whose own swept cells are clear: a straighter or slower one, "
            "or turn on the spot away from the obstacle" + ("" if done else ", or stop") + "."
        )
        lines = [
            "# Generated by `xain-verify spec footprint"
            + (f" --horizon {H:g}" if horizon is not None else "")
            + (f" --margin {margin:g}" if margin else "")
            + (" --tag " + " --tag ".join(tags) if tags else "")
            + "`; do not edit by hand.",
            f"name = {_toml_string(name)}",
            'description = """',
            f"Driving {', '.join(m.name for m in members)} while a grid cell its "
            f"{robot.length_m:g} x {robot.width_m:g} m footprint sweeps within {H:g} s is",
            "occupied at t: the robot would hit what the lidar sees there (a sound",
            "over-approximation of the swept cells: xain_verify/specgen/_footprint.py).",
            f"Swept cells (row, col): {sorted(cells)}.",
            '"""',
            'source = "xain-verify spec footprint: schema robot geometry, actions, grid edges; '
            f'horizon {H:g} s, margin {margin:g} m"',
            f"schemas = [{_toml_string(schema.name)}]",
            f"condition = {_toml_string(cells_expression(cells))}",
            f"forbidden = {_toml_string(_actions(m.name for m in members))}",
            "# While the episode runs the goal is farther than the env's 0.3 m goal tolerance.",
            'assume = "goal_dist > 0.3"',
            "",
            "[repair]",
            f"description = {_toml_string(repair_text)}",
        ]
        for guard, names, note in rules:
            lines += ["", "[[repair.rules]]"]
            lines += [f"when = {_toml_string(guard)}"] if guard else []
            lines += [f"action = {_toml_string(_actions(names))}", f"note = {_toml_string(note)}"]
        if stops and not done:
            lines += [
                "",
                "[[repair.rules]]",
                f"action = {_toml_string(_actions(stops))}",
                'note = "every other action sweeps an occupied cell: stop (sweeps nothing)"',
            ]
        files[f"{name}.toml"] = "\n".join(lines) + "\n"
    return files, swept


def _cell_list(cells) -> str:
    """A cells expression naming exactly ``cells`` (for count): ``occ[t][r][c]`` terms."""
    # count() takes one cell set; a run per row, summed.
    return ") + count(".join(f"occ[t][{r}][{span}]" for r, span in _runs(cells))


def _runs(cells):
    for row in sorted({r for r, _ in cells}):
        cols = sorted(c for r, c in cells if r == row)
        start = prev = cols[0]
        for c in [*cols[1:], None]:
            if c is not None and c == prev + 1:
                prev = c
                continue
            yield row, (f"{start}" if start == prev else f"{start}..{prev}")
            if c is not None:
                start = prev = c
