"""The variable table (controller_fmu_src/variables.py) is the one place the FMU's variables are
written: the start values of the paper scenario's parameters come from cosim/data/paper.toml,
the default initial estimates are the paper scenario's nominal model, value references of the
variables that existed before the table are unchanged, and a row that cannot be generated is
refused at build time with a message naming it."""
from __future__ import annotations

import dataclasses
import tomllib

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


def test_paper_scenario_start_values_come_from_paper_toml(fmu_file, table):
    """Every [scenario] fact the FMU has and every [controller] entry of paper.toml is the start
    value of that parameter in the built FMU; the [scenario] -> parameter map agrees with the one
    cosim.scenario hands to the controller."""
    from cosim.scenario import FACTS, PAPER_TOML
    paper = tomllib.loads(PAPER_TOML.read_text())
    md = {v.name: v for v in read_model_description(str(fmu_file)).modelVariables}
    assert table.SCENARIO_KEYS == {k: v[0] for k, v in FACTS.items() if v[0] is not None}
    for key, name in table.SCENARIO_KEYS.items():
        assert float(md[name].start) == paper["scenario"][key], name
    for name, value in paper["controller"].items():
        assert float(md[name].start) == value, name
    assert table.PAPER_TOML.resolve() == PAPER_TOML.resolve()


def test_a_changed_paper_toml_changes_the_start_values(table, tmp_path):
    """The defaults have one source: a paper.toml with another Ts and x_r gives those starts."""
    text = table.PAPER_TOML.read_text().replace("sample_period_s = 0.006", "sample_period_s = 0.004")
    text = text.replace("x_r = 0.265", "x_r = 0.25")
    assert "0.004" in text and "x_r = 0.25" in text
    path = tmp_path / "paper.toml"
    path.write_text(text)
    starts = {r.name: r.start for r in table.load(path)}
    assert starts["Ts"] == 0.004 and starts["x_r"] == 0.25
    gen = builder().generate(tmp_path / "gen", table.load(path))
    assert 'stepSize="0.004"' in gen["modelDescription.xml"].read_text()


@pytest.mark.parametrize("line,words", [
    ("KD9 = 1.0", "[controller] KD9 is not a parameter"),
    ("KD1 = 3.0", "its default is written in controller_fmu_src/variables.py"),
])
def test_paper_toml_controller_entries_are_checked(table, tmp_path, line, words):
    path = tmp_path / "paper.toml"
    path.write_text(table.PAPER_TOML.read_text().replace("[controller]\n", f"[controller]\n{line}\n"))
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace(".", r"\.")):
        table.load(path)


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
