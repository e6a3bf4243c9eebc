"""The robust adaptation of the controller FMU (docs/design.md section 7) on stepped traces:

- projection keeps every estimate inside its bounds (and M positive definite with the margin) in
  every sample of carried throws on a plant where the paper's law runs away;
- no estimate changes in a sample whose torque saturates, and adapt_skipped counts those samples;
- adapt_robust = false is the paper's law bit for bit (replays of throws recorded with the FMU
  before the robust law, one of them a runaway with 101 saturated samples);
- carried estimates that plan above the torque limit start the throw from the nominal estimates
  (init_estimates, one warning) instead of ending the experiment;
- the predictor extrapolates from the low-passed rates (release_rate_filter);
- the paper scenario's proposed mean |e| is not worse than the paper's law's 0.024 m.
"""
from __future__ import annotations

import hashlib
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from cosim import master
from cosim.controller_fmu import ControllerError, ControllerFMU, ESTIMATES, INPUTS
from cosim.tasks import make_plant
from cosim.scenario import load_scenario
from fmu_helpers import TRUE_PHI, Controller, closed_loop, init_error, predict, rises_once, scenario_on_grid

DATA = Path(__file__).resolve().parent / "data"
FRICTION = {3, 4}        # D, F in each joint's [M12, Mjj, Mg, D, F]
LO_REL, HI_REL, MARGIN = 0.25, 4.0, 0.1     # the FMU's defaults (adapt_bound_lo/hi, adapt_M_margin)


def bounds(nominal: dict) -> tuple[np.ndarray, np.ndarray]:
    """The FMU's default bounds (docs/design.md section 7), ESTIMATES order."""
    nom = np.array([nominal[f"{n}_0"] for n in ESTIMATES])
    lo = np.array([0.0 if i % 5 in FRICTION else LO_REL * v for i, v in enumerate(nom)])
    return lo, HI_REL * nom


def carried_series(fmu, scenario, preset: dict, n: int):
    """n throws of the scenario with the estimates carried; stops at a refused throw.
    Returns (ThrowResults, the refusal message or None)."""
    params = scenario.controller_parameters(preset)
    results = []
    with ControllerFMU(fmu) as c:
        for i in range(n):
            try:
                r = master.run_throw(c, make_plant(scenario, scenario.experiment.seed, i), params)
            except ControllerError as exc:
                return results, str(exc)
            results.append(r)
            params = dict(params)
            params.update({f"{k}_0": v for k, v in r.final_estimates.items()})
    return results, None


def estimates(r) -> np.ndarray:
    return np.column_stack([r.column(n) for n in ESTIMATES])


@pytest.fixture(scope="module")
def stiff_belt():
    return load_scenario(overrides={"plant": {"belt_stiffness_Nm_per_rad": 1000.0}})


def test_projection_keeps_every_estimate_in_its_bounds_where_the_paper_law_runs_away(fmu_file, stiff_belt):
    """Belt of 1000 N m/rad, 4 throws with carried estimates. The paper's law: M22 leaves its bound
    (4 x nominal) within the first throw, the torque saturates in over 50 samples of it and the
    next throw is refused (its plan needs more than tau_max). The robust law: all 4 throws run;
    in every sample every estimate is within [lo, hi] and each M12 estimate satisfies
    M12^2 <= 0.9 M11 M22 (relative tolerance 1e-12: the projection's own rounding); no throw
    saturates in more than 5 samples."""
    nominal = stiff_belt.nominal_estimates()
    lo, hi = bounds(nominal)
    paper, refused = carried_series(fmu_file, stiff_belt, {"mode": 2, "adapt_robust": False}, 4)
    assert refused is not None and "tau_max" in refused and len(paper) < 4
    m22 = estimates(paper[0])[:, 6]
    assert m22.max() > hi[6] and int(paper[0].column("sat_count")[-1]) > 50
    robust, refused = carried_series(fmu_file, stiff_belt, {"mode": 2}, 4)
    assert refused is None and len(robust) == 4
    tol = 1e-12 * np.maximum(np.abs(lo), np.abs(hi))
    for r in robust:
        phi = estimates(r)
        assert np.all(phi >= lo - tol) and np.all(phi <= hi + tol)
        assert np.all(np.maximum(phi[:, 0], phi[:, 5]) ** 2 <= (1 - MARGIN) * phi[:, 1] * phi[:, 6] * (1 + 1e-12))
        assert int(r.column("sat_count")[-1]) <= 5
        assert math.isfinite(r.target_error)


def _replay(fmu, params: dict, inputs: np.ndarray) -> dict:
    """The FMU stepped sample by sample with recorded inputs: outputs per sample by name."""
    with ControllerFMU(fmu) as c:
        c.start_throw(params, inputs[0])
        rows = []
        for k, u in enumerate(inputs):
            c.sample(k * c.Ts, u)
            rows.append(c.outputs())
        names = list(c.output_names)
    data = np.array(rows)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def saturating(fmu_file, stiff_belt):
    """A robust throw on the stiff belt with KD x2 and tau_max2 = 6.6 N m (the plan needs 6.3 with
    the initial estimates, the feedback more): parameters and the inputs it measured, to replay."""
    params = stiff_belt.controller_parameters({"mode": 1, "KD1": 4.0, "KD2": 2.0, "tau_max2": 6.6})
    with ControllerFMU(fmu_file) as c:
        r = master.run_throw(c, make_plant(stiff_belt, stiff_belt.experiment.seed, 0), params)
    return params, np.column_stack([r.column(n) for n in INPUTS])


def test_no_estimate_changes_in_a_saturated_sample(fmu_file, saturating):
    """Replaying one trace: in every estimating-window sample whose torque saturates the ten
    estimates are those of the sample before, bit for bit, and adapt_skipped counts these
    samples (a sample whose updated torque would saturate is skipped as well, its output then
    unsaturated); with adapt_skip_saturated = false the same inputs change the estimates in
    those samples."""
    params, inputs = saturating
    on = _replay(fmu_file, params, inputs)
    off = _replay(fmu_file, {**params, "adapt_skip_saturated": False}, inputs)
    k_stop = int(round(on["t_R"][0] / 0.006)) - params.get("n_est_stop", 5)
    phi_on = np.column_stack([on[n] for n in ESTIMATES])
    phi_off = np.column_stack([off[n] for n in ESTIMATES])
    sat = [k for k in range(1, k_stop) if on["saturated"][k]]
    assert len(sat) >= 5, "the trace must saturate"
    for k in sat:
        assert phi_on[k].tobytes() == phi_on[k - 1].tobytes(), k
        assert not on["estimating"][k]
    assert on["adapt_skipped"][-1] >= len(sat)
    changed = [k for k in range(1, k_stop) if off["saturated"][k] and not np.array_equal(phi_off[k], phi_off[k - 1])]
    assert len(changed) >= 5
    assert off["adapt_skipped"][-1] == 0


@pytest.mark.parametrize("case", ["paper", "belt1000"])
def test_paper_law_is_bit_identical_to_the_fmu_before_the_robust_law(fmu_file, case):
    """adapt_robust = false: replaying the inputs of a throw recorded with the FMU before this
    extension gives every output column bit for bit (SHA-256 of the float64 column). 'belt1000' is
    the runaway of the paper's law on a 1000 N m/rad belt: M22 to 7.2, 101 saturated samples."""
    rec = json.loads((DATA / "paper_law_throws.json").read_text())[case]
    inputs = np.array([[float.fromhex(x) for x in row] for row in rec["inputs"]])
    # the FMU of the recording had neither the robust law nor the release extensions
    paper = {"adapt_robust": False, "release_subsample": 0, "link_state_source": 0, "rate_estimate": 0}
    out = _replay(fmu_file, {"release_latency": 0.0, **rec["parameters"], **paper}, inputs)
    tau = np.array([[float.fromhex(x) for x in row] for row in rec["tau"]])
    first = np.flatnonzero((out["tau1"] != tau[:, 0]) | (out["tau2"] != tau[:, 1]))
    assert len(first) == 0, f"tau differs from sample {first[0]}"
    differ = [n for n, sha in rec["output_sha256"].items()
              if hashlib.sha256(struct.pack(f"<{len(out[n])}d", *out[n])).hexdigest() != sha]
    assert differ == []


def test_carried_estimates_above_the_torque_limit_start_from_the_nominal_ones(fmu_file):
    """Estimates like those the paper's law carries out of a runaway (M22 10x, D2 -0.6): the paper's
    law refuses the throw naming tau_max2; the robust law projects them (init_estimates 1) and,
    since the plan still needs more than tau_max2 = 7 N m with the projection, starts from the
    nominal estimates (init_estimates 2) with one warning saying why; without the fallback it
    refuses; with projection alone enough (tau_max2 = 20) it starts from the projected ones."""
    sc = load_scenario()
    base = sc.controller_parameters({"mode": 2})
    carried = dict(base, phi2_M22_0=10 * base["phi2_M22_0"], phi2_D2_0=-0.6, tau_max2=7.0)
    assert "tau_max2" in init_error(fmu_file, {**carried, "adapt_robust": False})
    with Controller(fmu_file, carried, plan_as_given=False) as c:
        assert c.get("init_estimates") == 2
        assert c.get("phi2_M22") == base["phi2_M22_nom"] and c.get("phi2_D2") == base["phi2_D2_nom"]
        warn = [m for s, _, m in c.messages if s == 1]
        assert len(warn) == 1 and "nominal estimates" in warn[0] and "tau2" in warn[0]
    assert "tau_max2" in init_error(fmu_file, {**carried, "adapt_init_fallback": False})
    with Controller(fmu_file, dict(carried, tau_max2=20.0), plan_as_given=False) as c:
        assert c.get("init_estimates") == 1
        assert c.get("phi2_M22") == pytest.approx(4 * base["phi2_M22_nom"], rel=1e-15)
        assert c.get("phi2_D2") == 0.0
        warn = [m for s, _, m in c.messages if s == 1]
        assert len(warn) == 1 and "projected" in warn[0]


def test_nominal_estimates_that_cannot_anchor_bounds_are_refused_naming_them(fmu_file):
    """A nominal friction < 0 or inertia <= 0 is refused at exitInitializationMode with the
    parameter's name and value; a nominal of 0 takes the initial estimate (so phi2_M22_0 = 0.1 is
    not projected), a given one anchors the bounds (0.02: [0.005, 0.08], so 0.1 is projected onto
    0.08)."""
    base = load_scenario().controller_parameters({"mode": 2})
    for name, value in (("phi2_D2_nom", -0.01), ("phi1_M11_nom", -0.1)):
        assert f"{name} = {value:g}" in init_error(fmu_file, {**base, name: value})
    p = dict(base, phi2_M22_0=0.1, phi2_M22_nom=0.0)
    with Controller(fmu_file, p, plan_as_given=False) as c:
        assert c.get("init_estimates") == 0 and c.get("phi2_M22") == 0.1
    p = dict(base, phi2_M22_0=0.1, phi2_M22_nom=0.02)
    with Controller(fmu_file, p, plan_as_given=False) as c:
        assert c.get("init_estimates") == 1 and c.get("phi2_M22") == pytest.approx(0.08, rel=1e-15)


def test_mode_2_predicts_from_low_passed_rates(fmu_file):
    """Robust law, mode 2, release_rate_filter = 10 ms, the predictor on the motor encoders
    (link_state_source = 0: the filter feeds that predictor), on the rigid arm: at every window sample
    t_R and e_y_pred equal the numpy predictor's (Eq. 20-21) fed the measured angles and the rates
    through y_k = y_(k-1) + a (w_k - y_(k-1)), a = 1 - exp(-Ts / 10 ms), y_(-1) = 0; the release
    rises once, where that predictor says. Tolerance as for the paper's predictor (1e-9 m)."""
    t_c = scenario_on_grid(fmu_file, k=51)
    wrong = {n + "_0": v for n, v in zip(ESTIMATES, (0.8 * TRUE_PHI).ravel())}
    # the paper's predictor on the motor encoders (no observer, at samples, no latency), which
    # release_rate_filter feeds
    params = dict(wrong, mode=2, t_c=t_c, release_rate_filter=0.01, link_state_source=0,
                  release_subsample=0, release_latency=0.0)
    r = closed_loop(fmu_file, params, n_samples=60)
    a = -math.expm1(-r["Ts"] / 0.01)
    y = np.zeros(2)
    filtered = r["x"].copy()
    for k in range(len(filtered)):
        y = y + a * (r["x"][k, 2:] - y)
        filtered[k, 2:] = y
    rf = dict(r, x=filtered)
    k_r = r["k_r"]
    k0, k_last = k_r - 4, k_r + 4
    k_rel = rises_once(r["release"])
    expected = None
    for k in range(k0, k_rel + 1):
        best, e_y = predict(rf, k, k_last, reference_loop=True)
        assert r["t_R"][k] == pytest.approx(best * r["Ts"], abs=1e-12), k
        assert abs(r["e_y_pred"][k] - e_y) < 1e-9, k
        if expected is None and (best == k or k == k_last):
            expected = k
    assert k_rel == expected


def test_paper_scenario_proposed_not_worse_than_the_paper_law(fmu_file):
    """The paper experiment's 10 throws (seed 1, estimates carried), on the sample nearest the plan
    (51 samples; release_on_grid = 1, t_r_target = 0) and on the paper's own 54: the paper preset
    (its law and its forward search at the gains of the stated rule, docs/design.md section 3.1)
    throws all ten without a saturated sample, mean |e| 0.10 m (measured 0.1035 / 0.1006 m: it
    releases two or three samples early, as the paper did); ours with its defaults is not worse
    and below 0.01 m (the ablation's goal; measured 0.0065 / 0.0049 m)."""
    from cosim.presets import PRESETS
    for over, e_expected in (({"controller": {"release_on_grid": 1, "t_r_target": 0.0}}, 0.1035), ({}, 0.1006)):
        sc = load_scenario(overrides=over)
        paper, _ = carried_series(fmu_file, sc, PRESETS["paper"], 10)
        robust, _ = carried_series(fmu_file, sc, {"mode": 2}, 10)
        e_paper = np.mean([abs(r.target_error) for r in paper])
        e_robust = np.mean([abs(r.target_error) for r in robust])
        assert len(paper) == len(robust) == 10 and all(r.saturated_samples == 0 for r in paper + robust)
        assert abs(e_paper - e_expected) < 0.002
        assert e_robust <= e_paper and e_robust < 0.01


def test_the_papers_law_at_the_fmus_default_gains_runs_away_on_the_54_samples(fmu_file):
    """What the stated rule avoids: the paper's law at the FMU's default gains (four times the
    rule's; 1e-4 inertias, 1e-2 gravity, 1e-3 friction) with the smallest-|e_y| release rule, on
    the paper scenario's 54 samples (seed 1): throw 6 runs away (the M22 estimate grows until the
    joint-2 torque saturates for dozens of samples) and a later throw is refused (its carried
    estimates plan above tau_max2)."""
    from cosim.presets import DEFAULT_GAMMAS, PAPER_GAMMAS, PRESETS
    at_defaults = {**PRESETS["paper"], "release_rule": 0,
                   **{n: DEFAULT_GAMMAS[n.split("_")[1]] for n in PAPER_GAMMAS}}
    paper, refusal = carried_series(fmu_file, load_scenario(), at_defaults, 10)
    assert 5 <= len(paper) < 10 and "tau_max" in refusal
    assert max(r.saturated_samples for r in paper) > 20

def _chatter(r) -> float:
    """Share of the samples before the release whose torque-2 increment reverses the previous one
    (about 1/3 for a smooth torque with noise, 1 for a torque that flips every sample)."""
    t, tau2 = r.column("time"), r.column("tau2")
    d = np.diff(tau2[t <= r.release_time])
    return float(np.mean(d[1:] * d[:-1] < 0))


def test_rate_blend_stops_the_chatter_of_doubled_gains_on_a_stiff_belt(fmu_file):
    """PD gains x2 on a 2500 N m/rad belt (its mode above half the sample rate), the model at half
    the truth, the observer given the calibrated belt (1613 N m/rad): with adapt_rate_blend = 0
    (this sample's rates, as the nominal compensator) the elbow torque flips sign from sample to
    sample (test_adapt_mechanism: the sampled loop is unstable) and saturates in 19-40 samples of
    each throw; with the default 0.25 no sample saturates, the torque is smooth and the hit within
    2 cm (measured 0.2-5.5 mm; docs/design.md section 7.2)."""
    import cosim
    cfg = {"controller": {"KD1": 4.0, "KD2": 2.0, "belt_stiffness": 1613.0},
           "plant": {"belt_stiffness_Nm_per_rad": 2500.0}, "nominal_model": {"scale": 0.5}}
    for k in range(2):
        plain = cosim.simulate_throw(cfg, "proposed", throw_index=k, fmu=fmu_file,
                                     parameters={"adapt_rate_blend": 0.0})
        blended = cosim.simulate_throw(cfg, "proposed", throw_index=k, fmu=fmu_file)
        assert plain.saturated_samples >= 15 and _chatter(plain) > 0.65, k
        assert blended.saturated_samples == 0 and _chatter(blended) < 0.5, k
        assert abs(blended.target_error) < 0.02, k
