"""The co-simulation master, the one-call API and the paper experiment, on stepped traces."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import cosim
from cosim import experiment, master, store
from cosim.scenario import load_scenario
from cosim.controller_fmu import ControllerError, ControllerFMU, ESTIMATES, ThrowRefused
from cosim.presets import PRESETS
from cosim.tasks import make_plant
from cosim.trace import read_trace, units_path
from cosim.store import read_rows
from rows_helpers import drop_last_rows


@pytest.fixture(scope="module")
def controller(fmu_file):
    with ControllerFMU(fmu_file) as c:
        yield c


@pytest.fixture(scope="module")
def scenario():
    return load_scenario()


@pytest.fixture(scope="module")
def paper_run(fmu_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return cosim.run_experiment(out=out, fmu=fmu_file, progress=False)


@pytest.fixture(scope="module")
def run_51(fmu_file, tmp_path_factory):
    """The experiment with the release on the sample nearest the plan (51 samples, t_c moved):
    there the paper's law completes its ten throws."""
    out = tmp_path_factory.mktemp("paper51")
    config = out / "grid51.toml"
    config.write_text("[controller]\nrelease_on_grid = 1\nt_r_target = 0.0\n")
    return cosim.run_experiment(config, out=out / "run", fmu=fmu_file, progress=False)


def _ran(rows):
    """The rows of throws that ran (a refused throw has no flight)."""
    return [r for r in rows if r["flight_status"] != "refused"]


def _undisturbed(scenario, controller, name):
    params = scenario.controller_parameters(PRESETS[name])
    return master.run_throw(controller, make_plant(scenario, None, None), params, t_max=2.0), params


def test_undisturbed_proposed_throw_hits_the_mark_within_5cm(controller, scenario):
    # Nothing perturbed: the only error sources are the 20 % light initial model (which the
    # estimation corrects), the belt the encoders cannot see and release only at samples (about
    # 9 mm per ms, docs/paper.md). 5 cm is a quarter of the paper's measured mean error.
    result, _ = _undisturbed(scenario, controller, "proposed")
    assert result.flight["status"] == "hit", result.flight
    assert abs(result.target_error) < 0.05


def test_simulate_throw_is_the_same_throw_in_one_call(fmu_file, controller, scenario):
    """cosim.simulate_throw (one call) gives the trace of the five-call path, bit for bit."""
    by_hand, _ = _undisturbed(scenario, controller, "proposed")
    one = cosim.simulate_throw(fmu=fmu_file)
    assert one.columns == by_hand.columns and np.array_equal(one.data, by_hand.data)
    assert one.target_error == by_hand.target_error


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
    # the command instant is the edge's sample plus the FMU's release_delay (0 <= delay < Ts)
    delay = result.column("release_delay")[edges[0]]
    assert 0.0 <= delay < 0.006
    assert result.column("time")[edges[0]] + delay == pytest.approx(result.release_time, abs=1e-12)
    assert result.column("t_release")[-1] == pytest.approx(result.column("time")[edges[0]], abs=1e-12)
    # the plant commands the release then; the object leaves its mechanical latency later
    assert result.flight["release_command_time"] == pytest.approx(result.release_time, abs=1e-12)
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


def test_proposed_controller_beats_nominal_over_the_experiment(paper_run):
    nominal = np.array([r["target_error_m"] for r in paper_run.series("nominal")])
    proposed = np.array([r["target_error_m"] for r in paper_run.series("proposed")])
    assert len(nominal) == len(proposed) == 10
    assert np.all(np.isfinite(nominal)) and np.all(np.isfinite(proposed)), "every throw must reach the mark plane"
    # "clearly smaller": at most half the nominal mean absolute error (the paper has 0.15 vs 0.29)
    assert np.mean(np.abs(proposed)) < 0.5 * np.mean(np.abs(nominal))


def test_predicted_error_at_release_is_close_to_the_measured_one(paper_run, run_51):
    # The paper's predicted and measured errors differ by up to 0.23 m (throw 5) and 0.079 m on
    # average (Table 1). Ours: within 1 cm on average over the ten throws, on the paper's 54
    # samples and on 51; the paper's law (its predictor, which leaves out the belt and the
    # solenoid's 2 ms) within the paper's own 0.079 m (measured 0.058 / 0.052 m).
    for run, name, bound in ((paper_run, "proposed", 0.01), (run_51, "proposed", 0.01), (paper_run, "paper", 0.079),
                             (run_51, "paper", 0.079)):
        rows = run.series(name)
        assert len(_ran(rows)) == 10, name
        diff = [abs(r["predicted_error_m"] - r["target_error_m"]) for r in rows]
        assert np.mean(diff) < bound, (name, np.mean(diff))


def test_the_papers_law_completes_every_throw_of_seeds_1_to_8_at_its_rule_gains(fmu_file, tmp_path):
    """The paper preset at the gains of the stated rule (docs/design.md section 3.1) completes all
    ten throws with no saturated sample on each of seeds 1-8 of the paper scenario, releasing
    early as the paper did (mean release 0.3126 s against the paper's 0.312 s); our controller
    throws all of them within 2 cm."""
    res = cosim.run_experiment(out=tmp_path / "seeds", seeds="1-8", fmu=fmu_file, progress=False)
    paper, ours = res.summary["over_seeds"]["paper"], res.summary["over_seeds"]["proposed"]
    assert (paper["completed"], paper["refused"], paper["saturated"], paper["hits"]) == (80, 0, 0, 80)
    assert abs(paper["release_mean_s"] - 0.3126) < 0.001
    assert (ours["completed"], ours["saturated"]) == (80, 0)
    assert max(abs(r["target_error_m"]) for r in res.series("proposed")) < 0.02


def test_estimates_carry_over_from_throw_to_throw(paper_run, controller, scenario):
    """Throw i + 1 of an adaptive controller starts from the final estimates of throw i: redoing
    throw 2 by hand from the final estimates in throw 1's row gives throw 2's row bit for bit,
    and starting it from the nominal estimates instead does not."""
    first, second = paper_run.series("proposed")[:2]
    carried = {f"{k}_0": first[f"final_{k}"] for k in ESTIMATES}
    plant = lambda: make_plant(scenario, scenario.experiment.seed, 1)
    redo = master.run_throw(controller, plant(), scenario.controller_parameters({"mode": 2, **carried}), record=False)
    assert redo.target_error == second["target_error_m"]
    assert all(redo.final_estimates[k] == second[f"final_{k}"] for k in ESTIMATES)
    fresh = master.run_throw(controller, plant(), scenario.controller_parameters({"mode": 2}), record=False)
    assert fresh.target_error != second["target_error_m"]


def test_rerun_with_the_same_seed_is_bit_identical_and_another_seed_differs(controller, scenario):
    params = scenario.controller_parameters(2)
    seed = scenario.experiment.seed
    a = master.run_throw(controller, make_plant(scenario, seed, 3), params).data
    b = master.run_throw(controller, make_plant(scenario, seed, 3), params).data
    assert a.shape == b.shape and np.array_equal(a, b)
    c = master.run_throw(controller, make_plant(scenario, seed + 1, 3), params).data
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_reports_are_written(paper_run, scenario):
    out = paper_run.folder
    for name in ("table1.md", "table1.csv", "summary.json", "settings.toml", "fig9.png", "results.parquet"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "run.json").read_text())["status"] == "complete"
    # one trace per throw that ran (none for a refused throw)
    n_ran = sum(len(_ran(paper_run.series(c))) for c in ("nominal", "paper", "proposed"))
    assert n_ran > 2 * scenario.experiment.n_throws
    assert len(list((out / "traces").glob("*.csv"))) == n_ran
    # the trace follows fmpy's CSV convention (quoted names, `time` first) and reads back with
    # fmpy.util.read_csv to the same numbers; its units are in the sidecar
    from fmpy.util import read_csv
    path = store.trace_path(out, "proposed", 0)
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == '"time"' and '"tau1"' in header
    fm = read_csv(path)
    back = read_trace(path)
    assert list(fm.dtype.names) == back.columns
    assert np.array_equal(np.column_stack([fm[n] for n in fm.dtype.names]), back.data)
    units = json.loads(units_path(path).read_text())
    assert units["time"] == "s" and units["tau1"] in ("N.m", "N m") and units["theta1_m"] == "rad"
    summary = json.loads((out / "summary.json").read_text())
    assert math.isfinite(summary["controllers"]["proposed"]["mean_m"])
    # settings.toml repeats the run: loading it gives the same controller table
    again = load_scenario(out / "settings.toml")
    assert again.controller == scenario.controller and again.facts == scenario.facts


def test_results_parquet_has_one_row_per_throw(paper_run):
    from cosim.store import read_parquet
    rows = read_parquet(paper_run.folder / "results.parquet")
    assert len(rows) == 30
    assert {r["controller"] for r in rows} == {"nominal", "paper", "proposed"}
    by = {(r["controller"], r["throw"]): r for r in rows}
    for r in paper_run.rows:
        stored = by[(r["controller"], r["throw"])]
        assert stored["flight_status"] == r["flight_status"]
        # a refused throw's error is NaN in both
        assert np.array_equal(stored["target_error_m"], r["target_error_m"], equal_nan=True)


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
    from cosim.controller_fmu import check_settings as check_with_fmu
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        scenario = load_scenario(path, model_description=read_model_description(str(fmu_file)))
        check_with_fmu(scenario, fmu_file)
    for w in words:
        assert w in str(info.value), str(info.value)


def test_missing_fmu_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="cosim build"):
        ControllerFMU(tmp_path / "nowhere.fmu")
    with pytest.raises(FileNotFoundError, match="cosim build"):
        cosim.simulate_throw(fmu=tmp_path / "nowhere.fmu")


def test_cli_reports_a_bad_setting_without_a_traceback(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    path = tmp_path / "bad.toml"
    path.write_text("[experiment]\nseed = -4\n")
    assert main(["throw", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "experiment.seed" in err and "-4" in err and "Traceback" not in err


def test_cli_experiment_writes_table_figure_and_traces(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path), "--seed", "5"]) == 0
    out = capsys.readouterr().out
    assert "| paper | 0.324 | -0.29 ± 0.09" in out
    for name in ("table1.md", "table1.csv", "fig9.png", "summary.json", "settings.toml", "results.parquet"):
        assert (tmp_path / name).is_file(), name
    assert sorted(p.name for p in (tmp_path / "traces").glob("*.csv")) == [
        "nominal_01.csv", "nominal_02.csv", "paper_01.csv", "paper_02.csv", "proposed_01.csv", "proposed_02.csv"]
    assert "seed = 5" in (tmp_path / "settings.toml").read_text()


def test_cli_throw_prints_the_target_error_and_writes_the_trace(tmp_path, capsys, fmu_file):
    from cosim.cli import main
    trace = tmp_path / "t.csv"
    assert main(["throw", "--controller", "nominal", "--trace", str(trace)]) == 0
    out = capsys.readouterr().out
    assert "planned release 0.324 s, actual 0.3240 s" in out and "measured" in out
    assert trace.stat().st_size > 0 and units_path(trace).is_file()


def test_cli_throw_with_the_fmi3_fmu_writes_the_same_trace_as_fmi2(tmp_path, fmu_file):
    from cosim.cli import main
    for v in (2, 3):
        assert main(["throw", "--fmi", str(v), "--trace", str(tmp_path / f"fmi{v}.csv")]) == 0
    assert (tmp_path / "fmi2.csv").read_bytes() == (tmp_path / "fmi3.csv").read_bytes()


def test_the_readme_settings_example_is_a_valid_scenario(tmp_path, fmu_file):
    # the TOML block of docs/usage.md "Settings" must load and pass the FMU's own checks
    import re
    from pathlib import Path
    from fmpy import read_model_description
    from cosim.controller_fmu import check_settings as check_with_fmu
    readme = (Path(__file__).resolve().parents[2] / "docs" / "usage.md").read_text()
    block = re.search(r"```toml\n(.*?)```", readme, re.S).group(1)
    path = tmp_path / "example.toml"
    path.write_text(block)
    scenario = load_scenario(path, model_description=read_model_description(str(fmu_file)))
    check_with_fmu(scenario, fmu_file)
    assert scenario.controller["KD1"] == 3.0 and scenario.experiment.seed == 7
    assert scenario.plant.belt_stiffness_Nm_per_rad == 300.0 and scenario.disturbance.latency_sd_s == 0.001


def test_a_failing_throw_keeps_the_throws_done_before_it(tmp_path, capsys, fmu_file, monkeypatch):
    # the fourth throw fails inside the master: the CLI reports it (exit 2) and the three throws
    # done before it are written (traces, Table 1 rows, summary), not lost; --resume completes it
    from cosim.cli import main
    real = master.run_throw
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:
            raise ControllerError("controller FMU failed at t = 0.1 s (injected)")
        return real(*args, **kwargs)

    monkeypatch.setattr(master, "run_throw", flaky)
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "nominal throw 2" in err and "injected" in err and "the 3 throws done" in err
    assert sorted(p.name for p in (tmp_path / "traces").glob("*.csv")) == ["nominal_01.csv", "paper_01.csv", "proposed_01.csv"]
    rows = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[2].split(",")[1] == "nan"
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "failed"
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path), "--resume"]) == 0
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "complete"
    assert len(list((tmp_path / "traces").glob("*.csv"))) == 6


def test_a_throw_the_controller_refuses_is_recorded_and_the_experiment_goes_on(tmp_path, capsys, fmu_file, monkeypatch):
    # e.g. carried estimates that make the next plan exceed the torque limit: the controller's
    # refusal is an outcome of that throw (a row "refused", shown in Table 1), not a fault
    from cosim.cli import main
    real = master.run_throw
    calls = {"n": 0}

    def refusing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:
            raise ThrowRefused("controller FMU: exitInitializationMode failed (injected)")
        return real(*args, **kwargs)

    monkeypatch.setattr(master, "run_throw", refusing)
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    rows = {(r["controller"], r["throw"]): r for r in read_rows(tmp_path)}
    assert rows[("paper", 1)]["flight_status"] == "refused" and "injected" in rows[("paper", 1)]["error"]
    assert math.isnan(rows[("paper", 1)]["target_error_m"]) and len(rows) == 6
    assert "| refused | refused | refused |" in (tmp_path / "table1.md").read_text()


def test_the_summary_counts_a_refused_throw_as_refused_not_completed(tmp_path, fmu_file, monkeypatch):
    # summary.json: per controller throws, completed, refused, saturated, hits; no field that
    # counts a refused throw as done
    from cosim.cli import main
    real = master.run_throw
    calls = {"n": 0}

    def refusing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:                      # the paper's second throw
            raise ThrowRefused("controller FMU: exitInitializationMode failed (injected)")
        return real(*args, **kwargs)

    monkeypatch.setattr(master, "run_throw", refusing)
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    summ = json.loads((tmp_path / "summary.json").read_text())
    paper = summ["controllers"]["paper"]
    assert (paper["throws"], paper["completed"], paper["refused"], paper["hits"]) == (2, 1, 1, 1)
    assert summ["controllers"]["nominal"]["completed"] == 2 and summ["over_seeds"]["paper"]["refused"] == 1
    assert not [k for k in json.dumps({k: v for k, v in summ.items() if k != "throws"}).split('"') if "done" in k]
    html = (tmp_path / "report.html").read_text()
    assert "<th>completed</th>" in html and "<th>refused</th>" in html


def test_series_stats_tell_completed_refused_saturated_and_hits_apart():
    from cosim.tables import series_stats
    row = dict(release_s=0.324, predicted_error_m=0.0, saturated_samples=0)
    rows = [dict(row, flight_status="hit", target_error_m=0.01), dict(row, flight_status="hit", target_error_m=-0.01,
            saturated_samples=3), dict(row, flight_status="landed", target_error_m=math.nan),
            dict(row, flight_status="refused", target_error_m=math.nan, release_s=math.nan, saturated_samples=0)]
    st = series_stats(rows)
    assert (st["throws"], st["completed"], st["refused"], st["saturated"], st["hits"]) == (4, 3, 1, 1, 2)
    assert st["mean_m"] == 0.0 and abs(st["std_m"] - 0.01414213562) < 1e-9 and st["mean_abs_m"] == 0.01


def test_an_experiment_over_seeds_is_each_seed_alone_and_its_table_is_theirs(tmp_path, fmu_file):
    # one folder, seeds 2 and 5: each seed's rows, traces and Table 1 are those of a run with that
    # seed alone; the table over the seeds is the mean and spread of their summaries
    import cosim
    multi = cosim.run_experiment(out=tmp_path / "multi", seeds="2,5", throws=2, progress=False, fmu=fmu_file)
    assert multi.seeds == [2, 5] and len(multi.rows) == 12
    singles = {s: cosim.run_experiment(out=tmp_path / f"s{s}", seed=s, throws=2, progress=False, fmu=fmu_file)
               for s in (2, 5)}
    for seed, one in singles.items():
        strip = lambda rows: [{k: v for k, v in r.items() if k != "point"} for r in rows]  # noqa: E731
        assert json.dumps(strip(multi.series("proposed", seed)), default=str) == \
            json.dumps(strip(one.series("proposed")), default=str)
        assert (tmp_path / "multi" / "seeds" / str(seed) / "table1.csv").read_text() == \
            (tmp_path / f"s{seed}" / "table1.csv").read_text()
        assert (tmp_path / "multi" / "traces" / f"seed_{seed}" / "paper_02.csv").read_bytes() == \
            (tmp_path / f"s{seed}" / "traces" / "paper_02.csv").read_bytes()
    over = multi.summary["over_seeds"]["proposed"]
    means = [singles[s].summary["controllers"]["proposed"]["mean_abs_m"] for s in (2, 5)]
    assert abs(over["mean_abs_m"] - np.mean(means)) < 1e-15
    assert abs(over["mean_abs_m_across_seeds_sd"] - np.std(means, ddof=1)) < 1e-15
    assert over["completed"] == sum(singles[s].summary["controllers"]["proposed"]["completed"] for s in (2, 5))
    assert (tmp_path / "multi" / "table1.csv").read_text() == (tmp_path / "s2" / "table1.csv").read_text()
    csv_rows = (tmp_path / "multi" / "over_seeds.csv").read_text().splitlines()
    assert len(csv_rows) == 4 and csv_rows[0].startswith("controller,seeds,throws,completed,refused,saturated")
    assert "Over the seeds" in (tmp_path / "multi" / "report.html").read_text()


def test_an_experiment_over_seeds_resumes_to_the_same_bytes(tmp_path, fmu_file):
    # a run killed after some throws (its last rows gone, run.json not complete) and resumed gives
    # the folder of an uninterrupted run
    import shutil
    import cosim
    whole = cosim.run_experiment(out=tmp_path / "a" / "run", seeds="1-2", throws=2, progress=False, fmu=fmu_file)
    cut = tmp_path / "b" / "run"          # the same folder name: the report names its folder
    shutil.copytree(whole.folder, cut)
    drop_last_rows(cut, 5)
    (cut / "run.json").write_text(json.dumps({"status": "interrupted"}))
    cosim.run_experiment(out=cut, resume=True, progress=False, fmu=fmu_file)
    for name in ("summary.json", "over_seeds.csv", "seeds.csv", "over_seeds.md", "table1.csv", "seeds/2/table1.md",
                 "report.html"):
        assert (cut / name).read_bytes() == (whole.folder / name).read_bytes(), name


@pytest.mark.parametrize("spec, words", [("1-x", ["'1-x' is not a seed"]), ("5-2", ["5-2 is empty"]),
                                         ("1,1", ["a seed repeated"]), ("0-300", ["longer than 256"])])
def test_bad_seeds_are_refused_naming_the_option(spec, words, capsys, tmp_path):
    from cosim.cli import main
    assert main(["experiment", "--seeds", spec, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--seeds" in err and all(w in err for w in words), err
    assert not (tmp_path / "x").exists()
