"""The layers of ARCHITECTURE.md, enforced on every import of the package (lazy ones too).

Three rules, with no exceptions listed anywhere:

1. **No upward import.** A component imports only the components :data:`DEPENDS`
   declares below it (directly or transitively).
2. **No cycle.** Neither between components nor between the modules of one
   component (a function-level import counts: it is a dependency all the same).
3. **No private name across components.** From another component, import its
   public names from its public modules: ``from ..verify.engine import Program``,
   never ``from ..verify._intervals import Program`` or ``from ..verify import _key``.
   The shared foundations (``_io``, ``_float32``, ``_limits``, ``_lazy``) are private to the
   package, not to a component: every component may import their public names.

A new package is one line in :data:`DEPENDS` (and a box in ARCHITECTURE.md's graph).
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "xain_verify"

#: component -> the components it may import directly. A component is a top-level
#: module or subpackage of xain_verify; "xain_verify" is the package's own __init__.
FOUNDATIONS = ("exceptions", "_limits", "_version", "_float32", "_io", "_lazy")
DEPENDS: dict[str, tuple[str, ...]] = {
    "exceptions": (),
    "_limits": (),
    "_version": (),
    "_float32": (),
    "_lazy": (),
    "_io": ("exceptions", "_limits"),
    "model": FOUNDATIONS,
    # Where rollouts run (local pool, Ray): registered tasks over batches of plain data.
    "execute": FOUNDATIONS,
    "verify": ("model",),
    # Oscillation repair (Algorithm 3-4) finds the oscillating leaves in rollouts.
    "repair": ("verify", "sim"),
    "sim": ("model", "execute"),
    "train": ("sim",),
    "extract": ("train",),
    "simtest": ("sim", "verify"),
    "tables": ("extract", "repair", "simtest"),
    "deploy": ("verify",),
    "report": ("verify", "sim"),
    # Spec generation from the schema's robot geometry (footprint specs).
    "specgen": ("model",),
    # The project configuration (xain-verify.toml): paths and values, checked; what they
    # mean (specs, parameters, trees) is decided by verify and the commands.
    "config": FOUNDATIONS,
    "xain_verify": ("model",),
    "cli": ("tables", "deploy", "report", "extract", "repair", "simtest", "specgen", "config"),
    "__main__": ("cli",),
}


def _closure() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}

    def below(c: str, seen=()) -> set[str]:
        if c in out:
            return out[c]
        assert c not in seen, f"DEPENDS itself has a cycle through {c}"
        acc = set()
        for d in DEPENDS[c]:
            acc |= {d} | below(d, (*seen, c))
        out[c] = acc
        return acc

    for c in DEPENDS:
        below(c)
    return out


ALLOWED = _closure()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _component(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "xain_verify"


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


MODULES = _modules()


def _imports(module: str, path: Path):
    """``(target module, imported name or None, line)`` for every import in the package."""
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "xain_verify":
                    yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "xain_verify":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in MODULES:  # `from . import lang`: the submodule itself
                    yield sub, None, node.lineno
                else:
                    yield target, alias.name, node.lineno


EDGES = [
    (module, target, name, line)
    for module, path in MODULES.items()
    for target, name, line in _imports(module, path)
]


def _private_path(module: str) -> bool:
    """Does ``module`` lie in a private part of its component (``verify._engine``)?"""
    parts = module.split(".")[2:]
    return any(p.startswith("_") for p in parts)


def test_every_component_is_declared():
    found = {_component(m) for m in MODULES}
    missing = sorted(found - set(DEPENDS))
    assert not missing, f"add {missing} to DEPENDS (and ARCHITECTURE.md's graph)"


def test_no_upward_import():
    bad = []
    for module, target, _, line in EDGES:
        src, dst = _component(module), _component(target)
        if src != dst and dst not in ALLOWED[src]:
            bad.append(f"{module}:{line}: {src} -> {dst}")
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_no_private_name_across_components():
    bad = []
    for module, target, name, line in EDGES:
        src, dst = _component(module), _component(target)
        if src == dst or (dst in FOUNDATIONS and not (name or "").startswith("_")):
            continue
        private_name = name is not None and name.startswith("_") and not name.startswith("__")
        if private_name or _private_path(target):
            what = f"{target}.{name}" if name else target
            bad.append(f"{module}:{line}: {what}")
    assert not bad, "private names imported across components:\n" + "\n".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _owner(target: str) -> str:
    """The module an import edge lands in (a package's names live in its __init__)."""
    while target not in MODULES and "." in target:
        target = target.rsplit(".", 1)[0]
    return target


def test_no_cycle_between_components():
    graph: dict[str, set[str]] = {}
    for module, target, _, _ in EDGES:
        src, dst = _component(module), _component(target)
        if src != dst:
            graph.setdefault(src, set()).add(dst)
    assert not _cycles(graph)


def test_no_cycle_between_modules():
    # A package's __init__ re-exports its modules: edges into an __init__ from its own
    # package's modules are the cycles that count (an __init__ importing its modules is not).
    graph: dict[str, set[str]] = {}
    for module, target, _, _ in EDGES:
        dst = _owner(target)
        if dst != module:
            graph.setdefault(module, set()).add(dst)
    cycles = _cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


@pytest.mark.parametrize(
    ("source", "problem"),
    [
        ("from ..train import load_expert", "sim -> train"),
        ("from ..verify._engine import check_tree", "verify._engine"),
        ("from ..verify import _key", "xain_verify.verify._key"),
    ],
)
def test_the_rules_catch_what_they_forbid(tmp_path, monkeypatch, source, problem):
    # The checks above on a planted module of sim: each rule fails on its violation.
    planted = "xain_verify.sim._planted"
    path = tmp_path / "_planted.py"
    path.write_text(source + "\n")
    monkeypatch.setitem(MODULES, planted, path)
    edges = [(planted, t, n, line) for t, n, line in _imports(planted, path)]
    monkeypatch.setattr(f"{__name__}.EDGES", edges)
    failures = []
    for check in (test_no_upward_import, test_no_private_name_across_components):
        try:
            check()
        except AssertionError as exc:
            failures.append(str(exc))
    assert any(problem in f for f in failures), failures


def test_every_import_in_the_package_resolves():
    # Function-level imports run only when their function does: a name moved or renamed
    # elsewhere breaks them silently until then. Each must name a module or an attribute.
    import importlib

    bad = []
    for module, target, name, line in EDGES:
        try:
            found = importlib.import_module(target)
        except ImportError as exc:
            bad.append(f"{module}:{line}: {target} ({exc})")
            continue
        if name is not None and name != "*" and not hasattr(found, name):
            bad.append(f"{module}:{line}: {target}.{name}")
    assert not bad, "imports that do not resolve:\n" + "\n".join(bad)
