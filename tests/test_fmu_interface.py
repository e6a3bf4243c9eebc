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

from fmu_helpers import fmu_source, hand_written_c

SRC = Path(__file__).resolve().parent.parent / "controller_fmu_src"

PARAMETERS_REAL = ["Ts", "l1", "l2", "g", "x_e", "y_e", "t_t", "t_c", "T_dec", "theta1_0", "theta2_0", "x_r", "y_r",
                   *[f"{n}_0" for n in ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
                                        "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")],
                   "Lambda1", "Lambda2", "KD1", "KD2",
                   "gamma1_M12", "gamma1_M11", "gamma1_Mg1", "gamma1_D1", "gamma1_F1",
                   "gamma2_M12", "gamma2_M22", "gamma2_Mg2", "gamma2_D2", "gamma2_F2",
                   "lambda_pen1", "lambda_pen2", "tau_max1", "tau_max2", "release_latency", "t_r_target",
                   "belt_stiffness", "belt_damping", "rotor2_inertia",
                   "adapt_bound_lo", "adapt_bound_hi", "adapt_M_margin",
                   *[f"{n}_nom" for n in ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
                                          "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")],
                   "adapt_nu", "adapt_dead_zone", "adapt_s_filter", "adapt_leakage", "release_rate_filter",
                   "adapt_rate_blend", "belt_identify_lo", "belt_identify_hi"]
PARAMETERS_INT = ["mode", "n_est_stop", "n_mod_before", "n_mod_after", "release_on_grid", "release_subsample",
                  "link_state_source", "adapt_regressor", "output_delay", "observer_model",
                  "release_error_dynamics", "belt_identify", "belt_identify_points"]
PARAMETERS_BOOL = ["adapt_robust", "adapt_projection", "adapt_skip_saturated", "adapt_init_fallback"]
INPUTS = ["theta1_m", "theta2_m", "omega1_m", "omega2_m", "theta2_l"]
OUTPUTS = {"Real": ["tau1", "tau2", "qd1", "qd2", "qd1_dot", "qd2_dot", "qd1_ddot", "qd2_ddot",
                    "e1", "e2", "e1_dot", "e2_dot", "tau_f1", "tau_f2",
                    "phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
                    "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2", "e_y_pred", "t_R", "t_release",
                    "release_delay", "theta1_obs", "theta2_obs", "omega1_obs", "omega2_obs", "obs_innovation",
                    "belt_identified"],
           "Integer": ["stage", "sat_count", "adapt_skipped"], "Boolean": ["release", "saturated", "estimating"]}
CALCULATED = {"Real": ["t_r_plan", "t_f_plan", "theta1_r", "theta2_r", "omega1_r", "omega2_r", "t_S1", "t_S2",
                       "t_start1", "t_start2", "tau_plan_max1", "tau_plan_max2", "t_t_plan", "t_c_plan"],
              "Integer": ["k_r_plan", "n_solutions", "init_estimates"]}
DEFAULTS = {"mode": 2, "Ts": 0.006, "l1": 0.304, "l2": 0.304, "g": 9.81, "x_e": -2.0, "y_e": 0.5, "t_t": 0.8,
            "t_c": 0.025, "T_dec": 0.0, "theta1_0": 0.0, "theta2_0": 0.0, "x_r": 0.265, "y_r": 0.54,
            # the paper scenario's nominal model, 0.8 x plant.rigid_parameters(PlantConfig())
            "phi1_M12_0": 0.043250688, "phi1_M11_0": 0.107316394666667, "phi1_Mg1_0": 3.60254592,
            "phi1_D1_0": 0.04, "phi1_F1_0": 0.08, "phi2_M12_0": 0.043250688, "phi2_M22_0": 0.040776874666667,
            "phi2_Mg2_0": 1.39568832, "phi2_D2_0": 0.04, "phi2_F2_0": 0.08,
            "Lambda1": 20.0, "Lambda2": 20.0, "KD1": 2.0, "KD2": 1.0, "tau_max1": 40.0, "tau_max2": 20.0,
            "n_est_stop": 5, "n_mod_before": 4, "n_mod_after": 4,
            # the extensions of docs/design.md section 6, all on: a 2 ms solenoid, the release
            # between samples, the belt observer with the plant's nominal belt
            "release_latency": 0.002, "release_subsample": 1, "link_state_source": 1,
            "belt_stiffness": 400.0, "belt_damping": 0.1, "rotor2_inertia": 0.01,
            # the paper scenario's release on the grid: t_t moved so that t_r is the paper's 54 Ts
            "release_on_grid": 2, "t_r_target": 0.324,
            # the robust adaptation (docs/design.md section 7): on, with its defaults
            "adapt_regressor": 1, "adapt_bound_lo": 0.25, "adapt_bound_hi": 4.0, "adapt_M_margin": 0.1,
            **{f"{n}_nom": 0.0 for n in ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
                                         "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")},
            "adapt_nu": 16.0, "adapt_dead_zone": 0.1, "adapt_s_filter": 0.02, "adapt_leakage": 0.0,
            "release_rate_filter": 0.01, "adapt_rate_blend": 0.25,
            # the belt observer's rigid model: the current estimates; the predictor's error
            # dynamics: the loop of the law in use
            "observer_model": 0, "release_error_dynamics": 1,
            # the belt identified in the throw: off; 21 candidates from 40 to 4000 N m/rad
            "belt_identify": 0, "belt_identify_lo": 40.0, "belt_identify_hi": 4000.0,
            "belt_identify_points": 21}
BOOL_DEFAULTS = {"adapt_robust": True, "adapt_projection": True, "adapt_skip_saturated": True,
                 "adapt_init_fallback": True}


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
    n_expected = len(PARAMETERS_REAL) + len(PARAMETERS_INT) + len(PARAMETERS_BOOL) + len(INPUTS) + sum(map(len, OUTPUTS.values())) \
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
