"""Release between samples, the latency and the belt observer through the FMU on stepped traces
(docs/design.md section 6): the rigid arm of fmu_helpers (Eq. 1, exact states) and the Exudyn
plant co-simulated by cosim.master."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_helpers import ESTIMATES, TRUE_PHI, Controller, closed_loop, scenario_on_grid
from fmu_helpers import rigid_arm_rk4 as rk4
from test_fmu_release import predict
from cosim.controller_fmu import ControllerFMU
from cosim.tasks import make_plant

PAPER = {"release_subsample": 0, "release_latency": 0.0, "link_state_source": 0}
TRUE = {n + "_0": v for n, v in zip(ESTIMATES, TRUE_PHI.ravel())}
WRONG = {n + "_0": v for n, v in zip(ESTIMATES, (0.8 * TRUE_PHI).ravel())}
L1 = L2 = 0.304
G, XE, YE = 9.81, -2.0, 0.5


@pytest.fixture(scope="module")
def t_c_grid(fmu_file):
    return scenario_on_grid(fmu_file, k=51)


def hit_error(x):
    """e = y_e - y at the plane x = x_e of the object leaving the hand with the arm state x."""
    th1, th2, w1, w2 = x
    px, py = L1 * math.cos(th1) + L2 * math.cos(th2), L1 * math.sin(th1) + L2 * math.sin(th2)
    vx = -L1 * math.sin(th1) * w1 - L2 * math.sin(th2) * w2
    vy = L1 * math.cos(th1) * w1 + L2 * math.cos(th2) * w2
    tf = (XE - px) / vx
    return YE - (py + vy * tf - 0.5 * G * tf * tf)


def rigid_throw(fmu_file, params, latency=0.0, n_samples=70, substeps=24):
    """Co-simulate the FMU with the rigid arm (exact states as measurements, torque held over
    each sample, RK4 with Ts/24 steps); the object leaves release_delay + latency after the
    release sample, its hand state integrated to that instant exactly. Returns a dict."""
    names = ("tau1", "tau2", "release_delay", "t_R", "t_release", "e_y_pred")
    with Controller(fmu_file, params, logging_on=True) as c:
        Ts = c.Ts
        h = Ts / substeps
        x = np.array([c.get("theta1_0"), c.get("theta2_0"), 0.0, 0.0])
        steps, rec = [], {n: [] for n in names + ("release",)}
        for k in range(n_samples):
            c.step(list(x))
            vals = c.get(*names)
            for n, v in zip(names, vals):
                rec[n].append(v)
            rec["release"].append(c.get("release"))
            for i in range(substeps):
                steps.append((k * Ts + i * h, x.copy(), np.array(vals[:2])))
                x = rk4(x, vals[:2], h)
        out = {n: np.array(v) for n, v in rec.items()}
        out.update(Ts=Ts, k_r=c.get("k_r_plan"), t_r=c.get("t_r_plan"), log=c.log_text())
    k_rel = int(np.flatnonzero(out["release"])[0])
    t_leave = k_rel * Ts + out["release_delay"][k_rel] + latency
    i = int(math.floor(t_leave / h + 1e-9))
    t_i, x_i, tau_i = steps[i]
    out["k_release"] = k_rel
    out["hit_error"] = hit_error(rk4(x_i, tau_i, t_leave - t_i))
    return out


# exact rates: no low-pass on them (release_rate_filter, the robust law's guard against a ringing
# rotor, lags exact rates by 10 ms, docs/design.md section 7)
# the robust law with this sample's rates: unfiltered for the predictor and unblended in the
# feedback, whose loop e'' = -M^-1 KD (e' + Lambda e) the predictor assumes (release_error_dynamics)
EXACT_RATES = {"release_rate_filter": 0.0, "adapt_rate_blend": 0.0}
PAPER_LAW = {"adapt_robust": False}


@pytest.mark.parametrize("law", [PAPER_LAW, EXACT_RATES], ids=["paper's law", "robust law"])
def test_sub_sample_release_hits_the_mark_within_1_mm_on_a_rigid_arm(fmu_file, t_c_grid, law):
    """A rigid arm, no latency, exact measurements, the true model as the initial estimates: the
    object leaves at the instant the FMU chose between two samples and hits within 1 mm of the
    mark (the prediction's only error is the error dynamics against the sampled closed loop over
    < 6 ms: Eq. 20 for the paper's law, the reference loop for the robust law's regressor on the
    reference). Released at the planned sample instead (the paper's predictor) it misses by
    several mm, and a whole sample earlier or later by about 5 cm."""
    r = rigid_throw(fmu_file, dict(TRUE, mode=2, t_c=t_c_grid, release_subsample=1, release_latency=0.0,
                                   link_state_source=0, **law))
    k = r["k_release"]
    assert 0.0 < r["release_delay"][k] < r["Ts"]
    assert abs(r["hit_error"]) < 1e-3, r["hit_error"]
    paper = rigid_throw(fmu_file, dict(TRUE, mode=2, t_c=t_c_grid, **PAPER, **law))
    assert paper["release_delay"][paper["k_release"]] == 0.0
    assert abs(paper["hit_error"]) > 2e-3


def test_the_robust_law_predicts_with_its_own_loop_not_eq_20(fmu_file, t_c_grid):
    """The robust law's regressor on the reference closes the loop M e'' = -KD (e' + Lambda e),
    not Eq. 20's M (e'' + Lambda e') = -KD (e' + Lambda e): predicting with Eq. 20
    (release_error_dynamics = 0) on the rigid arm with the true model and a 2 ms latency misses
    by 4.4 mm; with its own loop (the default) by 0.2 mm (both well above the 1e-6 m the chosen
    instant's predicted error is, so the difference is the model's)."""
    base = dict(TRUE, mode=2, t_c=t_c_grid, release_subsample=1, release_latency=0.002, link_state_source=0,
                **EXACT_RATES)
    own = rigid_throw(fmu_file, base, latency=0.002)
    eq20 = rigid_throw(fmu_file, dict(base, release_error_dynamics=0), latency=0.002)
    assert abs(own["hit_error"]) < 1e-3
    assert abs(eq20["hit_error"]) > 3e-3


@pytest.mark.parametrize("start", [TRUE, WRONG], ids=["true model", "20% light model"])
def test_release_delay_contract(fmu_file, t_c_grid, start):
    """release rises once; release_delay is 0 before, in [0, Ts) at the release sample and frozen
    after; t_release is the sample's time and t_R = t_release + release_delay after release; the
    predicted error of the chosen instant is 0 (a zero of e_y was found in the window), and the
    object hits within 5 mm (the robust law, exact rates: release_rate_filter = 0)."""
    r = rigid_throw(fmu_file, dict(start, mode=2, t_c=t_c_grid, release_subsample=1, release_latency=0.002,
                                   link_state_source=0, **EXACT_RATES), latency=0.002)
    k, Ts = r["k_release"], r["Ts"]
    assert np.all(r["release"][k:]) and not np.any(r["release"][:k])
    assert np.all(r["release_delay"][:k] == 0.0)
    assert 0.0 <= r["release_delay"][k] < Ts
    assert np.all(r["release_delay"][k:] == r["release_delay"][k])
    assert r["t_release"][k] == pytest.approx(k * Ts, abs=1e-12)
    assert np.all(r["t_R"][k:] == pytest.approx(k * Ts + r["release_delay"][k], abs=1e-12))
    assert abs(r["e_y_pred"][k]) < 1e-6
    assert abs(r["hit_error"]) < 5e-3
    assert "release at sample" in r["log"]


@pytest.mark.parametrize("mode", [0, 1])
def test_modes_0_and_1_release_at_the_planned_instant_with_the_latency_in_the_prediction(fmu_file, mode):
    """Modes 0/1 with release_subsample: the hand opens at t_r_plan itself (off the sample grid
    here: sample floor(t_r / Ts) plus the rest as release_delay), and e_y_pred is the error
    predicted for the object leaving release_latency = 3 ms later, the same way as in mode 2 (from
    the measured state with the loop of the law: the reference loop for the nominal compensator
    and the robust law, Eq. 20 with release_error_dynamics = 0; numpy's predict with the latency,
    to 1e-9 m; exact rates, release_rate_filter = 0); without release_subsample they release at
    the sample round(t_r / Ts) with delay 0."""
    from cosim.trajectory import plan_throw
    t_c, L = 0.03, 0.003
    base = dict(WRONG, mode=mode, t_c=t_c, release_latency=L, link_state_source=0, **EXACT_RATES)
    r = rigid_throw(fmu_file, dict(base, release_subsample=1), latency=L)
    Ts, t_r, k = r["Ts"], r["t_r"], r["k_release"]
    assert k == math.floor(t_r / Ts) and 1e-6 < r["release_delay"][k] < Ts
    assert k * Ts + r["release_delay"][k] == pytest.approx(t_r, abs=1e-12)
    samples = rigid_throw(fmu_file, dict(base, release_subsample=0), latency=L)
    assert samples["k_release"] == round(t_r / Ts) and samples["release_delay"][samples["k_release"]] == 0.0
    # e_y_pred of the sample-grid release: the error dynamics over the latency from the measured state
    kk = round(t_r / Ts)
    plan = plan_throw(0.265, 0.54, t_t=0.8, t_c=t_c)
    for dynamics, reference_loop in ((1, True), (0, False)):
        c = closed_loop(fmu_file, dict(base, release_subsample=0, release_error_dynamics=dynamics), n_samples=60)
        if mode == 0:
            c["phi"] = np.broadcast_to((0.8 * TRUE_PHI), c["phi"].shape)
        _, e = predict(c, kk, kk, L, plan, reference_loop=reference_loop)
        assert c["e_y_pred"][kk] == pytest.approx(e, abs=1e-9)


def cosim_throw(fmu_file, controller: dict, plant: dict | None = None, throw_index=None):
    from cosim import master
    from cosim.scenario import load_scenario
    scenario = load_scenario(overrides={"plant": plant or {}})
    params = scenario.controller_parameters({"mode": 2, **controller})
    with ControllerFMU(fmu_file) as ctl:
        plant_ = make_plant(scenario, scenario.experiment.seed, throw_index)
        return master.run_throw(ctl, plant_, params), plant_


@pytest.mark.parametrize("latency", [0.0, 0.0023])
def test_the_object_leaves_at_the_fmu_instant_plus_the_plant_latency(fmu_file, latency):
    """Exudyn plant, the FMU's defaults: the plant's release command is the FMU's sample plus its
    release_delay (exact to rounding, 1e-12 s: the plant's timer interpolates inside its internal
    step) and the object leaves the plant's latency later."""
    result, plant = cosim_throw(fmu_file, {"release_latency": latency}, {"release_latency_s": latency})
    f = result.flight
    k = int(np.flatnonzero(result.column("release"))[0])
    delay = result.column("release_delay")[k]
    assert 0.0 < delay < plant.config.sample_period_s
    assert result.release_time == pytest.approx(k * 0.006 + delay, abs=1e-12)
    assert f["release_command_time"] == pytest.approx(result.release_time, abs=1e-12)
    assert f["release_time"] == pytest.approx(result.release_time + latency, abs=1e-12)


def test_with_the_plant_latency_in_the_prediction_predicted_and_measured_agree_within_5_mm(fmu_file):
    """A 3 ms solenoid in the plant (no jitter) and release_latency = 3 ms: predicted and measured
    target error agree within 5 mm (the observer's rate error, ~0.02 rad/s, is ~3 mm at the
    mark). The same throw predicted without the latency misses by about 9 mm/ms x 3 ms."""
    L = 0.003
    on, _ = cosim_throw(fmu_file, {"release_latency": L}, {"release_latency_s": L})
    off, _ = cosim_throw(fmu_file, {"release_latency": 0.0}, {"release_latency_s": L})
    assert abs(on.predicted_error - on.target_error) < 5e-3
    assert abs(on.target_error) < 5e-3
    assert abs(off.predicted_error - off.target_error) > 1.5e-2


@pytest.mark.parametrize("law", [{}, PAPER_LAW], ids=["robust law", "paper's law"])
@pytest.mark.parametrize("throw", [0, 1])
def test_belt_observer_tracks_the_true_link_2_state_on_the_default_belt(fmu_file, throw, law):
    """Throws 0 and 1 of the paper experiment's disturbed plant (2^17-count encoders with noise,
    friction and payload spread), the FMU's defaults: from sample 10 to the release the
    observer's link-2 angle is within 0.6 mrad of the plant's true theta2, while the motor encoder
    differs by the belt twist (up to 17 mrad); its link-2 rate is within 0.06 rad/s rms (0.15 at
    most, in the acceleration stage) and within 0.03 rad/s rms over the last 5 samples before the
    release, where the prediction starts; the motor encoder's rate is 4x worse there (twist rate
    and encoder noise, 0.2-0.3 rad/s rms). The observer's rigid model is the current estimates
    (observer_model = 0), with the robust law (its normalised step keeps the inertia estimates
    near the physical ones within the throw, docs/design.md section 7.4) and with the paper's
    law. The observer is given the belt (belt_identify = 0; the identification is the next test)."""
    result, _ = cosim_throw(fmu_file, {**law, "belt_identify": 0}, throw_index=throw)
    c = result.column
    k = int(np.flatnonzero(c("release"))[0])
    s, w = slice(10, k + 1), slice(k - 4, k + 1)
    err_th = c("theta2_obs") - c("theta2")
    err_w = c("omega2_obs") - c("omega2")
    enc_w = c("omega2_m") - c("omega2")
    rms = lambda v: math.sqrt(np.mean(v ** 2))
    assert np.max(np.abs(c("theta2_m")[s] - c("theta2")[s])) > 0.01
    assert np.max(np.abs(err_th[s])) < 6e-4
    assert rms(err_w[s]) < 0.06 and np.max(np.abs(err_w[s])) < 0.15
    assert rms(err_w[w]) < 0.03
    assert rms(enc_w[s]) > 4 * rms(err_w[s])


@pytest.mark.parametrize("throw", [0, 1])
def test_the_belt_identified_in_the_throw_tracks_the_link_as_well_on_the_default_belt(fmu_file, throw):
    """The same throws with the belt identified (belt_identify = 1, 21 candidates from 40 to
    4000 N m/rad): belt_identified starts at the candidate nearest belt_stiffness (400) and may
    move to a neighbour of the grid (measured: 504 N m/rad for some samples of throw 0), never
    further; over the last 5 samples before the release the link-2 rate is as close to the truth
    as with the belt given (0.016-0.017 rad/s rms, bound 0.03), the angle within 1 mrad; the
    identified belt is frozen from the release on."""
    result, _ = cosim_throw(fmu_file, {"belt_identify": 1}, throw_index=throw)
    c = result.column
    k = int(np.flatnonzero(c("release"))[0])
    s, w = slice(10, k + 1), slice(k - 4, k + 1)
    ident = c("belt_identified")
    assert ident[0] == pytest.approx(400.0, rel=1e-12)
    assert set(np.round(ident[s])) <= {318.0, 400.0, 504.0}
    assert np.all(ident[k:] == ident[k])
    err_w = c("omega2_obs") - c("omega2")
    assert math.sqrt(np.mean(err_w[w] ** 2)) < 0.03
    assert np.max(np.abs(c("theta2_obs")[w] - c("theta2")[w])) < 1e-3


def test_link_encoder_input_is_read_only_with_link_state_source_2(fmu_file, t_c_grid):
    """theta2_l changes nothing with link_state_source 0 or 1 and enters the observer with 2."""
    outs = {}
    for src in (1, 2):
        for offset in (0.0, 0.01):
            with Controller(fmu_file, dict(WRONG, t_c=t_c_grid, link_state_source=src)) as c:
                for k in range(20):
                    c.set({"theta2_l": c.get("qd2") + offset})
                    c.step([c.get("qd1"), c.get("qd2"), c.get("qd1_dot"), c.get("qd2_dot")])
                outs[src, offset] = c.get("theta2_obs")
    assert outs[1, 0.0] == outs[1, 0.01]
    assert abs(outs[2, 0.01] - outs[2, 0.0]) > 1e-3


@pytest.mark.parametrize("params,name", [({"rotor2_inertia": 0.05}, "rotor2_inertia"),
                                         ({"belt_stiffness": 9e5}, "belt_stiffness")])
def test_observer_refuses_a_model_it_cannot_use_naming_the_parameter(fmu_file, t_c_grid, params, name):
    """rotor2_inertia at or above the initial M22 estimate (0.0408 kg m^2 here) leaves link 2 no
    inertia; a belt of 9e5 N m/rad needs more than 32 RK4 substeps per sample. No controller is
    refused for it (none controls with the observer): exitInitialization succeeds, the observer
    is off for the throw (trust bit 32) and one warning says which parameter; with
    link_state_source = 0 (no observer) both are accepted without one."""
    with Controller(fmu_file, dict(WRONG, t_c=t_c_grid, link_state_source=1, **params)) as c:
        warned = [m for s, cat, m in c.messages if "belt observer cannot model this robot" in m]
        assert len(warned) == 1 and f"Parameter {name}" in warned[0] and c.get("trust_flags") & 32
        assert c.log_text(3) == ""
    with Controller(fmu_file, dict(WRONG, t_c=t_c_grid, link_state_source=0, **params)) as ok:
        assert ok.get("k_r_plan") == 51
