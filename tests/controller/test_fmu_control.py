"""Controller maths against an independent numpy evaluation of the paper (Eq. 3, 5, 10-14) and
docs/paper.md sections 2 and 3, on stepped traces with varied inputs.

Tolerance: the C and the numpy code evaluate the same sums of a few products in possibly a
different order, so they agree to a few ulps of the largest term; 1e-12 relative to the sum of
the absolute values of the terms is a safe bound (ulp = 2.2e-16) that still catches any wrong
sign, index or factor (those show up at 1e-3 or more)."""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import ESTIMATES, Controller

REL = 1e-12
NOMINAL = np.array([[0.0462, 0.1332, 4.47, 0.05, 0.1], [0.0462, 0.0408, 1.49, 0.05, 0.1]])


def sgn(x):
    return np.sign(x)  # sgn(0) = 0


def zeta(q, qdot, qr_dd):
    """Per-joint regressors of Eq. 10 as written in docs/paper.md section 2."""
    s, c = np.sin(q[1] - q[0]), np.cos(q[1] - q[0])
    z1 = np.array([c * qr_dd[1] - s * qdot[1] ** 2, qr_dd[0], np.cos(q[0]), qdot[0], sgn(qdot[0])])
    z2 = np.array([c * qr_dd[0] + s * qdot[0] ** 2, qr_dd[1], np.cos(q[1]), qdot[1] - qdot[0], sgn(qdot[1] - qdot[0])])
    return np.array([z1, z2])


def close(a, b, scale):
    return abs(a - b) <= REL * max(scale, 1e-300)


GAINS = {"Lambda1": 17.0, "Lambda2": 23.0, "KD1": 2.5, "KD2": 0.8,
         "gamma1_M12": 2e-4, "gamma1_M11": 3e-4, "gamma1_Mg1": 2e-2, "gamma1_D1": 4e-3, "gamma1_F1": 5e-3,
         "gamma2_M12": 1.5e-4, "gamma2_M22": 2.5e-4, "gamma2_Mg2": 1e-2, "gamma2_D2": 3e-3, "gamma2_F2": 2e-3,
         "lambda_pen1": 900.0, "lambda_pen2": 1300.0, "tau_max1": 1e6, "tau_max2": 1e6, "n_est_stop": 5,
         "adapt_robust": False,   # the paper's law: the robust one is tested in test_fmu_adaptation.py
         "rate_estimate": 0}      # the measured rates (the random inputs' rates are not their angles')


def run_adaptive_trace(fmu_file, mode, n_samples=70, seed=0, zero_rate_every=7):
    rng = np.random.default_rng(seed)
    params = dict(GAINS, mode=mode, phi1_M12_0=0.05, phi2_M12_0=0.04)
    rows = []
    with Controller(fmu_file, params) as c:
        k_r = c.get("k_r_plan")
        phi0 = np.array(c.get(*[n + "_0" for n in ESTIMATES])).reshape(2, 5)
        for k in range(n_samples):
            q = rng.normal(0.0, 0.3, 2) + 0.05 * k
            qdot = rng.normal(0.0, 3.0, 2)
            if k % zero_rate_every == 0:
                qdot[0] = 0.0          # sgn(0) = 0 for joint 1
                qdot[1] = qdot[0]      # and for the relative rate of joint 2
            c.step([q[0], q[1], qdot[0], qdot[1]])
            out = dict(zip(["qd1", "qd2", "qd1_dot", "qd2_dot", "qd1_ddot", "qd2_ddot", "tau1", "tau2",
                            "tau_f1", "tau_f2", "e1", "e2", "e1_dot", "e2_dot"],
                           c.get("qd1", "qd2", "qd1_dot", "qd2_dot", "qd1_ddot", "qd2_ddot", "tau1", "tau2",
                                 "tau_f1", "tau_f2", "e1", "e2", "e1_dot", "e2_dot")))
            out["phi"] = np.array(c.get(*ESTIMATES)).reshape(2, 5)
            out["estimating"] = c.get("estimating")
            rows.append((k, q, qdot, out))
    return k_r, phi0, rows


@pytest.mark.parametrize("seed", [0, 1])
def test_tau_and_estimates_follow_eq_11_to_14(fmu_file, seed):
    """Mode 1: per sample, tau_j = zeta_j(q, q', qr'') phi_hat_j(k) + KD_j (e_j' + Lambda_j e_j) with
    phi_hat(k) = phi_hat(k-1) + 2 Gamma zeta tau_f - Gamma lambda dDelta^2/dphi (penalty on phi_hat(k-1)),
    while k < k_r - n_est_stop, frozen after (docs/paper.md section 3, docs/design.md section 3)."""
    k_r, phi, rows = run_adaptive_trace(fmu_file, mode=1, seed=seed)
    L = np.array([GAINS["Lambda1"], GAINS["Lambda2"]])
    KD = np.array([GAINS["KD1"], GAINS["KD2"]])
    G = np.array([[GAINS["gamma1_M12"], GAINS["gamma1_M11"], GAINS["gamma1_Mg1"], GAINS["gamma1_D1"], GAINS["gamma1_F1"]],
                  [GAINS["gamma2_M12"], GAINS["gamma2_M22"], GAINS["gamma2_Mg2"], GAINS["gamma2_D2"], GAINS["gamma2_F2"]]])
    lam = np.array([GAINS["lambda_pen1"], GAINS["lambda_pen2"]])
    n_checked = n_updates = 0
    for k, q, qdot, o in rows:
        qd = np.array([o["qd1"], o["qd2"]])
        qd_dot = np.array([o["qd1_dot"], o["qd2_dot"]])
        qd_dd = np.array([o["qd1_ddot"], o["qd2_ddot"]])
        e, ed = qd - q, qd_dot - qdot
        tau_f = KD * (ed + L * e)
        z = zeta(q, qdot, qd_dd + L * ed)
        estimating = k < k_r - GAINS["n_est_stop"]
        assert o["estimating"] == estimating, k
        if estimating:
            prev = phi.copy()
            phi = phi + 2 * G * z * tau_f[:, None]
            dD1 = +(prev[0, 0] - prev[1, 0]) / 2   # dDelta_1^2/dphi_11
            dD2 = -(prev[0, 0] - prev[1, 0]) / 2   # dDelta_2^2/dphi_21
            phi[0, 0] -= G[0, 0] * lam[0] * dD1
            phi[1, 0] -= G[1, 0] * lam[1] * dD2
            n_updates += 1
        tau = (z * phi).sum(axis=1) + tau_f
        scale_tau = (np.abs(z * phi)).sum(axis=1) + np.abs(tau_f)
        for j in range(2):
            assert close(o[f"e{j+1}"], e[j], abs(qd[j]) + abs(q[j]))
            assert close(o[f"e{j+1}_dot"], ed[j], abs(qd_dot[j]) + abs(qdot[j]))
            assert close(o[f"tau_f{j+1}"], tau_f[j], KD[j] * (abs(ed[j]) + L[j] * abs(e[j])) + 1e-300)
            assert close(o[f"tau{j+1}"], tau[j], scale_tau[j] + 1e-12), (k, j, o[f"tau{j+1}"], tau[j])
        np.testing.assert_allclose(o["phi"], phi, rtol=1e-11, atol=1e-14)
        n_checked += 1
    assert n_checked == len(rows) and n_updates == k_r - GAINS["n_est_stop"]
    assert any(r[2][0] == 0.0 for r in rows)  # the sgn(0) samples were exercised


def test_nominal_compensator_is_eq_3_plus_eq_5(fmu_file):
    """Mode 0: tau = Y(qd, qd', qd'') a_nominal + KD (e' + Lambda e), estimates never change."""
    k_r, phi0, rows = run_adaptive_trace(fmu_file, mode=0, seed=3)
    L = np.array([GAINS["Lambda1"], GAINS["Lambda2"]])
    KD = np.array([GAINS["KD1"], GAINS["KD2"]])
    for k, q, qdot, o in rows:
        qd = np.array([o["qd1"], o["qd2"]])
        qd_dot = np.array([o["qd1_dot"], o["qd2_dot"]])
        qd_dd = np.array([o["qd1_ddot"], o["qd2_ddot"]])
        tau_f = KD * ((qd_dot - qdot) + L * (qd - q))
        z = zeta(qd, qd_dot, qd_dd)
        tau = (z * phi0).sum(axis=1) + tau_f
        scale = np.abs(z * phi0).sum(axis=1) + np.abs(tau_f)
        for j in range(2):
            assert close(o[f"tau{j+1}"], tau[j], scale[j] + 1e-12), (k, j)
        assert np.array_equal(o["phi"], phi0)
        assert not o["estimating"]


def test_penalty_contracts_the_m12_difference_geometrically(fmu_file):
    """With zero tracking error (q = qd, q' = qd') tau_f = 0, so only the penalty acts: the two M12
    estimates' difference is multiplied by exactly 1 - (gamma1_M12 lambda_1 + gamma2_M12 lambda_2)/2
    per estimation sample, and their mean is kept when gamma1 lambda1 = gamma2 lambda2. (The rates
    fed are the reference's of each sample, so the feedback must see this sample's rates:
    adapt_rate_blend = 0; with the blend e' would be b (qd'(k-1) - qd'(k)).)"""
    params = {"mode": 1, "phi1_M12_0": 0.06, "phi2_M12_0": 0.03, "gamma1_M12": 1e-4, "gamma2_M12": 1e-4,
              "lambda_pen1": 3e3, "lambda_pen2": 3e3, "adapt_rate_blend": 0.0}
    kappa = (1e-4 * 3e3 + 1e-4 * 3e3) / 2
    # a second instance runs one sample ahead and provides the reference of the next sample
    with Controller(fmu_file, params) as c, Controller(fmu_file, params, logging_on=False) as ref:
        diffs = []
        for k in range(12):
            ref.step([0.0, 0.0, 0.0, 0.0])
            qd = ref.get("qd1", "qd2", "qd1_dot", "qd2_dot")  # reference of sample k
            c.step(qd)
            assert c.get("tau_f1") == 0.0 and c.get("tau_f2") == 0.0
            p1, p2 = c.get("phi1_M12", "phi2_M12")
            diffs.append(p1 - p2)
            assert abs((p1 + p2) / 2 - 0.045) < 1e-15
    expected = 0.03 * (1 - kappa) ** np.arange(1, 13)
    np.testing.assert_allclose(diffs, expected, rtol=1e-12)


def test_saturation_is_reported_flag_count_and_one_warning(fmu_file):
    """tau is clipped to +-tau_max, `saturated` is set at those samples, `sat_count` counts them
    and one logStatusWarning is issued per throw (never silent)."""
    with Controller(fmu_file, {"mode": 1, "tau_max1": 40.0, "tau_max2": 20.0}) as c:
        n_sat = 0
        for k in range(10):
            c.step([-1.0, -1.0, -20.0, -20.0])   # far behind the reference: large positive tau_f
            t1, t2, sat, cnt = c.get("tau1", "tau2", "saturated", "sat_count")
            assert abs(t1) <= 40.0 and abs(t2) <= 20.0
            if sat:
                n_sat += 1
                assert t1 == 40.0 or t2 == 20.0 or t1 == -40.0 or t2 == -20.0
            assert cnt == n_sat
        assert n_sat == 10
        warnings = [m for s, cat, m in c.messages if s == 1 and "saturated" in m]
        assert len(warnings) == 1 and [cat for s, cat, m in c.messages if "saturated" in m] == ["logStatusWarning"]
