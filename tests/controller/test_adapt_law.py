"""The robust adaptive law of controller_fmu_src/control.c (docs/design.md section 3), called
directly through ctypes on control.c compiled here into a temporary shared library (no FMI shell):

- all modifications off is bit-identical to the paper's law (control_adaptive, Eq. 14);
- projection keeps every estimate in its bounds and the estimated inertia matrix positive definite
  with the margin, in every sample of a trace where the paper's law leaves them;
- no estimate changes in a sample whose torque saturates (skip_saturated);
- the normalised step changes the model torque zeta . phi by less than tau_f / nu per sample;
- the dead zone, the leakage and the low-pass filters do what their definitions say.

The ctypes structures mirror control.h; a small C program compiled with it prints sizeof and
offsetof of every field, so a change of the header that the mirror misses fails here first."""
from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

SRC = Path(__file__).resolve().parents[2] / "controller_fmu_src" / "maths"
CC = shutil.which("gcc") or shutil.which("cc")
N_PHI = 5
Row = ctypes.c_double * N_PHI
Mat = Row * 2
Vec2 = ctypes.c_double * 2


class ControlGains(ctypes.Structure):
    _fields_ = [("Lambda", Vec2), ("KD", Vec2), ("gamma", Mat), ("lambda_pen", Vec2), ("tau_max", Vec2)]


class ControlOutput(ctypes.Structure):
    _fields_ = [("e", Vec2), ("e_dot", Vec2), ("tau_f", Vec2), ("tau_unsat", Vec2), ("tau", Vec2),
                ("saturated", ctypes.c_int), ("nonfinite", ctypes.c_int), ("update_rejected", ctypes.c_int),
                ("update_skipped", ctypes.c_int), ("projected", ctypes.c_int)]


class AdaptConfig(ctypes.Structure):
    _fields_ = [("desired_regressor", ctypes.c_int), ("projection", ctypes.c_int), ("lo", Mat), ("hi", Mat),
                ("m_margin", ctypes.c_double), ("skip_saturated", ctypes.c_int), ("nu", ctypes.c_double),
                ("dead_zone", ctypes.c_double), ("s_alpha", ctypes.c_double), ("leakage", ctypes.c_double),
                ("phi_nom", Mat), ("rate_alpha", ctypes.c_double), ("rate_blend", ctypes.c_double)]


class AdaptState(ctypes.Structure):
    _fields_ = [("s_f", Vec2), ("omega_f", Vec2), ("omega_prev", Vec2), ("have_prev", ctypes.c_int),
                ("rates_settled", ctypes.c_int)]


STRUCTS = {"ControlGains": ControlGains, "ControlOutput": ControlOutput, "AdaptConfig": AdaptConfig,
           "AdaptState": AdaptState}
NOMINAL = np.array([[0.0462, 0.1332, 4.47, 0.05, 0.1], [0.0462, 0.0408, 1.49, 0.05, 0.1]])


def _layout_program() -> str:
    lines = ['#include <stddef.h>', '#include <stdio.h>', '#include "control.h"', "int main(void) {"]
    for name, cls in STRUCTS.items():
        lines.append(f'    printf("{name} size %lu\\n", (unsigned long)sizeof({name}));')
        for field, _ in cls._fields_:
            lines.append(f'    printf("{name} {field} %lu\\n", (unsigned long)offsetof({name}, {field}));')
    return "\n".join(lines + ["    return 0;", "}"]) + "\n"


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (gcc or cc) on PATH")
    tmp = tmp_path_factory.mktemp("adapt_law")
    so = tmp / "libcontrol.so"
    flags = ["-std=c99", "-O2", "-DTHROW_LIBM_LINKED", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
    subprocess.run([CC, *flags, "-shared", str(SRC / "control.c"), "-lm", "-o", str(so)], check=True,
                   capture_output=True, text=True)
    (tmp / "layout.c").write_text(_layout_program())
    exe = tmp / "layout"
    subprocess.run([CC, *flags, "-I", str(SRC), str(tmp / "layout.c"), "-o", str(exe)], check=True,
                   capture_output=True, text=True)
    c_layout = dict(line.rsplit(" ", 1) for line in subprocess.run([str(exe)], capture_output=True, text=True,
                                                                     check=True).stdout.splitlines())
    for name, cls in STRUCTS.items():
        assert int(c_layout[f"{name} size"]) == ctypes.sizeof(cls), f"{name}: ctypes mirror out of date"
        for field, _ in cls._fields_:
            assert int(c_layout[f"{name} {field}"]) == getattr(cls, field).offset, f"{name}.{field}"
    dll = ctypes.CDLL(str(so))
    P = ctypes.POINTER
    d2 = P(ctypes.c_double)
    dll.control_adaptive.argtypes = [P(ControlGains), d2, d2, d2, d2, d2, P(Mat), ctypes.c_int, P(ControlOutput)]
    dll.control_adaptive_robust.argtypes = [P(ControlGains), P(AdaptConfig), P(AdaptState), d2, d2, d2, d2, d2,
                                            P(Mat), ctypes.c_int, P(ControlOutput)]
    dll.adapt_config_off.argtypes = [P(AdaptConfig)]
    dll.adapt_default_bounds.argtypes = [P(AdaptConfig), P(Mat), ctypes.c_double, ctypes.c_double]
    dll.adapt_project.argtypes = [P(AdaptConfig), P(Mat)]
    dll.adapt_project.restype = ctypes.c_int
    dll.adapt_admissible.argtypes = [P(AdaptConfig), P(Mat)]
    dll.adapt_admissible.restype = ctypes.c_int
    dll.adapt_filter_rates.argtypes = [P(AdaptConfig), P(AdaptState), d2, d2]
    dll.adapt_resolve_nominal.argtypes = [P(Mat), P(Mat), P(Mat)]
    dll.adapt_check_nominal.argtypes = [P(Mat)]
    dll.adapt_check_nominal.restype = ctypes.c_int
    dll.lowpass_coefficient.argtypes = [ctypes.c_double, ctypes.c_double]
    dll.lowpass_coefficient.restype = ctypes.c_double
    return dll


def mat(a) -> Mat:
    m = Mat()
    for j in range(2):
        for i in range(N_PHI):
            m[j][i] = float(a[j][i])
    return m


def arr(m: Mat) -> np.ndarray:
    return np.array([[m[j][i] for i in range(N_PHI)] for j in range(2)])


def gains(kd=(2.0, 1.0), gamma_scale=1.0, tau_max=(40.0, 20.0), lambda_pen=(1000.0, 1000.0)) -> ControlGains:
    g = ControlGains()
    g.Lambda[:] = [20.0, 20.0]
    g.KD[:] = list(kd)
    g.gamma = mat(gamma_scale * np.array([[1e-4, 1e-4, 1e-2, 1e-3, 1e-3]] * 2))
    g.lambda_pen[:] = list(lambda_pen)
    g.tau_max[:] = list(tau_max)
    return g


def config_off(lib) -> AdaptConfig:
    a = AdaptConfig()
    lib.adapt_config_off(ctypes.byref(a))
    return a


def config_bounded(lib, lo_rel=0.25, hi_rel=4.0, margin=0.1) -> AdaptConfig:
    a = config_off(lib)
    lib.adapt_default_bounds(ctypes.byref(a), ctypes.byref(mat(NOMINAL)), lo_rel, hi_rel)
    a.projection = 1
    a.m_margin = margin
    a.phi_nom = mat(NOMINAL)
    return a


def trace(seed, n=200, rate_sd=3.0, err_sd=0.05):
    """Stepped inputs: a smooth reference and a measurement around it with errors and rate noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.006
    qd = np.column_stack([1.2 * np.sin(3 * t), -0.8 * np.sin(4 * t)])
    qd_dot = np.column_stack([3.6 * np.cos(3 * t), -3.2 * np.cos(4 * t)])
    qd_ddot = np.column_stack([-10.8 * np.sin(3 * t), 12.8 * np.sin(4 * t)]) * 5.0
    q = qd + rng.normal(0, err_sd, qd.shape)
    q_dot = qd_dot + rng.normal(0, rate_sd, qd.shape)
    return qd, qd_dot, qd_ddot, q, q_dot


def v2(x) -> Vec2:
    return Vec2(float(x[0]), float(x[1]))


def step_robust(lib, g, a, st, k, tr, phi: Mat, estimate=1) -> ControlOutput:
    out = ControlOutput()
    qd, qd_dot, qd_ddot, q, q_dot = tr
    lib.control_adaptive_robust(ctypes.byref(g), ctypes.byref(a), ctypes.byref(st), v2(qd[k]), v2(qd_dot[k]),
                                v2(qd_ddot[k]), v2(q[k]), v2(q_dot[k]), ctypes.byref(phi), estimate,
                                ctypes.byref(out))
    return out


def step_paper(lib, g, k, tr, phi: Mat, estimate=1) -> ControlOutput:
    out = ControlOutput()
    qd, qd_dot, qd_ddot, q, q_dot = tr
    lib.control_adaptive(ctypes.byref(g), v2(qd[k]), v2(qd_dot[k]), v2(qd_ddot[k]), v2(q[k]), v2(q_dot[k]),
                         ctypes.byref(phi), estimate, ctypes.byref(out))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_all_modifications_off_is_bit_identical_to_eq_14(lib, seed):
    """adapt_config_off: every torque, error and estimate of control_adaptive_robust equals the
    paper's control_adaptive to the last bit, with estimation on and off and with saturation."""
    g = gains(tau_max=(15.0, 6.0))
    a = config_off(lib)
    st = AdaptState()
    tr = trace(seed)
    phi_a, phi_b = mat(NOMINAL), mat(NOMINAL)
    n_sat = 0
    for k in range(len(tr[0])):
        est = int(k < 150)
        oa = step_paper(lib, g, k, tr, phi_a, est)
        ob = step_robust(lib, g, a, st, k, tr, phi_b, est)
        assert bytes(oa) == bytes(ob), k
        assert arr(phi_a).tobytes() == arr(phi_b).tobytes(), k
        n_sat += oa.saturated != 0
    assert n_sat > 10  # the trace exercised the saturated path too
    assert not np.array_equal(arr(phi_a), NOMINAL)


def test_projection_moves_onto_box_and_positive_definite_set(lib):
    """adapt_project: the result lies in [lo, hi] and |M12_j| <= sqrt((1 - margin) M11 M22); a
    point already inside is not moved, and projecting twice changes nothing (idempotent)."""
    a = config_bounded(lib, margin=0.1)
    lo, hi = arr(a.lo), arr(a.hi)
    np.testing.assert_array_equal(lo[:, 3:], 0.0)              # friction >= 0
    np.testing.assert_allclose(lo[:, :3], 0.25 * NOMINAL[:, :3])
    np.testing.assert_allclose(hi, 4.0 * NOMINAL)
    rng = np.random.default_rng(5)
    for _ in range(500):
        p = NOMINAL * rng.uniform(-6.0, 8.0, NOMINAL.shape)
        m = mat(p)
        moved = lib.adapt_project(ctypes.byref(a), ctypes.byref(m))
        r = arr(m)
        assert np.all(r >= lo) and np.all(r <= hi)
        lim = np.sqrt(0.9 * r[0, 1] * r[1, 1])
        assert np.all(np.abs(r[:, 0]) <= lim * (1 + 1e-15))
        assert lib.adapt_admissible(ctypes.byref(a), ctypes.byref(m)) == 1
        assert moved == int(not np.array_equal(r, p))
        again = mat(r)
        assert lib.adapt_project(ctypes.byref(a), ctypes.byref(again)) == 0
    inside = mat(NOMINAL)
    assert lib.adapt_project(ctypes.byref(a), ctypes.byref(inside)) == 0
    assert np.array_equal(arr(inside), NOMINAL)


def test_projection_holds_bounds_in_every_sample_where_eq_14_leaves_them(lib):
    """A trace with a large rate noise and ten times the adaptation gains: the paper's law drives
    the estimates out of the bounds (M22 above 4x nominal, a friction estimate below 0), the
    projected law keeps all ten inside in every sample, and M positive definite with the margin."""
    g = gains(gamma_scale=10.0, tau_max=(1e6, 1e6))
    bounded = config_bounded(lib, margin=0.1)
    lo, hi = arr(bounded.lo), arr(bounded.hi)
    tr = trace(3, n=300, rate_sd=8.0)
    phi_paper, phi_proj = mat(NOMINAL), mat(NOMINAL)
    st = AdaptState()
    left = 0
    n_projected = 0
    for k in range(300):
        step_paper(lib, g, k, tr, phi_paper)
        out = step_robust(lib, g, bounded, st, k, tr, phi_proj)
        p = arr(phi_paper)
        left += bool(np.any(p < lo) or np.any(p > hi))
        r = arr(phi_proj)
        assert np.all(r >= lo) and np.all(r <= hi), k
        assert np.all(r[:, 0] ** 2 <= 0.9 * r[0, 1] * r[1, 1] * (1 + 1e-14)), k
        n_projected += out.projected
    assert left > 100 and n_projected > 0


def test_no_estimate_changes_in_a_saturated_sample(lib):
    """skip_saturated: in every sample whose output torque is saturated the estimates are those of
    the previous sample, bit for bit, and the torque is the one from phi(k-1). A sample whose
    torque would saturate only with the updated estimates is skipped too (update_skipped, output
    from phi(k-1), unsaturated); in all other samples the estimates do change."""
    g = gains(tau_max=(12.0, 5.0))
    a = config_off(lib)
    a.skip_saturated = 1
    st = AdaptState()
    tr = trace(4)
    phi = mat(NOMINAL)
    n_sat = n_free = 0
    for k in range(len(tr[0])):
        before = arr(phi)
        probe = mat(before)
        ref = step_paper(lib, g, k, tr, probe, estimate=0)   # the torque with phi(k-1)
        out = step_robust(lib, g, a, st, k, tr, phi)
        after = arr(phi)
        if out.saturated or out.update_skipped:
            n_sat += out.saturated != 0
            assert after.tobytes() == before.tobytes(), k
            assert out.update_skipped == 1
            assert list(out.tau) == list(ref.tau)
        else:
            n_free += 1
            assert not np.array_equal(after, before), k
    assert n_sat > 20 and n_free > 20


@pytest.mark.parametrize("nu", [0.5, 1.0, 4.0])
def test_normalised_step_changes_model_torque_by_less_than_tau_f_over_nu(lib, nu):
    """With the normalisation n_j = 1 + nu 2 zeta_j' Gamma_j zeta_j (penalty off) the per-sample
    change of the model torque, zeta_j . (phi(k) - phi(k-1)) = 2 zeta' Gamma zeta tau_f / n_j, is
    smaller than |tau_f,j| / nu whatever the signal size; without it (nu = 0) it exceeds that
    bound by far on this trace (up to 10x tau_f)."""
    g = gains(gamma_scale=5.0, tau_max=(1e6, 1e6), lambda_pen=(0.0, 0.0))
    a = config_off(lib)
    a.nu = nu
    st = AdaptState()
    tr = trace(6, rate_sd=6.0)
    qd, qd_dot, qd_ddot, q, q_dot = tr
    phi = mat(NOMINAL)
    G = arr(g.gamma)
    worst = 0.0
    worst_off = 0.0
    for k in range(len(qd)):
        before = arr(phi)
        out = step_robust(lib, g, a, st, k, tr, phi)
        z = _zeta(q[k], q_dot[k], qd_ddot[k] + 20.0 * (qd_dot[k] - q_dot[k]))
        dtau = np.abs((z * (arr(phi) - before)).sum(axis=1))
        tau_f = np.abs(np.array(out.tau_f[:]))
        worst = max(worst, float(np.max(dtau / tau_f * nu)))
        worst_off = max(worst_off, float(np.max(2 * (G * z * z).sum(axis=1))))
    assert worst < 1.0
    assert worst_off > 10.0


def _zeta(q, qdot, qr_dd):
    s, c = np.sin(q[1] - q[0]), np.cos(q[1] - q[0])
    return np.array([[c * qr_dd[1] - s * qdot[1] ** 2, qr_dd[0], np.cos(q[0]), qdot[0], np.sign(qdot[0])],
                     [c * qr_dd[0] + s * qdot[0] ** 2, qr_dd[1], np.cos(q[1]), qdot[1] - qdot[0],
                      np.sign(qdot[1] - qdot[0])]])


def test_dead_zone_stops_updates_while_s_is_inside_it(lib):
    """dead_zone d (penalty off, equal M12 estimates): no estimate moves in a sample with
    |e_j' + Lambda_j e_j| <= d for both joints; outside, the update uses KD (s - d sgn s)."""
    g = gains(tau_max=(1e6, 1e6), lambda_pen=(0.0, 0.0))
    a = config_off(lib)
    a.dead_zone = 0.5
    st = AdaptState()
    tr = trace(7, rate_sd=0.4, err_sd=0.005)
    qd, qd_dot, qd_ddot, q, q_dot = tr
    phi = mat(NOMINAL)
    inside = outside = 0
    for k in range(len(qd)):
        before = arr(phi)
        step_robust(lib, g, a, st, k, tr, phi)
        s = (qd_dot[k] - q_dot[k]) + 20.0 * (qd[k] - q[k])
        if np.all(np.abs(s) <= 0.5):
            inside += 1
            assert arr(phi).tobytes() == before.tobytes(), k
        else:
            outside += 1
            z = _zeta(q[k], q_dot[k], qd_ddot[k] + 20.0 * (qd_dot[k] - q_dot[k]))
            tau_u = np.array(g.KD[:]) * (s - np.clip(s, -0.5, 0.5))
            np.testing.assert_allclose(arr(phi), before + 2 * arr(g.gamma) * z * tau_u[:, None], rtol=1e-13,
                                       atol=1e-15)
    assert inside > 20 and outside > 20


def test_leakage_pulls_estimates_to_nominal_geometrically(lib):
    """leakage sigma with zero tracking error (tau_f = 0) and the penalty off: phi - phi_nom is
    multiplied by exactly (1 - sigma) each sample."""
    g = gains(lambda_pen=(0.0, 0.0))
    a = config_off(lib)
    a.leakage = 0.01
    a.phi_nom = mat(NOMINAL)
    st = AdaptState()
    n = 50
    z = np.zeros((n, 2))
    tr = (z, z, z, z, z)
    start = NOMINAL * 1.7
    phi = mat(start)
    for k in range(n):
        step_robust(lib, g, a, st, k, tr, phi)
        np.testing.assert_allclose(arr(phi) - NOMINAL, (start - NOMINAL) * 0.99 ** (k + 1), rtol=1e-12)


def test_lowpass_coefficient_and_step_response(lib):
    """lowpass_coefficient(T, Ts) = 1 - exp(-Ts/T), 1 for T = 0 (no filter); the low-passed s of
    the update and the predictor's low-passed rates follow a unit step as 1 - (1 - alpha)^(k+1),
    and with the coefficient 1 the rates pass unchanged, bit for bit."""
    assert lib.lowpass_coefficient(0.0, 0.006) == 1.0
    alpha = lib.lowpass_coefficient(0.02, 0.006)
    assert abs(alpha - (1 - np.exp(-0.3))) < 1e-16
    g = gains()
    a = config_off(lib)
    a.s_alpha = alpha
    st = AdaptState()
    n = 30
    zero = np.zeros((n, 2))
    qd = np.full((n, 2), 1.0 / 20.0)      # e = 1/Lambda, e' = 0: s = 1 rad/s on both joints
    tr = (qd, zero, zero, zero, zero)
    phi = mat(NOMINAL)
    for k in range(n):
        step_robust(lib, g, a, st, k, tr, phi, estimate=0)
        np.testing.assert_allclose(st.s_f[:], 1 - (1 - alpha) ** (k + 1), rtol=1e-13)
    a.rate_alpha = alpha
    st = AdaptState()
    use = Vec2()
    for k in range(n):
        lib.adapt_filter_rates(ctypes.byref(a), ctypes.byref(st), Vec2(1.0, -2.0), use)
        np.testing.assert_allclose(use[:], np.array([1.0, -2.0]) * (1 - (1 - alpha) ** (k + 1)), rtol=1e-13)
    a.rate_alpha = 1.0
    for w in (0.1, -3.7, 1e300):
        lib.adapt_filter_rates(ctypes.byref(a), ctypes.byref(st), Vec2(w, 2 * w), use)
        assert use[:] == [w, 2 * w]


def test_desired_regressor_uses_the_reference_state(lib):
    """desired_regressor: tau = zeta(qd, qd', qd'') . phi + tau_f (the nominal compensator's
    structure, Eq. 3 + 5, with the current estimates), whatever the measured state."""
    g = gains(tau_max=(1e6, 1e6))
    a = config_off(lib)
    a.desired_regressor = 1
    st = AdaptState()
    tr = trace(8)
    qd, qd_dot, qd_ddot, q, q_dot = tr
    phi = mat(NOMINAL)
    for k in range(50):
        out = step_robust(lib, g, a, st, k, tr, phi, estimate=0)
        z = _zeta(qd[k], qd_dot[k], qd_ddot[k])
        tau_f = np.array(g.KD[:]) * ((qd_dot[k] - q_dot[k]) + 20.0 * (qd[k] - q[k]))
        np.testing.assert_allclose(out.tau[:], (z * NOMINAL).sum(axis=1) + tau_f, rtol=1e-13)


def test_nominal_estimates_default_to_the_initial_ones_and_are_checked(lib):
    """adapt_resolve_nominal: an entry of 0 takes the initial estimate, any other is kept.
    adapt_check_nominal: -1 for the paper's nominal model; the index of the first inertia or
    gravity term <= 0 or friction < 0; 2 * N_PHI when only M11 M22 > M12^2 fails."""
    given = np.zeros((2, N_PHI))
    given[1, 1] = 0.07
    phi0 = NOMINAL * 1.3
    out = Mat()
    lib.adapt_resolve_nominal(ctypes.byref(mat(given)), ctypes.byref(mat(phi0)), ctypes.byref(out))
    expected = phi0.copy()
    expected[1, 1] = 0.07
    assert np.array_equal(arr(out), expected)
    assert lib.adapt_check_nominal(ctypes.byref(mat(NOMINAL))) == -1
    zero_friction = NOMINAL.copy()
    zero_friction[:, 3:] = 0.0
    assert lib.adapt_check_nominal(ctypes.byref(mat(zero_friction))) == -1
    for (j, i, v) in ((0, 2, 0.0), (1, 1, -0.01), (1, 4, -1e-9), (0, 0, 0.0)):
        bad = NOMINAL.copy()
        bad[j, i] = v
        assert lib.adapt_check_nominal(ctypes.byref(mat(bad))) == j * N_PHI + i
    not_pd = NOMINAL.copy()
    not_pd[:, 0] = 0.075                   # M12^2 = 0.0056 > M11 M22 = 0.0054
    assert lib.adapt_check_nominal(ctypes.byref(mat(not_pd))) == 2 * N_PHI


@pytest.mark.parametrize("b", [0.0, 0.25, 0.5])
def test_rate_blend_is_the_law_on_blended_rates(lib, b):
    """rate_blend = b: every sample of control_adaptive_robust equals, to the last bit, the same law
    with rate_blend = 0 given the rates (1 - b) q_dot(k) + b q_dot(k-1) (q_dot(0) in the first
    sample); and its e_dot is qd_dot minus those rates. b = 0 feeds the measured rates through."""
    g = gains(tau_max=(15.0, 6.0))
    a_blend, a_plain = config_bounded(lib), config_bounded(lib)
    a_blend.rate_blend = b
    st_blend, st_plain = AdaptState(), AdaptState()
    qd, qd_dot, qd_ddot, q, q_dot = trace(4)
    mixed = q_dot.copy()
    mixed[1:] = (1.0 - b) * q_dot[1:] + b * q_dot[:-1]
    if b == 0.0:
        mixed = q_dot
    phi_a, phi_b = mat(NOMINAL), mat(NOMINAL)
    for k in range(len(qd)):
        oa = step_robust(lib, g, a_blend, st_blend, k, (qd, qd_dot, qd_ddot, q, q_dot), phi_a)
        ob = step_robust(lib, g, a_plain, st_plain, k, (qd, qd_dot, qd_ddot, q, mixed), phi_b)
        assert bytes(oa) == bytes(ob), k
        assert arr(phi_a).tobytes() == arr(phi_b).tobytes(), k
        assert list(oa.e_dot) == [qd_dot[k][j] - mixed[k][j] for j in range(2)], k
    assert not np.array_equal(arr(phi_a), NOMINAL)
    if b:
        assert not np.array_equal(mixed, q_dot)


def test_rate_blend_keeps_its_state_finite_on_absurd_rates(lib):
    """A non-finite measured rate is not remembered: the next sample blends with the last finite one."""
    g = gains()
    a = config_bounded(lib)
    a.rate_blend = 0.25
    st = AdaptState()
    qd, qd_dot, qd_ddot, q, q_dot = trace(5, n=3)
    q_dot[1] = [np.nan, np.inf]
    phi = mat(NOMINAL)
    for k in range(3):
        step_robust(lib, g, a, st, k, (qd, qd_dot, qd_ddot, q, q_dot), phi)
        assert np.isfinite(list(st.omega_prev)).all(), k
    assert list(st.omega_prev) == list(q_dot[2])
