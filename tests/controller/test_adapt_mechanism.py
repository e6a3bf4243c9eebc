"""Why the paper's adaptive law runs away on stiffer belts and higher gains (docs/design.md
section 7), on the linearised motor-2 loop: rotor J_r -- belt (k, d) -- link 2 about the elbow J_L
(link 1 held), the torque computed from the rotor's angle and rate at t_k and held over [t_k, t_k+1).

Perturbed about the reference, the paper's controller (Eq. 11-13) gives
tau2 = -(KD2 + Lambda2 M22_hat) w_m - KD2 Lambda2 th_m: the estimate M22_hat is a derivative gain on
the rotor rate. The nominal compensator (and the robust law's regressor on the reference) gives
tau2 = -KD2 w_m - KD2 Lambda2 th_m, whatever the estimates. The largest M22_hat for which the sampled
loop is stable falls as the belt stiffens (the belt mode moves towards the Nyquist frequency,
83 Hz at Ts = 6 ms) and as KD2 grows; the figures are the ones docs/design.md quotes."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from plant import PlantConfig, rigid_parameters

TS = 0.006
LAMBDA2 = 20.0
CONFIG = PlantConfig()
J_R = CONFIG.rotor2_inertia_kgm2
J_L = rigid_parameters(CONFIG)["M22"] - J_R          # link 2 + hand + object about the elbow
BELT_D = CONFIG.belt_damping_Nms_per_rad


def sampled_belt(k: float) -> tuple[np.ndarray, np.ndarray]:
    """Ad, Bd of the rotor-belt-link model, x = [th_m, w_m, th_L, w_L], the torque on the rotor held
    over one sample (zero-order hold)."""
    d = BELT_D
    A = np.array([[0, 1, 0, 0], [-k / J_R, -d / J_R, k / J_R, d / J_R],
                  [0, 0, 0, 1], [k / J_L, d / J_L, -k / J_L, -d / J_L]])
    B = np.array([0.0, 1.0 / J_R, 0.0, 0.0])
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A, B
    E = expm(M * TS)
    return E[:4, :4], E[:4, 4]


def spectral_radius(k: float, kd: float, kp: float) -> float:
    """Largest |eigenvalue| of the sampled loop x(k+1) = (Ad - Bd K) x(k), x = [th_m, w_m, th_L, w_L]."""
    Ad, Bd = sampled_belt(k)
    K = np.array([kp, kd, 0.0, 0.0])
    return float(np.max(np.abs(np.linalg.eigvals(Ad - np.outer(Bd, K)))))


def paper_loop(k: float, KD2: float, m22_hat: float) -> float:
    return spectral_radius(k, KD2 + LAMBDA2 * m22_hat, KD2 * LAMBDA2)


def critical_m22(k: float, KD2: float) -> float:
    """The largest M22_hat with a stable loop (bisection; 0 if even M22_hat = 0 is unstable)."""
    if paper_loop(k, KD2, 0.0) >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if paper_loop(k, KD2, mid) < 1.0 else (lo, mid)
    return lo


@pytest.mark.parametrize("k, KD2, expected", [(400.0, 1.0, 0.095), (600.0, 1.0, 0.084), (1000.0, 1.0, 0.058),
                                              (1500.0, 1.0, 0.020), (400.0, 2.0, 0.045), (1000.0, 2.0, 0.008)])
def test_m22_estimate_is_a_rate_gain_that_destabilises_the_rotor_loop(k, KD2, expected):
    """The stability limit of M22_hat: 0.095 kg m^2 on the paper's 400 N m/rad belt with KD2 = 1 (the
    true M22 is 0.051, the initial estimate 0.041), 0.058 at 1000 N m/rad, 0.020 at 1500; with KD2 = 2
    0.045 at 400 N m/rad, below the true value, so an estimator that converged would make the loop
    unstable. Tolerance 1e-3 kg m^2: the docs round to that."""
    assert abs(critical_m22(k, KD2) - expected) < 1e-3


@pytest.mark.parametrize("k", [80.0, 200.0, 400.0, 600.0, 1000.0, 1500.0])
def test_nominal_feedback_is_stable_where_the_paper_law_is_not(k):
    """With the estimates out of the feedback (the nominal compensator, the robust law's regressor on
    the reference) the loop is stable on all these belts with KD2 = 1 (spectral radius < 0.96), while
    the paper's loop with M22_hat at the 4x-nominal bound (0.163) is unstable on each of them:
    projection alone cannot stop the runaway."""
    assert spectral_radius(k, 1.0, LAMBDA2) < 0.96
    assert paper_loop(k, 1.0, 4 * 0.0408) > 1.0


def blended_radius(k: float, kd: float, kp: float, b: float) -> float:
    """spectral_radius with the rate of the feedback blended over two samples, as adapt_rate_blend
    does: tau = -kp th_m - kd ((1 - b) w_m(k) + b w_m(k-1)); state [th_m, w_m, th_L, w_L, w_m(k-1)]."""
    Ad, Bd = sampled_belt(k)
    Z = np.zeros((5, 5))
    Z[:4, :4] = Ad - np.outer(Bd, [kp, kd * (1.0 - b), 0.0, 0.0])
    Z[:4, 4] = -Bd * kd * b
    Z[4, 1] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(Z))))


def test_blend_zero_is_the_plain_loop():
    for k in (80.0, 1000.0, 2500.0):
        assert abs(blended_radius(k, 2.0, 40.0, 0.0) - spectral_radius(k, 2.0, 40.0)) < 1e-12


@pytest.mark.parametrize("k", [1500.0, 2500.0])
def test_doubled_gains_on_a_stiff_belt_chatter_and_the_blend_stops_it(k):
    """KD2 = 2 (PD x2) on a belt whose mode is near or above half the sample rate: the sampled
    motor-2 loop of the nominal feedback is unstable (spectral radius 1.31 at 1500 N m/rad, 1.011 at
    2500: the torque chatters from sample to sample into the limits), with adapt_rate_blend = 0.25
    it is stable (0.979, 0.974)."""
    assert spectral_radius(k, 2.0, 2.0 * LAMBDA2) > 1.0
    assert blended_radius(k, 2.0, 2.0 * LAMBDA2, 0.25) < 0.98


@pytest.mark.parametrize("kd2", [1.0, 2.0])
@pytest.mark.parametrize("k", [80.0, 200.0, 400.0, 1000.0, 1500.0, 2500.0])
def test_blend_quarter_is_stable_on_every_belt_of_the_map_and_half_is_not(k, kd2):
    """b = 0.25, the default, is stable on every belt of the robustness map with KD2 = 1 and 2
    (largest spectral radius 0.979); b = 0.5 (a zero exactly at half the sample rate, 3 ms of delay)
    is unstable at 1000 N m/rad with KD2 = 2 (1.098): the delay costs the phase margin of the belt
    mode below half the sample rate, which is why the default is the smaller weight."""
    assert blended_radius(k, kd2, kd2 * LAMBDA2, 0.25) < 0.98
    if (k, kd2) in ((400.0, 2.0), (1000.0, 2.0)):
        assert blended_radius(k, kd2, kd2 * LAMBDA2, 0.5) > 1.04
