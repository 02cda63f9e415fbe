"""Human-readable exports of a tree policy: indented text and Graphviz DOT."""

from __future__ import annotations

from .._io import printable
from ._tree import TreePolicy

__all__ = ["export_dot", "export_text"]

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


def export_dot(policy: TreePolicy) -> str:
    """The tree in Graphviz DOT; render with ``dot -Tpng tree.dot -o tree.png``.

    Internal nodes show the test, leaves the action (filled by action); the
    edge to the left child is labelled ``True`` (the test holds).
    """
    names, actions = _names(policy)
    out = [
        "digraph tree {",
        '  node [shape=box, style="rounded,filled", fillcolor=white, fontname="Helvetica"];',
        '  edge [fontname="Helvetica"];',
    ]
    for node in range(policy.node_count):
        if policy.is_leaf[node]:
            a = int(policy.action[node])
            label = f"#{node}\\n{_escape(actions[a])}"
            colour = _COLOURS[a % len(_COLOURS)]
            out.append(f'  {node} [label="{label}", fillcolor={colour}];')
        else:
            test = f"{names[policy.feature[node]]} <= {float(policy.threshold[node])!r}"
            out.append(f'  {node} [label="#{node}\\n{_escape(test)}"];')
    for node in range(policy.node_count):
        if not policy.is_leaf[node]:
            out.append(f'  {node} -> {policy.left[node]} [label="True"];')
            out.append(f'  {node} -> {policy.right[node]} [label="False"];')
    out.append("}")
    return "\n".join(out) + "\n"


def _names(policy: TreePolicy) -> tuple[list[str], list[str]]:
    """Feature and action names with control characters escaped (schemas are files too)."""
    schema = policy.schema
    return [printable(n) for n in schema.feature_names], [printable(a) for a in schema.action_names]


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')
