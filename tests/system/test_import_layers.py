"""The house has no import circle: every import of cosim/ and plant/ (module level, inside
functions, under TYPE_CHECKING) is walked, the graph has no cycle, each cosim module imports only
modules of the layers above its own (cosim.LAYERS, the map in cosim/__init__.py), the plant never
imports the master and the controller's build tools import neither. The C includes are walked by
the controller room's own test."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cosim

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("cosim", "plant", "controller_fmu_src")


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every module of the project `path` imports, resolved (relative imports too)."""
    tree = ast.parse(path.read_text())
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return found


def project_graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")]
    names = {module_name(p): p for p in files}
    graph = {}
    for name, path in names.items():
        targets = set()
        for imp in imports_of(path):
            # the longest project module that the import names (a from-import of a function names its module)
            while imp and imp not in names:
                imp = imp.rpartition(".")[0]
            if imp and imp != name and imp.split(".")[0] in PACKAGES:
                targets.add(imp)
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as a list of nodes (first == last), or None."""
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if state.get(m) is None:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if state.get(n) is None:
            found = visit(n)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_cycle_and_names_it():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_no_import_circle_in_cosim_plant_and_the_controller_tools():
    # a submodule's import of its own package (plant.arm: `from plant import ...` is not used, but
    # `from . import x` would be) is the package's __init__ re-exporting it: leave those edges out
    graph = {n: {m for m in ms if not n.startswith(m + ".")} for n, ms in project_graph().items()}
    assert find_cycle(graph) is None, f"import circle: {' -> '.join(find_cycle(graph))}"


def test_each_cosim_module_imports_only_the_layers_above_it():
    layer = {f"cosim.{m}": i for i, group in enumerate(cosim.LAYERS) for m in group}
    modules = {module_name(p) for p in (REPO / "cosim").glob("*.py")} - {"cosim"}
    assert modules == set(layer), f"modules missing from cosim.LAYERS: {sorted(modules - set(layer))}; " \
                                  f"listed but absent: {sorted(set(layer) - modules)}"
    graph = project_graph()
    wrong = [f"{n} (layer {layer[n]}) imports {m} (layer {layer[m]})" for n in sorted(modules)
             for m in sorted(graph[n]) if m in layer and layer[m] >= layer[n]]
    assert not wrong, "imports against the layers of cosim/__init__.py:\n  " + "\n  ".join(wrong)


@pytest.mark.parametrize("room, forbidden", [("plant", "cosim"), ("controller_fmu_src", "cosim"),
                                             ("controller_fmu_src", "plant")])
def test_the_lower_rooms_do_not_import_the_higher_ones(room, forbidden):
    graph = project_graph()
    wrong = sorted(f"{n} imports {m}" for n, ms in graph.items() if n.split(".")[0] == room
                   for m in ms if m.split(".")[0] == forbidden)
    assert not wrong, wrong
