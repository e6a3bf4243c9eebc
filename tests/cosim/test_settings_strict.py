"""Settings that used to be taken silently or to end in a traceback (each test reproduces one
reported defect): one scenario for both sides, strict types, bounded sizes, OS errors as messages."""
from __future__ import annotations

import tomllib

import pytest

from cosim.cli import main
from cosim.scenario import load_scenario, SettingsError


def _file(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


# --- one scenario: each physical fact once, handed to both sides ----------------------------------
def test_cosim_plan_for_another_mark_writes_it_for_both_the_controller_and_the_plant(tmp_path, capsys):
    # before: the mark went into [controller] only, the plant kept its target at -2.0 m and the
    # experiment measured the error at the old mark
    toml = tmp_path / "m.toml"
    assert main(["plan", "--x-e", "-2.5", "--no-figures", "--grid", "60", "--write-toml", str(toml)]) == 0
    sc = load_scenario(toml)
    assert sc.controller_parameters(2)["x_e"] == -2.5 and sc.plant.target_x_m == -2.5


def test_cosim_plan_writes_the_start_pose_it_planned_for(tmp_path):
    toml = tmp_path / "p.toml"
    assert main(["plan", "--theta0", "0.1", "-0.2", "--no-figures", "--grid", "60", "--t-c", "0.05",
                 "--write-toml", str(toml)]) == 0
    sc = load_scenario(toml)
    assert sc.start_pose == (0.1, -0.2)
    params = sc.controller_parameters(2)
    assert (params["theta1_0"], params["theta2_0"]) == (0.1, -0.2)


@pytest.mark.parametrize("table, key, value, fact", [
    ("controller", "x_e", -2.5, "mark_x_m"),
    ("plant", "target_x_m", -2.5, "mark_x_m"),
    ("controller", "l1", 0.3, "link1_length_m"),
    ("plant", "link2_length_m", 0.3, "link2_length_m"),
    ("controller", "g", 9.8, "gravity_m_per_s2"),
    ("plant", "sample_period_s", 0.005, "sample_period_s"),
])
def test_a_copy_of_a_scenario_fact_that_contradicts_it_is_refused_naming_both(tmp_path, table, key, value, fact):
    with pytest.raises(SettingsError) as info:
        load_scenario(_file(tmp_path, f"[{table}]\n{key} = {value}\n"))
    msg = str(info.value)
    assert f"[{table}] {key} = {value}" in msg and f"[scenario] {fact}" in msg


def test_a_fact_changed_in_the_scenario_reaches_both_sides(tmp_path):
    sc = load_scenario(_file(tmp_path, "[scenario]\nmark_x_m = -2.5\nlink1_length_m = 0.3\n"))
    p = sc.controller_parameters(2)
    assert (p["x_e"], p["l1"]) == (-2.5, 0.3)
    assert (sc.plant.target_x_m, sc.plant.link1_length_m) == (-2.5, 0.3)


def test_a_slightly_higher_friction_with_the_disturbance_is_simulated(tmp_path, fmu_file):
    # before: 'friction_regularisation_rad_per_s = 0.025 is too small ... at internal_step_s'
    path = _file(tmp_path, "[plant]\nshoulder_coulomb_Nm = 0.15\nelbow_coulomb_Nm = 0.15\n")
    assert main(["throw", "--config", str(path), "--throw-index", "0"]) == 0


# --- strict types -------------------------------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    ('[plant]\nair_drag = "no"\n', ["air_drag", "'no'", "true or false"]),           # turned drag on
    ("[plant]\nencoder_counts_per_rev = true\n", ["encoder_counts_per_rev", "True", "integer"]),  # 1 count
    ("[scenario]\nlink1_length_m = true\n", ["link1_length_m", "True", "number"]),    # became 1.0
    ('[disturbance]\nlatency_sd_s = "0.001"\n', ["latency_sd_s", "'0.001'"]),          # a traceback
    ('[controller]\nKD1 = "3"\n', ["controller.KD1", "'3'", "number"]),
    ("[controller]\nmode = 1.0\n", ["controller.mode", "integer"]),
    ('[experiment]\nout = 3\n', ["experiment.out", "string"]),
])
def test_a_value_of_the_wrong_type_is_refused(tmp_path, fmu_file, text, words):
    from fmpy import read_model_description
    with pytest.raises(SettingsError) as info:
        load_scenario(_file(tmp_path, text), model_description=read_model_description(str(fmu_file)))
    for w in words:
        assert w in str(info.value), str(info.value)


def test_every_error_of_a_file_is_reported_at_once(tmp_path, fmu_file, capsys):
    path = _file(tmp_path, '[plant]\nair_drag = "no"\nlink1_mass_kg = -1\n[experiment]\nseed = "x"\n'
                           '[controller]\nKD2 = -1.0\nfoo = 2\n[disturbance]\nlatency_sd_s = "1"\n')
    assert main(["throw", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "6 errors" in err
    for w in ("air_drag", "link1_mass_kg", "experiment.seed", "KD2", "unknown key 'foo'", "latency_sd_s"):
        assert w in err, w
    assert "Traceback" not in err


# --- sizes that must stay finite ----------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["--grid", "100000"], ["grid", "100000", "600"]),          # before: MemoryError
    (["--snap", "1e-12"], ["--snap", "1e-12"]),                  # before: MemoryError
    (["--t-t", "1e6"], ["t_t", "1000000.0"]),                       # before: 24 GB, killed
])
def test_cosim_plan_refuses_sizes_that_would_exhaust_memory(args, words, capsys):
    assert main(["plan", "--no-figures", *args]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("text, word", [
    ("[controller]\nt_t = 1e6\n", "t_t"),
    ("[controller]\nT_dec = 1e6\n", "T_dec"),
])
def test_a_huge_time_in_the_controller_table_is_refused_before_any_throw(tmp_path, fmu_file, capsys, text, word):
    assert main(["throw", "--config", str(_file(tmp_path, text))]) == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err


def test_the_planner_refuses_a_task_time_it_cannot_grid():
    from cosim import trajectory as P
    with pytest.raises(ValueError, match="t_t = 1000000.0 s and T_dec = 0.0 s must be at most 60 s"):
        P.plan_throw(0.265, 0.54, t_t=1e6, t_c=0.02)
    with pytest.raises(ValueError, match="T_dec"):
        P.plan_throw(0.265, 0.54, t_t=0.8, t_c=0.02, T_dec=1e6)


# --- OS errors are messages, not tracebacks ------------------------------------------------------
def test_a_trace_path_that_is_a_folder_is_refused_before_the_throw(tmp_path, capsys, fmu_file):
    assert main(["throw", "--trace", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--trace" in err and "is a folder" in err and "Traceback" not in err


def test_a_write_toml_path_that_is_a_folder_is_refused(tmp_path, capsys):
    assert main(["plan", "--no-figures", "--grid", "60", "--write-toml", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--write-toml" in err and "is a folder" in err


def test_a_build_out_that_is_a_folder_is_refused_and_leaves_no_temporary_file(tmp_path, capsys):
    assert main(["build", "--fmi", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "is a folder" in err
    assert list(tmp_path.iterdir()) == []


def test_settings_toml_of_a_run_loads_back_to_the_same_tables(tmp_path):
    sc = load_scenario(_file(tmp_path, "[scenario]\nmark_x_m = -2.5\n[plant]\nbelt_stiffness_Nm_per_rad = 300.0\n"))
    text = sc.to_toml()
    again = load_scenario(_file(tmp_path, text))
    assert again.tables() == sc.tables()
    assert tomllib.loads(text)["scenario"]["mark_x_m"] == -2.5
