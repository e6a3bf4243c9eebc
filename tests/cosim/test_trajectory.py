"""The trajectory planner (cosim.trajectory) against docs/design.md section 2 and the paper's Eq. 15-18."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import trajectory as P

SCEN = dict(x_e=-2.0, y_e=0.5, t_t=0.8)


def random_feasible(n, seed=0):
    """n random feasible settings (release point, t_t, t_c, mark, initial angles)."""
    rng = np.random.default_rng(seed)
    N = 40 * n
    kw = dict(x_r=rng.uniform(-0.61, 0.61, N), y_r=rng.uniform(0.0, 0.61, N),
              x_e=rng.uniform(-2.5, -1.5, N), y_e=rng.uniform(0.2, 0.8, N),
              t_t=rng.uniform(0.6, 1.0, N), t_c=rng.uniform(0.002, 0.08, N),
              theta0=np.stack([rng.uniform(-0.3, 0.3, N), rng.uniform(-0.3, 0.3, N)], -1))
    b = P.solve(**kw)
    idx = np.flatnonzero(b.status == P.STATUS_OK)[:n]
    assert len(idx) == n
    return {k: v[idx] for k, v in kw.items()}, idx, b


# --- Eq. 18 and the release state --------------------------------------------------------

def test_flight_time_satisfies_eq18_to_1e9_and_to_1e12_when_both_joints_move():
    """t_t = t_f + 2 max_j (theta_rj - theta0_j)/omega_rj - t_c (Eq. 18) for 2000 random feasible
    settings: |residual| < 1e-9 s everywhere, < 1e-12 s where each joint turns by >= 0.01 rad
    (a joint that barely moves has a 0/0 ratio and Eq. 18 is ill-conditioned in it)."""
    kw, _, _ = random_feasible(2000)
    b = P.solve(**kw)
    r = (b.theta_r - b.theta0) / b.omega_r
    res = kw["t_t"] - (b.t_f + 2 * r.max(-1) - kw["t_c"])
    assert np.max(np.abs(res)) < 1e-9
    moving = np.all(np.abs(b.theta_r - b.theta0) > 0.01, axis=-1)
    assert moving.sum() > 1500
    assert np.max(np.abs(res[moving])) < 1e-12
    assert np.allclose(b.t_r, kw["t_t"] - b.t_f, atol=1e-12, rtol=0)


def test_scalar_plan_satisfies_eq18_and_the_parabola_hits_the_mark():
    """Paper release point, t_t = 0.8 s: Eq. 18 residual < 1e-12 s; the hand velocity J w equals
    Eq. 17 to 1e-12 m/s and the ideal parabola from the release state crosses x = x_e at y_e to
    1e-12 m; IK gives theta1 >= theta2 and FK returns p_r to 1e-12 m."""
    p = P.plan_throw(0.265, 0.54, t_c=0.02, **SCEN)
    assert abs(P.eq18_residual(p)) < 1e-12
    assert p.theta_r[0] >= p.theta_r[1]
    x, y = P.forward_kinematics(*p.theta_r)
    assert abs(x - 0.265) < 1e-12 and abs(y - 0.54) < 1e-12
    vx, vy = P.hand_velocity(*p.theta_r, *p.omega_r)
    assert abs(vx - (p.x_e - p.x_r) / p.t_f) < 1e-12
    assert abs(vy - (p.y_e - p.y_r + 0.5 * p.g * p.t_f**2) / p.t_f) < 1e-12
    tf = (p.x_e - x) / vx
    y_hit = y + vy * tf - 0.5 * p.g * tf**2
    assert abs(y_hit - p.y_e) < 1e-12
    assert abs(p.t_r + p.t_f - p.t_t) < 1e-12


def _reference_planner(x_r, y_r, x_e, y_e, t_t, t_c, theta0, l1=0.304, l2=0.304, g=9.81):
    """Independent scalar implementation with np.roots (design.md section 2, literally)."""
    D = (x_r**2 + y_r**2 - l1**2 - l2**2) / (2 * l1 * l2)
    if abs(D) >= 1:
        return None
    el = -math.acos(D)
    th1 = math.atan2(y_r, x_r) - math.atan2(l2 * math.sin(el), l1 + l2 * math.cos(el))
    th = np.array([th1, th1 + el])
    J = np.array([[-l1 * math.sin(th[0]), -l2 * math.sin(th[1])],
                  [l1 * math.cos(th[0]), l2 * math.cos(th[1])]])
    Ji = np.linalg.inv(J)
    c = Ji @ np.array([x_e - x_r, y_e - y_r])
    d = Ji[:, 1] * g / 2
    dth = th - np.asarray(theta0)
    T = t_t + t_c
    best = None
    for j in range(2):
        for z in np.roots([-d[j], T * d[j], -(c[j] + 2 * dth[j]), T * c[j]]):
            if abs(z.imag) > 1e-9:
                continue
            tf = z.real
            w = (c + d * tf**2) / tf
            r = dth / w
            if (1e-12 < tf < t_t - 1e-12 and r[j] >= r[1 - j] - 1e-12 and min(r) > t_c + 1e-12):
                if best is None or np.max(np.abs(w)) < best[1]:
                    best = (tf, np.max(np.abs(w)), w)
    return best


def test_vectorised_planner_equals_an_independent_np_roots_planner():
    """500 random feasible settings: the batch planner (closed-form cubic + Newton) and a literal
    scalar implementation with np.roots choose the same root: t_f and omega_r equal to 1e-9."""
    kw, _, b = random_feasible(500, seed=3)
    bb = P.solve(**kw)
    for i in range(500):
        ref = _reference_planner(kw["x_r"][i], kw["y_r"][i], kw["x_e"][i], kw["y_e"][i],
                                 kw["t_t"][i], kw["t_c"][i], kw["theta0"][i])
        assert ref is not None
        assert abs(ref[0] - bb.t_f[i]) < 1e-9
        assert np.max(np.abs(ref[2] - bb.omega_r[i])) < 1e-9 * max(1, ref[1])


def test_choice_among_valid_roots_is_the_smallest_max_joint_speed():
    """Paper point with t_t = 0.8, t_c = 0.02: two valid roots of Eq. 18 (t_r ~ 0.307 s and
    ~ 0.35 s); the planner reports n_solutions = 2 and takes the slower one (w_max ~ 9.42 rad/s)."""
    p = P.plan_throw(0.265, 0.54, t_c=0.02, **SCEN)
    assert p.n_solutions == 2
    assert p.t_r == pytest.approx(0.30683, abs=1e-4)
    assert p.w_max == pytest.approx(9.4185, abs=1e-3)
    # the other root is the one with joint 2 limiting: joint 1 would have to move faster
    ref = _reference_planner(0.265, 0.54, -2.0, 0.5, 0.8, 0.02, (0.0, 0.0))
    assert ref[0] == pytest.approx(p.t_f, abs=1e-12)


def test_joint_with_larger_ratio_starts_at_zero_and_the_other_later():
    """design.md: the joint with the larger r_j starts at t = 0 (to 1e-15 s), the other at
    t_start >= 0; both accelerations end at t_S1 = t_r - t_c, release stage ends at t_r + t_c."""
    kw, _, _ = random_feasible(1000, seed=5)
    b = P.solve(**kw)
    assert np.all(np.min(b.t_start, axis=-1) == 0.0)
    assert np.all(b.t_start >= 0)
    assert np.allclose(b.t_start + b.T_acc, b.t_S1[:, None], atol=1e-15)
    assert np.allclose(b.t_S1, b.t_r - kw["t_c"], atol=1e-15)
    assert np.allclose(b.t_S2, b.t_r + kw["t_c"], atol=1e-15)
    assert np.all(b.T_acc > 0)


# --- reference trajectory -----------------------------------------------------------------

@pytest.mark.parametrize("T_dec", [0.0, 0.15])
def test_reference_reaches_release_state_and_has_continuous_acceleration(T_dec):
    """qd(t_r) = theta_r and qd'(t_r) = omega_r to 1e-12; q, q', q'' continuous at every stage
    boundary (jump over +-1e-9 s below 1e-5 in each, the largest slope of q'' being ~2e3
    rad/s^3); zero speed and acceleration after the deceleration; q'' integrates to q' and q'
    to q (trapezoid on a 1e-5 s grid, to 1e-6)."""
    p = P.plan_throw(0.265, 0.54, t_c=0.02, T_dec=T_dec, **SCEN)
    q, qd, qdd = P.reference(p, p.t_r)
    assert np.allclose(q, p.theta_r, atol=1e-12, rtol=0)
    assert np.allclose(qd, p.omega_r, atol=1e-12, rtol=0)
    assert np.allclose(qdd, 0, atol=1e-12)
    eps = 1e-9
    for j in range(2):
        for tb in (p.t_start[j], p.t_S1, p.t_S2, p.t_S2 + p.T_dec[j]):
            lo = [v[j] for v in P.reference(p, tb - eps)]
            hi = [v[j] for v in P.reference(p, tb + eps)]
            assert np.allclose(lo, hi, atol=1e-5, rtol=0), (j, tb, lo, hi)
            assert abs(P.reference(p, tb)[2][j]) < 1e-5   # q'' is zero at every boundary
    q_end, qd_end, qdd_end = P.reference(p, np.array([p.t_end + 1e-9, p.t_end + 1.0]))
    assert np.all(qd_end == 0) and np.all(qdd_end == 0)
    assert np.allclose(q_end[0], q_end[1])
    # the final angle: theta_r + w t_c + w Td / 2
    exp = np.array(p.theta_r) + np.array(p.omega_r) * (p.t_c + np.array(p.T_dec) / 2)
    assert np.allclose(q_end[0], exp, atol=1e-12)
    t = np.arange(0, p.t_end + 0.01, 1e-5)
    q, qd, qdd = P.reference(p, t)
    dt = np.diff(t)[:, None]
    assert np.max(np.abs(np.cumsum((qdd[1:] + qdd[:-1]) / 2 * dt, axis=0) - qd[1:])) < 1e-6
    assert np.max(np.abs(q[0] + np.cumsum((qd[1:] + qd[:-1]) / 2 * dt, axis=0) - q[1:])) < 1e-6


def test_reference_before_start_is_rest_at_theta0():
    """Before its start each joint rests at theta0 (joint 2 starts later in the paper scenario,
    as in the paper's Fig. 9(a))."""
    p = P.plan_throw(0.265, 0.54, t_c=0.02, theta0=(0.1, -0.2), **SCEN)
    assert p.t_start[1] > 0.05
    q, qd, qdd = P.reference(p, [-1.0, 0.5 * p.t_start[1]])
    assert np.allclose(q[:, 1], -0.2) and np.all(qd[:, 1] == 0) and np.all(qdd[:, 1] == 0)


# --- torque --------------------------------------------------------------------------------

def test_torque_is_the_rigid_model_along_the_reference():
    """Plan.tau_max = max |Y(qd, qd', qd'') a| over the Ts/2 grid (design.md) with the nominal
    model; at release (qd'' = 0) tau matches docs/paper.md section 2 by hand to 1e-12 N m."""
    p = P.plan_throw(0.265, 0.54, t_c=0.02, **SCEN)
    t = np.arange(0, p.t_end + 1e-12, 0.003)
    tau = np.abs(P.rigid_torque(*P.reference(p, t)))
    assert np.allclose(p.tau_max, tau.max(axis=0), rtol=1e-12)
    M12, M11, Mg1, D1, F1, M22, Mg2, D2, F2 = P.NOMINAL_PHI
    (t1, t2), (w1, w2) = p.theta_r, p.omega_r
    s = math.sin(t2 - t1)  # c multiplies only accelerations, zero at release
    tau1 = -M12 * s * w2**2 + D1 * w1 + F1 * np.sign(w1) + Mg1 * math.cos(t1)
    tau2 = M12 * s * w1**2 + D2 * (w2 - w1) + F2 * np.sign(w2 - w1) + Mg2 * math.cos(t2)
    tr = P.rigid_torque(*P.reference(p, p.t_r))
    assert tr[0] == pytest.approx(tau1, abs=1e-12) and tr[1] == pytest.approx(tau2, abs=1e-12)
    # well within the FMU's default limits (40, 20) N m
    assert p.tau_max[0] < 40 and p.tau_max[1] < 20


# --- sample grid --------------------------------------------------------------------------

def test_t_c_for_sample_grid_puts_t_r_on_a_sample():
    """Default k (nearest sample to t_r at t_c = 0.02 s) is 51 for the paper point at t_t = 0.8 s:
    t_r = 51 * 6 ms = 0.306 s to 1e-12 s; k = 37 at t_t = 0.7 s likewise."""
    tc = P.t_c_for_sample_grid(0.265, 0.54, Ts=0.006, **SCEN)
    p = P.plan_throw(0.265, 0.54, t_c=tc, **SCEN)
    assert abs(p.t_r - 51 * 0.006) < 1e-12
    tc7 = P.t_c_for_sample_grid(0.265, 0.54, Ts=0.006, k=37, x_e=-2.0, y_e=0.5, t_t=0.7)
    p7 = P.plan_throw(0.265, 0.54, t_c=tc7, x_e=-2.0, y_e=0.5, t_t=0.7)
    assert abs(p7.t_r - 37 * 0.006) < 1e-12


def test_t_c_for_sample_grid_raises_when_no_t_c_reaches_the_sample():
    """With t_t = 0.8 s the paper point's t_r stays within ~[0.2955, 0.3104] s for every feasible
    t_c, so the paper's 54 samples (0.324 s) cannot be reached by t_c: ValueError naming k,
    the reachable t_r range and what to change."""
    with pytest.raises(ValueError, match=r"sample 54.*t_r ranges over \[0\.29\d+, 0\.31\d+\].*t_t"):
        P.t_c_for_sample_grid(0.265, 0.54, Ts=0.006, k=54, **SCEN)
