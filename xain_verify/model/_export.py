"""Human-readable exports of a tree policy: indented text, Graphviz DOT and SVG.

A large tree (thousands of nodes) is unreadable as one picture, so DOT and
SVG draw a :class:`TreeView`: the nodes shown, and the subtrees collapsed
into one box that says how many nodes and leaves it hides. Views:
the path to a leaf with its siblings collapsed (``leaf``), the top of the
tree (``max_depth``), or a node's neighbourhood (``around`` and ``radius``),
in the manner of scikit-learn's ``plot_tree(max_depth=...)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from html import escape

import numpy as np

from .._io import printable
from ..exceptions import InputError
from ._tree import TreePolicy

__all__ = ["TreeView", "export_dot", "export_svg", "export_text", "tree_view"]

# One fill colour per action index (Graphviz X11 names, readable in print).
_COLOURS = [
    "palegreen",
    "lightskyblue",
    "lightgreen",
    "lightcoral",
    "khaki",
    "plum",
    "aquamarine",
    "lightblue",
    "wheat",
    "thistle",
]


def _threshold(value: float, decimals: int | None) -> str:
    return repr(value) if decimals is None else f"{value:.{decimals}f}"


def export_text(policy: TreePolicy, *, decimals: int | None = None) -> str:
    """The tree as indented rules, like scikit-learn's ``export_text`` with names.

    Parameters
    ----------
    policy : TreePolicy
    decimals : int, optional
        Digits after the point for thresholds. Default: the exact float64
        value (shortest round-trip form), since a rounded threshold can
        route a state differently.

    Returns
    -------
    str
        One line per node; leaves show the action name and the node id.
    """
    names, actions = _names(policy)
    lines: list[str] = []
    # Iterative depth-first walk (trees can be deeper than Python's recursion
    # limit). A stack item is a node to print, or a ready line: the "else"
    # branch of a test must print after the whole left subtree.
    stack: list[tuple[int, int] | str] = [(0, 0)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            lines.append(item)
            continue
        node, depth = item
        bar = "|   " * depth + "|--- "
        if policy.is_leaf[node]:
            lines.append(f"{bar}action: {actions[policy.action[node]]}  [node {node}]")
            continue
        test = f"{bar}{names[policy.feature[node]]}"
        thr = _threshold(float(policy.threshold[node]), decimals)
        lines.append(f"{test} <= {thr}")
        stack.append((int(policy.right[node]), depth + 1))
        stack.append(f"{test} >  {thr}")
        stack.append((int(policy.left[node]), depth + 1))
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class TreeView:
    """Part of a tree to draw: the nodes shown and the subtrees collapsed.

    Attributes
    ----------
    shown : ndarray of int
        Node ids drawn in full, in increasing order; the root is always
        shown, and so is the parent of every shown node.
    collapsed : ndarray of int
        Internal nodes drawn as one box for their whole subtree (children of
        shown nodes that are not shown themselves; a leaf child is shown).
    nodes, leaves : ndarray of int
        Number of nodes and of leaves in the subtree of every node of the tree.
    focus : int or None
        The node the view is about (``leaf`` or ``around``), highlighted.
    what : str
        The view in words, e.g. ``"path to leaf 18"``.
    """

    shown: np.ndarray
    collapsed: np.ndarray
    nodes: np.ndarray
    leaves: np.ndarray
    focus: int | None
    what: str


def subtree_sizes(policy: TreePolicy) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and leaves in the subtree of every node (vectorised, deepest level first)."""
    nodes = np.ones(policy.node_count, dtype=np.int64)
    leaves = policy.is_leaf.astype(np.int64)
    depth = policy.depths
    internal = np.flatnonzero(~policy.is_leaf)
    for d in range(policy.max_depth - 1, -1, -1):
        at = internal[depth[internal] == d]
        for arr in (nodes, leaves):
            arr[at] += arr[policy.left[at]] + arr[policy.right[at]]
    return nodes, leaves


def tree_view(
    policy: TreePolicy,
    *,
    leaf: int | None = None,
    max_depth: int | None = None,
    around: int | None = None,
    radius: int = 2,
) -> TreeView:
    """Choose the part of ``policy`` to draw; with no option, the whole tree.

    Parameters
    ----------
    policy : TreePolicy
    leaf : int, optional
        The path from the root to this node, every sibling subtree collapsed.
    max_depth : int, optional
        Every node down to this depth; deeper subtrees collapsed. Combined
        with ``leaf`` or ``around``: those nodes too.
    around : int, optional
        Every node within ``radius`` edges of this node, plus the path to it
        from the root (siblings collapsed).
    radius : int
        See ``around`` (default 2).

    Raises
    ------
    InputError
        A node id that is not in the tree, or ``leaf`` and ``around`` together.

    Examples
    --------
    >>> from xain_verify import TreePolicy
    >>> tree = TreePolicy.load("trees/examples/handbuilt.json")  # doctest: +SKIP
    >>> view = tree_view(tree, leaf=18)                            # doctest: +SKIP
    """
    n = policy.node_count
    for option, node in (("--leaf", leaf), ("--around", around)):
        if node is not None and not 0 <= node < n:
            raise InputError(
                f"{option} {node}: no such node (the tree has nodes 0..{n - 1})",
                fix="pick a node id from `xain-verify export TREE --to text`",
            )
    if leaf is not None and around is not None:
        raise InputError("--leaf and --around are two views", fix="give one of them")
    if radius < 0:
        raise InputError(f"--radius must be at least 0, got {radius}")
    nodes, leaves = subtree_sizes(policy)
    parents, depth = policy.parents, policy.depths
    keep = np.zeros(n, dtype=bool)
    focus = leaf if leaf is not None else around
    whats = []
    if focus is not None:
        on_path = [p for p, _ in policy.path(focus)] + [focus]
        keep[on_path] = True
        if leaf is not None:
            whats.append(f"path to node {leaf}, siblings collapsed")
    if around is not None:
        # Breadth-first over the undirected tree, ``radius`` steps from ``around``.
        frontier = [around]
        for _ in range(radius):
            nxt = []
            for v in frontier:
                nxt.append(int(parents[v]))
                if not policy.is_leaf[v]:
                    nxt += [int(policy.left[v]), int(policy.right[v])]
            frontier = [v for v in nxt if v >= 0 and not keep[v]]
            keep[frontier] = True
        whats.append(f"nodes within {radius} edges of node {around}")
    if max_depth is not None:
        keep |= depth <= max_depth
        whats.append(f"depth <= {max_depth}")
    if focus is None and max_depth is None:
        keep[:] = True
        whats.append("the whole tree")
    keep[0] = True
    # Close under parents (a kept node's ancestors are kept), shallow to deep.
    for v in np.flatnonzero(keep)[np.argsort(depth[keep], kind="stable")][::-1]:
        p = int(parents[v])
        while p >= 0 and not keep[p]:
            keep[p] = True
            p = int(parents[p])
    internal = np.flatnonzero(keep & ~policy.is_leaf)
    children = np.concatenate([policy.left[internal], policy.right[internal]])
    hidden = children[~keep[children]]
    keep[hidden[policy.is_leaf[hidden]]] = True  # a leaf is its own summary: show it
    collapsed = np.sort(hidden[~policy.is_leaf[hidden]])
    return TreeView(
        shown=np.flatnonzero(keep),
        collapsed=collapsed,
        nodes=nodes,
        leaves=leaves,
        focus=focus,
        what=", ".join(whats),
    )


def _edges(policy: TreePolicy, view: TreeView):
    """``(parent, child, went_left)`` of every drawn edge, parents in increasing order."""
    drawn = np.zeros(policy.node_count, dtype=bool)
    drawn[view.shown] = True
    drawn[view.collapsed] = True
    for v in view.shown:
        if not policy.is_leaf[v]:
            for child, left in ((int(policy.left[v]), True), (int(policy.right[v]), False)):
                if drawn[child]:
                    yield int(v), child, left


def _labels(policy: TreePolicy, view: TreeView) -> dict[int, tuple[str, str]]:
    """Node id -> (kind, text) for every drawn node; kind is test, leaf or collapsed."""
    names, actions = _names(policy)
    out = {}
    for v in view.shown.tolist():
        if policy.is_leaf[v]:
            out[v] = ("leaf", actions[int(policy.action[v])])
        else:
            out[v] = ("test", f"{names[policy.feature[v]]} <= {float(policy.threshold[v])!r}")
    for v in view.collapsed.tolist():
        out[v] = ("collapsed", f"{view.nodes[v]:,} nodes, {view.leaves[v]:,} leaves")
    return out


def export_dot(policy: TreePolicy, *, view: TreeView | None = None) -> str:
    """The tree (or a :class:`TreeView` of it) in Graphviz DOT.

    Render with ``dot -Tpng tree.dot -o tree.png``. Internal nodes show the
    test, leaves the action (filled by action), collapsed subtrees (dashed)
    their size; the edge to the left child is labelled ``True`` (the test
    holds).
    """
    view = tree_view(policy) if view is None else view
    out = [
        "digraph tree {",
        '  node [shape=box, style="rounded,filled", fillcolor=white, fontname="Helvetica"];',
        '  edge [fontname="Helvetica"];',
    ]
    if view.collapsed.size or view.focus is not None:
        out.append(f'  label="{_escape(view.what)}"; labelloc=t;')
    for v, (kind, text) in _labels(policy, view).items():
        extra = ', penwidth=3, color="red"' if v == view.focus else ""
        if kind == "leaf":
            colour = _COLOURS[int(policy.action[v]) % len(_COLOURS)]
            out.append(f'  {v} [label="#{v}\\n{_escape(text)}", fillcolor={colour}{extra}];')
        elif kind == "collapsed":
            out.append(
                f'  {v} [label="#{v} (collapsed)\\n{_escape(text)}", '
                f'style="dashed,rounded", fillcolor=white{extra}];'
            )
        else:
            out.append(f'  {v} [label="#{v}\\n{_escape(text)}"{extra}];')
    for p, c, left in _edges(policy, view):
        out.append(f'  {p} -> {c} [label="{"True" if left else "False"}"];')
    out.append("}")
    return "\n".join(out) + "\n"


#: SVG layout: pixels per leaf slot and per level, box size.
_SLOT, _LEVEL, _BOX_W, _BOX_H = 168, 74, 160, 40


def export_svg(policy: TreePolicy, *, view: TreeView | None = None) -> str:
    """The tree (or a :class:`TreeView` of it) as a standalone SVG, no Graphviz needed.

    A tidy layout: the drawn nodes without drawn children take consecutive
    slots left to right, a parent sits above the middle of its children.
    Linear in the drawn nodes; every string is XML-escaped.
    """
    view = tree_view(policy) if view is None else view
    labels = _labels(policy, view)
    kids: dict[int, list[int]] = {}
    for p, c, _ in _edges(policy, view):
        kids.setdefault(p, []).append(c)
    x: dict[int, float] = {}
    slot = 0
    # Post-order without recursion: leaves of the view take slots, parents centre.
    stack = [(0, False)]
    while stack:
        v, done = stack.pop()
        if done or v not in kids:
            if v in kids:
                x[v] = sum(x[c] for c in kids[v]) / len(kids[v])
            else:
                x[v], slot = float(slot), slot + 1
            continue
        stack.append((v, True))
        stack += [(c, False) for c in reversed(kids[v])]
    depth = policy.depths
    top = 34
    width = max(slot, 1) * _SLOT
    height = top + (max(int(depth[v]) for v in labels) + 1) * _LEVEL
    px = {v: 4 + x[v] * _SLOT for v in labels}
    py = {v: top + int(depth[v]) * _LEVEL for v in labels}
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width + 8}" height="{height}" '
        f'viewBox="0 0 {width + 8} {height}" font-family="Helvetica, Arial, sans-serif" '
        'font-size="11">',
        f"<title>{escape(view.what)}</title>",
        f'<text x="4" y="16" font-size="13">{escape(view.what)}: {len(view.shown):,} nodes '
        f"shown, {len(view.collapsed):,} subtrees collapsed, of {policy.node_count:,}</text>",
    ]
    for p, c, left in _edges(policy, view):
        x1, y1 = px[p] + _BOX_W / 2, py[p] + _BOX_H
        x2, y2 = px[c] + _BOX_W / 2, py[c]
        out.append(f'<line x1="{x1:.0f}" y1="{y1}" x2="{x2:.0f}" y2="{y2}" stroke="#888"/>')
        out.append(
            f'<text x="{(x1 + x2) / 2:.0f}" y="{(y1 + y2) / 2:.0f}" fill="#555" '
            f'text-anchor="middle">{"True" if left else "False"}</text>'
        )
    fills = {"test": "#ffffff", "collapsed": "#f2f2f2"}
    for v, (kind, text) in labels.items():
        fill = fills.get(kind) or _SVG_COLOURS[int(policy.action[v]) % len(_SVG_COLOURS)]
        dash = ' stroke-dasharray="4 3"' if kind == "collapsed" else ""
        stroke = ' stroke="red" stroke-width="3"' if v == view.focus else ' stroke="#333"'
        head = f"#{v}" + (" (collapsed)" if kind == "collapsed" else "")
        out.append(
            f'<g><rect x="{px[v]:.0f}" y="{py[v]}" width="{_BOX_W}" height="{_BOX_H}" rx="6" '
            f'fill="{fill}"{stroke}{dash}/>'
            f'<text x="{px[v] + 6:.0f}" y="{py[v] + 15}">{escape(head)}</text>'
            f'<text x="{px[v] + 6:.0f}" y="{py[v] + 31}">{escape(_clip(text, 26))}</text>'
            f"<title>{escape(text)}</title></g>"
        )
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _clip(text: str, n: int) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


# The same palette as _COLOURS, as hex (SVG knows X11 names too, but not every viewer).
_SVG_COLOURS = [
    "#98fb98",
    "#87cefa",
    "#90ee90",
    "#f08080",
    "#f0e68c",
    "#dda0dd",
    "#7fffd4",
    "#add8e6",
    "#f5deb3",
    "#d8bfd8",
]


def _names(policy: TreePolicy) -> tuple[list[str], list[str]]:
    """Feature and action names with control characters escaped (schemas are files too)."""
    schema = policy.schema
    return [printable(n) for n in schema.feature_names], [printable(a) for a in schema.action_names]


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')
