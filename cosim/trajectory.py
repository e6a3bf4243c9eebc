"""The throwing trajectory (paper Sec. 3, Eq. 15-18), exactly as docs/design.md section 2: the
Python twin of the controller FMU's planner, used by the design maps and the tests.

Two layers:

* `solve(x_r, y_r, ...)` -- pure numpy, broadcast over arrays of release positions (and of
  any other numeric argument).  It returns a `Batch` of arrays plus a status code per point;
  the design maps (cosim.maps) are built on it.
* `plan_throw(x_r, y_r, ...)` -> `Plan` (frozen dataclass) for one release point, raising
  ValueError with an actionable message when no trajectory exists; `reference(plan, t)` gives
  qd, qd', qd'' and `t_c_for_sample_grid` picks t_c so that t_r falls on the sample grid.

Units: metres, seconds, radians, N m.  Angles are absolute (docs/paper.md section 1).

Choices made here beyond docs/design.md (see also the module constants):

* "no real solution" vs "contradicts timing" (Fig. 4).  A cubic with real coefficients always has a
  real root, so "no real root at all" would never occur.  We call a real root t_f of cubic j a
  *solution of Eq. 18* when t_f > 0 and joint j really has the larger ratio (r_j >= r_other): only
  then is it a root of the max{} in Eq. 18 rather than of the wrong branch.  No such root is
  STATUS_NO_SOLUTION; solutions that all fail a timing check (t_f < t_t, r_1 > 0, r_2 > 0,
  r_other > t_c so that every stage is positive) is STATUS_CONTRADICTS_TIMING.  The set of valid
  plans is exactly the one of docs/design.md; only the label of a failure depends on this.
* Tolerances: comparisons that design.md writes as non-strict (r_j >= r_other) accept a 1e-12
  violation; strict ones (0 < t_f, t_f < t_t, r > 0, r_other > t_c) need a 1e-12 margin.
* Real roots: the cubic is solved in closed form (Cardano / trigonometric, classified by the sign
  of the discriminant), then polished by Newton steps on the original polynomial so that Eq. 18
  holds to ~1e-15 s.
* The reachable set is |D| < 1 with |sin(theta2 - theta1)| >= 1e-9 (a stretched or folded arm
  has a singular Jacobian, so no release rate can be computed there); both are "unreachable".
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.scenario import paper_design, paper_nominal_phi

STATUS_OK = 0
STATUS_UNREACHABLE = 1
STATUS_NO_SOLUTION = 2
STATUS_CONTRADICTS_TIMING = 3
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_UNREACHABLE: "unreachable",
    STATUS_NO_SOLUTION: "no real solution",
    STATUS_CONTRADICTS_TIMING: "contradicts timing",
}

TOL = 1e-12  # design.md section 2: tolerance on the validity comparisons and for merging roots
NEWTON_STEPS = 4
SINGULAR_TOL = 1e-9  # |sin(theta2 - theta1)| below this: stretched/folded arm, treated as unreachable

# Defaults of the keyword arguments: the paper scenario (cosim/data/paper.toml, via cosim.scenario.paper_design).
# The rigid-model parameters a = [M12 M11 Mg1 D1 F1 M22 Mg2 D2 F2] of the torque check default to
# the paper scenario's nominal model (phi=None); pass `phi=` for other values.
_D = paper_design()
T_MAX = 60.0       # s: upper bound of t_t and T_dec (the torque check's grid grows with them)
TS_MIN = 1e-4      # s: smallest sample period of the torque check's grid


# --------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------

def inverse_kinematics(x, y, l1=_D["l1"], l2=_D["l2"]):
    """Release angles with theta1 >= theta2 (elbow angle theta2 - theta1 = -acos(D) <= 0).

    Returns (theta1, theta2, reachable); angles are NaN where |D| >= 1."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    D = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    reachable = np.abs(D) < 1.0
    with np.errstate(invalid="ignore"):
        delta = -np.arccos(np.where(reachable, D, np.nan))
    th1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(delta), l1 + l2 * np.cos(delta))
    return th1, th1 + delta, reachable


def forward_kinematics(th1, th2, l1=_D["l1"], l2=_D["l2"]):
    """Hand position (Eq. 15)."""
    return l1 * np.cos(th1) + l2 * np.cos(th2), l1 * np.sin(th1) + l2 * np.sin(th2)


def hand_velocity(th1, th2, w1, w2, l1=_D["l1"], l2=_D["l2"]):
    """Hand velocity J(q) q' (Eq. 15)."""
    return (-l1 * np.sin(th1) * w1 - l2 * np.sin(th2) * w2,
            l1 * np.cos(th1) * w1 + l2 * np.cos(th2) * w2)


# --------------------------------------------------------------------------------------------
# the cubic of Eq. 18, batch closed form + Newton polish
# --------------------------------------------------------------------------------------------

def _cubic_poly(t, T, c, d, dth):
    """p(t) = -d t^3 + T d t^2 - (c + 2 dth) t + T c and p'(t)."""
    p = ((-d * t + T * d) * t - (c + 2 * dth)) * t + T * c
    dp = (-3 * d * t + 2 * T * d) * t - (c + 2 * dth)
    return p, dp


def cubic_roots(T, c, d, dth):
    """Real roots of -d t^3 + T d t^2 - (c + 2 dth) t + T c = 0, element-wise.

    Returns an array of shape (..., 3): real roots, NaN where a root is complex (or absent when
    the cubic degenerates, d ~ 0, to the linear equation)."""
    T, c, d, dth = np.broadcast_arrays(*(np.asarray(v, float) for v in (T, c, d, dth)))
    e = c + 2 * dth
    scale = np.abs(e) + np.abs(c) + 1e-300
    linear = np.abs(d) * T * T <= 1e-14 * scale
    ds = np.where(linear, 1.0, d)
    # monic: t^3 + a t^2 + b t + c0
    a = -T
    b = e / ds
    c0 = -T * c / ds
    p = b - a * a / 3
    q = 2 * a**3 / 27 - a * b / 3 + c0
    disc = (q / 2) ** 2 + (p / 3) ** 3
    shift = -a / 3
    roots = np.full(T.shape + (3,), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        # one real root (disc >= 0)
        sq = np.sqrt(np.maximum(disc, 0))
        u = np.cbrt(-q / 2 + sq)
        v = np.cbrt(-q / 2 - sq)
        one = u + v + shift
        # three real roots (disc < 0, hence p < 0)
        m = 2 * np.sqrt(np.maximum(-p / 3, 0))
        arg = np.clip(3 * q / (p * m + (p * m == 0)), -1, 1)
        phi = np.arccos(arg) / 3
        three = [m * np.cos(phi - 2 * np.pi * k / 3) + shift for k in range(3)]
        lin = T * c / np.where(e == 0, np.nan, e)
    three_real = disc < 0
    roots[..., 0] = np.where(three_real, three[0], one)
    roots[..., 1] = np.where(three_real, three[1], np.nan)
    roots[..., 2] = np.where(three_real, three[2], np.nan)
    roots[linear] = np.nan
    roots[..., 0] = np.where(linear, lin, roots[..., 0])
    # Newton polish on the original (unnormalised) polynomial
    Tb, cb, db, eb = (v[..., None] for v in (T, c, d, dth))
    with np.errstate(invalid="ignore", divide="ignore"):
        for _ in range(NEWTON_STEPS):
            f, df = _cubic_poly(roots, Tb, cb, db, eb)
            step = np.where(df != 0, f / df, 0.0)
            # a step larger than the root itself means p' ~ 0 (double root): keep the estimate
            ok = np.isfinite(step) & (np.abs(step) < 1e-3 * (1 + np.abs(roots)))
            roots = np.where(ok, roots - step, roots)
    return roots


# --------------------------------------------------------------------------------------------
# batch planner
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Batch:
    """Element-wise planner results; arrays have the broadcast shape S of the inputs.

    Fields with a trailing joint axis have shape S + (2,).  Where the status is not ok the
    results are NaN (theta_r is kept wherever the point is reachable)."""
    status: np.ndarray        # int, STATUS_*
    n_solutions: np.ndarray   # int, number of distinct valid roots t_f
    t_f: np.ndarray           # flight time [s]
    t_r: np.ndarray           # release time [s]
    t_S1: np.ndarray          # end of the acceleration stages [s]
    t_S2: np.ndarray          # end of the release stage [s] = t_r + t_c
    theta_r: np.ndarray       # (2,) release angles [rad]
    omega_r: np.ndarray       # (2,) release rates [rad/s]
    t_start: np.ndarray       # (2,) start of each joint's acceleration [s]
    T_acc: np.ndarray         # (2,) acceleration durations [s]
    T_dec: np.ndarray         # (2,) deceleration durations [s]
    w_max: np.ndarray         # max(|omega_1|, |omega_2|) [rad/s] (the max joint speed)
    v_r: np.ndarray           # (2,) hand velocity at release [m/s] (Eq. 17)
    theta0: np.ndarray        # (2,) initial angles [rad]
    x_r: np.ndarray
    y_r: np.ndarray


def solve(x_r, y_r, *, x_e=_D["x_e"], y_e=_D["y_e"], t_t=_D["t_t"], t_c=_D["t_c"], l1=_D["l1"],
          l2=_D["l2"], g=_D["g"], theta0=_D["theta0"], T_dec=0.0) -> Batch:
    """Vectorised planner (docs/design.md section 2); all numeric arguments broadcast."""
    x_r, y_r, x_e, y_e, t_t, t_c, l1, l2, g, T_dec_in = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (x_r, y_r, x_e, y_e, t_t, t_c, l1, l2, g, T_dec)))
    th0 = np.asarray(theta0, float)
    th01 = np.broadcast_to(th0[..., 0], x_r.shape)
    th02 = np.broadcast_to(th0[..., 1], x_r.shape)
    th1, th2, reach = inverse_kinematics(x_r, y_r, l1, l2)
    th1 = np.where(reach, th1, 0.0)
    th2 = np.where(reach, th2, 0.0)
    det = l1 * l2 * np.sin(th2 - th1)
    reach &= np.abs(det) >= SINGULAR_TOL * l1 * l2
    det = np.where(reach, det, 1.0)
    # rows of J^-1, J = [[-l1 s1, -l2 s2], [l1 c1, l2 c2]]
    a = np.stack([l2 * np.cos(th2) / det, -l1 * np.cos(th1) / det], axis=-1)
    b = np.stack([l2 * np.sin(th2) / det, -l1 * np.sin(th1) / det], axis=-1)
    dx = (x_e - x_r)[..., None]
    dy = (y_e - y_r)[..., None]
    c = a * dx + b * dy                               # w_j = (c_j + d_j t_f^2) / t_f
    d = b * g[..., None] / 2
    dth = np.stack([th1 - th01, th2 - th02], axis=-1)
    T = (t_t + t_c)[..., None]

    roots = cubic_roots(T, c, d, dth)                 # S + (2 cubics, 3 roots)
    tf = roots                                        # candidate t_f, NaN where none
    # rates and ratios of both joints at each candidate
    with np.errstate(invalid="ignore", divide="ignore"):
        tf4 = tf[..., None]                           # S + (2, 3, 1 -> joint axis)
        c4, d4, dth4 = c[..., None, None, :], d[..., None, None, :], dth[..., None, None, :]
        w = (c4 + d4 * tf4**2) / tf4                  # S + (cubic, root, joint)
        r = dth4 / w
    j_idx = np.arange(2)
    r_own = np.take_along_axis(r, np.broadcast_to(j_idx[:, None, None], r.shape[:-1] + (1,)), -1)[..., 0]
    r_oth = np.take_along_axis(r, np.broadcast_to(1 - j_idx[:, None, None], r.shape[:-1] + (1,)), -1)[..., 0]
    tcb = t_c[..., None, None]
    ttb = t_t[..., None, None]
    with np.errstate(invalid="ignore"):
        is_solution = np.isfinite(tf) & (tf > TOL) & (r_own >= r_oth - TOL) & np.isfinite(r_oth)
        valid = (is_solution & (tf < ttb - TOL) & (r_own > TOL) & (r_oth > TOL)
                 & (r_oth > tcb + TOL) & (tcb > TOL))
    valid &= reach[..., None, None]
    is_solution &= reach[..., None, None]

    # merge roots closer than TOL and count
    flat_tf = np.where(valid, tf, np.inf).reshape(x_r.shape + (6,))
    srt = np.sort(flat_tf, axis=-1)
    fin = np.isfinite(srt)
    with np.errstate(invalid="ignore"):
        gaps = np.diff(srt, axis=-1) > TOL
    distinct = fin & np.concatenate([fin[..., :1], gaps], axis=-1)
    n_sol = distinct.sum(axis=-1)

    # choose the valid root with the smallest max joint speed
    wmax_c = np.where(valid, np.max(np.abs(w), axis=-1), np.inf).reshape(x_r.shape + (6,))
    best = np.argmin(wmax_c, axis=-1)
    ok = n_sol > 0
    S = x_r.shape
    bi = best[..., None]
    t_f = np.take_along_axis(tf.reshape(S + (6,)), bi, axis=-1)[..., 0]
    omega = np.take_along_axis(w.reshape(S + (6, 2)), bi[..., None], axis=-2)[..., 0, :]
    rsel = np.take_along_axis(r.reshape(S + (6, 2)), bi[..., None], axis=-2)[..., 0, :]
    nan = np.where(ok, 1.0, np.nan)
    t_f = t_f * nan
    omega = omega * nan[..., None]
    rmax = np.max(rsel, axis=-1) * nan
    t_r = 2 * rmax - t_c                              # == t_t - t_f to rounding
    t_S1 = 2 * (rmax - t_c)
    T_acc = 2 * (rsel - t_c[..., None]) * nan[..., None]
    t_start = t_S1[..., None] - T_acc
    t_S2 = t_r + t_c
    T_dec_j = np.where(T_dec_in[..., None] > 0, T_dec_in[..., None], T_acc)
    vx = (x_e - x_r) / t_f
    vy = (y_e - y_r + 0.5 * g * t_f**2) / t_f

    status = np.full(x_r.shape, STATUS_OK, dtype=int)
    status[~ok] = STATUS_CONTRADICTS_TIMING
    status[~ok & ~is_solution.any(axis=(-1, -2))] = STATUS_NO_SOLUTION
    status[~reach] = STATUS_UNREACHABLE
    theta_r = np.stack([th1, th2], axis=-1)
    theta_r = np.where(reach[..., None], theta_r, np.nan)
    return Batch(status=status, n_solutions=n_sol, t_f=t_f, t_r=t_r, t_S1=t_S1, t_S2=t_S2,
                 theta_r=theta_r, omega_r=omega, t_start=t_start, T_acc=T_acc, T_dec=T_dec_j,
                 w_max=np.max(np.abs(omega), axis=-1), v_r=np.stack([vx, vy], axis=-1),
                 theta0=np.stack([th01, th02], axis=-1), x_r=x_r, y_r=y_r)


# --------------------------------------------------------------------------------------------
# reference trajectory and torque, vectorised over plans and times
# --------------------------------------------------------------------------------------------

def reference_arrays(theta0, t_start, T_acc, omega, t_S2, T_dec, t):
    """qd, qd', qd'' of one joint (docs/design.md section 2); all arguments broadcast."""
    t = np.asarray(t, float)
    theta0, t_start, T_acc, omega, t_S2, T_dec = (np.asarray(v, float) for v in
                                                  (theta0, t_start, T_acc, omega, t_S2, T_dec))
    t_S1 = t_start + T_acc
    ka = 6 * omega / T_acc**3
    kd = 6 * omega / T_dec**3
    ta = np.clip(t - t_start, 0, T_acc)          # time in the acceleration stage
    tc = np.clip(t - t_S1, 0, None)              # time since its end
    td = np.clip(t - t_S2, 0, T_dec)             # time in the deceleration stage
    acc_phase = (t >= t_start) & (t < t_S1)
    dec_phase = (t >= t_S2) & (t < t_S2 + T_dec)
    # position: acceleration part + constant speed part (up to t_S2) + deceleration part
    q = (theta0 + ka * (T_acc * ta**3 / 6 - ta**4 / 12)
         + omega * np.minimum(tc, t_S2 - t_S1)
         + omega * td - kd * (T_dec * td**3 / 6 - td**4 / 12))
    qd = np.where(t < t_start, 0.0,
                  np.where(acc_phase, ka * (T_acc * ta**2 / 2 - ta**3 / 3),
                           np.where(t < t_S2, omega,
                                    np.where(dec_phase, omega - kd * (T_dec * td**2 / 2 - td**3 / 3),
                                             0.0))))
    qdd = np.where(acc_phase, ka * ta * (T_acc - ta),
                   np.where(dec_phase, -kd * td * (T_dec - td), 0.0))
    return q, qd, qdd


PHI_NAMES = ("M12", "M11", "Mg1", "D1", "F1", "M22", "Mg2", "D2", "F2")   # the order of phi


def rigid_torque(q, qd, qdd, phi=None):
    """tau = Y(q, q', q'') a, Eq. 1 (docs/paper.md; sgn(0) = 0).  q, qd, qdd: (..., 2).  The
    plant's plant.rigid_model_torque, with phi in the order PHI_NAMES; None: the paper scenario's
    nominal model."""
    from plant import rigid_model_torque
    phi = paper_nominal_phi() if phi is None else phi
    return rigid_model_torque(dict(zip(PHI_NAMES, (np.asarray(x, float) for x in phi))), q, qd, qdd)


def batch_reference(batch: Batch, t):
    """qd, qd', qd'' for every plan of a batch at times t (broadcast against the batch shape,
    e.g. t of shape S + (n,) with the batch shape S); each result has shape ... + (2,)."""
    t = np.asarray(t, float)
    extra = t.ndim - batch.t_r.ndim
    ex = lambda v: v.reshape(v.shape + (1,) * max(extra, 0))
    out = [reference_arrays(ex(batch.theta0[..., j]), ex(batch.t_start[..., j]), ex(batch.T_acc[..., j]),
                            ex(batch.omega_r[..., j]), ex(batch.t_S2), ex(batch.T_dec[..., j]), t)
           for j in range(2)]
    return tuple(np.stack([out[0][i], out[1][i]], axis=-1) for i in range(3))


STAGE_NODES = 17   # torque check points per acceleration/deceleration stage (as the FMU)


def batch_max_torque(batch: Batch, *, phi=None, n_nodes=None, Ts=_D["Ts"]):
    """max_t |tau_j| along each planned trajectory with the rigid model `phi`, shape S + (2,).

    n_nodes=None: what the controller FMU checks (docs/design.md section 2): every sample and
    midpoint (step Ts/2) from 0 to the end of the deceleration, and STAGE_NODES equally spaced
    times over each joint's own acceleration [t_start_j, t_S1] and deceleration
    [t_S2, t_S2 + Td_j] (the release stage has qd'' = 0), so a stage shorter than Ts cannot hide
    its peak. n_nodes given (the maps): only the stage nodes, n_nodes // 4 per stage.
    NaN where the plan is not ok."""
    ok = batch.status == STATUS_OK
    res = np.full(batch.t_r.shape + (2,), np.nan)
    if not ok.any():
        return res
    th0, ts, ta, om, td = (getattr(batch, f)[ok] for f in ("theta0", "t_start", "T_acc", "omega_r", "T_dec"))
    s2 = batch.t_S2[ok]
    t_end = s2 + np.max(td, axis=-1)
    u = np.linspace(0, 1, STAGE_NODES if n_nodes is None else max(n_nodes // 4, 2))
    t = np.concatenate([ts[:, j, None] + u * ta[:, j, None] for j in range(2)]
                       + [s2[:, None] + u * td[:, j, None] for j in range(2)], axis=-1)
    if n_nodes is None:
        n = int(np.ceil(t_end.max() / (Ts / 2))) + 1
        grid = np.broadcast_to(np.arange(n) * (Ts / 2), t_end.shape + (n,))
        grid = np.where(grid <= t_end[:, None] + 1e-12, grid, t_end[:, None])   # pad with the last node
        t = np.concatenate([grid, t], axis=-1)
    out = [reference_arrays(th0[:, j, None], ts[:, j, None], ta[:, j, None], om[:, j, None],
                            s2[:, None], td[:, j, None], t) for j in range(2)]
    q, qd, qdd = (np.stack([out[0][i], out[1][i]], axis=-1) for i in range(3))
    res[ok] = np.max(np.abs(rigid_torque(q, qd, qdd, phi)), axis=-2)
    return res


# --------------------------------------------------------------------------------------------
# scalar API
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Plan:
    """One planned throw (docs/design.md section 2).  Times in s from the start of the motion,
    angles in rad (absolute), rates in rad/s; per-joint tuples are (joint 1, joint 2)."""
    x_r: float
    y_r: float
    x_e: float
    y_e: float
    t_t: float
    t_c: float
    l1: float
    l2: float
    g: float
    theta0: tuple[float, float]
    t_f: float                   # flight time
    t_r: float                   # release time = t_t - t_f
    theta_r: tuple[float, float]
    omega_r: tuple[float, float]
    t_S1: float                  # end of both acceleration stages
    t_S2: float                  # start of both deceleration stages = t_r + t_c
    t_start: tuple[float, float]
    T_acc: tuple[float, float]
    T_dec: tuple[float, float]
    n_solutions: int             # number of valid roots of Eq. 18 (the one with min w_max taken)
    w_max: float                 # max |omega_r_j|
    v_r: tuple[float, float]     # hand velocity at release (Eq. 17)
    tau_max: tuple[float, float]  # max |tau_j| along the trajectory, nominal model, Ts/2 grid

    @property
    def t_end(self) -> float:
        """End of the deceleration (t_S3)."""
        return self.t_S2 + max(self.T_dec)

    def release_sample(self, Ts: float = _D["Ts"]) -> int:
        return int(round(self.t_r / Ts))


def _check_inputs(x_r, y_r, x_e, t_t, t_c, l1, l2, g, T_dec):
    for name, v in (("x_r", x_r), ("y_r", y_r), ("x_e", x_e), ("t_t", t_t), ("t_c", t_c),
                    ("l1", l1), ("l2", l2), ("g", g), ("T_dec", T_dec)):
        if not math.isfinite(v):
            raise ValueError(f"{name} = {v} is not a finite number")
    if l1 <= 0 or l2 <= 0:
        raise ValueError(f"link lengths must be positive, got l1 = {l1} m, l2 = {l2} m")
    if g <= 0:
        raise ValueError(f"g = {g} m/s^2 must be positive")
    if t_t <= 0:
        raise ValueError(f"t_t = {t_t} s must be positive (total time from start to hit)")
    if not 0 < t_c < t_t:
        raise ValueError(f"t_c = {t_c} s must satisfy 0 < t_c < t_t = {t_t} s "
                         "(t_c = t_r - t_S1 is half the constant-speed release stage)")
    if T_dec < 0:
        raise ValueError(f"T_dec = {T_dec} s must be >= 0 (0 = mirror of the acceleration)")
    if t_t > T_MAX or T_dec > T_MAX:
        raise ValueError(f"t_t = {t_t} s and T_dec = {T_dec} s must be at most {T_MAX:g} s")
    if abs(x_e - x_r) < 1e-9:
        raise ValueError(f"x_r = {x_r} m equals x_e = {x_e} m: the object must fly horizontally "
                         "to the mark; move the release point or the mark")


def plan_throw(x_r, y_r, *, x_e=_D["x_e"], y_e=_D["y_e"], t_t=_D["t_t"], t_c, l1=_D["l1"], l2=_D["l2"],
               g=_D["g"], theta0=_D["theta0"], T_dec=0.0, phi=None, Ts=_D["Ts"]) -> Plan:
    """Plan one throw from release point (x_r, y_r) to the mark (x_e, y_e) in total time t_t.

    Raises ValueError saying what failed and what to change.  `phi` (nominal rigid-model
    parameters, in the order of docs/paper.md section 2) and `Ts` only affect `Plan.tau_max`."""
    x_r, y_r, x_e, y_e, t_t, t_c, l1, l2, g, T_dec = map(float, (x_r, y_r, x_e, y_e, t_t, t_c,
                                                                 l1, l2, g, T_dec))
    th0 = (float(theta0[0]), float(theta0[1]))
    _check_inputs(x_r, y_r, x_e, t_t, t_c, l1, l2, g, T_dec)
    b = solve(x_r, y_r, x_e=x_e, y_e=y_e, t_t=t_t, t_c=t_c, l1=l1, l2=l2, g=g, theta0=th0,
              T_dec=T_dec)
    st = int(b.status)
    where = f"release point p_r = [{x_r:g}, {y_r:g}] m"
    if st == STATUS_UNREACHABLE:
        dist = math.hypot(x_r, y_r)
        raise ValueError(f"{where} is unreachable: |p_r| = {dist:.4g} m must lie strictly between "
                         f"|l1 - l2| = {abs(l1 - l2):.4g} m and l1 + l2 = {l1 + l2:.4g} m; "
                         "move x_r, y_r inside the arm's reach")
    if st == STATUS_NO_SOLUTION:
        raise ValueError(f"{where}: Eq. 18 has no real solution with 0 < t_f for t_t = {t_t:g} s, "
                         f"t_c = {t_c:g} s and mark [{x_e:g}, {y_e:g}] m; change t_t (try "
                         "`cosim plan` to see the throwable domain) or the release point")
    if st == STATUS_CONTRADICTS_TIMING:
        raise ValueError(f"{where}: every solution of Eq. 18 contradicts the timing for "
                         f"t_t = {t_t:g} s, t_c = {t_c:g} s (flight time >= t_t, a joint moving "
                         "away from its release angle, or an acceleration stage of length <= 0); "
                         "decrease t_c, change t_t or pick a point inside the throwable domain "
                         "(`cosim plan`)")
    if not (isinstance(Ts, (int, float)) and TS_MIN <= Ts <= 1.0):
        raise ValueError(f"Ts = {Ts!r} s must lie in [{TS_MIN:g}, 1] s")
    tau = batch_max_torque(b, phi=phi, Ts=Ts)
    tup = lambda a: (float(a[0]), float(a[1]))
    return Plan(x_r=x_r, y_r=y_r, x_e=x_e, y_e=y_e, t_t=t_t, t_c=t_c, l1=l1, l2=l2, g=g,
                theta0=th0, t_f=float(b.t_f), t_r=float(b.t_r), theta_r=tup(b.theta_r),
                omega_r=tup(b.omega_r), t_S1=float(b.t_S1), t_S2=float(b.t_S2),
                t_start=tup(b.t_start), T_acc=tup(b.T_acc), T_dec=tup(b.T_dec),
                n_solutions=int(b.n_solutions), w_max=float(b.w_max), v_r=tup(b.v_r),
                tau_max=tup(tau))


def reference(plan: Plan, t):
    """Reference qd, qd', qd'' at time(s) t; each has shape np.shape(t) + (2,)."""
    t = np.asarray(t, float)
    out = [reference_arrays(plan.theta0[j], plan.t_start[j], plan.T_acc[j], plan.omega_r[j],
                            plan.t_S2, plan.T_dec[j], t) for j in range(2)]
    return tuple(np.stack([out[0][i], out[1][i]], axis=-1) for i in range(3))


def eq18_residual(plan: Plan) -> float:
    """t_t - (t_f + 2 max_j (theta_rj - theta0_j)/omega_rj - t_c): zero for a solution of Eq. 18."""
    r = [(plan.theta_r[j] - plan.theta0[j]) / plan.omega_r[j] for j in range(2)]
    return plan.t_t - (plan.t_f + 2 * max(r) - plan.t_c)


def t_c_for_sample_grid(x_r, y_r, *, Ts=_D["Ts"], k=None, t_c0=_D["t_c"], **kwargs) -> float:
    """t_c such that the planned release time is exactly k samples, t_r = k * Ts (to 1e-12 s).

    kwargs are plan_throw's (x_e, y_e, t_t, l1, l2, g, theta0, T_dec); a `t_c` among them is
    the starting value and replaces t_c0.  k=None: the multiple of Ts nearest to the t_r planned
    with t_c = t_c0, or the next one on the other side of it if no t_c reaches the nearest.
    The search scans 0 < t_c < t_t (800 steps) for sign changes of t_r(t_c) - k Ts among feasible
    plans and refines the one nearest t_c0 with brentq.  Raises ValueError if no t_c works."""
    from scipy.optimize import brentq

    if not (isinstance(Ts, (int, float)) and TS_MIN <= Ts <= 1.0):
        raise ValueError(f"Ts = {Ts!r} s must lie in [{TS_MIN:g}, 1] s")
    t_t = float(kwargs.get("t_t", _D["t_t"]))
    if not 0 < t_t <= T_MAX:
        raise ValueError(f"t_t = {t_t} s must lie in (0, {T_MAX:g}] s")
    t_c0 = float(kwargs.pop("t_c", t_c0))
    kwargs["t_t"] = t_t
    skw = {key: v for key, v in kwargs.items() if key != "phi"}
    grid = np.linspace(0, t_t, 801)[1:-1]
    t_r_grid = solve(x_r, y_r, t_c=grid, **skw).t_r
    step = grid[1] - grid[0]

    def t_c_for(target):
        fun = lambda tc: float(solve(x_r, y_r, t_c=tc, **skw).t_r) - target
        f = t_r_grid - target
        both = np.isfinite(f[:-1]) & np.isfinite(f[1:])
        idx = np.flatnonzero(both & (f[:-1] * f[1:] <= 0))
        for i in sorted(idx, key=lambda i: abs(grid[i] - t_c0)):
            if f[i] == 0:
                return float(grid[i])
            try:
                root = brentq(fun, grid[i], grid[i] + step, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                              maxiter=200)
            except ValueError:
                continue
            if abs(fun(root)) < 1e-12:      # not a jump between two roots of Eq. 18
                return float(root)
        return None

    if k is None:
        try:
            t_r0 = plan_throw(x_r, y_r, t_c=t_c0, **kwargs).t_r
        except ValueError as exc:
            raise ValueError(f"cannot choose the release sample k: planning with t_c = {t_c0} s "
                             f"failed ({exc}); give k explicitly or another starting t_c") from exc
        near = int(round(t_r0 / Ts))
        ks = [near, near + 1 if t_r0 / Ts > near else near - 1]
    else:
        ks = [int(k)]
    for kk in ks:
        tc = t_c_for(kk * Ts)
        if tc is not None:
            return tc
    feas = np.isfinite(t_r_grid)
    span = (f"planned t_r ranges over [{np.nanmin(t_r_grid):.4f}, {np.nanmax(t_r_grid):.4f}] s for "
            f"feasible t_c in [{grid[feas].min():.4f}, {grid[feas].max():.4f}] s"
            if feas.any() else "no t_c in (0, t_t) gives a feasible plan")
    which = " or ".join(f"sample {kk} (t_r = {kk * Ts:.6g} s)" for kk in ks)
    raise ValueError(f"no t_c puts t_r on {which}, Ts = {Ts} s, at p_r = [{x_r}, {y_r}] m: {span}; "
                     "choose another k, t_t or release point")


def plan_on_grid(x_r, y_r, *, Ts=_D["Ts"], k=None, **kwargs) -> Plan:
    """plan_throw with t_c from t_c_for_sample_grid (kwargs go to both)."""
    t_c = t_c_for_sample_grid(x_r, y_r, Ts=Ts, k=k, **kwargs)
    kwargs.pop("t_c", None)
    return plan_throw(x_r, y_r, t_c=t_c, Ts=Ts, **kwargs)


def __getattr__(name):
    if name == "NOMINAL_PHI":   # the paper scenario's nominal model, computed on first use
        return paper_nominal_phi()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
