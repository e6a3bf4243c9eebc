"""The controller FMU's planner (C, controller_fmu_src/planner.c) equals cosim.trajectory.

Both implement docs/design.md section 2; the FMU computes its plan at exitInitializationMode and
exposes it as calculated parameters.  For 300 random feasible settings (release point, mark,
t_t, t_c, initial angles, T_dec) the planned t_r, t_f, release angles and rates, stage times and
the number of valid roots must agree to 1e-9 (absolute, in s, rad, rad/s)."""
from __future__ import annotations

import shutil
import tempfile

import numpy as np
import pytest

from cosim import trajectory as P

N_SETTINGS = 300
TOL = 1e-9
# cosim.trajectory's default nominal model (P.NOMINAL_PHI) as the FMU's initial estimates, so both
# check the torque of the same model
NOMINAL_FMU = dict(zip(("phi1_M12_0", "phi1_M11_0", "phi1_Mg1_0", "phi1_D1_0", "phi1_F1_0",
                        "phi2_M22_0", "phi2_Mg2_0", "phi2_D2_0", "phi2_F2_0"), P.NOMINAL_PHI),
                   phi2_M12_0=P.NOMINAL_PHI[0])


@pytest.fixture(scope="module")
def fmu(request):
    """The FMU from the session fixture `fmu_file` (tests/conftest.py); skip only if it cannot
    be built, with the builder's reason."""
    try:
        path = request.getfixturevalue("fmu_file")
    except pytest.FixtureLookupError:
        from cosim.fmus import build_fmu  # no conftest fixture: build it here
        path = build_fmu()
    except Exception as exc:                    # the builder failed (no compiler, ...)
        pytest.skip(f"controller FMU could not be built: {type(exc).__name__}: {exc}")
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    unzip = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="planner_fmu_"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="planner_test")
    slave.instantiate()
    yield slave, vr, types
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)


def fmu_plan(fmu, params: dict) -> dict:
    slave, vr, types = fmu
    slave.reset()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    params = {"release_on_grid": 0, **params}   # plan with t_t, t_c as given unless told otherwise
    reals = [n for n in params if types[n] == "Real"]
    ints = [n for n in params if types[n] == "Integer"]
    slave.setReal([vr[n] for n in reals], [float(params[n]) for n in reals])
    slave.setInteger([vr[n] for n in ints], [int(params[n]) for n in ints])
    slave.exitInitializationMode()
    out_r = ["t_r_plan", "t_f_plan", "theta1_r", "theta2_r", "omega1_r", "omega2_r", "t_S1", "t_S2",
             "t_start1", "t_start2", "tau_plan_max1", "tau_plan_max2", "t_t_plan", "t_c_plan"]
    res = dict(zip(out_r, slave.getReal([vr[n] for n in out_r])))
    n_sol = "n_solutions"
    res[n_sol] = (slave.getInteger([vr[n_sol]])[0] if types[n_sol] == "Integer"
                  else slave.getReal([vr[n_sol]])[0])
    slave.terminate()
    return res


def random_settings(n, seed=11):
    rng = np.random.default_rng(seed)
    N = 40 * n
    kw = dict(x_r=rng.uniform(-0.61, 0.61, N), y_r=rng.uniform(0.0, 0.61, N),
              x_e=rng.uniform(-2.5, -1.5, N), y_e=rng.uniform(0.2, 0.8, N),
              t_t=rng.uniform(0.6, 1.0, N), t_c=rng.uniform(0.002, 0.08, N),
              theta0=np.stack([rng.uniform(-0.3, 0.3, N), rng.uniform(-0.3, 0.3, N)], -1),
              T_dec=np.where(rng.random(N) < 0.5, 0.0, rng.uniform(0.05, 0.3, N)))
    b = P.solve(**kw)
    idx = np.flatnonzero(b.status == P.STATUS_OK)[:n]
    assert len(idx) == n
    return [{k: (v[i] if k != "theta0" else tuple(v[i])) for k, v in kw.items()} for i in idx]


def test_fmu_plan_equals_python_plan_for_300_random_feasible_settings(fmu):
    """t_r, t_f, theta_r, omega_r, t_S1, t_S2, t_start and n_solutions of the FMU equal
    cosim.trajectory.plan_throw's to 1e-9 for 300 random feasible settings (tau_max set to 1e6 N m
    so that the FMU's torque check at initialisation never rejects a plan)."""
    worst = 0.0
    for s in random_settings(N_SETTINGS):
        p = P.plan_throw(s["x_r"], s["y_r"], x_e=s["x_e"], y_e=s["y_e"], t_t=s["t_t"],
                         t_c=s["t_c"], theta0=s["theta0"], T_dec=s["T_dec"])
        params = dict(x_r=s["x_r"], y_r=s["y_r"], x_e=s["x_e"], y_e=s["y_e"], t_t=s["t_t"],
                      t_c=s["t_c"], l1=0.304, l2=0.304, g=9.81, theta1_0=s["theta0"][0],
                      theta2_0=s["theta0"][1], T_dec=s["T_dec"], Ts=0.006,
                      tau_max1=1e6, tau_max2=1e6)
        f = fmu_plan(fmu, params)
        pairs = [("t_r_plan", p.t_r), ("t_f_plan", p.t_f), ("theta1_r", p.theta_r[0]),
                 ("theta2_r", p.theta_r[1]), ("omega1_r", p.omega_r[0]), ("omega2_r", p.omega_r[1]),
                 ("t_S1", p.t_S1), ("t_S2", p.t_S2), ("t_start1", p.t_start[0]),
                 ("t_start2", p.t_start[1])]
        for name, py in pairs:
            assert abs(f[name] - py) < TOL, (name, f[name], py, s)
            worst = max(worst, abs(f[name] - py))
        assert int(f["n_solutions"]) == p.n_solutions, (f["n_solutions"], p.n_solutions, s)
    print(f"worst |FMU - Python| over {N_SETTINGS} settings: {worst:.2e}")


def test_fmu_planned_torque_equals_python_on_the_same_grid(fmu):
    """Paper point, t_t = 0.8 s, t_c = 0.05 s: the FMU's tau_plan_max (samples and midpoints,
    nominal model = cosim.trajectory.NOMINAL_PHI as initial estimates) equals Plan.tau_max to 1e-9 N m."""
    p = P.plan_throw(0.265, 0.54, t_t=0.8, t_c=0.05)
    f = fmu_plan(fmu, dict(x_r=0.265, y_r=0.54, t_t=0.8, t_c=0.05, tau_max1=1e6, tau_max2=1e6, **NOMINAL_FMU))
    assert f["tau_plan_max1"] == pytest.approx(p.tau_max[0], abs=1e-9)
    assert f["tau_plan_max2"] == pytest.approx(p.tau_max[1], abs=1e-9)


def test_fmu_torque_check_resolves_a_stage_shorter_than_a_sample(fmu):
    """At p_r = [0.4432, 0.2] m (t_t = 0.8 s, t_c = 0.05 s) joint 2 accelerates for 0.7 ms, well
    under Ts: the peak torque lies between the Ts/2 grid points. The FMU checks each stage's own
    nodes too, so its tau_plan_max equals the planner's (FMU-equivalent) value, which a grid
    resolving every stage with 100 points confirms to 0.1 %."""
    x_r, y_r = 0.4432160804020101, 0.2
    p = P.plan_throw(x_r, y_r, t_t=0.8, t_c=0.05)
    assert min(p.T_acc) < 0.006 / 2
    batch = P.solve(np.array([x_r]), np.array([y_r]), t_t=0.8, t_c=0.05)
    fine = P.batch_max_torque(batch, n_nodes=400)[0]
    f = fmu_plan(fmu, dict(x_r=x_r, y_r=y_r, t_t=0.8, t_c=0.05, tau_max1=1e9, tau_max2=1e9, **NOMINAL_FMU))
    assert f["tau_plan_max1"] == pytest.approx(p.tau_max[0], rel=1e-9)
    assert f["tau_plan_max2"] == pytest.approx(p.tau_max[1], rel=1e-9)
    np.testing.assert_allclose([f["tau_plan_max1"], f["tau_plan_max2"]], fine, rtol=1e-3)


def test_fmu_release_on_grid_moves_t_c_as_the_python_planner_for_300_random_feasible_settings(fmu):
    """release_on_grid = 1, t_r_target = 0: the FMU's t_c_plan equals
    cosim.trajectory.t_c_for_sample_grid's t_c to 1e-12 s (both scan t_t i / 800 and refine the
    sign change nearest the given t_c), its t_r_plan is a whole number of samples to 1e-12 s and
    t_t is untouched; where Python finds no t_c, the FMU refuses naming t_c."""
    worst, refused = 0.0, 0
    for s in random_settings(N_SETTINGS, seed=12):
        kw = dict(x_e=s["x_e"], y_e=s["y_e"], t_t=s["t_t"], t_c=s["t_c"], theta0=s["theta0"], T_dec=s["T_dec"])
        try:
            t_c_py = P.t_c_for_sample_grid(s["x_r"], s["y_r"], Ts=0.006, **kw)
        except ValueError:
            t_c_py = None
        params = dict(x_r=s["x_r"], y_r=s["y_r"], x_e=s["x_e"], y_e=s["y_e"], t_t=s["t_t"], t_c=s["t_c"],
                      theta1_0=s["theta0"][0], theta2_0=s["theta0"][1], T_dec=s["T_dec"],
                      tau_max1=1e6, tau_max2=1e6, release_on_grid=1, t_r_target=0.0)
        if t_c_py is None:
            refused += 1
            with pytest.raises(Exception):
                fmu_plan(fmu, params)
            continue
        f = fmu_plan(fmu, params)
        assert abs(f["t_c_plan"] - t_c_py) < 1e-12, (f["t_c_plan"], t_c_py, s)
        k = round(f["t_r_plan"] / 0.006)
        assert abs(f["t_r_plan"] - k * 0.006) < 1e-12 and f["t_t_plan"] == s["t_t"]
        worst = max(worst, abs(f["t_c_plan"] - t_c_py))
    assert refused < N_SETTINGS // 2
    print(f"worst |t_c FMU - Python| over {N_SETTINGS} settings: {worst:.2e}; {refused} without a t_c")
