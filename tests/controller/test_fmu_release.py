"""Release decision (paper Sec. 4, docs/paper.md section 5, docs/design.md section 4) on closed-loop
traces: the release output rises exactly once; in modes 0/1 at k_r_plan; in mode 2 at the sample
that a numpy re-implementation of the predictor (scipy.linalg.expm) chooses, with the same
predicted target error.

Tolerance for e_y: the C expm (Taylor, scaling and squaring) and scipy's (Pade) agree to ~1e-15
relative; propagated over at most 9 samples and through t_f ~ 0.5 s this stays far below 1e-9 m,
while any modelling slip (a sign, Lambda, M12 mean, one sample of offset) moves e_y by > 1 mm."""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import ESTIMATES, TRUE_PHI, closed_loop, predict, rises_once, scenario_on_grid, target_error

# the paper's law (Eq. 11-14 and the predictor as published): these tests state its equations;
# the robust law (adapt_robust, on by default) has its own in test_fmu_adaptation.py
WRONG = {n + "_0": v for n, v in zip(ESTIMATES, (0.8 * TRUE_PHI).ravel())}
# the paper's predictor: release at samples, no latency, the motor encoders (the FMU's defaults
# switch on the extensions of docs/design.md section 6, tested in test_fmu_subsample.py)
PAPER = {"release_subsample": 0, "release_latency": 0.0, "link_state_source": 0}
WRONG["adapt_robust"] = False
DEFAULT_GAMMA = {"M12": 1e-4, "M11": 1e-4, "M22": 1e-4, "Mg1": 1e-2, "Mg2": 1e-2}


@pytest.fixture(scope="module")
def t_c_grid(fmu_file):
    return scenario_on_grid(fmu_file, k=51)


@pytest.mark.parametrize("mode", [0, 1])
def test_release_once_at_the_planned_sample_in_modes_0_and_1(fmu_file, t_c_grid, mode):
    """Modes 0 and 1: release rises exactly once, at k_r_plan; t_release = k_r Ts; e_y_pred is the
    target error predicted from the measured state at that sample, then frozen."""
    r = closed_loop(fmu_file, dict(WRONG, **PAPER, mode=mode, t_c=t_c_grid), n_samples=60)
    k_r = r["k_r"]
    assert k_r == 51
    k_rel = rises_once(r["release"])
    assert k_rel == k_r
    assert r["t_release"][k_rel] == pytest.approx(k_r * r["Ts"], abs=1e-15)
    assert np.all(r["t_release"][:k_rel] == -1.0)
    e_y = target_error(r["x"][k_rel, :2], r["x"][k_rel, 2:])
    assert abs(r["e_y_pred"][k_rel] - e_y) < 1e-12
    assert np.all(r["e_y_pred"][k_rel:] == r["e_y_pred"][k_rel])
    if mode == 0:
        assert e_y < -0.05  # the wrong nominal model throws short, as in the paper's Table 1


@pytest.mark.parametrize("gain_scale", [1.0, 0.1, 0.01])
def test_mode_2_releases_where_the_predictor_says(fmu_file, t_c_grid, gain_scale):
    """Mode 2: in the window k_r - n_mod_before .. k_r + n_mod_after the FMU's t_R and e_y_pred at
    every sample equal the numpy predictor's choice; release rises once, at the first sample that
    chooses itself (or the last of the window); before the window t_R is the planned sample time.
    Smaller adaptation gains leave larger tracking errors, so the chosen sample moves (here 51, 52,
    53)."""
    params = dict(WRONG, **PAPER, mode=2, t_c=t_c_grid)
    for n in ESTIMATES:
        params["gamma" + n[3:]] = DEFAULT_GAMMA.get(n[5:], 1e-3) * gain_scale
    r = closed_loop(fmu_file, params, n_samples=60)
    k_r, Ts = r["k_r"], r["Ts"]
    k0, k_last = k_r - 4, k_r + 4
    k_rel = rises_once(r["release"])
    assert k0 <= k_rel <= k_last
    assert np.all(r["t_R"][:k0] == pytest.approx(k_r * Ts, abs=1e-15))
    assert np.all(r["e_y_pred"][:k0] == 0.0)
    expected_release = None
    for k in range(k0, k_rel + 1):
        best, e_y = predict(r, k, k_last)
        assert best is not None
        assert r["t_R"][k] == pytest.approx(best * Ts, abs=1e-12), k
        assert abs(r["e_y_pred"][k] - e_y) < 1e-9, (k, r["e_y_pred"][k], e_y)
        if expected_release is None and (best == k or k == k_last):
            expected_release = k
    assert k_rel == expected_release
    assert np.all(r["e_y_pred"][k_rel:] == r["e_y_pred"][k_rel])  # frozen at release
    assert r["t_release"][k_rel] == pytest.approx(k_rel * Ts, abs=1e-15)
    assert any("release at sample" in m for _, _, m in r["log"])


def test_mode_2_with_a_release_latency_predicts_the_state_when_the_object_leaves(fmu_file, t_c_grid):
    """release_latency = 3 ms: each candidate's hand state is the one predicted 3 ms after its
    sample (error dynamics propagated, reference taken then). The FMU's t_R and e_y_pred in the
    window equal the numpy predictor's. At the release sample the 3 ms move the predicted hit by
    2-4 cm, about 9 mm per ms of release timing (README)."""
    from cosim.trajectory import plan_throw
    latency = 0.003
    params = dict(WRONG, **dict(PAPER, release_latency=latency), mode=2, t_c=t_c_grid)
    for n in ESTIMATES:
        params["gamma" + n[3:]] = DEFAULT_GAMMA.get(n[5:], 1e-3) * 0.1
    r = closed_loop(fmu_file, params, n_samples=60)
    plan = plan_throw(0.265, 0.54, t_t=0.8, t_c=t_c_grid)
    k_r, Ts = r["k_r"], r["Ts"]
    k0, k_last = k_r - 4, k_r + 4
    k_rel = rises_once(r["release"])
    for k in range(k0, k_rel + 1):
        best, e_y = predict(r, k, k_last, latency, plan)
        assert r["t_R"][k] == pytest.approx(best * Ts, abs=1e-12), k
        assert abs(r["e_y_pred"][k] - e_y) < 1e-9, (k, r["e_y_pred"][k], e_y)
    _, e_now = predict(r, k_rel, k_rel, latency, plan)
    _, e_now0 = predict(r, k_rel, k_rel)
    assert r["e_y_pred"][k_rel] == pytest.approx(e_now, abs=1e-9)
    assert 0.02 < abs(e_now - e_now0) < 0.04


def _record_of(result) -> dict:
    """The arrays fmu_helpers.predict reads, from a co-simulated throw's trace (motor encoders)."""
    r = {n: result.column(n) for n in result.columns}
    r["x"] = np.column_stack([result.column(n) for n in ("theta1_m", "theta2_m", "omega1_m", "omega2_m")])
    r["phi"] = np.stack([result.column(n) for n in ESTIMATES], axis=-1).reshape(-1, 2, 5)
    r["Ts"] = float(result.column("time")[1] - result.column("time")[0])
    return r


@pytest.mark.parametrize("throw", [0, 3, 6])
def test_the_papers_forward_search_releases_at_the_sample_its_rule_names(fmu_file, throw):
    """release_rule = 1 (the paper preset): from the window's start k_r - 4, the release is at the
    first sample whose predicted |e_y| of releasing now (Eq. 20 from the measured state, Eq. 21;
    numpy here) is not smaller than the previous sample's, at k_r + 4 at the latest. The rule
    replayed on the recorded throw names the FMU's release sample, and its prediction is the
    FMU's e_y_pred (1e-9 m)."""
    import cosim
    result = cosim.simulate_throw(controller="paper", throw_index=throw, fmu=fmu_file)
    r = _record_of(result)
    k_r = int(round(result.planned_release_time / r["Ts"]))
    k0, k_last = k_r - 4, k_r + 4
    now = {k: predict(r, k, k)[1] for k in range(k0, k_last + 1)}
    expected = next(k for k in range(k0 + 1, k_last + 1) if k == k_last or abs(now[k]) >= abs(now[k - 1]))
    k_rel = rises_once(result.column("release") > 0.5)
    assert k_rel == expected, (k_rel, expected, now)
    assert abs(result.column("e_y_pred")[k_rel] - now[k_rel]) < 1e-9
    assert result.release_time == pytest.approx(k_rel * r["Ts"], abs=1e-12)      # at samples only


def test_release_rule_0_is_the_smallest_error_of_the_window_and_bit_identical_to_before(fmu_file):
    """release_rule = 0 (the default) is the rule the FMU had: the paper preset with it releases
    where fmu_helpers.predict's smallest-|e_y| scan of the window says, as before the parameter."""
    import cosim
    result = cosim.simulate_throw(controller="paper", throw_index=3, fmu=fmu_file, parameters={"release_rule": 0})
    r = _record_of(result)
    k_r = int(round(result.planned_release_time / r["Ts"]))
    k_rel = rises_once(result.column("release") > 0.5)
    chosen = next(k for k in range(k_r - 4, k_r + 5) if predict(r, k, k_r + 4)[0] == k or k == k_r + 4)
    assert k_rel == chosen
