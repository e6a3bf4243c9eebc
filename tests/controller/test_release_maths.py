"""The maths of the sub-sample release and of the belt observer in C (linalg.c, observer.c,
predictor.c), called through ctypes without the FMU (tests/helpers/cmaths.py), against numpy/scipy.

Tolerances: the matrix functions are compared at 1e-12 relative (both sides are accurate to a few
1e-15; 16 x 16 products add rounding); the flexible model's accelerations at 1e-12 relative
(the same equations written twice, from the Lagrangian here and term by term in C); instants at
1e-8 s (the C search stops at 1e-9 s; 1e-8 s moves the hit by 1e-7 m, while one sample of 6 ms
moves it by 5 cm)."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_discrete_are
from scipy.optimize import brentq, minimize_scalar

import cmaths as cm
from cosim.trajectory import plan_throw, reference

T_C = 0.024684857839036          # s: t_r = 0.306 s = 51 samples in the paper scenario at t_t = 0.8 s
TS = 0.006
L1 = L2 = 0.304
G, XE, YE = 9.81, -2.0, 0.5
LAM, KD = np.array([20.0, 20.0]), np.array([2.0, 1.0])
# rigid parameters of the plant's default arm (plant.rigid_parameters), per joint [M12, Mjj, Mgj, Dj, Fj]
PHI = np.array([[0.05406336, 0.13414549, 4.5031824, 0.05, 0.1], [0.05406336, 0.05097109, 1.7446104, 0.05, 0.1]])
J_ROTOR, K_BELT, D_BELT = 0.01, 400.0, 0.1


@pytest.fixture(scope="module")
def so(tmp_path_factory):
    return cm.build(tmp_path_factory.mktemp("cmaths"))


@pytest.fixture(scope="module")
def plans(so):
    return cm.plan(so, t_c=T_C), plan_throw(0.265, 0.54, t_t=0.8, t_c=T_C)


def arr(values):
    return cm.doubles(np.ravel(values))


# --- linalg -------------------------------------------------------------------------------------

@pytest.mark.parametrize("n,scale", [(4, 0.05), (8, 1.0), (8, 30.0), (16, 3.0)])
def test_expm_n_equals_scipy_expm_to_1e_12(so, n, scale):
    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n)) * scale / math.sqrt(n)
    E = (ctypes.c_double * (n * n))()
    assert so.expm_n(n, arr(A), E) == 1
    ref = expm(A)
    assert np.max(np.abs(np.array(E).reshape(n, n) - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_expm_n_refuses_a_size_above_16_and_a_nan(so):
    E = (ctypes.c_double * 289)()
    assert so.expm_n(17, arr(np.eye(17)), E) == 0
    assert so.expm_n(2, arr([1.0, math.nan, 0.0, 1.0]), E) == 0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_spd_inverse_equals_numpy_and_refuses_an_indefinite_matrix(so, n):
    rng = np.random.default_rng(n)
    B = rng.standard_normal((n, n))
    S = B @ B.T + 0.1 * np.eye(n)
    Si = (ctypes.c_double * 9)()
    assert so.spd_inverse(n, arr(S), Si) == 1
    assert np.allclose(np.array(Si[:n * n]).reshape(n, n), np.linalg.inv(S), rtol=1e-12, atol=0)
    assert so.spd_inverse(n, arr(-S), Si) == 0


# --- the flexible-arm model ---------------------------------------------------------------------

def lagrange_accelerations(x, tau, phi=PHI, k=K_BELT, d=D_BELT, Jr=J_ROTOR):
    """theta1'', theta2'', phi_m2'' from the Lagrangian of link 1, link 2 and rotor 2 behind the
    belt: T = 1/2 M11 w1^2 + M12 cos(th2 - th1) w1 w2 + 1/2 (M22 - Jr) w2^2 + 1/2 Jr wp^2,
    V = Mg1 sin th1 + Mg2 sin th2 + 1/2 k (ph - th2)^2, Rayleigh dissipation of D1 on w1, of the
    elbow D2 on w2 - w1 and of the belt d on wp - w2, Coulomb F1, F2 on the same rates, and the
    bias torques f1, f2 acting on th1, th2."""
    th1, th2, ph, w1, w2, wp, f1, f2 = x
    M12 = 0.5 * (phi[0][0] + phi[1][0])
    c, s = math.cos(th2 - th1), math.sin(th2 - th1)
    M = np.array([[phi[0][1], M12 * c, 0.0], [M12 * c, phi[1][1] - Jr, 0.0], [0.0, 0.0, Jr]])
    w = np.array([w1, w2, wp])
    # dM/dq_i (only the M12 cos entries depend on the angles)
    dM = [np.array([[0, M12 * s, 0], [M12 * s, 0, 0], [0, 0, 0.0]]),
          np.array([[0, -M12 * s, 0], [-M12 * s, 0, 0], [0, 0, 0.0]]), np.zeros((3, 3))]
    Mdot_w = sum(dM[i] * w[i] for i in range(3)) @ w
    dT_dq = np.array([0.5 * w @ dM[i] @ w for i in range(3)])
    dV = np.array([phi[0][2] * math.cos(th1), phi[1][2] * math.cos(th2) - k * (ph - th2), k * (ph - th2)])
    rel, tw = w2 - w1, wp - w2
    diss = np.array([phi[0][3] * w1 + phi[0][4] * np.sign(w1) - phi[1][3] * rel - phi[1][4] * np.sign(rel),
                     phi[1][3] * rel + phi[1][4] * np.sign(rel) - d * tw, d * tw])
    Q = np.array([tau[0] + f1, f2, tau[1]])
    return np.linalg.solve(M, Q - Mdot_w + dT_dq - dV - diss)


def model(so, k=K_BELT, d=D_BELT, phi=PHI):
    return cm.flex_model(phi, k_belt=k, d_belt=d, J_rotor=J_ROTOR)


STATES = [np.array([0.3, 0.1, 0.104, 5.0, 7.0, 7.4, 0.0, 0.0]),
          np.array([1.26, 0.97, 0.975, 7.6, 9.5, 9.2, 0.3, -0.2]),
          np.array([-0.4, 2.5, 2.49, -3.0, 1.0, 0.5, -1.0, 0.5])]


@pytest.mark.parametrize("x", STATES)
def test_flex_model_accelerations_equal_the_lagrange_equations(so, x):
    m = model(so)
    tau = (3.0, -1.5)
    xd = (ctypes.c_double * 6)()
    assert so.flex_derivative(ctypes.byref(m), arr(x), arr(tau), xd) == 1
    ref = lagrange_accelerations(x, tau)
    assert np.allclose(np.array(xd[:3]), x[3:6], rtol=0, atol=0)
    assert np.allclose(np.array(xd[3:]), ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


def test_flex_model_refuses_a_rotor_inertia_above_the_M22_estimate(so):
    m = cm.flex_model(PHI, J_rotor=PHI[1][1] * 1.01)
    xd = (ctypes.c_double * 6)()
    assert so.flex_derivative(ctypes.byref(m), arr(STATES[0]), arr((0.0, 0.0)), xd) == 0
    assert so.flex_substeps(ctypes.byref(m), 0.006) == 0


def test_flex_substeps_resolve_the_belt_mode_and_refuse_a_belt_too_stiff(so):
    """Substeps = ceil(rho dt / 1): rho = sqrt(k (M11/det + 1/Jr)) + d (M11/det + 1/Jr), the belt
    mode's magnitude at |cos| = 1 (264 rad/s here); a belt that needs more than 32 substeps per
    6 ms (rho > 5333 rad/s, k ~ 1.6e5 N m/rad here) is refused."""
    M11, M12, J2 = PHI[0][1], PHI[0][0], PHI[1][1] - J_ROTOR
    chi = M11 / (M11 * J2 - M12 ** 2) + 1 / J_ROTOR
    for k in (150.0, 400.0, 5000.0, 1.5e5):
        rho = math.sqrt(k * chi) + D_BELT * chi
        assert so.flex_substeps(ctypes.byref(model(so, k=k)), TS) == max(1, math.ceil(rho * TS))
    assert so.flex_substeps(ctypes.byref(model(so, k=2e5)), TS) == 0


def energy(x, phi=PHI, k=K_BELT, Jr=J_ROTOR):
    th1, th2, ph, w1, w2, wp = x[:6]
    M12 = 0.5 * (phi[0][0] + phi[1][0])
    T = 0.5 * phi[0][1] * w1 ** 2 + M12 * math.cos(th2 - th1) * w1 * w2 + 0.5 * (phi[1][1] - Jr) * w2 ** 2 \
        + 0.5 * Jr * wp ** 2
    return T + phi[0][2] * math.sin(th1) + phi[1][2] * math.sin(th2) + 0.5 * k * (ph - th2) ** 2


def test_flex_propagation_conserves_energy_without_losses_at_fourth_order(so):
    """No friction, no belt damping, no torque: the energy of a 0.3 s swing is conserved up to the
    RK4 error, which falls by about 2^4 = 16 when the substep halves (calls of 6, 1.5 and 0.75 ms
    give substeps of 3, 1.5 and 0.75 ms here); with the 3 ms substep of a 6 ms sample the drift
    stays below 2e-4 of the energy (the belt mode loses (|lambda| h)^6 / 144 per step)."""
    phi = PHI.copy()
    phi[:, 3:] = 0.0
    m = cm.flex_model(phi, k_belt=K_BELT, d_belt=0.0, J_rotor=J_ROTOR)
    drifts = []
    for dt in (0.006, 0.0015, 0.00075):
        x = arr(STATES[1] * [1, 1, 1, 1, 1, 1, 0, 0])
        E0 = energy(np.array(x[:6]), phi)
        for _ in range(round(0.3 / dt)):
            assert so.flex_propagate(ctypes.byref(m), x, arr((0.0, 0.0)), dt, None) == 1
        drifts.append(abs(energy(np.array(x[:6]), phi) - E0) / abs(E0))
    assert drifts[0] < 2e-4
    assert drifts[1] / drifts[2] > 10.0


def test_flex_propagation_and_its_dense_output_follow_an_accurate_integration(so):
    """6 ms with a torque held, against solve_ivp (DOP853, rtol 1e-12): two RK4 substeps with
    |lambda| h = 0.8 for the belt mode err by about (|lambda| h)^5 / 120 = 3e-3 of its motion per
    step; the belt's twist rate here is 0.3 rad/s, so the rates must agree to 1e-3 rad/s and the
    angles to 1e-5 rad, also between the substeps (cubic Hermite dense output). Compared with the
    observer's own error (a few 0.01 rad/s) this is small."""
    m = model(so)
    x0 = STATES[1]
    tau = (4.0, 2.0)
    traj = cm.FlexTrajectory()
    x = arr(x0)
    assert so.flex_propagate(ctypes.byref(m), x, arr(tau), TS, ctypes.byref(traj)) == 1
    rhs = lambda t, y: np.concatenate([y[3:6], lagrange_accelerations(np.concatenate([y, x0[6:]]), tau)])
    sol = solve_ivp(rhs, (0, TS), x0[:6], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert traj.n == 2 and traj.h == pytest.approx(TS / 2, rel=1e-15)
    assert np.max(np.abs(np.array(x[:3]) - sol.y[:3, -1])) < 1e-5
    assert np.max(np.abs(np.array(x[3:6]) - sol.y[3:, -1])) < 1e-3
    assert np.array_equal(np.array(x[6:]), x0[6:])
    out = (ctypes.c_double * 6)()
    for u in np.linspace(0, TS, 13):
        so.flex_trajectory_eval(ctypes.byref(traj), u, out)
        ref = sol.sol(u)
        assert np.max(np.abs(np.array(out[:3]) - ref[:3])) < 1e-5
        assert np.max(np.abs(np.array(out[3:]) - ref[3:])) < 1e-3


# --- the observer -------------------------------------------------------------------------------

def numpy_gain(phi, c, k, d, Jr, Ts, n_meas, sd_torque=(1.0, 1.0, 0.1), sd_bias=100.0, sd_enc=2e-5):
    """The observer design written out with scipy: continuous model (belt, mass matrix at the
    elbow cosine c, bias torques), Van Loan discretisation, solve_discrete_are."""
    M12 = 0.5 * (phi[0][0] + phi[1][0]) * c
    M = np.array([[phi[0][1], M12, 0], [M12, phi[1][1] - Jr, 0], [0, 0, Jr]])
    S = np.outer([0, 1, -1], [0, 1, -1])
    Mi = np.linalg.inv(M)
    A = np.zeros((8, 8))
    A[:3, 3:6] = np.eye(3)
    A[3:6, :3], A[3:6, 3:6], A[3:6, 6:] = -k * Mi @ S, -d * Mi @ S, Mi[:, :2]
    Gq = np.zeros((8, 5))
    Gq[3:6, :3], Gq[6, 3], Gq[7, 4] = Mi, 1.0, 1.0
    Qc = Gq @ np.diag(np.square([*sd_torque, sd_bias, sd_bias])) @ Gq.T
    E = expm(np.block([[-A, Qc], [np.zeros((8, 8)), A.T]]) * Ts)
    Phi = E[8:, 8:].T
    Qd = Phi @ E[:8, 8:]
    H = np.zeros((n_meas, 8))
    for row, col in enumerate((0, 2, 1)[:n_meas]):
        H[row, col] = 1.0
    R = sd_enc ** 2 * np.eye(n_meas)
    P = solve_discrete_are(Phi.T, H.T, Qd, R)
    return P @ H.T @ np.linalg.inv(H @ P @ H.T + R), Phi, H


def c_gain(so, m, c, n_meas, Ts=TS):
    g, msg = cm.ObserverGain(), ctypes.create_string_buffer(400)
    ok = so.observer_gain(ctypes.byref(m), c, Ts, n_meas, ctypes.byref(g), msg, 400)
    return ok, g, msg.value.decode()


@pytest.mark.parametrize("k,n_meas", [(400.0, 2), (150.0, 2), (400.0, 3), (5000.0, 2)])
def test_observer_gain_equals_the_scipy_riccati_solution(so, k, n_meas):
    c = math.cos(0.968 - 1.261)
    ok, g, msg = c_gain(so, model(so, k=k), c, n_meas)
    assert ok == 1, msg
    K = np.array([[g.K[i][a] for a in range(n_meas)] for i in range(8)])
    ref, _, _ = numpy_gain(PHI, c, k, D_BELT, J_ROTOR, TS, n_meas)
    assert np.max(np.abs(K - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert 10 < g.iterations < 1000


def test_observer_gain_refuses_a_rotor_inertia_above_M22_with_a_message(so):
    ok, _, msg = c_gain(so, cm.flex_model(PHI, J_rotor=0.2), 1.0, 2)
    assert ok == 0 and "rotor2_inertia = 0.2" in msg


def test_observer_recovers_the_link_state_of_its_own_model(so):
    """The truth is the observer's own model (same parameters) driven by a chirp torque; the
    observer starts with the belt twist 2 mrad wrong, the link-2 rate 0.5 rad/s wrong and sees
    noise-free motor angles only. Its error then decays like the linear observer's (spectral
    radius of (I - K H) Phi: 0.56 per sample, below 0.7 asserted): after 80 samples the link-2
    angle is within 1e-7 rad and its rate within 1e-5 rad/s (the nonlinear terms are not in the
    gain design, so the decay is slower than 0.56^80)."""
    m = model(so)
    c = math.cos(-0.3)
    ok, g, msg = c_gain(so, m, c, 2)
    K, Phi, H = numpy_gain(PHI, c, K_BELT, D_BELT, J_ROTOR, TS, 2)
    rho = np.max(np.abs(np.linalg.eigvals((np.eye(8) - K @ H) @ Phi)))
    assert rho < 0.7
    truth = arr([0.2, -0.1, -0.1 + 0.004, 0.0, 0.0, 0.0, 0.0, 0.0])
    est = arr(np.array(truth[:]) + [0, -0.002, 0, 0, 0.5, 0, 0, 0])
    for n in range(80):
        tau = arr((2.0 * math.sin(9.0 * n * TS), 1.0 * math.sin(17.0 * n * TS) + 1.4))
        so.observer_correct(ctypes.byref(g), arr((truth[0], truth[2], 0.0)), est)
        so.flex_propagate(ctypes.byref(m), truth, tau, TS, None)
        so.flex_propagate(ctypes.byref(m), est, tau, TS, None)
    so.observer_correct(ctypes.byref(g), arr((truth[0], truth[2], 0.0)), est)
    assert abs(est[1] - truth[1]) < 1e-7
    assert abs(est[4] - truth[4]) < 1e-5


def test_observer_start_puts_the_belt_at_its_static_twist(so):
    """At rest the belt carries link 2's weight: k (phi_m2 - theta2) = Mg2 cos(theta2), solved by
    fixed-point iteration (contraction Mg2 / k = 4e-3: three iterations leave 1e-7 of the twist)."""
    m = model(so)
    x = (ctypes.c_double * 8)()
    so.observer_start(ctypes.byref(m), 2, arr((0.3, 0.5, 0.0)), arr((0.0, 0.0)), x)
    assert K_BELT * (x[2] - x[1]) == pytest.approx(PHI[1][2] * math.cos(x[1]), rel=1e-7)
    assert x[0] == 0.3 and x[2] == 0.5 and list(x[3:]) == [0.0] * 5


# --- the predictor ------------------------------------------------------------------------------

def error_matrix(phi, q, reference_loop=0):
    """Eq. 20, e'' = -Lambda e' - M^-1 KD (e' + Lambda e); with reference_loop the loop of a model
    torque on the reference, e'' = -M^-1 KD (e' + Lambda e)."""
    m12 = 0.5 * (phi[0, 0] + phi[1, 0]) * np.cos(q[1] - q[0])
    M = np.array([[phi[0, 1], m12], [m12, phi[1, 1]]])
    MK = np.linalg.solve(M, np.diag(KD))
    own = np.zeros((2, 2)) if reference_loop else np.diag(LAM)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-MK @ np.diag(LAM), -own - MK]])


def numpy_curve(plan, phi, q, qdot, t_k, latency, reference_loop=0):
    """e_y of the command at t_k + tau (the object leaving at + latency), the error dynamics
    (error_matrix) with scipy's expm."""
    A = error_matrix(phi, q, reference_loop)
    qd, qdd, _ = reference(plan, t_k)
    x0 = np.concatenate([qd - q, qdd - qdot])

    def e_y(tau):
        u = latency + tau
        x = expm(A * u) @ x0
        a, b, _ = reference(plan, t_k + u)
        return target_error_np(a - x[:2], b - x[2:])
    return e_y


def target_error_np(q, qd):
    x = L1 * np.cos(q[0]) + L2 * np.cos(q[1])
    y = L1 * np.sin(q[0]) + L2 * np.sin(q[1])
    xd = -L1 * np.sin(q[0]) * qd[0] - L2 * np.sin(q[1]) * qd[1]
    yd = L1 * np.cos(q[0]) * qd[0] + L2 * np.cos(q[1]) * qd[1]
    tf = (XE - x) / xd
    return YE - (y + yd * tf - 0.5 * G * tf * tf)


def predictor_input(latency, subsample, reference_loop=0):
    return cm.PredictorInput(l1=L1, l2=L2, g=G, x_e=XE, y_e=YE, Lambda=cm.D2(*LAM), KD=cm.D2(*KD), Ts=TS,
                             latency=latency, subsample=subsample, reference_loop=reference_loop)


def c_choose(so, plans, q, qdot, k, k_last, latency, subsample, flex=None, reference_loop=0):
    st = cm.PredictorStart(q=cm.D2(*q), q_dot=cm.D2(*qdot), flex=ctypes.pointer(flex) if flex else None)
    res = cm.PredictorResult()
    so.predict_release_time(ctypes.byref(predictor_input(latency, subsample, reference_loop)), ctypes.byref(plans[0]),
                            ctypes.byref(cm.phi_array(PHI)), ctypes.byref(st), k, k_last, ctypes.byref(res))
    return res


def offset_state(plan, k, de, dw):
    qd, qdd, _ = reference(plan, k * TS)
    return qd + np.asarray(de), qdd + np.asarray(dw)


# tracking errors of a few mrad and tens of mrad/s, as in the window of a throw
OFFSETS = [((-1e-3, 2e-3), (-0.02, 0.03)), ((4e-3, -3e-3), (0.1, -0.2)), ((0.0, 0.0), (0.0, 0.0))]


@pytest.mark.parametrize("reference_loop", [0, 1], ids=["eq20", "reference_loop"])
@pytest.mark.parametrize("latency", [0.0, 0.002, 0.009])
@pytest.mark.parametrize("de,dw", OFFSETS)
def test_sub_sample_instant_is_the_first_zero_of_the_predicted_error(so, plans, latency, de, dw, reference_loop):
    """At every window sample k = 47 .. 55 against the numpy curve e_y(tau) on [0, (55 - k) Ts]
    (with Eq. 20, and with the reference loop's error dynamics)
    (brentq on the first sign change of a 0.25 ms scan): when its first zero lies in this sample
    (tau < Ts) the C releases there (best = k, delay = tau to 1e-8 s, |e_y| < 1e-6 m); when it lies
    later the C waits and reports the zero of the chord between the two samples around it, within
    2e-4 s (e_y's slope changes by a few % per sample); without a zero the C takes the smallest
    |e_y| (scipy's bounded minimiser) when it lies in this sample, to 1e-6 s, and waits otherwise.
    At the last sample it releases with delay 0."""
    plan = plans[1]
    for k in range(47, 56):
        q, qdot = offset_state(plan, k, de, dw)
        res = c_choose(so, plans, q, qdot, k, 55, latency, 1, reference_loop=reference_loop)
        f = numpy_curve(plan, PHI, q, qdot, k * TS, latency, reference_loop)
        grid = np.linspace(0, (55 - k) * TS, 24 * (55 - k) + 1) if k < 55 else np.array([0.0])
        vals = np.array([f(t) for t in grid])
        tau_c = (res.best - k) * TS + res.delay
        assert 0.0 <= res.delay < TS
        assert res.e_y_now == pytest.approx(f(0.0), abs=1e-9)
        assert res.n_eval <= (55 - k) + 1 + 2 * 60
        cross = np.flatnonzero(vals[:-1] * vals[1:] <= 0)
        if k == 55:
            assert res.best == 55 and res.delay == 0.0
            continue
        if len(cross):
            tau = brentq(f, grid[cross[0]], grid[cross[0] + 1], xtol=1e-13)
            tol = 1e-8 if tau < TS else 2e-4
        else:
            i = int(np.argmin(np.abs(vals)))
            lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
            tau = minimize_scalar(lambda t: abs(f(t)), bounds=(lo, hi), method="bounded",
                                  options={"xatol": 1e-10}).x
            tol = 1e-6 if tau < TS else None
        assert (res.best == k) == (tau < TS), (k, tau, tau_c)
        if res.best == k:
            assert tau_c == pytest.approx(tau, abs=tol), k
            assert res.e_y == pytest.approx(f(tau_c), abs=1e-9)
            if len(cross):
                assert abs(res.e_y) < 1e-6
        elif tol is not None:
            assert tau_c == pytest.approx(tau, abs=tol), k


@pytest.mark.parametrize("latency", [0.0, 0.003])
def test_samples_only_choice_is_the_paper_candidate_scan(so, plans, latency):
    """subsample = 0: the sample of the smallest |e_y| among n = k .. k_last (first on ties),
    delay 0, e_y equal to numpy's at that sample."""
    plan = plans[1]
    for k in range(47, 56):
        q, qdot = offset_state(plan, k, *OFFSETS[1])
        res = c_choose(so, plans, q, qdot, k, 55, latency, 0)
        f = numpy_curve(plan, PHI, q, qdot, k * TS, latency)
        vals = [abs(f(n * TS)) for n in range(56 - k)]
        assert res.best == k + int(np.argmin(vals)) and res.delay == 0.0
        assert res.e_y == pytest.approx(f((res.best - k) * TS), abs=1e-9)


def test_prediction_from_a_flexible_trajectory_takes_its_states_then_the_error_dynamics(so, plans):
    """With a flexible trajectory over [t_k, t_k + Ts] the state at u <= Ts is the trajectory's
    (Hermite), after that Eq. 20 from the trajectory's state at Ts: e_y is continuous at u = Ts and
    equals the numpy curve started from that state beyond."""
    plan = plans[1]
    k = 50
    q, qdot = offset_state(plan, k, *OFFSETS[0])
    x0 = np.array([q[0], q[1], q[1] + 2e-3, qdot[0], qdot[1], qdot[1] + 0.1, 0.2, -0.1])
    traj = cm.FlexTrajectory()
    so.flex_propagate(ctypes.byref(model(so)), arr(x0), arr((5.0, 2.0)), TS, ctypes.byref(traj))
    st = cm.PredictorStart(q=cm.D2(*q), q_dot=cm.D2(*qdot), flex=ctypes.pointer(traj))
    pin = predictor_input(0.002, 1)
    out = (ctypes.c_double * 6)()
    so.flex_trajectory_eval(ctypes.byref(traj), TS, out)
    # Eq. 20 from the flexible state at Ts, with M_hat at the start state's q (as the C does)
    m12 = 0.5 * (PHI[0, 0] + PHI[1, 0]) * np.cos(q[1] - q[0])
    MK = np.linalg.solve(np.array([[PHI[0, 1], m12], [m12, PHI[1, 1]]]), np.diag(KD))
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-MK @ np.diag(LAM), -np.diag(LAM) - MK]])
    qd, qdd, _ = reference(plan, (k + 1) * TS)
    xs = np.concatenate([qd - [out[0], out[1]], qdd - [out[3], out[4]]])

    def e_c(delay):
        e = ctypes.c_double()
        assert so.predict_target_error(ctypes.byref(pin), ctypes.byref(plans[0]), ctypes.byref(cm.phi_array(PHI)),
                                       ctypes.byref(st), k, delay, ctypes.byref(e)) == 1
        return e.value
    for delay in (0.0, 0.001, 0.0035):
        so.flex_trajectory_eval(ctypes.byref(traj), delay + 0.002, out)
        assert e_c(delay) == pytest.approx(target_error_np([out[0], out[1]], [out[3], out[4]]), abs=1e-12)
    for delay in (0.0045, 0.009, 0.02):
        o = delay + 0.002 - TS
        x = expm(A * o) @ xs
        a, b, _ = reference(plan, k * TS + delay + 0.002)
        assert e_c(delay) == pytest.approx(target_error_np(a - x[:2], b - x[2:]), abs=1e-10)
    assert e_c(0.004 - 1e-9) == pytest.approx(e_c(0.004 + 1e-9), abs=1e-7)
