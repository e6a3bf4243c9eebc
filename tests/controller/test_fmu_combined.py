"""The robust adaptation and the release extensions together (docs/design.md sections 6.5 and
7.4): the normalised step that keeps the inertia estimates physical within a throw, the belt
observer's rigid model (observer_model) and its nominal fallback when carried estimates cannot
carry it, on the co-simulated plant and on the rigid arm of fmu_helpers."""
from __future__ import annotations

import numpy as np
import pytest

import plant
from cosim import master
from cosim.scenario import load_scenario
from cosim.controller_fmu import ControllerFMU
from cosim.tasks import make_plant
from fmu_helpers import ESTIMATES, TRUE_PHI, Controller, init_error

# the paper robot's M22 (link 2 and the rotor of motor 2, 0.051 kg m^2); the nominal model is 20 % light
M22_TRUE = plant.rigid_parameters(plant.PlantConfig())["M22"]
M22_NOMINAL = 0.8 * M22_TRUE


def carried(fmu, scenario, controller: dict, n: int, seed: int = 1):
    """n proposed throws with the estimates carried (the experiment's disturbance)."""
    params = scenario.controller_parameters({"mode": 2, **controller})
    out = []
    with ControllerFMU(fmu) as c:
        for i in range(n):
            r = master.run_throw(c, make_plant(scenario, seed, i), params)
            out.append(r)
            params.update({f"{k}_0": v for k, v in r.final_estimates.items()})
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_the_m22_estimate_stays_physical_within_the_first_throws(fmu_file, seed):
    """The paper robot, the FMU's defaults (adapt_nu = 16: the model torque moves by at most
    1/16 of the PD torque per sample, i.e. over about 0.1 s, the settling time of the PD loop):
    in every sample of the first three carried throws the M22 estimate lies between the nominal
    0.041 and 1.2 x the true 0.051 kg m^2 (measured 0.041 .. 0.056). With the step of
    adapt_nu = 1 (one sample, 6 ms) the update overshoots within the first throw: M22 falls below
    half the truth (measured 0.018; on 51 samples to its bound 0.0105), and with it the belt
    observer's link inertia M22 - rotor2_inertia."""
    sc = load_scenario()
    for r in carried(fmu_file, sc, {}, 3, seed):
        m22 = r.column("phi2_M22")
        assert m22.min() >= M22_NOMINAL * (1 - 1e-9) and m22.max() <= 1.2 * M22_TRUE
    fast = carried(fmu_file, sc, {"adapt_nu": 1.0}, 1, seed)[0]
    assert fast.column("phi2_M22").min() < 0.5 * M22_TRUE


# estimates carried from throw 2 of the robustness map's point belt 2500 N m/rad, 10 g, model
# x0.75, PD x1, far mark, with the FMU of adapt_nu = 1: M22 near its bound, M12 large, so the
# link mass matrix of the belt observer is not positive definite at a stretched elbow
CARRIED_2500 = {"phi1_M12_0": 0.01013688, "phi1_M11_0": 0.1696093609813332, "phi2_M12_0": 0.04583903165898935,
                "phi2_M22_0": 0.013765073730970958}


def test_carried_estimates_that_cannot_carry_the_observer_start_it_on_the_nominal_model(fmu_file):
    """Before: such a throw was refused naming belt_stiffness (the substep count of the flexible
    model with the carried estimates), so the map recorded 26 refused proposed throws. Now the
    throw starts, one warning says the observer uses the nominal model for this throw, and the
    observer runs (its link angle differs from the motor encoder's by the belt twist)."""
    sc = load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": 2500.0}, "nominal_model": {"scale": 0.75},
                                  "scenario": {"mark_x_m": -2.5, "mark_y_m": 0.3},
                                  "controller": {"x_r": 0.2395, "y_r": 0.5381}})
    params = sc.controller_parameters({"mode": 2, **CARRIED_2500})
    with Controller(fmu_file, params, plan_as_given=False) as c:
        log = c.log_text()
        assert "it uses the nominal model for this throw" in log
        for k in range(30):
            c.step([c.get("qd1"), c.get("qd2") + 0.01, c.get("qd1_dot"), c.get("qd2_dot")])
        assert abs(c.get("theta2_obs") - c.get("qd2") - 0.01) > 1e-4
        assert "belt observer stops" not in c.log_text()
    with ControllerFMU(fmu_file) as ctl:
        r = master.run_throw(ctl, make_plant(sc, 1, 2), params)
    assert r.flight["status"] == "hit" and abs(r.target_error) < 0.1


def test_a_nominal_model_that_cannot_carry_the_observer_is_not_refused_but_named(fmu_file):
    """When the nominal model itself leaves the observer no link inertia the throw is not refused
    (no controller needs the observer to control): the observer is off for the throw, with one
    warning naming rotor2_inertia; carried estimates the observer cannot carry fall back to the
    nominal model."""
    base = load_scenario().controller_parameters({"mode": 2})
    for mode in (0, 2):
        assert init_error(fmu_file, {**base, "mode": mode, "rotor2_inertia": 0.045}) == ""
        with Controller(fmu_file, {**base, "mode": mode, "rotor2_inertia": 0.045}, plan_as_given=False) as c:
            warned = [m for s, cat, m in c.messages if "belt observer cannot model this robot" in m]
            assert len(warned) == 1 and "Parameter rotor2_inertia = 0.045" in warned[0] and c.get("trust_flags") & 32
    # the paper robot with the estimates of CARRIED_2500: the nominal model carries it
    with Controller(fmu_file, {**base, **CARRIED_2500}, plan_as_given=False) as c:
        assert "it uses the nominal model for this throw" in c.log_text()
        assert c.log_text(min_status=3) == ""


def observer_trace(fmu, params, n=45):
    """The observer's link-2 rate over n samples of the rigid arm fed the reference plus an offset
    (the estimates move: the arm lags the 20 % light model's feed-forward)."""
    with Controller(fmu, params) as c:
        out = []
        for k in range(n):
            c.step([c.get("qd1") - 0.01, c.get("qd2") - 0.02, c.get("qd1_dot") - 0.2, c.get("qd2_dot") - 0.3])
            out.append((c.get("omega2_obs"), c.get("phi2_M22")))
    return np.array(out)


def test_observer_model_selects_the_rigid_model_of_the_propagation(fmu_file):
    """observer_model = 1 (the start estimates, held) and 2 (the nominal model) propagate the same
    model when the nominal model is the start (phi*_nom = 0 takes phi*_0), and differ from 0 (the
    current estimates) once the estimates move; with another nominal model 2 differs from 1."""
    start = {n + "_0": v for n, v in zip(ESTIMATES, (0.8 * TRUE_PHI).ravel())}
    runs = {m: observer_trace(fmu_file, dict(start, observer_model=m)) for m in (0, 1, 2)}
    assert np.ptp(runs[0][:, 1]) > 1e-3                       # the estimates moved
    assert np.array_equal(runs[1][:, 0], runs[2][:, 0])
    assert np.max(np.abs(runs[0][:, 0] - runs[1][:, 0])) > 1e-6
    other = dict(start, observer_model=2, phi2_M22_nom=1.2 * TRUE_PHI[1, 1])
    assert np.max(np.abs(observer_trace(fmu_file, other)[:, 0] - runs[1][:, 0])) > 1e-6


def innovation_rms(fmu, belt: float, model_belt: float, throws: int = 3) -> float:
    """RMS of obs_innovation from sample 10 to the release over `throws` nominal throws (mode 0:
    the control does not depend on the observer) of a plant with `belt`, observer with model_belt."""
    sc = load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": belt},
                                  "controller": {"belt_stiffness": model_belt}})
    params = sc.controller_parameters({"mode": 0})
    values = []
    with ControllerFMU(fmu) as c:
        for i in range(throws):
            r = master.run_throw(c, make_plant(sc, 1, i), params)
            k = int(np.flatnonzero(r.column("release"))[0])
            values.append(r.column("obs_innovation")[10:k + 1])
    return float(np.sqrt(np.mean(np.concatenate(values) ** 2)))


@pytest.mark.parametrize("belt", [80.0, 400.0])
def test_the_observer_innovation_is_smallest_with_the_plants_belt(fmu_file, belt):
    """obs_innovation measures how well the observer's model explains the motor encoders: over
    three nominal throws it is smallest when belt_stiffness is the plant's belt, at least 20 %
    below its value with half or twice the stiffness (measured 0.0146 against 0.0269 and 0.0223
    on 80 N m/rad, 0.0124 against 0.0234 and 0.0183 on 400), so a user can find the belt by a
    scan of belt_stiffness (docs/design.md section 6.3)."""
    right = innovation_rms(fmu_file, belt, belt)
    assert right < 0.8 * min(innovation_rms(fmu_file, belt, 0.5 * belt), innovation_rms(fmu_file, belt, 2.0 * belt))
    assert 0.0 < right < 0.05
