"""The C99 header export (format ``xain-c``, version 1) and its reader.

The header defines ``static inline int xain_policy(const float obs[N])``,
returning the action index. Every comparison is ``obs[f] <= T`` with both
sides ``float``: ``T`` is the float32 value the tree compares against
(:attr:`~xain_verify.model.TreePolicy.threshold32`), written as an exact
hex-float literal (``0x1.99999ap-3f``), so the C comparison decides every
float32 input as the tree does. Two styles, the same routing:

* ``nested`` (the default): one ``if (obs[f] <= T) { ... } else { ... }`` per
  internal node;
* ``walk``: the node arrays as ``static const`` tables and a branch-free walk
  of exactly ``XAIN_POLICY_DEPTH`` steps (a leaf's two children are itself),
  ``n = child[2 * n + !(obs[feature[n]] <= threshold[n])]``.

Nested if-else is the default because it is the faster at the shipped trees'
sizes, 4 to 10 times on ``trees/crowdnav/xain.json`` (``benchmarks/export.py``;
figures in ``docs/deploy.md``): the walk's steps are a chain of dependent
table loads, all ``XAIN_POLICY_DEPTH`` of them on every call, while the
branches of the nested code are predicted and speculated through. The walk's
code size does not grow with the tree and its time does not depend on the
state (constant-time), which some targets want. Neither uses the heap, recursion or
a stack that grows with the tree; the header includes nothing (``<math.h>``
only for a threshold of ``-INFINITY``, which only a threshold below
``-FLT_MAX`` produces).

Everything that comes from a schema file and is printed into the header
(feature and action names, in comments only) is reduced to letters, digits
and ``[]._+-`` so that no name can end a comment or form a trigraph.

:func:`read_c` reads a header back into node arrays and its identity, and
requires the header to be byte for byte what :func:`to_c` writes for them:
a header that was reformatted or edited in any way other than through its
numbers is refused, so what ``verify-export`` compiles is always text this
module generated.
"""

from __future__ import annotations

import re

import numpy as np

from .._limits import MAX_EXPORT_DIGITS, MAX_NODES
from ..exceptions import InputError
from ._identity import Identity
from ._routing import Routing, checked, hex32

FORMAT = "xain-c"
FORMAT_VERSION = 1
#: The header styles, the default first.
STYLES = ("nested", "walk")
DEFAULT_STYLE = "nested"

_UNSAFE = re.compile(r"[^A-Za-z0-9_\[\].+-]")
_PER_LINE = 12


def _comment_text(name: str) -> str:
    return _UNSAFE.sub("_", name)


def _float_literal(value) -> str:
    text = hex32(value)
    return text if "INFINITY" in text else text + "f"


def _int_type(high: int, *, signed: bool = False) -> str:
    if signed:
        return "short" if high <= 32767 else "long"
    if high <= 255:
        return "unsigned char"
    return "unsigned short" if high <= 65535 else "unsigned long"


def _array(kind: str, name: str, values: list[str]) -> list[str]:
    out = [f"    static const {kind} {name}[{len(values)}] = {{"]
    for i in range(0, len(values), _PER_LINE):
        out.append("        " + ", ".join(values[i : i + _PER_LINE]) + ",")
    out.append("    };")
    return out


def to_c(routing: Routing, identity: Identity, schema, *, style: str = DEFAULT_STYLE) -> str:
    """The header text for ``routing`` (see the module docstring for the format).

    Parameters
    ----------
    routing : Routing
        The node arrays (:func:`~xain_verify.deploy._routing.routing`).
    identity : Identity
        The hashes the header records.
    schema : Schema
        For the feature and action names in comments and the velocity tables.
    style : {"walk", "nested"}
    """
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    nf, na = schema.n_features, schema.n_actions
    depth = routing.depth
    uses_inf = bool(np.isinf(routing.threshold).any())
    cert = identity.certificate_hash
    head = [
        f"/* xain-verify export: a decision-tree policy in C99 ({FORMAT} {FORMAT_VERSION}).",
        " *",
        f" * tree         {identity.tree_hash}",
        f" * schema       {identity.schema_name} {identity.schema_hash}",
        f" * certificate  {cert or 'none (exported without --certificate)'}",
        f" * nodes        {routing.node_count} ({int(routing.is_leaf.sum())} leaves), depth {depth}",
        f" * style        {style}",
        f" * written by   xain-verify {identity.tool_version}",
        " *",
        " * int xain_policy(const float obs[XAIN_POLICY_N_FEATURES]) returns the action index.",
        " * It routes exactly as the tree: at each node, left iff obs[f] <= T compared in float,",
        " * T being the float32 value the tree compares against, as an exact hex-float literal.",
        " * NaN goes right (no state of the schema's domain is NaN). No heap, no recursion.",
        " *",
        " * Check it against the tree (and its certificate) before deploying:",
        " *   xain-verify verify-export THIS_HEADER TREE.json --certificate CERT.json",
        " * verify-export refuses a header that was edited in any way: regenerate, never edit.",
        " */",
        "#ifndef XAIN_POLICY_H",
        "#define XAIN_POLICY_H",
        "",
        *(["#include <math.h>", ""] if uses_inf else []),
        f'#define XAIN_POLICY_FORMAT "{FORMAT}"',
        f"#define XAIN_POLICY_FORMAT_VERSION {FORMAT_VERSION}",
        f'#define XAIN_POLICY_STYLE "{style}"',
        f'#define XAIN_POLICY_TREE_HASH "{identity.tree_hash}"',
        f'#define XAIN_POLICY_SCHEMA_NAME "{identity.schema_name}"',
        f'#define XAIN_POLICY_SCHEMA_HASH "{identity.schema_hash}"',
        '/* "" when exported without a certificate */',
        f'#define XAIN_POLICY_CERTIFICATE_HASH "{cert}"',
        f'#define XAIN_POLICY_TOOL_VERSION "{identity.tool_version}"',
        f"#define XAIN_POLICY_N_FEATURES {nf}",
        f"#define XAIN_POLICY_N_ACTIONS {na}",
        f"#define XAIN_POLICY_N_NODES {routing.node_count}",
        f"#define XAIN_POLICY_DEPTH {depth}",
        "",
        "/* Actions: index, name, linear velocity v (m/s), angular velocity w (rad/s, + is left).",
    ]
    for a in schema.actions:
        head.append(f" *   {a.index}  {_comment_text(a.name)}  v {a.v!r}  w {a.w!r}")
    head += [
        " * XAIN_POLICY_ACTION_V and _W initialise float[XAIN_POLICY_N_ACTIONS] tables. */",
        "#define XAIN_POLICY_ACTION_V {"
        + ", ".join(_float_literal(a.v) for a in schema.actions)
        + "}",
        "#define XAIN_POLICY_ACTION_W {"
        + ", ".join(_float_literal(a.w) for a in schema.actions)
        + "}",
        "",
        "static inline int xain_policy(const float obs[XAIN_POLICY_N_FEATURES])",
        "{",
    ]
    body = _walk(routing, nf, na) if style == "walk" else _nested(routing, schema)
    tail = ["}", "", "#endif /* XAIN_POLICY_H */", ""]
    return "\n".join(head + body + tail)


def _walk(r: Routing, nf: int, na: int) -> list[str]:
    n = r.node_count
    leaf = r.is_leaf
    ids = np.arange(n)
    child = np.empty(2 * n, dtype=np.int64)
    child[0::2] = np.where(leaf, ids, r.left)
    child[1::2] = np.where(leaf, ids, r.right)
    feature = np.where(leaf, 0, r.feature)
    action = np.where(leaf, r.action, 0)
    out = [
        "    /* Node n tests obs[feature[n]] <= threshold[n] and goes to child[2 * n] if it holds,",
        "     * else to child[2 * n + 1]; a leaf's children are itself, so exactly",
        "     * XAIN_POLICY_DEPTH steps end at the leaf. Node ids are the tree file's. */",
    ]
    out += _array(_int_type(nf - 1), "feature", [str(v) for v in feature.tolist()])
    out += _array("float", "threshold", [_float_literal(v) for v in r.threshold.tolist()])
    out += _array(_int_type(n - 1, signed=True), "child", [str(v) for v in child.tolist()])
    out += _array(_int_type(na - 1), "action", [str(v) for v in action.tolist()])
    out += [
        "    int node = 0;",
        "    int step;",
        "    (void)obs;",
        "    for (step = 0; step < XAIN_POLICY_DEPTH; ++step) {",
        "        node = child[2 * node + !(obs[feature[node]] <= threshold[node])];",
        "    }",
        "    return action[node];",
    ]
    return out


def _nested(r: Routing, schema) -> list[str]:
    features = [_comment_text(f) for f in schema.feature_names]
    actions = [_comment_text(a) for a in schema.action_names]
    # Plain lists: indexing numpy arrays one node at a time is ten times slower.
    leaf, left, right = r.is_leaf.tolist(), r.left.tolist(), r.right.tolist()
    feature, action = r.feature.tolist(), r.action.tolist()
    threshold = r.threshold.tolist()
    out = ["    (void)obs;"]
    # Iterative pre-order walk: a stack item is a node with its depth, or a ready line.
    stack: list = [(0, 1)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        node, depth = item
        ind = "    " * depth
        if leaf[node]:
            a = action[node]
            out.append(f"{ind}return {a}; /* node {node}: {actions[a]} */")
            continue
        f = feature[node]
        t = _float_literal(threshold[node])
        out.append(f"{ind}if (obs[{f}] <= {t}) {{ /* node {node}: {features[f]} */")
        stack += [f"{ind}}}", (right[node], depth + 1), f"{ind}}} else {{"]
        stack.append((left[node], depth + 1))
    return out


# ---------------------------------------------------------------------- reading
_DEFINE = re.compile(r"^#define (XAIN_POLICY_[A-Z_]+) (.*)$", re.MULTILINE)
_STRING = re.compile(r'"([A-Za-z0-9:._+-]*)"')
_ARRAY = re.compile(r"static const [a-z ]+ (\w+)\[(\d+)\] = \{\n(.*?)\n    \};", re.DOTALL)
_IF = re.compile(r" *if \(obs\[(\d+)\] <= ([^)]+)\) \{ /\* node (\d+):")
_RETURN = re.compile(r" *return (\d+); /\* node (\d+):")
_LITERAL = re.compile(r"-?0x[0-9a-f](?:\.[0-9a-f]+)?p[+-]\d+f|-?INFINITY")


def is_c_export(data: bytes) -> bool:
    """Whether ``data`` starts like a header :func:`to_c` writes."""
    return data.startswith(b"/* xain-verify export: a decision-tree policy in C99 (xain-c ")


def read_c(text: str, *, n_features: int, n_actions: int) -> tuple[Routing, Identity, str]:
    """Read a header written by :func:`to_c`: its node arrays, identity and style.

    Only the structure is read here; the caller regenerates the header from
    what was read and compares (:func:`to_c` is the grammar).

    Raises
    ------
    InputError
        Text that is not such a header, or node arrays that do not form a tree.
    """
    defines = dict(_DEFINE.findall(text))

    def string(key: str) -> str:
        m = _STRING.fullmatch(defines.get(f"XAIN_POLICY_{key}", ""))
        if m is None:
            raise InputError(f"XAIN_POLICY_{key} is missing or malformed", where="#define")
        return m.group(1)

    def integer(key: str) -> int:
        value = defines.get(f"XAIN_POLICY_{key}", "")
        if not value.isdigit() or len(value) > MAX_EXPORT_DIGITS:
            raise InputError(f"XAIN_POLICY_{key} is missing or malformed", where="#define")
        return int(value)

    if string("FORMAT") != FORMAT or integer("FORMAT_VERSION") != FORMAT_VERSION:
        raise InputError(
            f"not a {FORMAT} version {FORMAT_VERSION} header",
            where="XAIN_POLICY_FORMAT",
            fix="regenerate it with this xain-verify (export --to c)",
        )
    style = string("STYLE")
    if style not in STYLES:
        raise InputError(f"unknown style {style!r}", where="XAIN_POLICY_STYLE")
    ident = Identity(
        tree_hash=string("TREE_HASH"),
        schema_name=string("SCHEMA_NAME"),
        schema_hash=string("SCHEMA_HASH"),
        certificate_hash=string("CERTIFICATE_HASH"),
        tool_version=string("TOOL_VERSION"),
    )
    n = integer("N_NODES")
    if not 1 <= n <= MAX_NODES:
        raise InputError(f"{n} nodes is outside 1..{MAX_NODES}", where="XAIN_POLICY_N_NODES")
    if integer("N_FEATURES") != n_features or integer("N_ACTIONS") != n_actions:
        raise InputError(
            f"the header is for {integer('N_FEATURES')} features and {integer('N_ACTIONS')} "
            f"actions, the tree's schema has {n_features} and {n_actions}",
            where="XAIN_POLICY_N_FEATURES",
        )
    read = _read_walk if style == "walk" else _read_nested
    arrays = read(text, n)
    return checked(*arrays, n_features=n_features, n_actions=n_actions), ident, style


def _numbers(body: str) -> list[str]:
    items = [v.strip() for v in body.replace("\n", " ").split(",")]
    if items and items[-1] == "":
        items.pop()
    return items


def _ints(items: list[str], where: str) -> np.ndarray:
    if not all(v.isdigit() and len(v) <= MAX_EXPORT_DIGITS for v in items):
        raise InputError("expected non-negative integers", where=where)
    return np.array([int(v) for v in items], dtype=np.int64)


def _float(text: str, where: str) -> np.float32:
    if not _LITERAL.fullmatch(text):
        raise InputError(f"{text[:40]!r} is not a float32 hex literal", where=where)
    if "INFINITY" in text:
        return np.float32(-np.inf if text.startswith("-") else np.inf)
    value = float.fromhex(text[:-1])
    if float(np.float32(value)) != value:
        raise InputError(f"{text} is not a float32 value", where=where)
    return np.float32(value)


def _read_walk(text: str, n: int):
    arrays = {name: (int(size), body) for name, size, body in _ARRAY.findall(text)}
    if set(arrays) != {"feature", "threshold", "child", "action"}:
        raise InputError("the node tables are missing or malformed", where="xain_policy")
    values = {}
    for name, (size, body) in arrays.items():
        items = _numbers(body)
        want = 2 * n if name == "child" else n
        if size != want or len(items) != want:
            raise InputError(f"{len(items)} entries, expected {want}", where=f"{name}[]")
        if name == "threshold":
            values[name] = np.array(
                [_float(v, f"threshold[{i}]") for i, v in enumerate(items)], dtype=np.float32
            )
        else:
            values[name] = _ints(items, f"{name}[]")
    child = values["child"]
    if n and child.max() >= n:
        raise InputError("a child id is out of range", where="child[]")
    ids = np.arange(n)
    left, right = child[0::2], child[1::2]
    leaf = (left == ids) & (right == ids)
    left = np.where(leaf, -1, left)
    right = np.where(leaf, -1, right)
    return left, right, values["feature"], values["threshold"], values["action"]


def _read_nested(text: str, n: int):
    left = np.full(n, -1, dtype=np.int64)
    right = np.full(n, -1, dtype=np.int64)
    feature = np.full(n, -1, dtype=np.int64)
    threshold = np.zeros(n, dtype=np.float32)
    action = np.full(n, -1, dtype=np.int64)
    seen = np.zeros(n, dtype=bool)
    stack: list[list] = []  # [node, side]: side 0 while in the if-branch, 1 in the else-branch

    def place(node: int, line: int) -> None:
        if node >= n or seen[node]:
            raise InputError(f"node id {node} is out of range or repeated", where=f"line {line}")
        seen[node] = True
        if stack:
            parent, side = stack[-1]
            (left if side == 0 else right)[parent] = node
        elif node != 0:
            raise InputError("the root must be node 0", where=f"line {line}")

    lines = text.split("\n")
    start = next((i for i, s in enumerate(lines) if s == "    (void)obs;"), None)
    if start is None:
        raise InputError("the function body is missing", where="xain_policy")
    for i in range(start + 1, len(lines)):
        s = lines[i]
        if s == "}":
            break
        if m := _IF.match(s):
            node = int(m.group(3)[:MAX_EXPORT_DIGITS])
            place(node, i + 1)
            feature[node] = int(m.group(1)[:MAX_EXPORT_DIGITS])
            threshold[node] = _float(m.group(2), f"line {i + 1}")
            stack.append([node, 0])
        elif m := _RETURN.match(s):
            node = int(m.group(2)[:MAX_EXPORT_DIGITS])
            place(node, i + 1)
            action[node] = int(m.group(1)[:MAX_EXPORT_DIGITS])
        elif s.strip() == "} else {" and stack and stack[-1][1] == 0:
            stack[-1][1] = 1
        elif s.strip() == "}" and stack and stack[-1][1] == 1:
            stack.pop()
        else:
            raise InputError("not a line export --to c writes", where=f"line {i + 1}")
    if stack or not seen.all():
        raise InputError("the if-else tree is incomplete", where="xain_policy")
    return left, right, feature, threshold, action
