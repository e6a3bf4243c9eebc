"""The controller's C include graph has no cycle, and its rooms depend one way.

Every `#include "..."` of controller_fmu_src and of the generated variables.c/h is resolved as the
build resolves it (the including file's folder first, then the build's -I folders of
tools/build_fmu.py), recursively. A module is a .c file with the .h of the same name; module A
depends on B when a file of A includes a file of B. That graph has no cycle (a cycle is named,
module by module), and the rooms depend one way: maths/ on maths/ only, the model (the folder
itself and the generated files) on itself and maths/, fmi/ on anything. No file but the two
shells reaches an FMI header (fmpy's c-code folder). The checker is shown to find a cycle made
on purpose in a copy of the sources."""
from __future__ import annotations

import importlib.util
import re
import shutil
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.M)
SHELLS = {"fmi/fmi2Functions", "fmi/fmi3Functions"}
# room -> the rooms it may include from
ALLOWED = {"maths": {"maths"}, "model": {"model", "maths"}, "fmi": {"fmi", "model", "maths"}}


def load_builder(src: Path):
    """tools/build_fmu.py of a source tree (the checkout's or a copy's), loaded by path."""
    path = src / "tools" / "build_fmu.py"
    spec = importlib.util.spec_from_file_location(f"c_graph_builder_{abs(hash(src))}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _no_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


class Graph:
    """Files and modules of a source tree with its generated files in gen."""

    def __init__(self, src: Path, gen: Path, include_dirs: list[Path]):
        self.src, self.gen, self.dirs = src.resolve(), gen.resolve(), [Path(d).resolve() for d in include_dirs]
        self.files = sorted(p.resolve() for p in list(src.rglob("*.[ch]")) + list(gen.glob("*.[ch]")))
        self.includes: dict[Path, list[Path]] = {}
        self.external: dict[Path, set[str]] = {}
        self.unresolved: list[str] = []
        todo = list(self.files)
        while todo:
            f = todo.pop()
            if f in self.includes:
                continue
            self.includes[f] = []
            for name in INCLUDE.findall(_no_comments(f.read_text())):
                target = self.resolve(f, name)
                if target is None:
                    self.unresolved.append(f"{self.module(f)}: #include \"{name}\"")
                elif self.ours(target):
                    self.includes[f].append(target)
                    todo.append(target)
                else:
                    self.external.setdefault(f, set()).add(name)

    def resolve(self, including: Path, name: str) -> Path | None:
        for folder in [including.parent] + self.dirs:
            if (folder / name).is_file():
                return (folder / name).resolve()
        return None

    def ours(self, path: Path) -> bool:
        return path.is_relative_to(self.src) or path.is_relative_to(self.gen)

    def module(self, path: Path) -> str:
        if path.is_relative_to(self.gen):
            return "generated/" + path.stem
        return path.relative_to(self.src).with_suffix("").as_posix()

    def room(self, module: str) -> str:
        head = module.split("/")[0]
        return head if "/" in module and head in ("maths", "fmi") else "model"

    def edges(self) -> dict[str, set[str]]:
        out: dict[str, set[str]] = {}
        for f, targets in self.includes.items():
            a = self.module(f)
            out.setdefault(a, set())
            out[a] |= {self.module(t) for t in targets if self.module(t) != a}
        return out

    def reaches_external(self, module: str) -> set[str]:
        """FMI headers a module includes, directly or through the headers it includes."""
        seen, found, todo = set(), set(), [f for f in self.includes if self.module(f) == module]
        while todo:
            f = todo.pop()
            if f in seen:
                continue
            seen.add(f)
            found |= self.external.get(f, set())
            todo += self.includes.get(f, [])
        return found


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as [a, b, ..., a], or None."""
    colour, stack = {}, []

    def visit(node):
        colour[node] = "grey"
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if colour.get(nxt) == "grey":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in colour:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        colour[node] = "black"
        return None

    for node in sorted(edges):
        if node not in colour:
            found = visit(node)
            if found:
                return found
    return None


def graph_of(src: Path, tmp: Path) -> Graph:
    b = load_builder(src)
    gen = tmp / "generated"
    b.generate(gen)
    return Graph(src, gen, b.include_dirs(gen))


@pytest.fixture(scope="module")
def graph(tmp_path_factory) -> Graph:
    return graph_of(SRC, tmp_path_factory.mktemp("graph"))


def test_every_include_resolves_and_file_names_are_unique(graph):
    """The FMU's sources/ folder is flat: a file name may be in one room only."""
    assert graph.unresolved == []
    names = [p.name for p in graph.files if graph.ours(p)]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    assert len(graph.edges()) > 20      # the graph sees the modules


def test_the_build_lists_exactly_the_c_files_of_the_rooms():
    """tools/build_fmu.py's modules, header-only files and shells are every .c/.h of the folders
    (a file added but not listed, or listed but gone, fails here)."""
    b = load_builder(SRC)
    listed = b.room_files(".c") + b.room_files(".h") + [SRC / s for s in b.SHELL.values()]
    assert len(listed) == len(set(listed))
    assert set(listed) == set(SRC.rglob("*.[ch]"))
    assert {p.parent for p in listed} == {SRC / room for room in b.ROOMS}


def test_no_include_cycle(graph):
    cycle = find_cycle(graph.edges())
    assert cycle is None, "include cycle: " + " -> ".join(cycle)


def test_rooms_depend_one_way(graph):
    bad = [f"{a} -> {b}" for a, bs in graph.edges().items() for b in bs
           if graph.room(b) not in ALLOWED[graph.room(a)]]
    assert bad == []


def test_only_the_shells_include_fmi_headers(graph):
    reach = {m: graph.reaches_external(m) for m in graph.edges()}
    assert {m: r for m, r in reach.items() if r and m not in SHELLS} == {}
    assert reach["fmi/fmi2Functions"] >= {"fmi2Functions.h"}
    assert reach["fmi/fmi3Functions"] >= {"fmi3Functions.h"}


def test_the_checker_finds_a_cycle_made_on_purpose(tmp_path):
    """In a copy, linalg.h includes observer.h (observer.c includes linalg.h): the cycle is found
    and named; so is a header that includes itself through another one."""
    copy = tmp_path / "controller_fmu_src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert find_cycle(graph_of(copy, tmp_path / "a").edges()) is None
    h = copy / "maths" / "linalg.h"
    h.write_text(h.read_text().replace("#define", '#include "observer.h"\n#define', 1))
    cycle = find_cycle(graph_of(copy, tmp_path / "b").edges())
    assert cycle is not None and {"maths/linalg", "maths/observer"} <= set(cycle), cycle
    assert cycle[0] == cycle[-1]
    # the room rule on the same copy: maths may not include the model
    p = copy / "maths" / "release.h"
    p.write_text(p.read_text().replace("#define", '#include "model.h"\n#define', 1))
    g = graph_of(copy, tmp_path / "c")
    assert "model" in g.edges()["maths/release"]
    assert g.room("model") not in ALLOWED["maths"]
