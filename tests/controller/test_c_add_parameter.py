"""The recipe of controller_fmu_src/README.md, "How to add a parameter", done in a copy of the
controller's sources: one row appended to variables.py and its member in config.h's ModelData,
then `tools/build_fmu.py --readme` and the build. The new parameter is then in both model
descriptions (value reference = its position), the README's table and counts, the generated C
(value reference enum, VarInfo, start value, getter and setter) and the built FMUs, whose setter
enforces its range; no other file was touched."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from cosim.fmus import builder
from cosim.controller_fmu import ControllerError, ControllerFMU

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
ROW = ('    par("trial_gain", R, "1", 0.5, "trial_gain", "A throwaway parameter of the add-a-parameter '
       'test", min=0.0, max=1.0),\n')
MEMBER = "    double trial_gain;            /* the add-a-parameter test's throwaway parameter */\n"


def _run(copy: Path, *args: str, cwd: Path) -> str:
    r = subprocess.run([sys.executable, str(copy / "tools" / "build_fmu.py"), *args], capture_output=True,
                       text=True, cwd=cwd)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


@pytest.fixture(scope="module")
def added(tmp_path_factory):
    """The copy with the parameter added by the recipe, its generated files and both FMUs."""
    tmp = tmp_path_factory.mktemp("add_parameter")
    copy = tmp / "controller_fmu_src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = {p.relative_to(copy): p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    # 1. the row, appended to ROWS
    table = copy / "variables.py"
    text = table.read_text()
    end = text.index("\n]\n", text.index("ROWS: list[Var] = ["))
    table.write_text(text[:end + 1] + ROW + text[end + 1:])
    # 2. the member of ModelData (config.h)
    config = copy / "config.h"
    assert config.read_text().count("} ModelData;") == 1
    config.write_text(config.read_text().replace("} ModelData;", MEMBER + "} ModelData;"))
    # 3. the docs, then the build
    _run(copy, "--readme", cwd=tmp)
    _run(copy, "--generate", str(tmp / "gen"), cwd=tmp)
    fmus = {v: tmp / f"trial{v}.fmu" for v in (2, 3)}
    for v, path in fmus.items():
        _run(copy, "--fmi", str(v), "--out", str(path), cwd=tmp)
    changed = {p.relative_to(copy) for p in copy.rglob("*") if p.is_file()
               and before.get(p.relative_to(copy)) != p.read_bytes() and "__pycache__" not in p.parts}
    return {"copy": copy, "gen": tmp / "gen", "fmus": fmus, "changed": changed,
            "vr": len(builder().table()) + 1}


def test_only_the_row_the_member_and_the_generated_readme_changed(added):
    assert added["changed"] == {Path("variables.py"), Path("config.h"), Path("README.md")}


@pytest.mark.parametrize("version", [2, 3])
def test_the_parameter_is_in_both_model_descriptions(added, version):
    md = read_model_description(str(added["fmus"][version]))
    v = {x.name: x for x in md.modelVariables}["trial_gain"]
    assert v.valueReference == added["vr"]
    assert (v.causality, v.variability, v.type) == ("parameter", "fixed", "Real" if version == 2 else "Float64")
    assert (float(v.start), float(v.min), float(v.max), v.unit) == (0.5, 0.0, 1.0, "1")
    assert v.description == "A throwaway parameter of the add-a-parameter test"
    # the generated description of the copy is the one in the FMU
    name = "modelDescription.xml" if version == 2 else "modelDescription3.xml"
    import zipfile
    with zipfile.ZipFile(added["fmus"][version]) as z:
        assert z.read("modelDescription.xml") == (added["gen"] / name).read_bytes()


def test_the_parameter_is_in_the_readme_table_and_counts(added):
    readme = (added["copy"] / "README.md").read_text()
    vr = added["vr"]
    assert (f"| {vr} | `trial_gain` | Real | 1 | 0.5 | [0, 1] | A throwaway parameter of the "
            "add-a-parameter test |") in readme
    numbers = builder()._sibling("codegen").counts(builder().table())
    assert f"<!-- n:variables -->{numbers['variables'] + 1}<!-- /n -->" in readme
    assert f"<!-- n:parameters -->{numbers['parameters'] + 1}<!-- /n -->" in readme
    assert f"<!-- n:outputs -->{numbers['outputs']}<!-- /n -->" in readme


def test_the_parameter_is_in_every_generated_c_list(added):
    vr = added["vr"]
    header = (added["gen"] / "variables.h").read_text()
    assert f"    vr_trial_gain = {vr},\n" in header
    assert f"VR_COUNT = {vr + 1} " in header
    source = (added["gen"] / "variables.c").read_text()
    assert '    [vr_trial_gain] = { "trial_gain", "1", CAUS_PARAMETER, TYPE_REAL,\n' \
           "        BOUND_INCLUSIVE, BOUND_INCLUSIVE, 0.0, 1.0 }," in source
    assert "    d->trial_gain = 0.5;\n" in source                           # var_set_starts
    assert source.count("    case vr_trial_gain:\n") == 2                 # getter and setter
    assert "        *value = d->trial_gain;\n" in source
    assert "        p = &d->trial_gain;\n" in source


@pytest.mark.parametrize("version", [2, 3])
def test_the_built_fmus_set_get_and_range_check_it(added, version):
    with ControllerFMU(added["fmus"][version]) as ctl:
        s = ctl.slave
        if version == 3:
            s.enterInitializationMode(startTime=0.0)
        else:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        assert ctl.get(["trial_gain"]) == [0.5]
        ctl.set_values({"trial_gain": 0.75})
        assert ctl.get(["trial_gain"]) == [0.75]
        n0 = len(ctl.messages)
        with pytest.raises(ControllerError):
            ctl.set_values({"trial_gain": 1.5})
        assert any("trial_gain" in m and "out of range" in m for m in ctl.messages[n0:]), ctl.messages[n0:]
        assert ctl.get(["trial_gain"]) == [0.75]
