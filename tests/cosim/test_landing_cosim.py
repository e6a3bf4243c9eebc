"""The landing feedback in the master (docs/design.md sections 1 and 10): the rows, the carried
state, the experiment and its tables, `cosim throw --throws`, and the goals on robots whose hidden
facts differ from the FMU's (air drag on; a solenoid 3 ms slower than the FMU is told), which
these tests print.

tests/cosim/data/table1_seed1_nominal_paper.csv holds the nominal and paper columns of the paper
experiment's table1.csv (seed 1) as the project wrote them before the landing feedback; they must
stay the same bytes.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from cosim.presets import PRESETS
from cosim.scenario import load_scenario
from cosim.tasks import (LANDING_COLUMNS, FmuRef, Series, ThrowTask, carried_estimates, refused_row, run_task)

DATA = Path(__file__).resolve().parent / "data"
DRAG = {"plant": {"air_drag": True}}
SLOW_SOLENOID = {"disturbance": {"latency_mean_s": 0.005}}   # the FMU is told release_latency 2 ms


def proposed_series(fmu_file, overrides: dict, seed: int, n: int = 10, preset: str = "proposed") -> list[dict]:
    """The rows of n carried throws (tasks, as the experiment runs them) on the scenario with
    `overrides`, seed `seed`."""
    settings = load_scenario(overrides={**overrides, "experiment": {"seed": seed}}).tables()
    series = Series(point=0, controller=preset, preset=dict(PRESETS[preset]), seed=seed, n_throws=n)
    ref = FmuRef.of(fmu_file)
    rows, carried = [], {}
    for i in range(n):
        res = run_task(ThrowTask(settings, series, i, carried, ref, 2.0))
        rows.append(res.row)
        carried = carried_estimates(series, res.row)
    return rows


def test_a_row_has_the_landing_columns_and_carries_the_learnt_state(fmu_file):
    """Every row has the landing columns (predicted_sd_m, trust_flags, landing_bias_m, ...); the
    next throw starts from the row's landing state (landing_*_0) with the estimates; the nominal
    compensator carries the landing state only; a refused throw passes on what it was given."""
    rows = proposed_series(fmu_file, {}, 1, n=3)
    assert set(LANDING_COLUMNS.values()) <= set(rows[0])
    assert [r["landing_count"] for r in rows] == [1, 2, 3] and all(r["landing_updated"] for r in rows)
    for r in rows:
        assert r["landing_residual_m"] == r["target_error_m"] - r["predicted_error_m"]
        assert r["predicted_sd_m"] > 0 and isinstance(r["trust_flags"], int)
    s = Series(0, "proposed", dict(PRESETS["proposed"]), 1, 3)
    nxt = carried_estimates(s, rows[1])
    assert nxt["landing_bias_0"] == rows[1]["landing_bias_m"] and nxt["landing_count_0"] == 2
    assert nxt["landing_contradicted_0"] is False and "phi1_M11_0" in nxt
    nominal = carried_estimates(Series(0, "nominal", dict(PRESETS["nominal"]), 1, 3), rows[1])
    assert "phi1_M11_0" not in nominal and nominal["landing_bias_sd_0"] == rows[1]["landing_bias_sd_m"]
    task = ThrowTask({}, s, 2, nxt, FmuRef.of(fmu_file), 2.0)
    refused = refused_row(task, "refused")
    assert carried_estimates(s, refused) == nxt


def test_the_experiment_keeps_the_nominal_and_paper_columns_and_shows_the_trust(tmp_path, fmu_file):
    """table1.csv of the paper experiment (seed 1): the nominal and paper columns are the bytes
    written before the landing feedback; the proposed controller's trust follows in three new
    columns; the report shows the trust section and each throw's flags."""
    from cosim import api
    res = api.run_experiment(out=tmp_path / "exp", progress=False)
    text = (tmp_path / "exp" / "table1.csv").read_text()
    got = list(csv.DictReader(io.StringIO(text)))
    want = list(csv.DictReader((DATA / "table1_seed1_nominal_paper.csv").open()))
    assert [{k: r[k] for k in want[0]} for r in got] == want
    assert list(got[0])[-3:] == ["proposed_predicted_sd_m", "proposed_trust_flags", "proposed_landing_bias_m"]
    pro = res.series("proposed")
    assert [r["landing_count"] for r in pro] == list(range(1, 11))
    assert all(r["landing_bias_m"] == 0.0 for r in res.series("nominal") + res.series("paper"))
    page = (tmp_path / "exp" / "report.html").read_text()
    assert 'id="trust"' in page and 'id="trust-throws"' in page and "landing bias not converged" in page
    assert "+0.000 (sd 0.0" in (tmp_path / "exp" / "table1.md").read_text()


def _late(rows) -> float:
    return float(np.mean([abs(r["target_error_m"]) for r in rows[5:10]]))


@pytest.mark.parametrize("name, overrides", [("air drag", DRAG), ("solenoid 3 ms slower", SLOW_SOLENOID)])
def test_goal_the_proposed_controller_learns_what_no_model_in_the_fmu_represents(fmu_file, name, overrides, capsys):
    """Air drag on (every open-loop throw lands about +3.6 cm off), or the solenoid 3 ms slower
    than the FMU is told (+3.3 cm): the proposed controller's mean |e| over throws 6-10 is at most
    1 cm, seeds 1, 2 and 3; the same throws without the landing feedback stay above 2.5 cm."""
    for seed in (1, 2, 3):
        rows = proposed_series(fmu_file, overrides, seed)
        late = _late(rows)
        with capsys.disabled():
            print(f"\n  goal, {name}, seed {seed}: mean |e| throws 1-10 "
                  f"{np.mean([abs(r['target_error_m']) for r in rows]) * 1e3:.1f} mm, throws 6-10 {late * 1e3:.1f} mm")
        assert late <= 0.01
    assert _late(_open_loop(fmu_file, overrides, 1)) > 0.025


def _open_loop(fmu_file, overrides, seed):
    """The proposed controller's throws with landing_feedback = 0 (tasks with that preset)."""
    settings = load_scenario(overrides={**overrides, "experiment": {"seed": seed}}).tables()
    series = Series(point=0, controller="proposed", preset={**PRESETS["proposed"], "landing_feedback": 0},
                    seed=seed, n_throws=10)
    ref = FmuRef.of(fmu_file)
    rows, carried = [], {}
    for i in range(10):
        res = run_task(ThrowTask(settings, series, i, carried, ref, 2.0))
        rows.append(res.row)
        carried = carried_estimates(series, res.row)
    return rows


def test_goal_the_paper_robot_loses_almost_nothing_to_the_learning(fmu_file, capsys):
    """The paper robot at the new defaults: mean |e| at most 5.5 mm on seed 1 and over seeds 1-5
    (the learning adds a little noise early; its gain is small in steady state)."""
    per_seed = []
    for seed in range(1, 6):
        rows = proposed_series(fmu_file, {}, seed)
        per_seed.append(float(np.mean([abs(r["target_error_m"]) for r in rows])))
    with capsys.disabled():
        print("\n  goal, paper robot: mean |e| per seed " + " ".join(f"{m * 1e3:.2f}" for m in per_seed)
              + f" mm, over seeds 1-5 {np.mean(per_seed) * 1e3:.2f} mm")
    assert per_seed[0] <= 0.0055 and np.mean(per_seed) <= 0.0055


def test_cosim_throw_runs_a_carried_series_and_prints_each_throw(capsys):
    """`cosim throw --throws 4 --throw-index 0` prints one line per throw with the learnt bias,
    the landing count rising, and refuses --throws 0 naming the option and its range."""
    from cosim.cli import main
    assert main(["throw", "--throws", "4", "--throw-index", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    lines = [ln.split() for ln in out if ln.strip()[:1].isdigit()]
    assert [int(x[0]) for x in lines] == [1, 2, 3, 4]
    assert all(math.isfinite(float(x[6])) and len(x) == 8 for x in lines)
    assert main(["throw", "--throws", "0"]) == 2
    assert "--throws 0: allowed 1 to 1000" in capsys.readouterr().err
