"""The controller FMU's landing feedback and its trust in the prediction (docs/design.md section 10),
on stepped traces: co-simulated throws with the plant, the landing handed to the FMU by the master
(cosim.master.run_throw) or by hand (ControllerFMU.land), the learnt state carried to the next
throw's parameters (cosim.master.carried).

- landing_feedback = 0 replays the FMU before the landing feedback bit for bit (the recording of
  tests/controller/data/record_landing_v0.py), also when the master hands it the landing;
- the bias converges on a solenoid 3 ms slower than the FMU is told, and stays within its bounds;
- a step change of the robot is detected (the landing contradicts its prediction) and relearnt;
- nothing is learnt from a throw that did not land, before the release, or twice in a throw;
- a landing that contradicts its prediction raises the trust flags at once and the next throw
  starts flagged with a large e_y_pred_sd;
- the update is the filter docs/design.md states (the equations recomputed here);
- out-of-range landings and parameters are refused or bounded.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cosim import master
from cosim.controller_fmu import ControllerError, ControllerFMU, LANDING_CARRIED
from cosim.presets import PRESETS
from cosim.scenario import load_scenario
from plant import ArmPlant

DATA = Path(__file__).resolve().parent / "data"
INPUTS = ("theta1_m", "theta2_m", "omega1_m", "omega2_m")
CONTRADICTED = 16                      # trust_flags bit: the last landing contradicted its prediction
SCENARIO = load_scenario()


def slow_solenoid(latency_s: float):
    """The undisturbed paper robot whose solenoid opens latency_s after the command (the FMU is
    told release_latency = 2 ms)."""
    return ArmPlant(dataclasses.replace(SCENARIO.plant, release_latency_s=latency_s))


@pytest.fixture(scope="module")
def ctl(fmu_file):
    with ControllerFMU(fmu_file, instance_name="landing") as c:
        yield c


def series(ctl, latencies, extra=None, record=False):
    """Carried throws of the proposed controller, one per plant latency; their results."""
    out, carried = [], {}
    for lat in latencies:
        params = SCENARIO.controller_parameters({**PRESETS["proposed"], **(extra or {}), **carried})
        r = master.run_throw(ctl, slow_solenoid(lat), params, record=record)
        out.append(r)
        carried = master.carried(r)
    return out


def throw_then_land(ctl, params, hit: bool, z: float, *, plant=None):
    """A throw whose landing the test hands to the FMU itself (the master's landing step off):
    (the throw's result, the FMU's landing outputs after ControllerFMU.land(hit, z))."""
    ctl.has_landing = False
    try:
        r = master.run_throw(ctl, plant or slow_solenoid(0.002), params)
    finally:
        ctl.has_landing = True
    return r, ctl.land(len(r.data) * ctl.Ts, r.data[-1, 2:6], hit, z)


# --- landing_feedback = 0 is the FMU before it ------------------------------------------------------

def recording():
    meta = json.loads((DATA / "recorded_landing_v0.json").read_text())
    table = np.loadtxt(DATA / "recorded_landing_v0_inputs.csv", delimiter=",", skiprows=1)
    return meta, table


def replay(fmu_path, preset: str, overrides: dict, landing_after_release=None) -> tuple[str, dict, np.ndarray]:
    """The recorded inputs of a preset's throw through a fresh instance (FMI 2 or 3) with the
    recorded parameters and `overrides`; landing_after_release (hit, z): set from the sample after
    the release on. Returns the digest of the recorded outputs, the landing outputs at the end and
    the recorded-clear columns."""
    meta, table = recording()
    rec = meta["presets"][preset]
    inputs = table[table[:, 0] == ("nominal", "paper", "proposed").index(preset)][:, 2:6]
    c = ControllerFMU(fmu_path, instance_name="replay")
    try:
        s, v3 = c.slave, c.fmi_version == 3
        if v3:
            s.enterInitializationMode(startTime=0.0)
        else:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        as_type = {"Boolean": bool, "Integer": int, "Int32": int}     # the JSON keeps every value as a number
        c.set_values({n: as_type.get(p["type"], float)(p["value"]) for n, p in rec["parameters"].items()})
        c.set_values(overrides)
        c.set_values(dict(zip(INPUTS, inputs[0])))
        s.exitInitializationMode()
        names = rec["outputs"]
        rows = [c.get(names)]
        Ts = rec["parameters"]["Ts"]["value"]
        released = False
        for k, u in enumerate(inputs):
            if landing_after_release is not None and released:
                c.set_values({"hit": landing_after_release[0], "target_error": landing_after_release[1]})
            c.set_values(dict(zip(INPUTS, u)))
            (s.doStep(k * Ts, Ts, True) if v3 else s.doStep(k * Ts, Ts))
            rows.append(c.get(names))
            released = bool(c.get(["release"])[0])
        data = np.array([[float(x) for x in r] for r in rows])
        landing = dict(zip(("landing_updated", "landing_residual", "landing_bias"),
                           c.get(["landing_updated", "landing_residual", "landing_bias"])))
    finally:
        c.close()
    return hashlib.sha256(np.ascontiguousarray(data, dtype="<f8").tobytes()).hexdigest(), landing, data


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_any(request):
    from cosim.fmus import build_fmu
    return build_fmu(fmi_version=request.param)


def test_the_recording_is_a_whole_throw_of_each_preset():
    """The recording is what it claims: three presets, > 100 samples each with the release edge
    inside, the proposed throw's estimates carried (not the scenario's start values)."""
    meta, table = recording()
    assert set(meta["presets"]) == {"nominal", "paper", "proposed"}
    for preset, rec in meta["presets"].items():
        rel = np.array(rec["clear"]["release"])
        assert rec["samples"] > 100 and rel[0] == 0 and rel[-1] == 1 and np.count_nonzero(np.diff(rel)) == 1
        assert "landing_feedback" not in rec["parameters"]       # the FMU before the feedback
    start = SCENARIO.controller_parameters(PRESETS["proposed"])["phi1_M11_0"]
    assert meta["presets"]["proposed"]["parameters"]["phi1_M11_0"]["value"] != start


@pytest.mark.parametrize("preset", ["nominal", "paper", "proposed"])
def test_landing_feedback_0_replays_the_fmu_before_it_bit_for_bit(fmu_any, preset):
    """Every output the FMU had before the landing feedback, in every sample and the preview,
    has the same bits with landing_feedback = 0: without a landing, and with a landing handed in
    after the release (it changes the landing outputs only)."""
    meta, _ = recording()
    want = meta["presets"][preset]["digest"]
    got, landing, _ = replay(fmu_any, preset, {"landing_feedback": 0})
    assert got == want and not landing["landing_updated"]
    got, landing, _ = replay(fmu_any, preset, {"landing_feedback": 0}, landing_after_release=(True, 0.04))
    assert got == want and landing["landing_updated"] and landing["landing_bias"] == 0.0


def test_landing_feedback_1_with_nothing_learnt_yet_is_the_fmu_before_it(fmu_file):
    """With the default landing_feedback = 1 and landing_bias_0 = 0 (a first throw) the throw is
    the same bit for bit: the aim moves only by what was learnt."""
    meta, _ = recording()
    got, _, _ = replay(fmu_file, "proposed", {"landing_feedback": 1, "landing_bias_0": 0.0})
    assert got == meta["presets"]["proposed"]["digest"]


def test_the_nominal_and_paper_presets_have_no_landing_feedback():
    assert PRESETS["nominal"]["landing_feedback"] == 0 and PRESETS["paper"]["landing_feedback"] == 0
    assert "landing_feedback" not in PRESETS["proposed"]          # the FMU's default: 1


# --- convergence, bounds, change --------------------------------------------------------------------

def test_the_bias_converges_on_a_solenoid_3_ms_slower_than_the_fmu_is_told(ctl):
    """The plant's solenoid opens after 5 ms, the FMU is told 2 ms (undisturbed). Open loop every
    throw lands 3 to 4 cm off; with the feedback the first throw does, the error then shrinks by
    about the gain cap (landing_gain_max 0.3) a throw: the fifth lands within 4 mm, every one from
    the sixth within 2 mm; the bias settles (its last change below 0.5 mm) within its bounds, its
    sd falls throw by throw."""
    rs = series(ctl, [0.005] * 10)
    e = np.array([r.target_error for r in rs])
    b = np.array([r.landing["landing_bias"] for r in rs])
    sd = np.array([r.landing["landing_bias_sd"] for r in rs])
    assert 0.035 < e[0] < 0.045
    assert np.all(np.diff(e[:6]) < 0) and abs(e[4]) <= 0.004 and np.all(np.abs(e[5:]) <= 0.002)
    assert np.all(np.abs(b) <= 0.1) and 0.02 < b[-1] < 0.035 and abs(b[-1] - b[-2]) < 0.0005
    assert np.all(np.diff(sd) < 0)
    assert all(r.landing["landing_updated"] and not r.landing["landing_contradicted"] for r in rs)
    assert [r.landing["landing_count"] for r in rs] == list(range(1, 11))
    open_loop = series(ctl, [0.005] * 3, extra={"landing_feedback": 0})
    assert all(0.03 < r.target_error < 0.045 for r in open_loop)


def test_a_step_change_is_detected_and_relearnt_within_a_few_throws(ctl):
    """Six throws with the solenoid as the FMU is told, then it becomes 3 ms slower: that landing
    contradicts its prediction (beyond landing_jump_sigma sd), the next throw starts flagged with
    an e_y_pred_sd of about half the step (the step half learnt at once: landing_jump_gain 0.5),
    and the third throw after the change lands within 6 mm, the fifth within 2.5 mm."""
    rs = series(ctl, [0.002] * 6 + [0.005] * 6, record=True)
    e = [r.target_error for r in rs]
    assert all(abs(x) < 0.003 for x in e[:6])
    step = rs[6].landing
    assert e[6] > 0.025 and step["landing_contradicted"] and step["trust_flags"] & CONTRADICTED
    assert not any(r.landing["landing_contradicted"] for r in rs[:6] + rs[7:])
    start = rs[7].column("trust_flags")[0], rs[7].column("e_y_pred_sd")[0]
    assert int(start[0]) & CONTRADICTED and 0.4 * e[6] < start[1] < e[6]     # the next throw starts so
    assert not int(rs[6].column("trust_flags")[0]) & CONTRADICTED
    assert abs(e[9]) <= 0.006 and abs(e[11]) <= 0.0025


def test_nothing_is_learnt_from_a_throw_that_did_not_land(ctl):
    """hit false: every landing output passes on the carried value unchanged, the residual stays
    0, landing_updated false (the plant's target_error is then 0, the master hands that in)."""
    prior = {"landing_bias_0": 0.012, "landing_bias_sd_0": 0.004, "landing_scatter_0": 0.007,
             "landing_contradicted_0": True, "landing_last_residual_0": -0.003, "landing_count_0": 7}
    params = SCENARIO.controller_parameters({**PRESETS["proposed"], **prior})
    _, out = throw_then_land(ctl, params, False, 0.0)
    assert not out["landing_updated"] and out["landing_residual"] == 0.0
    assert {f"{k}_0": out[k] for k in LANDING_CARRIED} == prior


def test_the_landing_is_taken_once_and_only_after_the_release(fmu_file, recorded_throw):
    """The inputs of a recorded throw, hit true from the first sample: nothing happens before
    the release; the first sample after it takes the landing (residual = target_error -
    e_y_pred); a second landing in the same throw changes nothing."""
    from fmu_helpers import Controller
    u = recorded_throw.inputs
    with Controller(fmu_file, recorded_throw.params, plan_as_given=False, inputs=u[0]) as c:
        c.set({"hit": True, "target_error": 0.02})
        k = 0
        while not c.get("release"):
            c.step(u[k])
            k += 1
            assert not c.get("landing_updated")
        assert k > 40
        c.step(u[k])
        assert c.get("landing_updated")
        first = c.get("landing_bias", "landing_residual", "landing_count")
        assert first[1] == 0.02 - c.get("e_y_pred") and first[2] == 1 and first[0] != 0.0
        c.set({"target_error": -0.05})
        for j in range(k + 1, k + 4):
            c.step(u[j])
        assert c.get("landing_bias", "landing_residual", "landing_count") == first


def test_a_contradicted_landing_raises_the_trust_at_once_and_for_the_next_throw(ctl):
    """A throw predicted at about 0 that lands 10 cm off: at that landing landing_contradicted and
    bit 16 of trust_flags; the next throw starts with bit 16 and an e_y_pred_sd above 2.5 cm,
    where the same throw after an agreeing landing starts below 1.5 cm."""
    base = SCENARIO.controller_parameters({**PRESETS["proposed"], "landing_bias_sd_0": 0.004,
                                           "landing_count_0": 10})
    r, bad = throw_then_land(ctl, base, True, 0.10)
    assert abs(r.predicted_error) < 1e-6
    assert bad["landing_contradicted"] and bad["trust_flags"] & CONTRADICTED
    _, good = throw_then_land(ctl, base, True, r.predicted_error + 0.003)
    assert not good["landing_contradicted"] and not good["trust_flags"] & CONTRADICTED
    after = {}
    for name, landing in (("bad", bad), ("good", good)):
        params = {**base, **{f"{k}_0": landing[k] for k in LANDING_CARRIED}}
        ctl.start_throw(params, slow_solenoid(0.002).sensors())
        after[name] = dict(zip(("e_y_pred_sd", "trust_flags"), ctl.get(["e_y_pred_sd", "trust_flags"])))
    assert after["bad"]["trust_flags"] & CONTRADICTED and after["bad"]["e_y_pred_sd"] > 0.025
    assert not after["good"]["trust_flags"] & CONTRADICTED and after["good"]["e_y_pred_sd"] < 0.015


def reference_update(prior: dict, z: float, p: float, cfg: dict) -> dict:
    """The filter of docs/design.md section 10, written again from the equations."""
    b, P, s = prior["landing_bias_0"], prior["landing_bias_sd_0"] ** 2, prior["landing_scatter_0"]
    R = max(cfg["landing_noise_sd"], s) ** 2
    r = z - p
    jump = abs(r) > cfg["landing_jump_sigma"] * math.sqrt(P + R)
    if not jump and prior["landing_count_0"] >= 1 and not prior["landing_contradicted_0"]:
        w = cfg["landing_scatter_weight"]
        s = math.sqrt(min((1 - w) * s * s + w * 0.5 * (r - prior["landing_last_residual_0"]) ** 2, 1.0))
    Pm = max(P, r * r) if jump else P
    first = prior["landing_count_0"] < 1
    K = min(Pm / (Pm + R), cfg["landing_jump_gain"] if jump or first else cfg["landing_gain_max"])
    Pp = (1 - K) ** 2 * Pm + K * K * R
    if jump:
        Pp = max(Pp, 0.25 * (K * r) ** 2)
    Pp = min(Pp + cfg["landing_drift_sd"] ** 2, 1.0)
    return {"landing_bias": min(max(b + K * r, -cfg["landing_bias_max"]), cfg["landing_bias_max"]),
            "landing_bias_sd": math.sqrt(Pp), "landing_scatter": s, "landing_contradicted": jump,
            "landing_last_residual": r, "landing_count": prior["landing_count_0"] + 1, "landing_residual": r}


@pytest.mark.parametrize("z_offset, prior", [
    (0.004, {"landing_bias_0": 0.01, "landing_bias_sd_0": 0.03, "landing_scatter_0": 0.006,
             "landing_contradicted_0": False, "landing_last_residual_0": 0.0, "landing_count_0": 0}),
    (-0.007, {"landing_bias_0": -0.02, "landing_bias_sd_0": 0.003, "landing_scatter_0": 0.009,
              "landing_contradicted_0": False, "landing_last_residual_0": 0.002, "landing_count_0": 5}),
    (0.08, {"landing_bias_0": 0.0, "landing_bias_sd_0": 0.002, "landing_scatter_0": 0.004,
            "landing_contradicted_0": False, "landing_last_residual_0": -0.001, "landing_count_0": 30}),
    (0.002, {"landing_bias_0": 0.05, "landing_bias_sd_0": 0.02, "landing_scatter_0": 0.006,
             "landing_contradicted_0": True, "landing_last_residual_0": 0.06, "landing_count_0": 3}),
], ids=["first", "steady", "jump", "after-jump"])
def test_the_update_is_the_stated_filter(ctl, z_offset, prior):
    """The FMU's update equals the equations of docs/design.md section 10 (to 1e-15 m): a first
    landing, one in steady state, a jump (detected, variance spread), one after a jump (no scatter
    from the pair); the release aims at predicted + b = 0, so e_y_pred is about 0 with b."""
    cfg = {n: ctl.variables[n].start for n in ("landing_noise_sd", "landing_drift_sd", "landing_jump_sigma",
                                                "landing_gain_max", "landing_jump_gain", "landing_bias_max",
                                                "landing_scatter_weight")}
    cfg = {k: float(v) for k, v in cfg.items()}
    params = SCENARIO.controller_parameters({**PRESETS["proposed"], **prior})
    r, out = throw_then_land(ctl, params, True, z_offset)
    p = r.predicted_error
    want = reference_update(prior, z_offset, p, cfg)
    for k, v in want.items():
        if isinstance(v, bool) or isinstance(v, int):
            assert out[k] == v, k
        else:
            assert abs(out[k] - v) <= 1e-15, (k, out[k], v)
    assert out["landing_contradicted"] == (z_offset == 0.08)


def test_landings_and_parameters_out_of_range_are_refused_or_bounded(ctl, fmu_file):
    """A target_error beyond +-100 m is refused naming it and its range; a landing 50 m off moves
    the bias to +-landing_bias_max at most and its sd to 1 m at most; |landing_bias_0| above
    landing_bias_max is refused at exitInitializationMode naming both."""
    from fmu_helpers import init_error
    params = SCENARIO.controller_parameters(PRESETS["proposed"])
    ctl.start_throw(params, slow_solenoid(0.002).sensors())
    with pytest.raises(ControllerError, match=r"target_error = 200 is out of range: it must be >= -100 and <= 100 m"):
        ctl.set_values({"target_error": 200.0})
    _, out = throw_then_land(ctl, {**params, "landing_bias_sd_0": 0.5}, True, 50.0)
    assert out["landing_bias"] == 0.1 and out["landing_bias_sd"] <= 1.0 and out["landing_contradicted"]
    _, out = throw_then_land(ctl, {**params, "landing_gain_max": 1.0, "landing_bias_max": 0.02}, True, -0.3)
    assert out["landing_bias"] == -0.02
    text = init_error(fmu_file, {"landing_bias_0": 0.2, "landing_bias_max": 0.1})
    assert "landing_bias_0 = 0.2" in text and "landing_bias_max = 0.1" in text
    text = init_error(fmu_file, {"landing_jump_sigma": 0.5})
    assert "landing_jump_sigma = 0.5 is out of range: it must be >= 1 and <= 1000" in text


def test_the_trust_flags_say_why(ctl):
    """Each reason sets its bit: estimates that move (the first throw from the 0.8 model) and the
    landing bias not yet known (the default prior); the observer innovation (a belt far softer
    than the observer's, belt_identify = 0); a saturated torque (tau_max2 at 1.2 times the plan's peak), which also
    doubles e_y_pred_sd. A settled throw after carried landings has none of them, and its
    e_y_pred_sd is sqrt(landing_bias_sd^2 + R)."""
    params = SCENARIO.controller_parameters(PRESETS["proposed"])
    first = master.run_throw(ctl, slow_solenoid(0.002), params, record=False)
    assert first.landing["trust_flags"] == 2 + 8
    soft = ArmPlant(dataclasses.replace(SCENARIO.plant, belt_stiffness_Nm_per_rad=150.0))
    r = master.run_throw(ctl, soft, {**params, "belt_identify": 0}, record=False)   # taken for 400
    assert r.landing["trust_flags"] & 1
    peak = ctl.get(["tau_plan_max2"])[0]
    sat = master.run_throw(ctl, slow_solenoid(0.002), {**params, "tau_max2": 1.2 * peak}, record=False)
    assert sat.saturated_samples > 0 and sat.landing["trust_flags"] & 4
    assert sat.landing["e_y_pred_sd"] > 1.9 * first.landing["e_y_pred_sd"]
    carried = master.carried(first)
    settled = {**carried, "landing_bias_sd_0": 0.002, "landing_scatter_0": 0.004}
    ctl.start_throw(SCENARIO.controller_parameters({**PRESETS["proposed"], **settled}),
                    slow_solenoid(0.002).sensors())
    sd, flags = ctl.get(["e_y_pred_sd", "trust_flags"])
    assert flags == 0 and abs(sd - math.hypot(0.002, 0.005)) < 1e-15
