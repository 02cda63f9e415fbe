"""Tree views that scale: ``export --to dot|svg --leaf/--max-depth/--around``."""

import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from support import REPO, run_cli

from xain_verify import TreePolicy
from xain_verify.model import export_dot, export_svg, tree_view
from xain_verify.model._export import subtree_sizes

XAIN = REPO / "trees" / "crowdnav" / "xain.json"


@pytest.fixture(scope="module")
def big():
    return TreePolicy.load(XAIN)


def test_subtree_sizes_add_up(big):
    nodes, leaves = subtree_sizes(big)
    assert nodes[0] == big.node_count and leaves[0] == big.n_leaves
    internal = np.flatnonzero(~big.is_leaf)
    assert (nodes[internal] == 1 + nodes[big.left[internal]] + nodes[big.right[internal]]).all()


def test_leaf_view_is_the_path_with_collapsed_siblings(big):
    leaf = int(big.leaves[np.argmax(big.depths[big.leaves])])  # the deepest leaf
    view = tree_view(big, leaf=leaf)
    path = [p for p, _ in big.path(leaf)]
    assert set(path) | {leaf} <= set(view.shown.tolist())
    # Every node drawn is on the path or a child of a path node; every hidden subtree is
    # accounted for by a collapsed box: shown + collapsed sizes = the whole tree.
    parents = big.parents
    for v in [*view.shown.tolist(), *view.collapsed.tolist()]:
        assert v == 0 or v in path or v == leaf or parents[v] in path
    hidden = view.nodes[view.collapsed].sum()
    assert len(view.shown) + hidden == big.node_count
    dot = export_dot(big, view=view)
    assert f"{view.nodes[view.collapsed[0]]:,} nodes" in dot and "collapsed" in dot


def test_max_depth_and_around(big):
    view = tree_view(big, max_depth=3)
    assert big.depths[view.shown].max() <= 4  # depth 3, plus leaf children shown as leaves
    assert (big.depths[view.collapsed] == 4).all()
    node = int(big.leaves[100])
    near = tree_view(big, around=node, radius=2)
    shown = set(near.shown.tolist())
    assert node in shown and int(big.parents[big.parents[node]]) in shown
    assert len(near.shown) < 40


@pytest.mark.parametrize("to", ["dot", "svg"])
def test_cli_views_of_a_5873_node_tree(tmp_path, to):
    out = tmp_path / f"view.{to}"
    code, _, err = run_cli("export", XAIN, "--to", to, "--leaf", "766", "-o", out)
    assert code == 0, err
    text = out.read_text()
    if to == "svg":
        root = ET.fromstring(text)  # well-formed XML
        assert root.tag.endswith("svg") and "path to node 766" in text
    elif shutil.which("dot"):
        subprocess.run(["dot", "-Tsvg", str(out), "-o", str(tmp_path / "r.svg")], check=True)
    code, _, err = run_cli("export", XAIN, "--to", "svg", "-o", tmp_path / "top.svg")
    assert code == 0 and "drawing depth <= 5" in err


def test_view_options_are_checked(tmp_path):
    code, _, err = run_cli("export", XAIN, "--to", "dot", "--leaf", "99999")
    assert code == 2 and "no such node" in err
    code, _, err = run_cli("export", XAIN, "--to", "dot", "--leaf", "3", "--around", "4")
    assert code == 2 and "one of them" in err
    code, _, err = run_cli("export", XAIN, "--to", "text", "--max-depth", "2")
    assert code == 2


def test_svg_escapes_names():
    from support import small_tree

    from xain_verify import load_schema

    svg = export_svg(small_tree(load_schema("crowdnav")))
    ET.fromstring(svg)
    assert "goal_dist &lt;= 1.5" in svg
