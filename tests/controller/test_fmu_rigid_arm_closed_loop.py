"""Closed loop with a rigid arm simulated here (Eq. 1 with known parameters, 6 ms ZOH, RK4 at
0.25 ms): the adaptive controller tracks better than the nominal compensator when the nominal
model is 20 percent wrong, and the penalty of Eq. 14 keeps the two M12 estimates together."""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import ESTIMATES, TRUE_PHI, closed_loop, scenario_on_grid

# the paper's law (Eq. 11-14 and the predictor as published): these tests state its equations;
# the robust law (adapt_robust, on by default) has its own in test_fmu_adaptation.py
WRONG = {n + "_0": v for n, v in zip(ESTIMATES, (0.8 * TRUE_PHI).ravel())}  # every parameter 20 % low
WRONG["adapt_robust"] = False


@pytest.fixture(scope="module")
def t_c_grid(fmu_file):
    return scenario_on_grid(fmu_file, k=51)


def rms_error_before_release(r):
    k_r = r["k_r"]
    e = np.stack([r["qd1"], r["qd2"]], axis=1) - r["x"][:, :2]
    return np.sqrt(np.mean(e[:k_r] ** 2, axis=0))


def test_adaptive_tracks_better_than_nominal_with_20_percent_wrong_model(fmu_file, t_c_grid):
    """Same PD gains, same wrong initial model: the RMS angle error up to the planned release is
    at least 3 times smaller with adaptation (mode 1) than with the nominal compensator (mode 0),
    per joint. (Measured here: about 7x; 3x leaves room for gain changes, and no adaptation at
    all would give ratio ~1.)"""
    nominal = closed_loop(fmu_file, dict(WRONG, mode=0, t_c=t_c_grid), n_samples=55)
    adaptive = closed_loop(fmu_file, dict(WRONG, mode=1, t_c=t_c_grid), n_samples=55)
    e_nom, e_ad = rms_error_before_release(nominal), rms_error_before_release(adaptive)
    assert np.all(e_ad * 3 < e_nom), (e_ad, e_nom)
    assert not nominal["saturated"].any() and not adaptive["saturated"].any()
    # the gravity estimates (the dominant torque at these speeds) moved towards the truth; the
    # others need not (no persistent excitation in 0.3 s)
    phi = adaptive["phi"][-1]
    for j, i in [(0, 2), (1, 2)]:
        assert abs(phi[j, i] - TRUE_PHI[j, i]) < abs(0.8 * TRUE_PHI[j, i] - TRUE_PHI[j, i]), (j, i)


def test_penalty_keeps_the_two_m12_estimates_together(fmu_file, t_c_grid):
    """With the default penalty (kappa = (gamma1_M12 lambda1 + gamma2_M12 lambda2)/2 = 0.1 per
    sample) the two M12 estimates frozen for the throw differ by less than 10 percent of the true
    M12 and at least 3 times less than with a negligible penalty (lambda = 1e-3, kappa = 1e-7);
    during the throw they never differ by more than half the true M12. (Measured: 9 percent of
    M12 final with the penalty vs 52 percent without; 40 vs 68 percent at the worst sample.)"""
    with_pen = closed_loop(fmu_file, dict(WRONG, mode=1, t_c=t_c_grid), n_samples=50)
    no_pen = closed_loop(fmu_file, dict(WRONG, mode=1, t_c=t_c_grid, lambda_pen1=1e-3, lambda_pen2=1e-3), n_samples=50)
    d_pen = np.abs(with_pen["phi"][:, 0, 0] - with_pen["phi"][:, 1, 0])
    d_no = np.abs(no_pen["phi"][:, 0, 0] - no_pen["phi"][:, 1, 0])
    m12 = TRUE_PHI[0, 0]
    assert not with_pen["estimating"][-1]  # the last sample is after the estimation stop: frozen
    assert d_pen[-1] < 0.1 * m12, d_pen[-1]
    assert 3 * d_pen[-1] < d_no[-1], (d_pen[-1], d_no[-1])
    assert d_pen.max() < 0.5 * m12 and d_pen.max() < d_no.max()
