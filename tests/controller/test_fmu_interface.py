"""Contract of the FMU's interface: valid FMI 2.0 archive, value references of the generated
variables.h equal to the XML, the variable list of the brief with units, exported symbols, source-code FMU."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
import xml.etree.ElementTree as ET

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.fmus import builder
from fmu_helpers import fmu_source, hand_written_c

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src"

# The variables by causality and type, and the parameters' start values: the table's
# (controller_fmu_src/variables.py), which the model description must state.
ROWS = builder().table()


def _names(causality: str, type_: str) -> list[str]:
    return [r.name for r in ROWS if r.causality == causality and r.type == type_]


PARAMETERS_REAL = _names("parameter", "Real")
PARAMETERS_INT = _names("parameter", "Integer")
PARAMETERS_BOOL = _names("parameter", "Boolean")
INPUTS = _names("input", "Real")
INPUTS_BOOL = _names("input", "Boolean")       # hit (landing feedback)
OUTPUTS = {t: _names("output", t) for t in ("Real", "Integer", "Boolean")}
CALCULATED = {t: _names("calculatedParameter", t) for t in ("Real", "Integer")}
DEFAULTS = {r.name: r.start for r in ROWS if r.causality == "parameter" and r.type != "Boolean"}
BOOL_DEFAULTS = {r.name: r.start for r in ROWS if r.causality == "parameter" and r.type == "Boolean"}


def test_fmpy_validate_reports_no_problem(fmu_file):
    """`fmpy validate` (the modelDescription checks of fmpy) finds nothing."""
    assert validate_fmu(str(fmu_file)) == []
    out = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu_file)], capture_output=True, text=True)
    assert out.returncode == 0 and "No problems found" in out.stdout


def test_generated_header_value_references_equal_the_xml(fmu_file):
    """The generated variables.h's ValueReference enum and modelDescription.xml name the same
    variables with the same value references (unique across types, so an FMI 3 shell can reuse
    them), and the header carries the description's guid."""
    header = fmu_source(fmu_file, "variables.h")
    enum = dict(re.findall(r"^\s*vr_(\w+)\s*=\s*(\d+)\s*,", header, re.M))
    enum = {k: int(v) for k, v in enum.items()}
    md = read_model_description(str(fmu_file))
    xml = {v.name: v.valueReference for v in md.modelVariables}
    assert enum == xml
    assert len(set(xml.values())) == len(xml)
    guid = re.search(r'INSTANTIATION_TOKEN\s+"(\{[^"]+\})"', header).group(1)
    assert guid == md.guid


def test_variable_list_names_types_causalities_and_defaults(fmu_file):
    """Every variable of the brief exists with its type/causality; parameters have the stated
    defaults; every Real has a declared unit except none; outputs listed in ModelStructure."""
    md = read_model_description(str(fmu_file))
    v = {x.name: x for x in md.modelVariables}
    for n in PARAMETERS_REAL:
        assert (v[n].type, v[n].causality, v[n].variability) == ("Real", "parameter", "fixed"), n
    for n in PARAMETERS_INT:
        assert (v[n].type, v[n].causality) == ("Integer", "parameter"), n
    for n in PARAMETERS_BOOL:
        assert (v[n].type, v[n].causality, v[n].variability) == ("Boolean", "parameter", "fixed"), n
    for n in INPUTS:
        assert (v[n].type, v[n].causality) == ("Real", "input"), n
    for t, names in OUTPUTS.items():
        for n in names:
            assert (v[n].type, v[n].causality) == (t, "output"), n
    for t, names in CALCULATED.items():
        for n in names:
            assert (v[n].type, v[n].causality, v[n].variability) == (t, "calculatedParameter", "fixed"), n
    n_expected = len(PARAMETERS_REAL) + len(PARAMETERS_INT) + len(PARAMETERS_BOOL) + len(INPUTS) + len(INPUTS_BOOL) + sum(map(len, OUTPUTS.values())) \
        + sum(map(len, CALCULATED.values()))
    assert len(v) == n_expected
    for n, d in DEFAULTS.items():
        assert float(v[n].start) == d, n
    for n, d in BOOL_DEFAULTS.items():
        assert v[n].start == ("true" if d else "false"), n
    units = {u.name for u in md.unitDefinitions}
    for x in md.modelVariables:
        assert x.description, x.name
        if x.type == "Real":
            assert x.unit in units, x.name
    out_names = {o.variable.name for o in md.outputs}
    assert out_names == {n for names in OUTPUTS.values() for n in names}
    assert md.defaultExperiment.stepSize == "0.006" or float(md.defaultExperiment.stepSize) == 0.006
    assert float(md.defaultExperiment.startTime) == 0 and float(md.defaultExperiment.stopTime) == 1.2


def test_log_categories_and_capabilities_declared(fmu_file):
    md = read_model_description(str(fmu_file))
    cats = {c.name for c in md.logCategories}
    assert cats == {"logEvents", "logStatusWarning", "logStatusError", "logAll"}
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    # categories used by the C sources are exactly the declared ones
    used = set(re.findall(r'"(log\w+)"', hand_written_c()))
    assert used <= cats


def test_archive_is_a_source_code_fmu_too(fmu_file):
    """binaries/linux64/ThrowController.so plus sources/ with every .c/.h of ours, the generated
    variables.c/h and a buildDescription.xml listing the .c files; SourceFiles in the model
    description agree."""
    with zipfile.ZipFile(fmu_file) as z:
        names = set(z.namelist())
        assert "binaries/linux64/ThrowController.so" in names
        # every .c/.h of ours except the FMI 3 shell, which goes into ThrowController3.fmu
        ours = {p.name for p in SRC.rglob("*") if p.suffix in (".c", ".h") and p.name != "fmi3Functions.c"}
        ours |= {"variables.c", "variables.h"}
        assert {f"sources/{n}" for n in ours} <= names
        bd = ET.fromstring(z.read("sources/buildDescription.xml"))
        listed = {e.get("name") for e in bd.iter("SourceFile")}
        assert listed == {n for n in ours if n.endswith(".c")}
        mdx = ET.fromstring(z.read("modelDescription.xml"))
        assert {e.get("name") for e in mdx.iter("File")} == listed


def test_only_fmi2_symbols_are_exported(fmu_file, tmp_path):
    """-fvisibility=hidden: the shared library exports the fmi2* functions and nothing else of ours."""
    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    with zipfile.ZipFile(fmu_file) as z:
        z.extract("binaries/linux64/ThrowController.so", tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries/linux64/ThrowController.so")],
                         capture_output=True, text=True, check=True).stdout
    syms = {line.split()[-1] for line in out.splitlines() if line.split()[-2] in "TDB"}
    assert syms and all(s.startswith("fmi2") for s in syms), syms
    cs_functions = {"fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
                    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
                    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
                    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
                    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
                    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
                    "fmi2GetBooleanStatus", "fmi2GetStringStatus"}
    assert cs_functions <= syms
