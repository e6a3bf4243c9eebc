"""Campaigns (cosim.campaign): the same rows on 1 worker, 2 workers and a Dask cluster; an
interrupted campaign resumes to the same rows; a malformed [campaign] is refused before any throw."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import cosim.api as api
from cosim import campaign
from cosim.store import read_parquet, row_count
from cosim.scenario import SettingsError
from cosim.campaign_file import load_campaign, parse_campaign, point_seed

ROOT = Path(__file__).resolve().parents[2]
GRID = """
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = 2
seed = 7
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [300.0, 500.0]
"nominal_model.scale" = [0.7, 0.9]
"""


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("campaign") / "grid.toml"
    path.write_text(GRID)
    return path


@pytest.fixture(scope="module")
def one_worker(grid_file, fmu_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("w1") / "out"
    return api.run_campaign(grid_file, out=out, workers=1, progress=False, fmu=fmu_file)


def _strip(rows):
    """The rows in a canonical order and form (NaN compares equal to NaN here, as in the file)."""
    return json.dumps(sorted(rows, key=lambda r: (r["point"], r["controller"], r["throw"])), sort_keys=True)


def test_a_grid_campaign_has_one_row_per_throw_with_the_varied_keys_as_columns(one_worker):
    rows = read_parquet(one_worker.folder / "results.parquet")
    assert len(rows) == 4 * 2 * 2
    assert {(r["plant.belt_stiffness_Nm_per_rad"], r["nominal_model.scale"]) for r in rows} == \
        {(300.0, 0.7), (300.0, 0.9), (500.0, 0.7), (500.0, 0.9)}
    for key in ("controller", "point", "throw", "seed", "planned_release_s", "release_s", "predicted_error_m",
                "target_error_m", "hit", "saturated_samples", "final_phi2_M22"):
        assert key in rows[0], key
    # each point its own seed, the same for both controllers (paired comparison)
    seeds = {}
    for r in rows:
        seeds.setdefault(r["point"], set()).add(r["seed"])
    assert all(len(s) == 1 for s in seeds.values()) and len({s.pop() for s in seeds.values()}) == 4
    assert json.loads((one_worker.folder / "run.json").read_text())["status"] == "complete"
    assert "[campaign.grid]" in (one_worker.folder / "campaign.toml").read_text()


def test_the_summary_is_the_statistics_of_the_rows(one_worker):
    rows = read_parquet(one_worker.folder / "results.parquet")
    for s in one_worker.summary:
        e = np.array([r["target_error_m"] for r in rows if r["point"] == s["point"] and r["controller"] == s["controller"]])
        assert s["throws"] == len(e) == 2
        assert s["mean_m"] == pytest.approx(e.mean(), abs=1e-15)
        assert s["std_m"] == pytest.approx(e.std(ddof=1), abs=1e-15)
        assert s["share_within_5cm"] == np.mean(np.abs(e) <= 0.05)
    text = (one_worker.folder / "summary.csv").read_text().splitlines()
    assert text[0].startswith("point,controller,plant.belt_stiffness_Nm_per_rad,nominal_model.scale,")
    assert len(text) == 1 + 8
    for name in ("mean_abs_m.png", "share_within_5cm.png"):
        assert (one_worker.folder / "figures" / name).stat().st_size > 10_000


def test_two_workers_give_the_same_rows_as_one(grid_file, fmu_file, one_worker, tmp_path):
    two = api.run_campaign(grid_file, out=tmp_path / "out", workers=2, progress=False, fmu=fmu_file)
    assert _strip(read_parquet(two.folder / "results.parquet")) == _strip(read_parquet(one_worker.folder / "results.parquet"))


def test_a_dask_cluster_gives_the_same_rows_as_one_worker(grid_file, fmu_file, one_worker, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = api.run_campaign(grid_file, out=tmp_path / "out", scheduler=cluster.scheduler_address,
                               progress=False, fmu=fmu_file)
    assert _strip(read_parquet(res.folder / "results.parquet")) == _strip(read_parquet(one_worker.folder / "results.parquet"))


def _cli(args, tmp):
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _rows(out: Path) -> int:
    return row_count(out)


@pytest.mark.parametrize("how", ["sigterm", "dead worker"])
def test_an_interrupted_campaign_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path, fmu_file, how):
    path = tmp_path / "c.toml"
    # 12 a series (96 throws): enough left for the workers after the first ones the client
    # throws while they start
    path.write_text(GRID.replace("throws_per_point = 2", "throws_per_point = 12"))
    whole = api.run_campaign(path, out=tmp_path / "whole", workers=1, progress=False, fmu=fmu_file)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "cut"
    proc = _cli(["campaign", "--config", str(path), "--out", str(out), "--workers", "2", "--no-progress"], tmp)
    t0 = time.monotonic()
    while _rows(out) < 6 and time.monotonic() - t0 < 120 and proc.poll() is None:
        time.sleep(0.02)
    if how == "sigterm":
        proc.send_signal(signal.SIGTERM)
    else:   # a worker process dies (SIGKILL): the client notices, keeps the rows, exits with an error
        import psutil

        def leaf_workers():
            # the workers are the leaf processes (a forkserver or spawn parent, and the resource
            # tracker, are not workers); the first throws may run in the client while they start
            found = []
            for c in psutil.Process(proc.pid).children(recursive=True):
                try:
                    if not c.children() and "resource_tracker" not in " ".join(c.cmdline()):
                        found.append(c)
                except psutil.NoSuchProcess:
                    pass
            return found
        while len(workers := leaf_workers()) < 2 and time.monotonic() - t0 < 120 and proc.poll() is None:
            time.sleep(0.02)
        assert len(workers) == 2, [c.cmdline() for c in workers]
        workers[-1].kill()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == (143 if how == "sigterm" else 2), err
    done = _rows(out)
    assert 6 <= done < 96, done
    assert json.loads((out / "run.json").read_text())["status"] in ("interrupted", "failed")
    assert "--resume" in err and "Traceback" not in err
    proc = _cli(["campaign", "--config", str(path), "--out", str(out), "--workers", "2", "--no-progress", "--resume"], tmp)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert _strip(read_parquet(out / "results.parquet")) == _strip(read_parquet(whole.folder / "results.parquet"))
    assert (out / "summary.csv").read_bytes() == (whole.folder / "summary.csv").read_bytes()
    assert list(tmp.iterdir()) == [], "temporary folders removed"


@pytest.mark.parametrize("campaign_table, words", [
    ('[campaign]\nthrow_per_point = 3\n[campaign.grid]\n"plant.object_mass_kg" = [0.01]\n', ["throw_per_point", "[campaign]"]),
    ('[campaign]\n[campaign.grid]\n"plant.object_mass_kg" = []\n', ["plant.object_mass_kg", "non-empty list"]),
    ('[campaign]\ncontrollers = []\n[campaign.grid]\n"plant.object_mass_kg" = [0.01]\n', ["controllers", "non-empty"]),
    ('[campaign]\ncontrollers = ["mine"]\n[campaign.grid]\n"plant.object_mass_kg" = [0.01]\n', ["unknown controller 'mine'"]),
    ('[campaign]\n[campaign.sample]\nn = 5\n"plant.object_mass_kg" = {dist = "gauss", mean = 0.01, sd = 0.001}\n',
     ["plant.object_mass_kg", "unknown distribution 'gauss'"]),
    ('[campaign]\n[campaign.sample]\nn = 5\n"plant.object_mass_kg" = {dist = "uniform", low = 0.02}\n',
     ["plant.object_mass_kg", "missing high"]),
    ('[campaign]\n[campaign.grid]\n"plant.bogus" = [1.0]\n', ["point 0", "unknown key 'bogus'"]),
    ('[campaign]\n[campaign.grid]\n"weather.wind" = [1.0]\n', ["weather.wind", "unknown table [weather]"]),
    ('[campaign]\n[campaign.grid]\n"plant.object_mass_kg" = [0.01, -1.0]\n', ["point 1", "object_mass_kg"]),
    ('[campaign]\n', ["exactly one of [campaign.grid] and [campaign.sample]"]),
])
def test_a_malformed_campaign_is_refused_before_any_throw_naming_the_key(tmp_path, fmu_file, monkeypatch,
                                                                          campaign_table, words):
    from cosim import executor
    monkeypatch.setattr(executor, "execute", lambda *a, **k: pytest.fail("a throw ran"))
    path = tmp_path / "bad.toml"
    path.write_text(campaign_table)
    with pytest.raises((SettingsError, ValueError)) as info:
        api.run_campaign(path, out=tmp_path / "out", workers=1, progress=False, fmu=fmu_file)
    for w in words:
        assert w in str(info.value), str(info.value)
    assert not (tmp_path / "out").exists()


def test_monte_carlo_points_are_drawn_from_the_campaign_seed():
    table = {"seed": 3, "sample": {"n": 50, "plant.object_mass_kg": {"dist": "uniform", "low": 0.01, "high": 0.1},
                                   "plant.belt_stiffness_Nm_per_rad": {"dist": "loguniform", "low": 100.0, "high": 1000.0},
                                   "controller.KD2": {"dist": "choice", "values": [1.0, 2.0]}}}
    errors = []
    a, b = parse_campaign(table, errors), parse_campaign(dict(table), errors)
    assert not errors and a.points == b.points and len(a.points) == 50
    m = np.array([p["plant.object_mass_kg"] for p in a.points])
    k = np.array([p["plant.belt_stiffness_Nm_per_rad"] for p in a.points])
    assert m.min() >= 0.01 and m.max() <= 0.1 and k.min() >= 100 and k.max() <= 1000
    assert {p["controller.KD2"] for p in a.points} == {1.0, 2.0}
    other = parse_campaign({**table, "seed": 4}, errors)
    assert other.points != a.points
    assert point_seed(3, 0) != point_seed(3, 1) == point_seed(3, 1)


def test_the_example_campaign_file_of_the_readme_is_valid(fmu_file):
    """examples/campaign_belt_payload.toml loads with every point checked (not run here)."""
    spec, base, per_point = load_campaign(ROOT / "examples" / "campaign_belt_payload.toml", fmu_file)
    assert len(spec.points) == 15 and spec.controllers == ["nominal", "proposed"] and spec.n_throws == 150
    assert {p["plant.object_mass_kg"] for p in spec.points} == {0.01, 0.03, 0.06}
