"""The controller's C follows the project's C rules: lines under 100 characters, functions under
about 60 lines, one statement per line (controller_fmu_src and the generated variables.c/h).

The generated accessors are one `switch (vr)` per type over all variables, so their length grows with the table and is exempt
from the function-length rule only."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
MAX_LINE = 99
MAX_FUNCTION = 60


def c_files() -> list[Path]:
    return sorted(p for p in SRC.rglob("*") if p.suffix in (".c", ".h"))


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> dict:
    from cosim.fmus import builder
    return builder().generate(tmp_path_factory.mktemp("gen"))


def long_lines(text: str) -> list[int]:
    return [i + 1 for i, line in enumerate(text.splitlines()) if len(line) > MAX_LINE]


def _code(line: str) -> str:
    return re.sub(r'"(?:[^"\\]|\\.)*"', '""', line)


def _no_comments(text: str) -> str:
    """The text with every comment blanked (line breaks kept, so line numbers stay)."""
    return re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group()), text, flags=re.S)


def function_lengths(text: str) -> dict[str, int]:
    """Name -> lines of each function definition, from its first declaration line to the closing
    brace (braces counted outside strings, comments and macro definitions)."""
    out, depth, decl, name, start, in_macro = {}, 0, [], None, 0, False
    for i, line in enumerate(_no_comments(text).splitlines()):
        code = _code(line)
        if in_macro or code.lstrip().startswith("#"):
            in_macro = code.rstrip().endswith("\\")
            continue
        if depth == 0:
            if not decl:
                start = i
            decl.append(code)
            if "{" in code:
                head = " ".join(decl)
                m = re.search(r"(\w+)\s*\([^;]*\)\s*\{", head)
                name = m.group(1) if m and "=" not in head.split("(")[0] else None
        depth += code.count("{") - code.count("}")
        if depth == 0 and (";" in code or "}" in code):
            if name is not None:
                out[name] = i - start + 1
            decl, name = [], None
    return out


def multi_statement_lines(text: str) -> list[int]:
    bad = []
    for i, line in enumerate(_no_comments(text).splitlines()):
        code = _code(line)
        if code.lstrip().startswith(("for", "#")) or code.rstrip().endswith("\\"):
            continue
        if code.count(";") > 1 or re.search(r"\b(if|else|while)\b[^;{]*\)\s*[^\s{;][^;]*;", code):
            bad.append(i + 1)
    return bad


def test_no_line_reaches_100_characters(generated):
    files = c_files() + [generated["variables.c"], generated["variables.h"]]
    bad = {p.name: long_lines(p.read_text()) for p in files}
    assert {k: v for k, v in bad.items() if v} == {}


def test_functions_are_at_most_60_lines():
    bad = {f"{p.name}:{name}": n for p in c_files() for name, n in function_lengths(p.read_text()).items()
           if n > MAX_FUNCTION}
    assert bad == {}
    # the measure sees the functions (multi-line signatures too) and counts their lines
    assert sum(len(function_lengths(p.read_text())) for p in c_files()) > 100
    body = "static int f(int a,\n                 int b) {\n" + "    a++;\n" * 70 + "    return a;\n}\n"
    assert function_lengths(body) == {"f": 74}


def test_one_statement_per_line(generated):
    files = c_files() + [generated["variables.c"]]
    bad = {p.name: multi_statement_lines(p.read_text()) for p in files}
    assert {k: v for k, v in bad.items() if v} == {}
    # negative control: the checker flags what the rule forbids
    assert multi_statement_lines("    if (x) return 0;\n    a = 1; b = 2;\n") == [1, 2]
