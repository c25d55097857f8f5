"""The package's import graph has no cycle, between modules or between layers.

Every import counts (module level, inside functions, under ``TYPE_CHECKING``, relative ones): a
circle of function-local imports still means neither module can be understood, or moved, without
the other. The layers are the sub-packages (``integrations.sb3`` and ``integrations.ros2`` each its
own) and the top-level modules; ``deploy`` (the on-robot runtime) must import neither torch nor
MuJoCo, which the robot does not have.
"""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "flipper_rl"


def module_files(root: Path = SRC / PACKAGE) -> dict[str, Path]:
    """Dotted name -> file of every module of the package (a package is its ``__init__``)."""
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in its file.

    ``from a.b import c`` is an import of ``a.b.c`` where that is a module, else of ``a.b``.
    """
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            targets = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in modules else stem
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:  # `import a.b.c` of a name inside a module
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def layer_of(module: str) -> str:
    """``flipper_rl.training.run`` -> ``training``; ``integrations.sb3``; a top-level module is its own."""
    parts = module.split(".")[1:]
    if not parts:
        return PACKAGE
    return ".".join(parts[:2]) if parts[0] == "integrations" and len(parts) > 1 else parts[0]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None (depth-first search, three colours)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def module_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def layer_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    layers: dict[str, set[str]] = {}
    for module, targets in graph.items():
        # the package's __init__ only registers the envs; every module "imports" it implicitly
        if module == PACKAGE:
            continue
        layers.setdefault(layer_of(module), set()).update(
            layer_of(t) for t in targets if t != PACKAGE and layer_of(t) != layer_of(module))
    return layers


def test_no_module_cycle():
    cycle = find_cycle(module_graph())
    assert cycle is None, f"import cycle between modules: {' -> '.join(cycle)}"


def test_no_layer_cycle():
    graph = module_graph()
    cycle = find_cycle(layer_graph(graph))
    if cycle is not None:
        edges = []
        for a, b in itertools.pairwise(cycle):
            by = sorted(m for m, ts in graph.items() if layer_of(m) == a and any(layer_of(t) == b for t in ts))
            edges.append(f"{a} -> {b} ({', '.join(by)})")
        pytest.fail(f"import cycle between layers: {' -> '.join(cycle)}; " + "; ".join(edges))


def test_deploy_imports_neither_torch_nor_mujoco():
    modules = module_files()
    offenders = []
    for name, path in modules.items():
        if layer_of(name) != "deploy":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            offenders += [f"{name}: {n}" for n in names if n.split(".")[0] in ("torch", "mujoco")]
    assert not offenders, f"deploy imports {offenders}"


def test_the_checks_find_what_they_look_for(tmp_path):
    """The parser sees function-local, TYPE_CHECKING and relative imports, and the search finds a cycle."""
    pkg = tmp_path / PACKAGE
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .y import Y\n")
    (pkg / "a" / "y.py").write_text("def f():\n    from flipper_rl.a import x\n    import flipper_rl.b.z\n")
    (pkg / "b").mkdir()
    (pkg / "b" / "__init__.py").write_text("")
    (pkg / "b" / "z.py").write_text("from ..a.x import thing\n")
    modules = module_files(pkg)
    graph = {name: imports_of(name, path, modules) for name, path in modules.items()}
    assert graph["flipper_rl.a.x"] == {"flipper_rl.a.y"}
    assert graph["flipper_rl.a.y"] == {"flipper_rl.a.x", "flipper_rl.b.z"}
    assert graph["flipper_rl.b.z"] == {"flipper_rl.a.x"}
    assert find_cycle(graph) == ["flipper_rl.a.x", "flipper_rl.a.y", "flipper_rl.a.x"]
    assert find_cycle(layer_graph(graph)) == ["a", "b", "a"]
    assert find_cycle({"p": {"q"}, "q": set()}) is None
