"""The FMU's planner (paper Sec. 3, Eq. 15-18; docs/design.md section 2) against an independent
numpy solution, and the reference trajectory read from the FMU's qd outputs."""
from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import Controller

L1 = L2 = 0.304
G = 9.81
PE = np.array([-2.0, 0.5])


def ik(x, y):
    """theta1 >= theta2 branch, written from the law of cosines."""
    D = (x * x + y * y - L1 ** 2 - L2 ** 2) / (2 * L1 * L2)
    rel = -np.arccos(D)
    th1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(rel), L1 + L2 * np.cos(rel))
    return np.array([th1, th1 + rel])


def jac(th):
    return np.array([[-L1 * np.sin(th[0]), -L2 * np.sin(th[1])], [L1 * np.cos(th[0]), L2 * np.cos(th[1])]])


def joint_rates(th, pr, tf):
    """Eq. 17 then the inverse Jacobian."""
    v = np.array([(PE[0] - pr[0]) / tf, (PE[1] - pr[1] + 0.5 * G * tf ** 2) / tf])
    return np.linalg.solve(jac(th), v)


def numpy_plan(pr, t_t, t_c, th0=(0.0, 0.0)):
    """All valid t_f by np.roots on (T - t_f) w_j t_f = 2 dtheta_j t_f written as a polynomial."""
    th = ik(*pr)
    dth = th - np.asarray(th0)
    valid = []
    for j in range(2):
        # w_j(t) t = c_j + d_j t^2 with c_j, d_j from two evaluations of the linear map
        wt0 = joint_rates(th, pr, 1.0) * 1.0           # c + d
        wt2 = joint_rates(th, pr, 2.0) * 2.0           # c + 4 d
        d = (wt2 - wt0) / 3
        c = wt0 - d
        T = t_t + t_c
        roots = np.roots([-d[j], T * d[j], -(c[j] + 2 * dth[j]), T * c[j]])
        for r in roots[np.abs(roots.imag) < 1e-9].real:
            if not 0 < r < t_t:
                continue
            w = joint_rates(th, pr, r)
            ratio = dth / w
            if ratio[j] < ratio[1 - j] - 1e-12 or np.any(ratio <= 0) or np.any(ratio - t_c <= 0):
                continue
            if all(abs(r - v[0]) > 1e-9 for v in valid):
                valid.append((r, np.max(np.abs(w)), w, th))
    return valid


@pytest.mark.parametrize("pr,t_c,th0", [((0.265, 0.54), 0.05, (0.0, 0.0)), ((0.265, 0.54), 0.02, (0.0, 0.0)),
                                        ((0.2, 0.45), 0.03, (0.1, -0.1)), ((0.2, 0.5), 0.04, (0.0, 0.0)),
                                        ((0.3, 0.5), 0.04, (0.0, 0.0))])
def test_planned_flight_time_satisfies_eq_18(fmu_file, pr, t_c, th0):
    """t_t = t_f + 2 max_j (theta_rj - theta0_j)/omega_rj - t_c to 1e-9 s with the angles from
    inverse kinematics and the rates from Eq. 17 (numpy); t_f is the valid root with the smallest
    max joint speed; n_solutions counts the valid roots."""
    params = {"x_r": pr[0], "y_r": pr[1], "t_c": t_c, "theta1_0": th0[0], "theta2_0": th0[1], "mode": 0,
              "n_est_stop": 0, "n_mod_before": 0}
    with Controller(fmu_file, params) as c:
        tf, tr, th1, th2, w1, w2, n_sol = c.get("t_f_plan", "t_r_plan", "theta1_r", "theta2_r", "omega1_r",
                                                 "omega2_r", "n_solutions")
        msgs = c.log_text()
    th = ik(*pr)
    w = joint_rates(th, pr, tf)
    residual = 0.8 - (tf + 2 * np.max((th - np.asarray(th0)) / w) - t_c)
    assert abs(residual) < 1e-9
    assert abs(tr - (0.8 - tf)) < 1e-12
    np.testing.assert_allclose([th1, th2], th, atol=1e-12)
    np.testing.assert_allclose([w1, w2], w, rtol=1e-9)
    assert th1 >= th2
    valid = numpy_plan(pr, 0.8, t_c, th0)
    best = min(valid, key=lambda v: v[1])
    assert n_sol == len(valid)
    assert abs(tf - best[0]) < 1e-9
    assert f"{n_sol} valid solution" in msgs  # "say so": the choice and the count are logged


def reference_trace(fmu_file, params, Ts=0.0005, t_end=1.2):
    p = dict(params, Ts=Ts, mode=0, n_est_stop=0, n_mod_before=0, n_mod_after=0)
    with Controller(fmu_file, p, logging_on=False) as c:
        plan = dict(zip(["t_r", "t_S1", "t_S2", "t_start1", "t_start2", "th1", "th2", "w1", "w2"],
                        c.get("t_r_plan", "t_S1", "t_S2", "t_start1", "t_start2", "theta1_r", "theta2_r",
                              "omega1_r", "omega2_r")))
        rows = []
        for k in range(int(round(t_end / Ts))):
            c.step([0.0, 0.0, 0.0, 0.0])
            rows.append([k * Ts, *c.get("qd1", "qd2", "qd1_dot", "qd2_dot", "qd1_ddot", "qd2_ddot", "stage")])
    return plan, np.array(rows)


@pytest.mark.parametrize("T_dec", [0.0, 0.25])
def test_reference_is_smooth_hits_the_release_state_and_stops(fmu_file, T_dec):
    """Sampled at 0.5 ms: the acceleration is continuous (consecutive samples differ by at most
    jerk_max * dt, jerk_max = 6 w / Ta^2, with a 10 percent margin), rate and angle are the
    integrals of acceleration and rate (trapezoid: its error w dt^2/T^2 per stage for the rate,
    O(dt^4) for the angle since the acceleration vanishes at the stage ends), at t_r the
    reference is at the planned release angle with the planned rate (constant stage: exact to
    1e-12), and after the deceleration the speed and acceleration are exactly zero."""
    plan, a = reference_trace(fmu_file, {"T_dec": T_dec})
    t, q, qd, qdd = a[:, 0], a[:, 1:3], a[:, 3:5], a[:, 5:7]
    dt = t[1] - t[0]
    for j in range(2):
        Ta = plan["t_S1"] - plan[f"t_start{j+1}"]
        Td = T_dec if T_dec > 0 else Ta
        w = plan[f"w{j+1}"]
        jerk = 6 * abs(w) / min(Ta, Td) ** 2
        assert np.max(np.abs(np.diff(qdd[:, j]))) <= 1.1 * jerk * dt
        v_int = qd[0, j] + np.concatenate([[0], np.cumsum(0.5 * (qdd[1:, j] + qdd[:-1, j]) * dt)])
        # trapezoid error of a stage = dt^2/12 (jerk(end) - jerk(start)) = -/+ w dt^2 / T^2 exactly
        assert np.max(np.abs(v_int - qd[:, j])) < 1.01 * abs(w) * dt ** 2 * (1 / Ta ** 2 + 1 / Td ** 2) + 1e-9
        q_int = q[0, j] + np.concatenate([[0], np.cumsum(0.5 * (qd[1:, j] + qd[:-1, j]) * dt)])
        assert np.max(np.abs(q_int - q[:, j])) < 1e-5
        stage2 = (t >= plan["t_S1"] + dt) & (t <= plan["t_S2"] - dt)
        assert stage2.sum() > 10
        np.testing.assert_allclose(qd[stage2, j], w, rtol=1e-12)
        np.testing.assert_allclose(q[stage2, j] - w * (t[stage2] - plan["t_r"]), plan[f"th{j+1}"], atol=1e-12)
        assert np.all(qdd[stage2, j] == 0.0)
        t_stop = plan["t_S2"] + Td
        after = t > t_stop + dt
        assert after.sum() > 10
        assert np.all(qd[after, j] == 0.0) and np.all(qdd[after, j] == 0.0)
        assert np.ptp(q[after, j]) == 0.0
        # moved w Ta / 2 + 2 t_c w + w Td / 2 in total
        assert abs(q[after, j][0] - (0.0 + w * Ta / 2 + w * (plan["t_S2"] - plan["t_S1"]) + w * Td / 2)) < 1e-12
    # stage output: 1 acceleration, 2 release stage, 3 deceleration, 4 hold
    stage = a[:, 7]
    assert set(stage) <= {0, 1, 2, 3, 4}
    assert np.all(np.diff(stage) >= 0)
    assert stage[np.argmin(np.abs(t - plan["t_r"]))] == 2
    assert stage[-1] == 4
