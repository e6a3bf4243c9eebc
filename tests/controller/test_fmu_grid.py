"""The FMU puts the planned release on the sample grid itself (release_on_grid, t_r_target), so
no master has to plan a throw a second time: the paper scenario's defaults, the paper's own 54
samples (release_on_grid = 2, t_r_target = 0.324 s), move t_t to about 0.822 s, and
release_on_grid = 1, t_r_target = 0 moves t_c onto the nearest sample (51, as cosim.trajectory
does), both without a warning; mode 2 moves t_t to the root nearest the given one; an unreachable release time is
refused naming t_r_target, with the range the plans reach."""
from __future__ import annotations

import re

import numpy as np
import pytest

from cosim import trajectory as P
from cosim.fmus import build_fmu
from fmu_helpers import Controller

TS = 0.006
PAPER_54 = {"release_on_grid": 2, "t_r_target": 0.324}
NEAREST_51 = {"release_on_grid": 1, "t_r_target": 0.0}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("extra,k", [({}, 54), (NEAREST_51, 51)], ids=["defaults", "nearest_51"])
def test_paper_throw_releases_on_the_grid_and_logs_no_warning(version, extra, k):
    """A co-simulated paper throw (cosim.master.run_throw, the plant, the scenario's parameters),
    every log category on: no message of status Warning or worse, the planned and the actual
    planned release at k Ts exactly and the actual one on the sample grid (the paper preset's
    forward search releases at samples only, within the window k - 4 .. k + 4: here two samples
    early, as in the paper); the log says where the release was put."""
    from cosim.controller_fmu import ControllerFMU
    from cosim.master import run_throw
    from cosim.scenario import load_scenario
    from plant import ArmPlant
    from cosim.presets import PRESETS
    scenario = load_scenario()
    params = {**scenario.controller_parameters(PRESETS["paper"]), **extra}
    with ControllerFMU(build_fmu(fmi_version=version)) as ctl:
        ctl.slave.setDebugLogging(True, [])
        result = run_throw(ctl, ArmPlant(scenario.plant), params)
    assert [m for m in result.log if not m.startswith("[OK]")] == []
    assert any(f"release on the sample grid (release_on_grid = {params['release_on_grid']})" in m
               for m in result.log)
    assert result.planned_release_time == pytest.approx(k * TS, abs=1e-12)
    n = result.release_time / TS
    assert abs(n - round(n)) < 1e-9 and k - 4 <= round(n) <= k + 4


def test_default_plan_moves_t_t_onto_the_papers_54_samples(fmu_file):
    """The FMU's defaults are the paper scenario's: release_on_grid = 2, t_r_target = 0.324 s,
    t_c = 0.025 s kept, t_t moved from 0.8 s to the one that gives t_r = 54 Ts."""
    with Controller(fmu_file, plan_as_given=False) as c:
        t_t, t_c, t_r, k_r = c.get("t_t_plan", "t_c_plan", "t_r_plan", "k_r_plan")
        assert (c.get("release_on_grid"), c.get("t_r_target"), c.get("t_c")) == (2, 0.324, 0.025)
    assert k_r == 54 and abs(t_r - 54 * TS) < 1e-12 and t_c == 0.025 and 0.82 < t_t < 0.823


def test_nearest_sample_moves_t_c_onto_51_samples_as_the_python_planner(fmu_file):
    with Controller(fmu_file, NEAREST_51, plan_as_given=False) as c:
        t_t, t_c, t_r, k_r = c.get("t_t_plan", "t_c_plan", "t_r_plan", "k_r_plan")
    assert k_r == 51 and abs(t_r - 51 * TS) < 1e-12 and t_t == 0.8
    assert t_c == pytest.approx(P.t_c_for_sample_grid(0.265, 0.54, Ts=TS, t_t=0.8, t_c=0.025), abs=1e-12)


def test_paper_54_samples_move_t_t_to_822_ms(fmu_file):
    with Controller(fmu_file, PAPER_54) as c:
        t_t, t_c, t_r, k_r = c.get("t_t_plan", "t_c_plan", "t_r_plan", "k_r_plan")
    assert k_r == 54 and abs(t_r - 54 * TS) < 1e-12
    assert t_c == 0.025 and 0.82 < t_t < 0.823
    # the Python planner agrees: t_t_plan gives t_r = 0.324 s with t_c = 0.025 s
    assert P.plan_throw(0.265, 0.54, t_t=t_t, t_c=0.025).t_r == pytest.approx(0.324, abs=1e-12)


def _t_r(t_t, t_c, **kw):
    return P.solve(0.265 if "x_r" not in kw else kw.pop("x_r"), kw.pop("y_r", 0.54), t_t=t_t, t_c=t_c,
                   **kw).t_r


@pytest.mark.parametrize("t_t0,t_c,k", [(0.8, 0.025, 54), (0.8, 0.025, 51), (0.9, 0.04, 60),
                                        (0.7, 0.01, 42), (1.2, 0.05, 80)])
def test_mode_2_moves_t_t_to_the_nearest_root(fmu_file, t_t0, t_c, k):
    """t_r_plan = k Ts to 1e-12 s, t_c unchanged, and no root of t_r(t_t) - k Ts (numpy scan of
    the same 2 ms grid) lies nearer to the given t_t than the chosen one by more than one step."""
    params = dict(t_t=t_t0, t_c=t_c, release_on_grid=2, t_r_target=k * TS, tau_max1=1e6, tau_max2=1e6)
    with Controller(fmu_file, params) as c:
        t_t, t_c_plan, t_r = c.get("t_t_plan", "t_c_plan", "t_r_plan")
    assert abs(t_r - k * TS) < 1e-12 and t_c_plan == t_c
    assert float(_t_r(t_t, t_c)) == pytest.approx(k * TS, abs=1e-12)
    grid = 0.2 + np.arange(2401) * 0.002
    f = _t_r(grid, t_c) - k * TS
    sign_change = np.flatnonzero(np.isfinite(f[:-1]) & np.isfinite(f[1:]) & (f[:-1] * f[1:] <= 0))
    nearest = min(abs(grid[i] - t_t0) for i in sign_change)
    assert abs(t_t - t_t0) <= nearest + 0.002 + 1e-12


def test_t_r_target_is_rounded_to_the_nearest_sample(fmu_file):
    for target, k in ((0.3245, 54), (0.3262, 54), (0.3271, 55)):
        with Controller(fmu_file, dict(release_on_grid=2, t_r_target=target)) as c:
            assert c.get("k_r_plan") == k and abs(c.get("t_r_plan") - k * TS) < 1e-12


def test_unreachable_t_r_target_is_refused_with_the_reachable_range(fmu_file):
    """Moving t_c cannot reach 0.5 s at the paper's release point: exitInitializationMode fails
    naming t_r_target and the range of t_r the feasible plans reach (equal to a numpy scan of the
    same grid to 1e-6 s); the instance stays in initialization mode, and a reachable target then
    plans (nothing set before is lost)."""
    c = Controller(fmu_file, initialize=False)
    try:
        c.slave.setupExperiment(startTime=0.0)
        c.slave.enterInitializationMode()
        c.set(dict(release_on_grid=1, t_r_target=0.5, KD1=2.5))
        assert c.status(c.slave.exitInitializationMode) == 3
        msg = c.log_text(3)
        assert "Parameter t_r_target = 0.5" in msg and "sample 83" in msg
        lo, hi = map(float, re.search(r"reach t_r in \[([\d.e-]+), ([\d.e-]+)\] s", msg).groups())
        grid = np.arange(1, 800) * (0.8 / 800)
        t_r = _t_r(0.8, grid)
        assert lo == pytest.approx(np.nanmin(t_r), abs=1e-6) and hi == pytest.approx(np.nanmax(t_r), abs=1e-6)
        c.set(dict(t_r_target=0.306))
        assert c.status(c.slave.exitInitializationMode) == 0
        assert c.get("k_r_plan") == 51 and c.get("KD1") == 2.5
    finally:
        c.close()


@pytest.mark.parametrize("grid_mode", [1, 2])
def test_a_release_point_out_of_reach_is_named_whatever_the_grid_mode(fmu_file, grid_mode):
    c = Controller(fmu_file, initialize=False)
    try:
        c.slave.setupExperiment(startTime=0.0)
        c.slave.enterInitializationMode()
        c.set(dict(release_on_grid=grid_mode, x_r=0.7, y_r=0.3))
        assert c.status(c.slave.exitInitializationMode) == 3
        assert "Parameter x_r = 0.7" in c.log_text(3) and "out of reach" in c.log_text(3)
    finally:
        c.close()


def test_release_on_grid_0_plans_as_given_and_warns_off_grid(fmu_file):
    """The paper's own planner stays selectable: t_t, t_c used as given, off-grid warning."""
    with Controller(fmu_file, dict(release_on_grid=0, t_c=0.05)) as c:
        assert c.get("t_t_plan", "t_c_plan") == [0.8, 0.05]
        assert float(_t_r(0.8, 0.05)) == pytest.approx(c.get("t_r_plan"), abs=1e-12)
        assert any("not on the sample grid" in m for s, _, m in c.messages if s == 1)


def test_a_cosim_plan_toml_gives_the_fmu_the_chosen_plan(tmp_path, fmu_file):
    """`cosim plan --write-toml` settings over the paper defaults: the FMU plans with the chosen
    t_t and t_c (release_on_grid = 0 in the file), not moved to the paper's t_r_target."""
    from cosim.maps import write_toml
    from cosim.scenario import load_scenario
    plan = P.plan_on_grid(0.25, 0.55, Ts=TS, t_t=0.8, t_c=0.03)
    write_toml(tmp_path / "choice.toml", plan, Ts=TS)
    params = load_scenario(tmp_path / "choice.toml").controller_parameters(2)
    with Controller(fmu_file, params, plan_as_given=False) as c:
        assert c.get("t_t_plan", "t_c_plan") == [plan.t_t, plan.t_c]
        assert c.get("t_r_plan") == pytest.approx(plan.t_r, abs=1e-12)
