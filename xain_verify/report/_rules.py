"""A leaf in words: its path as readable rules, and the minimal tree view.

The readable rules merge the path's tests per feature into one interval
(``1.5 < prev_action <= 2.5`` reads ``prev_action = 2 (forward)``) and the
grid tests into occupied and free cells per frame. Numbers are shown to four
significant digits; the tree view (:func:`tree_view_html`) keeps the exact
thresholds, as ``export --to text`` does.
"""

from __future__ import annotations

import math

import numpy as np

from ._draw import esc


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def path_bounds(tree, leaf: int) -> dict[int, list]:
    """Feature index -> ``[low, high]``: the path to ``leaf`` requires ``low < x <= high``."""
    out: dict[int, list] = {}
    for p, went_left in tree.path(leaf):
        f, t = int(tree.feature[p]), float(tree.threshold[p])
        lo_hi = out.setdefault(f, [-math.inf, math.inf])
        if went_left:
            lo_hi[1] = min(lo_hi[1], t)
        else:
            lo_hi[0] = max(lo_hi[0], t)
    return out


def grid_needs(tree, bounds: dict) -> list[dict]:
    """Per frame, ``{(row, col): True (occupied) / False (free)}`` for the cells the path tests."""
    g = tree.schema.grid
    if g is None:
        return []
    out = [{} for _ in g.frames]
    for f, (lo, hi) in bounds.items():
        off = f - g.offset
        if 0 <= off < g.size:
            k, rest = divmod(off, g.cells_per_frame)
            r, c = divmod(rest, g.cols)
            if hi < 1:
                out[k][(r, c)] = False
            elif lo >= 0:
                out[k][(r, c)] = True
    return out


def _is_action_index(schema, feat) -> bool:
    return feat.kind == "int" and "action" in feat.name and feat.high == schema.n_actions - 1


def readable_rules(tree, leaf: int) -> list[str]:
    """The path to ``leaf`` as one plain-text rule per feature (not escaped)."""
    schema = tree.schema
    bounds = path_bounds(tree, leaf)
    g = schema.grid
    grid_idx = set() if g is None else set(range(g.offset, g.offset + g.size))
    lines = []
    for f in sorted(i for i in bounds if i not in grid_idx):
        lo, hi = bounds[f]
        feat = schema.features[f]
        name = feat.name
        if feat.kind != "real":
            a = math.ceil(feat.low) if lo < feat.low else math.floor(lo) + 1
            b = math.floor(feat.high) if hi >= feat.high else math.floor(hi)
            values = f"{a}" if a == b else f"{a}..{b}"
            text = f"{name} = {values}" if a == b else f"{name} in {values}"
            if _is_action_index(schema, feat) and b - a < 4:
                text += " (" + ", ".join(schema.action_names[i] for i in range(a, b + 1)) + ")"
            lines.append(text)
            continue
        unit = f" {feat.unit}" if getattr(feat, "unit", "") else ""
        if lo > -math.inf and hi < math.inf:
            text = f"{_fmt(lo)} < {name} <= {_fmt(hi)}{unit}"
        elif lo > -math.inf:
            text = f"{name} > {_fmt(lo)}{unit}"
        else:
            text = f"{name} <= {_fmt(hi)}{unit}"
        if unit.strip() == "rad":
            parts = [math.degrees(v) for v in (lo, hi) if math.isfinite(v)]
            text += " (" + " to ".join(f"{d:+.1f}°" for d in parts) + ")"
        lines.append(text)
    for k, need in enumerate(grid_needs(tree, bounds)):
        occ = [g.cell_name(k, r, c) for (r, c), v in sorted(need.items()) if v]
        free = [g.cell_name(k, r, c) for (r, c), v in sorted(need.items()) if not v]
        if occ:
            lines.append(f"occupied at {g.frames[k]}: " + ", ".join(occ))
        if free:
            lines.append(f"free at {g.frames[k]}: " + ", ".join(free))
    return lines or ["(the root is the leaf: no test)"]


def tree_view_html(tree, leaf: int) -> str:
    """The path to ``leaf`` as a nested list: each test, the branch taken, and the other
    branch collapsed with its size (the view of ``export --leaf N``)."""
    from ..model import tree_view

    view = tree_view(tree, leaf=leaf)
    shown = np.zeros(tree.node_count, dtype=bool)
    shown[view.shown] = True
    names, actions = tree.schema.feature_names, tree.schema.action_names
    out = ['<ul class="tv">']
    # Stack items: a node to open (with its edge label), or a closing tag.
    stack: list = [(0, "")]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        v, edge = item
        head = f"<i>{edge}</i> " if edge else ""
        if tree.is_leaf[v]:
            cls = ' class="focus"' if v == leaf else ""
            out.append(
                f'<li{cls}>{head}<span class="nid">#{v}</span> '
                f"<b>{esc(actions[int(tree.action[v])])}</b></li>"
            )
        elif not shown[v]:
            out.append(
                f'<li class="c">{head}#{v} … {view.nodes[v]:,} nodes, {view.leaves[v]:,} leaves</li>'
            )
        else:
            out.append(
                f"<li>{head}#{v} {esc(names[int(tree.feature[v])])} "
                f"&lt;= {float(tree.threshold[v])!r}<ul>"
            )
            stack.append("</ul></li>")
            stack.append((int(tree.right[v]), "False"))
            stack.append((int(tree.left[v]), "True"))
    out.append("</ul>")
    return "".join(out)
