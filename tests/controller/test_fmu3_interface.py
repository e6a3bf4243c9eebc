"""Contract of the FMI 3.0 controller FMU (fmus/ThrowController3.fmu): a valid FMI 3 archive
built from the same model sources, whose model description says the same as the FMI 2 one
(names, value references, types, units, start values, ranges, log categories, default experiment)."""
from __future__ import annotations

import inspect
import re
import shutil
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from fmu_helpers import fmu_source, fmu_xml, hand_written_c

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"
TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


@pytest.fixture(scope="module")
def fmu3_file():
    from cosim.fmus import build_fmu
    return build_fmu(fmi_version=3)


def _variables(root: ET.Element, fmi3: bool) -> dict:
    """name -> attributes (merged with the type element's attributes for FMI 2) and the type."""
    out = {}
    for el in root.find("ModelVariables"):
        if fmi3:
            a = dict(el.attrib, type=el.tag)
        else:
            a = dict(el.attrib, **el[0].attrib, type=TYPE3[el[0].tag])
        out[a.pop("name")] = a
    return out


def test_fmpy_validate_reports_no_problem(fmu3_file):
    assert validate_fmu(str(fmu3_file)) == []
    out = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu3_file)], capture_output=True, text=True)
    assert out.returncode == 0 and "No problems found" in out.stdout


def test_fmi3_description_says_what_the_fmi2_description_says(fmu_file, fmu3_file):
    """Every attribute of every variable is equal in both model descriptions (type names mapped
    Real->Float64, Integer->Int32); FMI 3 adds only the independent variable `time` at VR 0."""
    r2, r3 = fmu_xml(fmu_file), fmu_xml(fmu3_file)
    v2 = _variables(r2, fmi3=False)
    v3 = _variables(r3, fmi3=True)
    t = v3.pop("time")
    assert (t["valueReference"], t["causality"], t["type"], t["unit"]) == ("0", "independent", "Float64", "s")
    assert list(v2) == list(v3)
    for name in v2:
        assert v2[name] == v3[name], name
    for tag in ("UnitDefinitions", "LogCategories"):
        assert ET.tostring(r2.find(tag)) .split() == ET.tostring(r3.find(tag)).split(), tag
    assert r2.find("DefaultExperiment").attrib == r3.find("DefaultExperiment").attrib
    assert r3.find("DefaultExperiment").get("stepSize") == "0.006"
    for key in ("modelName", "description", "generationTool", "variableNamingConvention"):
        assert r2.get(key) == r3.get(key), key
    # the two FMUs have distinct tokens, so tools that cache unpacked FMUs by GUID keep them apart
    assert r2.get("guid") != r3.get("instantiationToken")


def test_model_structure_lists_outputs_and_initial_unknowns(fmu3_file):
    md = read_model_description(str(fmu3_file))
    v = {x.name: x for x in md.modelVariables}
    outputs = {x.name for x in md.modelVariables if x.causality == "output"}
    assert {o.variable.name for o in md.outputs} == outputs
    calculated = {x.name for x in md.modelVariables if x.causality == "calculatedParameter"}
    assert {u.variable.name for u in md.initialUnknowns} == outputs | calculated
    assert v["release"].type == "Boolean" and v["mode"].type == "Int32" and v["tau1"].type == "Float64"


def test_generated_header_token_and_value_references_equal_the_fmi3_xml(fmu3_file):
    """The variables.h shipped in sources/ (generated with the description) names the same value
    references and carries the description's instantiation token."""
    text = fmu_source(fmu3_file, "variables.h")
    enum = {k: int(n) for k, n in re.findall(r"^\s*vr_(\w+)\s*=\s*(\d+)\s*,", text, re.M)}
    md = read_model_description(str(fmu3_file))
    xml = {v.name: v.valueReference for v in md.modelVariables if v.name != "time"}
    assert enum == xml
    token = re.search(r'INSTANTIATION_TOKEN_FMI3\s+"(\{[^"]+\})"', text).group(1)
    assert token == md.guid


def test_capabilities_and_log_categories(fmu3_file):
    md = read_model_description(str(fmu3_file))
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.modelIdentifier == "ThrowController"
    assert md.modelExchange is None and md.scheduledExecution is None
    cs = fmu_xml(fmu3_file).find("CoSimulation").attrib  # FMI 3 spelling: FMUState
    assert cs["canGetAndSetFMUState"] == cs["canSerializeFMUState"] == "true"
    assert cs["canHandleVariableCommunicationStepSize"] == "true" and cs["hasEventMode"] == "false"
    cats = {c.name for c in md.logCategories}
    used = set(re.findall(r'"(log\w+)"', hand_written_c()))
    assert used <= cats


def test_archive_has_fmi3_binary_and_sources(fmu3_file, tmp_path):
    """binaries/x86_64-linux/ThrowController.so, sources/ with the model files, the generated ones
    and the FMI 3 shell (not the FMI 2 one), a buildDescription.xml listing exactly those .c
    files, and the model description the generator writes."""
    from cosim.fmus import builder
    generated = builder().generate(tmp_path / "gen")
    with zipfile.ZipFile(fmu3_file) as z:
        names = set(z.namelist())
        assert "binaries/x86_64-linux/ThrowController.so" in names
        assert not any(n.startswith("binaries/linux64") for n in names)
        c_files = {p.name for p in SRC.rglob("*.c") if p.name != "fmi2Functions.c"} | {"variables.c"}
        headers = {p.name for p in SRC.rglob("*.h")} | {"variables.h"}
        assert {f"sources/{n}" for n in c_files | headers} <= names
        assert "sources/fmi2Functions.c" not in names
        bd = ET.fromstring(z.read("sources/buildDescription.xml"))
        assert bd.get("fmiVersion") == "3.0"
        assert {e.get("name") for e in bd.iter("SourceFile")} == c_files
        assert z.read("modelDescription.xml") == generated["modelDescription3.xml"].read_bytes()


def test_exports_exactly_the_fmi3_api(fmu3_file, tmp_path):
    """Unprefixed fmi3* symbols only (fmpy 0.3.32 looks up every fmi3 function of its FMU3Slave
    class, so all of them must exist, the Model Exchange and clock ones included)."""
    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    with zipfile.ZipFile(fmu3_file) as z:
        z.extract("binaries/x86_64-linux/ThrowController.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/x86_64-linux/ThrowController.so")],
                         capture_output=True, text=True, check=True).stdout
    syms = {line.split()[-1] for line in out.splitlines() if line.split()[-2] in "TDB"}
    assert syms and all(s.startswith("fmi3") for s in syms), syms
    expected = {n for n, _ in inspect.getmembers(FMU3Slave) if n.startswith("fmi3")}
    assert expected == syms, (expected - syms, syms - expected)


def test_build_commands_write_either_or_both_fmus(tmp_path, capsys):
    """`python controller_fmu_src/tools/build_fmu.py --fmi 3 --out X` and `cosim build --fmi 3 --out X`
    write a valid FMI 3 FMU; --out with both versions is refused."""
    out = tmp_path / "tc3.fmu"
    r = subprocess.run([sys.executable, str(SRC / "tools" / "build_fmu.py"), "--fmi", "3", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == str(out), r.stderr
    assert read_model_description(str(out)).fmiVersion == "3.0" and validate_fmu(str(out)) == []
    r = subprocess.run([sys.executable, str(SRC / "tools" / "build_fmu.py"), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "--out needs --fmi 2 or --fmi 3" in r.stderr
    from cosim.cli import main
    out2 = tmp_path / "tc3b.fmu"
    assert main(["build", "--fmi", "3", "--force", "--out", str(out2)]) == 0
    assert capsys.readouterr().out.strip() == str(out2)
    assert read_model_description(str(out2)).fmiVersion == "3.0"
    assert main(["build", "--out", str(out2)]) == 2
