"""The controller's defaults live with the controller: every start value is written in
controller_fmu_src/variables.py, the build reads nothing outside controller_fmu_src (a copy of
that folder alone builds the same FMUs), the staleness digest of cosim.fmus covers every room of
it and nothing else, and cosim/data/paper.toml, which states the paper scenario for the master,
says what the FMU's start values say (written twice, checked here)."""
from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.fmus import builder
from cosim.scenario import FACTS, PAPER_TOML

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"


def paper_mismatches(paper: dict, starts: dict) -> list[str]:
    """Where paper.toml's [scenario] facts of the controller and its [controller] entries differ
    from the FMU's start values (name -> value), each naming the key and both values."""
    out = []
    for key, (name, _, _, _) in FACTS.items():
        if name and paper["scenario"][key] != starts[name]:
            out.append(f"[scenario] {key} = {paper['scenario'][key]!r}, FMU {name} = {starts[name]!r}")
    for name, value in paper["controller"].items():
        if name not in starts or value != starts[name]:
            out.append(f"[controller] {name} = {value!r}, FMU start {starts.get(name)!r}")
    return out


@pytest.fixture(scope="module")
def paper() -> dict:
    return tomllib.loads(PAPER_TOML.read_text())


def _md_starts(fmu) -> dict:
    types = {"Real": float, "Float64": float, "Integer": int, "Int32": int}
    return {v.name: types[v.type](v.start) for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "parameter" and v.type in types}


def test_paper_toml_says_what_the_fmu_start_values_say(paper, fmu_file):
    """The table, the FMI 2 and the FMI 3 description all agree with paper.toml's values."""
    from cosim.fmus import build_fmu
    table = {r.name: r.start for r in builder().table() if r.causality == "parameter"}
    assert paper_mismatches(paper, table) == []
    assert paper_mismatches(paper, _md_starts(fmu_file)) == []
    assert paper_mismatches(paper, _md_starts(build_fmu(fmi_version=3))) == []
    # the check sees every fact the controller has and the [controller] entries
    assert {n for n, *_ in FACTS.values() if n} <= set(table)
    assert {"x_r", "y_r", "t_t", "t_c", "release_on_grid", "t_r_target"} <= set(paper["controller"])


def test_a_differing_paper_toml_is_caught_naming_the_key(paper):
    table = {r.name: r.start for r in builder().table() if r.causality == "parameter"}
    changed = {"scenario": {**paper["scenario"], "sample_period_s": 0.004},
               "controller": {**paper["controller"], "t_t": 0.81, "KD9": 1.0}}
    found = paper_mismatches(changed, table)
    assert len(found) == 3
    assert "[scenario] sample_period_s = 0.004, FMU Ts = 0.006" in found
    assert any(f.startswith("[controller] t_t = 0.81") for f in found)
    assert any(f.startswith("[controller] KD9") for f in found)


def test_the_table_reads_no_file(tmp_path):
    """variables.py on its own (no cosim/ beside it) gives the same rows."""
    alone = tmp_path / "variables.py"
    shutil.copy(SRC / "variables.py", alone)
    code = ("import importlib.util, sys; s = importlib.util.spec_from_file_location('v', sys.argv[1]); "
            "m = importlib.util.module_from_spec(s); sys.modules['v'] = m; s.loader.exec_module(m); "
            "print(repr([(r.name, r.start) for r in m.load()]))")
    out = subprocess.run([sys.executable, "-c", code, str(alone)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == repr([(r.name, r.start) for r in builder().table()])


def test_a_copy_of_controller_fmu_src_alone_builds_the_same_fmus(tmp_path):
    """Nothing outside the folder is read: the copy (no cosim/ beside it) builds both FMUs, and
    their model descriptions are byte for byte the ones of the checkout."""
    import zipfile
    copy = tmp_path / "alone" / "controller_fmu_src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    ours = builder().generate(tmp_path / "gen")
    for version, name in ((2, "modelDescription.xml"), (3, "modelDescription3.xml")):
        out = tmp_path / f"alone{version}.fmu"
        r = subprocess.run([sys.executable, str(copy / "tools" / "build_fmu.py"), "--fmi", str(version),
                            "--out", str(out)], capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        with zipfile.ZipFile(out) as z:
            assert z.read("modelDescription.xml") == ours[name].read_bytes()


def test_the_staleness_digest_covers_the_rooms_and_nothing_else(tmp_path, monkeypatch):
    """cosim.fmus's digest lists every .c/.h/.py of controller_fmu_src and its rooms; a change in
    a room's file changes it, a change outside controller_fmu_src (paper.toml) does not."""
    from cosim import fmus
    listed = set(fmus._sources())
    assert all(p.is_relative_to(SRC) for p in listed)
    assert {p for p in SRC.rglob("*") if p.suffix in (".c", ".h", ".py")} <= listed
    assert {p.parent.name for p in listed} >= {"maths", "fmi", "tools", "controller_fmu_src"}
    root = tmp_path / "pkg"
    shutil.copytree(SRC, root / "controller_fmu_src", ignore=shutil.ignore_patterns("__pycache__"))
    (root / "cosim" / "data").mkdir(parents=True)
    shutil.copy(PAPER_TOML, root / "cosim" / "data" / "paper.toml")
    monkeypatch.setattr(fmus, "PACKAGE_ROOT", root)
    monkeypatch.setattr(fmus, "SRC_DIR", root / "controller_fmu_src")
    before = fmus.sources_digest()
    (root / "cosim" / "data" / "paper.toml").write_text("[scenario]\nsample_period_s = 0.004\n")
    assert fmus.sources_digest() == before
    for changed in ("maths/linalg.c", "fmi/instance.h", "tools/codegen.py", "variables.py"):
        path = root / "controller_fmu_src" / changed
        text = path.read_text()
        path.write_text(text + "\n")
        assert fmus.sources_digest() != before, changed
        path.write_text(text)
    assert fmus.sources_digest() == before
