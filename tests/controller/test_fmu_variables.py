"""The variable table (controller_fmu_src/variables.py) is the one place the FMU's variables are
written: the default initial estimates are the paper scenario's nominal model, value references
of the variables that existed before the table are unchanged, and a row that cannot be generated
is refused at build time with a message naming it. (That cosim/data/paper.toml repeats the start
values: tests/test_c_defaults.py.)"""
from __future__ import annotations

import dataclasses

import pytest
from fmpy import read_model_description

from cosim.fmus import builder


@pytest.fixture(scope="module")
def table():
    return builder().table_module()


def test_default_initial_estimates_are_the_paper_nominal_model(fmu_file):
    """phi*_0 start values = 0.8 x plant.rigid_parameters(PlantConfig()) to 1e-12 (the model 20 %
    light that the paper experiment gives the nominal compensator and the adaptive one)."""
    from plant import PlantConfig, rigid_parameters
    rigid = rigid_parameters(PlantConfig())
    md = {v.name: v for v in read_model_description(str(fmu_file)).modelVariables}
    names = {"phi1_M12_0": "M12", "phi1_M11_0": "M11", "phi1_Mg1_0": "Mg1", "phi1_D1_0": "D1",
             "phi1_F1_0": "F1", "phi2_M12_0": "M12", "phi2_M22_0": "M22", "phi2_Mg2_0": "Mg2",
             "phi2_D2_0": "D2", "phi2_F2_0": "F2"}
    for name, rigid_name in names.items():
        assert abs(float(md[name].start) - 0.8 * rigid[rigid_name]) < 1e-12, name


def test_value_references_of_the_first_release_are_unchanged(fmu_file):
    """Rows are appended, never moved: the value references of the hand-written descriptions."""
    vr = {v.name: v.valueReference for v in read_model_description(str(fmu_file)).modelVariables}
    assert (vr["mode"], vr["Ts"], vr["n_mod_after"], vr["theta1_m"], vr["omega2_m"], vr["tau1"],
            vr["t_release"], vr["t_r_plan"], vr["tau_plan_max2"], vr["release_latency"]) == \
        (1, 2, 45, 46, 49, 50, 81, 82, 95, 96)
    assert sorted(vr.values()) == list(range(1, len(vr) + 1))


@pytest.mark.parametrize("change,words", [
    (dict(start=-1.0), "start -1.0 outside its range"),
    (dict(unit="furlong"), "unit 'furlong' is not in UNITS"),
    (dict(type="String"), "type 'String'"),
])
def test_a_row_that_cannot_be_generated_is_refused_naming_it(table, change, words):
    row = dataclasses.replace(next(r for r in table.ROWS if r.name == "T_dec"), **change)
    with pytest.raises(ValueError, match=f"T_dec: .*{words}" if "type" in words else f"T_dec: {words}"):
        table.check_row(row)
