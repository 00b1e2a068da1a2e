"""The package's layers point one way (physics -> scenes -> data / models -> evaluation -> studies and entry points):
checked on the import statements of src/ (module level and inside functions alike)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "avalanche_pinn"
PACKAGE = "avalanche_pinn"


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(package modules imported at module level, every module imported anywhere) by the file at path."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    top_level_nodes = {id(node) for node in tree.body}
    top, anywhere = set(), set()
    for node in ast.walk(tree):
        found = []
        if isinstance(node, ast.Import):
            found = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            # `from . import x` imports the submodule x (the package's __init__ is only partly run by then)
            submodules = [f"{prefix}.{alias.name}" for alias in node.names
                          if (SRC.parent / f"{prefix}.{alias.name}".replace(".", "/")).with_suffix(".py").exists()
                          or (SRC.parent / f"{prefix}.{alias.name}".replace(".", "/") / "__init__.py").exists()]
            found = submodules if len(submodules) == len(node.names) else [prefix, *submodules]
        for module in found:
            anywhere.add(module)
            if id(node) in top_level_nodes and module.startswith(PACKAGE):
                top.add(module)
    return top, anywhere


def _graph() -> dict[str, tuple[set[str], set[str]]]:
    return {_module_name(p): _imports(p) for p in SRC.rglob("*.py")}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of module-level imports, if any (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph:
                continue
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycle_in_src():
    graph = {name: top for name, (top, _) in _graph().items()}
    assert _cycle(graph) is None, f"import cycle: {' -> '.join(_cycle(graph))}"


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize("layer, forbidden", [
    ("physics", ("scenes", "data", "models", "evaluation", "reference", "pipeline", "report", "studies", "calibration")),
    ("scenes", ("data", "models", "evaluation", "pipeline", "report", "studies", "calibration")),
    ("models", ("data", "evaluation", "reference", "pipeline", "report", "studies", "calibration")),
    ("reference", ("models", "data", "evaluation", "pipeline", "report", "studies")),
    ("evaluation", ("pipeline", "report", "studies", "calibration")),
])
def test_layers_point_one_way(layer, forbidden):
    bad = []
    for name, (_, anywhere) in _graph().items():
        if not name.startswith(f"{PACKAGE}.{layer}"):
            continue
        for module in anywhere:
            if any(module == f"{PACKAGE}.{f}" or module.startswith(f"{PACKAGE}.{f}.") for f in forbidden):
                bad.append(f"{name} imports {module}")
    assert not bad, "; ".join(sorted(bad))


def test_no_private_hydra_api():
    users = [name for name, (_, anywhere) in _graph().items() if any(m.startswith("hydra._internal") for m in anywhere)]
    assert not users, f"hydra._internal used by {users}"


def test_config_validation_module_does_not_import_torch():
    code = "import sys, avalanche_pinn.config; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
