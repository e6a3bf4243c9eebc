"""The co-simulation master and the paper experiment, on stepped traces (issue 4)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import experiment, master
from cosim.scenario import load_scenario


@pytest.fixture(scope="module")
def controller(fmu_file):
    with master.ControllerFMU(fmu_file) as c:
        yield c


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


@pytest.fixture(scope="module")
def paper_results(fmu_file, scenario):
    return experiment.paper_experiment(scenario, progress=False)


def _undisturbed(scenario, controller, name):
    params = scenario.controller_parameters(experiment.MODES[name])
    return master.run_throw(controller, experiment.make_plant(scenario, None), params, t_max=2.0), params


def test_undisturbed_proposed_throw_hits_the_mark_within_5cm(controller, scenario):
    # Nothing perturbed: the only error sources are the 20 % light initial model (which the
    # estimation corrects), the belt the encoders cannot see and release only at samples (about
    # 9 mm per ms, SPEC.md section 4). 5 cm is a quarter of the paper's measured mean error.
    result, _ = _undisturbed(scenario, controller, "proposed")
    assert result.flight["status"] == "hit", result.flight
    assert abs(result.target_error) < 0.05


def test_planned_release_time_is_on_the_sample_grid(controller, scenario):
    result, params = _undisturbed(scenario, controller, "nominal")
    Ts = params["Ts"]
    assert abs(result.planned_release_time / Ts - round(result.planned_release_time / Ts)) < 1e-6
    # the nominal compensator releases at the planned sample, exactly
    assert result.release_time == pytest.approx(result.planned_release_time, abs=1e-12)


def test_release_time_reported_equals_the_release_edge_in_the_trace(controller, scenario):
    result, _ = _undisturbed(scenario, controller, "proposed")
    release = result.column("release")
    edges = np.flatnonzero(np.diff(np.r_[0.0, release]) > 0.5)
    assert len(edges) == 1, "release must rise exactly once"
    assert result.column("time")[edges[0]] == pytest.approx(result.release_time, abs=1e-12)
    assert result.column("t_release")[-1] == pytest.approx(result.release_time, abs=1e-12)
    # the plant's object leaves the hand at that sample (plus its mechanical latency)
    assert result.flight["release_time"] >= result.release_time - 1e-12


def test_torque_over_a_sample_comes_from_that_samples_measurement(controller, scenario):
    # Call order (docs/design.md section 1): the tau recorded in row k was computed from the
    # inputs recorded in row k. Check it against the PD part: tau_f = KD (e' + Lambda e) with
    # e = qd - theta_m from the same row.
    result, params = _undisturbed(scenario, controller, "nominal")
    e1 = result.column("qd1") - result.column("theta1_m")
    e1d = result.column("qd1_dot") - result.column("omega1_m")
    KD1 = controller.get(["KD1"])[0]
    L1 = controller.get(["Lambda1"])[0]
    np.testing.assert_allclose(result.column("tau_f1"), KD1 * (e1d + L1 * e1), rtol=1e-12, atol=1e-12)


def test_proposed_controller_beats_nominal_over_the_experiment(paper_results):
    nominal = np.array([r.result.target_error for r in paper_results["nominal"]])
    proposed = np.array([r.result.target_error for r in paper_results["proposed"]])
    assert np.all(np.isfinite(nominal)) and np.all(np.isfinite(proposed)), "every throw must reach the mark plane"
    # "clearly smaller": at most half the nominal mean absolute error (the paper has 0.15 vs 0.29)
    assert np.mean(np.abs(proposed)) < 0.5 * np.mean(np.abs(nominal))


def test_predicted_error_at_release_is_close_to_the_measured_one(paper_results):
    # The predictor ignores the belt and the plant's latency; the paper's predicted and measured
    # errors differ by up to 0.22 m (throw 1) and 0.04 m on average. We ask for 5 cm on average.
    pro = paper_results["proposed"]
    diff = [abs(r.result.predicted_error - r.result.target_error) for r in pro]
    assert np.mean(diff) < 0.05


def test_estimates_carry_over_from_throw_to_throw(paper_results):
    pro = paper_results["proposed"]
    for prev, nxt in zip(pro, pro[1:]):
        for name, value in prev.result.final_estimates.items():
            assert nxt.params[f"{name}_0"] == value


def test_rerun_with_the_same_seed_is_bit_identical_and_another_seed_differs(controller, scenario):
    params = scenario.controller_parameters(2)
    a = master.run_throw(controller, experiment.make_plant(scenario, 3), params).data
    b = master.run_throw(controller, experiment.make_plant(scenario, 3), params).data
    assert a.shape == b.shape and np.array_equal(a, b)
    other = load_scenario()
    other.experiment.seed = scenario.experiment.seed + 1
    c = master.run_throw(controller, experiment.make_plant(other, 3), params).data
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_reports_are_written(paper_results, scenario, tmp_path):
    summary = experiment.write_reports(paper_results, scenario, tmp_path)
    for name in ("table1.md", "table1.csv", "summary.json", "settings.toml", "fig9.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len(list((tmp_path / "traces").glob("*.csv"))) == 2 * scenario.experiment.n_throws
    # the trace's header carries units and reads back to the same numbers
    rec = paper_results["proposed"][0].result
    path = tmp_path / "traces" / "proposed_01.csv"
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "tau1 [N.m]" in header or "tau1 [N m]" in header or "tau1 [Nm]" in header
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(data, rec.data)
    assert math.isfinite(summary["proposed_mean_m"])
    # settings.toml repeats the run: loading it gives the same controller table
    again = load_scenario(tmp_path / "settings.toml")
    assert again.controller == scenario.controller


@pytest.mark.parametrize("text, words", [
    ("[controller]\nfoo = 1\n", ["unknown key 'foo'", "[controller]"]),
    ("[plant]\nbogus_mass = 1\n", ["unknown key 'bogus_mass'", "[plant]"]),
    ("[weather]\nwind = 3\n", ["unknown table [weather]"]),
    ("[experiment]\nt_max = 2000\n", ["experiment.t_max", "2000", "out of range"]),
    ("[experiment]\nn_throws = 2.5\n", ["experiment.n_throws", "integer"]),
    ("[controller\nx_r = 1\n", ["not valid TOML"]),
])
def test_bad_toml_gives_a_clear_error(tmp_path, fmu_file, text, words):
    from fmpy import read_model_description
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_scenario(path, model_description=read_model_description(str(fmu_file)))
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("text, words", [
    ("[controller]\nKD1 = -2.0\n", ["KD1", "-2"]),
    ("[controller]\nt_t = 800\n", ["t_t"]),            # ms written where s is meant
    ("[controller]\nx_r = 0.7\ny_r = 0.5\n", ["reach"]),  # outside the arm's reach
    ("[controller]\ntau_max1 = 1.0\n", ["tau_max1"]),    # the plan needs more torque
])
def test_controller_settings_the_fmu_refuses_are_reported_at_configuration(tmp_path, fmu_file, text, words):
    from fmpy import read_model_description
    from cosim.scenario import check_with_fmu
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        scenario = load_scenario(path, model_description=read_model_description(str(fmu_file)))
        check_with_fmu(scenario, fmu_file)
    for w in words:
        assert w in str(info.value), str(info.value)


def test_missing_fmu_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="cosim build"):
        master.ControllerFMU(tmp_path / "nowhere.fmu")


def test_cli_reports_a_bad_setting_without_a_traceback(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    path = tmp_path / "bad.toml"
    path.write_text("[experiment]\nseed = -4\n")
    assert main(["throw", "--config", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "experiment.seed" in err and "-4" in err


def test_cli_experiment_writes_table_figure_and_traces(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path), "--seed", "5"]) == 0
    out = capsys.readouterr().out
    assert "| paper | 0.324 | -0.29 ± 0.09" in out
    for name in ("table1.md", "table1.csv", "fig9.png", "summary.json", "settings.toml"):
        assert (tmp_path / name).is_file(), name
    assert sorted(p.name for p in (tmp_path / "traces").iterdir()) == [
        "nominal_01.csv", "nominal_02.csv", "proposed_01.csv", "proposed_02.csv"]
    assert "seed = 5" in (tmp_path / "settings.toml").read_text()


def test_cli_throw_prints_the_target_error_and_writes_the_trace(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    trace = tmp_path / "t.csv"
    assert main(["throw", "--controller", "nominal", "--out", str(tmp_path), "--trace", str(trace)]) == 0
    out = capsys.readouterr().out
    assert "planned release 0.324 s, actual 0.324 s" in out and "measured" in out
    assert trace.stat().st_size > 0


def test_cli_throw_with_the_fmi3_fmu_writes_the_same_trace_as_fmi2(tmp_path, fmu_file):
    from cosim.cli import main
    for v in (2, 3):
        assert main(["throw", "--fmi", str(v), "--out", str(tmp_path), "--trace", str(tmp_path / f"fmi{v}.csv")]) == 0
    assert (tmp_path / "fmi2.csv").read_bytes() == (tmp_path / "fmi3.csv").read_bytes()


def test_the_readme_settings_example_is_a_valid_scenario(tmp_path, fmu_file):
    # the TOML block of README.md "The commands" must load and pass the FMU's own checks
    import re
    from pathlib import Path
    from fmpy import read_model_description
    from cosim.scenario import check_with_fmu
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = re.search(r"```toml\n(.*?)```", readme, re.S).group(1)
    path = tmp_path / "example.toml"
    path.write_text(block)
    scenario = load_scenario(path, model_description=read_model_description(str(fmu_file)))
    check_with_fmu(scenario, fmu_file)
    assert scenario.controller["KD1"] == 3.0 and scenario.experiment.seed == 7
    assert scenario.plant.belt_stiffness_Nm_per_rad == 300.0 and scenario.disturbance.latency_sd_s == 0.001


def test_a_failing_throw_keeps_the_throws_done_before_it(tmp_path, capsys, fmu_file, monkeypatch):
    # the third throw fails inside the master: the CLI reports it (exit 2) and the two throws
    # done before it are written (traces, Table 1 rows, summary), not lost
    from cosim.cli import main
    real = master.run_throw
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise master.ControllerError("controller FMU failed at t = 0.1 s (injected)")
        return real(*args, **kwargs)

    monkeypatch.setattr(master, "run_throw", flaky)
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "proposed throw 1 failed" in err and "injected" in err and "the 2 throws done" in err
    assert sorted(p.name for p in (tmp_path / "traces").iterdir()) == ["nominal_01.csv", "nominal_02.csv"]
    rows = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].split(",")[5] == "nan"
