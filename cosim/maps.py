"""The trajectory design maps (paper Sec. 3, Figs. 4-7) and the release point they choose for a
mark (`cosim plan`, `cosim.plan`); their figures are cosim.figures.

Everything is computed on a grid of release points with the vectorised planner
(`cosim.trajectory.solve`).  Definitions (the paper does not fix them):

* Max joint speed (Fig. 5): w_max = max(|omega_r1|, |omega_r2|) of the planned release rates.
* Position sensitivity (Fig. 6a): the release position is shifted by 0.05 m in each of 16
  directions (every 22.5 deg, so the +-x and +-y shifts are among them) while the planned hand
  velocity is kept; the ideal parabola is followed to the plane x = x_e and
  e_pos = max over the shifts of |e_y|, e_y = y_e - y(x_e).
* Velocity sensitivity (Fig. 6b): the planned hand velocity components are scaled by
  (s_x, s_y) in {0.9, 1, 1.1}^2 without (1, 1) -- the whole velocity by 0.9 or 1.1 and each
  component alone -- the position kept; e_vel = max |e_y|.  A shot that no longer reaches
  x = x_e cannot happen here (the scaling keeps the sign of x').
* Feasible domain: planner status ok and the planned torque (nominal rigid model, max over the
  trajectory) within tau_max for both joints.
* Criterion (Fig. 7): every quantity v is normalised by its range over the feasible domain,
  v_norm = (v - min v) / (max v - min v), so 0 is the best and 1 the worst feasible value;
  e_norm = (e_pos_norm + e_vel_norm) / 2, w_norm = w_max_norm, J = w e_norm + (1 - w) w_norm;
  the release point is argmin J over the feasible grid points.  (The torque limit removes the
  near-singular points at the domain's edge where w_max and the errors blow up, which would
  otherwise set the maxima.)
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim import trajectory as P
from cosim.files import atomic_write
from cosim.scenario import check_number, controller_defaults, paper_design, SettingsError

STATUS_TORQUE = 4  # map-only status: throwable, but the planned torque exceeds tau_max
WEIGHTS = (0.0, 0.25, 0.5, 0.75, 1.0)
_D = paper_design()


@dataclass(frozen=True)
class DesignConfig:
    """Inputs of the design maps.  Lengths in m, times in s, torques in N m.  Defaults: the paper
    scenario (cosim/data/paper.toml)."""
    x_e: float = _D["x_e"]
    y_e: float = _D["y_e"]
    t_t: float = _D["t_t"]
    t_c: float = _D["t_c"]
    l1: float = _D["l1"]
    l2: float = _D["l2"]
    g: float = _D["g"]
    theta0: tuple[float, float] = _D["theta0"]
    T_dec: float = 0.0
    n: int = 200                      # grid points per axis
    shift: float = 0.05               # release position shift of Fig. 6a [m]
    vel_scale: float = 0.10           # relative release velocity shift of Fig. 6b
    tau_max: tuple[float, float] = (controller_defaults()["tau_max1"],   # the controller
                                    controller_defaults()["tau_max2"])   # FMU's default limits
    phi: tuple | None = None          # rigid model of the torque check; None: the paper's nominal model
    torque_nodes: int = 64            # time nodes per trajectory for the map's torque check

    def planner_kwargs(self) -> dict:
        return dict(x_e=self.x_e, y_e=self.y_e, t_t=self.t_t, t_c=self.t_c, l1=self.l1,
                    l2=self.l2, g=self.g, theta0=self.theta0, T_dec=self.T_dec)


def hit_error(x, y, vx, vy, *, x_e, y_e, g):
    """e_y = y_e - y(x_e) of the ideal parabola from (x, y) with velocity (vx, vy); NaN if it
    never reaches x = x_e."""
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = (x_e - x) / vx
        e = y_e - (y + vy * tf - 0.5 * g * tf * tf)
    return np.where(tf > 0, e, np.nan)


def position_shift_error(batch: P.Batch, *, x_e, y_e, g, shift=0.05, n_dir=16):
    """Fig. 6a: worst |e_y| over release-position shifts of `shift` m in n_dir directions."""
    vx, vy = batch.v_r[..., 0], batch.v_r[..., 1]
    worst = np.zeros(batch.x_r.shape)
    for k in range(n_dir):
        a = 2 * math.pi * k / n_dir
        e = hit_error(batch.x_r + shift * math.cos(a), batch.y_r + shift * math.sin(a), vx, vy,
                      x_e=x_e, y_e=y_e, g=g)
        worst = np.fmax(worst, np.abs(e))
    return np.where(batch.status == P.STATUS_OK, worst, np.nan)


def velocity_shift_error(batch: P.Batch, *, x_e, y_e, g, scale=0.1):
    """Fig. 6b: worst |e_y| over scaling (x', y') by (s_x, s_y) in {1-scale, 1, 1+scale}^2."""
    vx, vy = batch.v_r[..., 0], batch.v_r[..., 1]
    worst = np.zeros(batch.x_r.shape)
    for sx in (1 - scale, 1.0, 1 + scale):
        for sy in (1 - scale, 1.0, 1 + scale):
            if sx == 1.0 and sy == 1.0:
                continue
            e = hit_error(batch.x_r, batch.y_r, sx * vx, sy * vy, x_e=x_e, y_e=y_e, g=g)
            worst = np.fmax(worst, np.abs(e))
    return np.where(batch.status == P.STATUS_OK, worst, np.nan)


@dataclass(frozen=True)
class Maps:
    """The design maps on an n x n grid (arrays indexed [iy, ix])."""
    config: DesignConfig
    x: np.ndarray                 # (n,) grid x [m]
    y: np.ndarray                 # (n,) grid y [m]
    batch: P.Batch
    status: np.ndarray            # planner status, or STATUS_TORQUE
    w_max: np.ndarray             # [rad/s]
    e_pos: np.ndarray             # [m]
    e_vel: np.ndarray             # [m]
    tau: np.ndarray               # (.., 2) max |tau_j| along the trajectory [N m]
    feasible: np.ndarray          # bool
    norms: dict = field(default_factory=dict)   # name -> (min, max) over the feasible domain

    def criterion(self, weight: float) -> np.ndarray:
        """J = w e_norm + (1 - w) w_norm (module docstring), NaN outside the feasible domain."""
        if not 0.0 <= weight <= 1.0:
            raise ValueError(f"weight = {weight} must lie in [0, 1] (0: max joint speed only, "
                             "1: target error only)")
        e_norm = 0.5 * (self.normalised("e_pos") + self.normalised("e_vel"))
        J = weight * e_norm + (1 - weight) * self.normalised("w_max")
        return np.where(self.feasible, J, np.nan)

    def normalised(self, name: str) -> np.ndarray:
        """(v - min) / (max - min) with min, max over the feasible domain."""
        lo, hi = self.norms[name]
        return (getattr(self, name) - lo) / (hi - lo if hi > lo else 1.0)

    def choose(self, weight: float) -> tuple[float, float, float]:
        """Release point (x_r, y_r) minimising J(weight) over the feasible grid, and J there."""
        J = self.criterion(weight)
        i = np.nanargmin(J)
        iy, ix = np.unravel_index(i, J.shape)
        return float(self.x[ix]), float(self.y[iy]), float(J[iy, ix])

    def argmin_w_max(self) -> tuple[int, int]:
        return np.unravel_index(np.nanargmin(np.where(self.feasible, self.w_max, np.nan)),
                                self.w_max.shape)


def compute_maps(config: DesignConfig | None = None, **overrides) -> Maps:
    """All design maps for one setting (DesignConfig fields as keywords)."""
    cfg = dataclasses.replace(config or DesignConfig(), **overrides)
    _check_config(cfg)
    reach = cfg.l1 + cfg.l2
    n = int(cfg.n)
    x = np.linspace(-reach, reach, n)
    y = (np.arange(n) + 0.5) * (reach / n)         # y_r > 0 (paper: "limited within y_r > 0")
    X, Y = np.meshgrid(x, y)
    b = P.solve(X, Y, **cfg.planner_kwargs())
    kw = dict(x_e=cfg.x_e, y_e=cfg.y_e, g=cfg.g)
    e_pos = position_shift_error(b, shift=cfg.shift, **kw)
    e_vel = velocity_shift_error(b, scale=cfg.vel_scale, **kw)
    tau = P.batch_max_torque(b, phi=cfg.phi, n_nodes=cfg.torque_nodes)
    ok = b.status == P.STATUS_OK
    within = np.all(tau <= np.asarray(cfg.tau_max), axis=-1) & ok
    status = np.where(ok & ~within, STATUS_TORQUE, b.status)
    if not within.any():
        if ok.any():
            raise ValueError(
                f"no release point within the torque limits tau_max = {cfg.tau_max} N m for "
                f"t_t = {cfg.t_t} s, t_c = {cfg.t_c} s (smallest planned peak torques "
                f"{np.nanmin(tau[..., 0]):.1f}, {np.nanmin(tau[..., 1]):.1f} N m): increase t_t, "
                "or raise the torque limits")
        raise ValueError(_no_domain_message(cfg, b))
    norms = {name: (float(np.nanmin(v[within])), float(np.nanmax(v[within])))
             for name, v in (("w_max", b.w_max), ("e_pos", e_pos), ("e_vel", e_vel))}
    return Maps(config=cfg, x=x, y=y, batch=b, status=status, w_max=b.w_max, e_pos=e_pos,
                e_vel=e_vel, tau=tau, feasible=within, norms=norms)


GRID_MAX = 600     # grid points per axis: the maps' arrays grow with n^2 (600: about 1.5 GB at the peak)


def _check_config(cfg: DesignConfig):
    errors = [check_number("x_e [m]", cfg.x_e, -1e3, 1e3), check_number("y_e [m]", cfg.y_e, -1e3, 1e3),
              check_number("t_t [s]", cfg.t_t, 0.0, P.T_MAX, lo_open=True),
              None if (isinstance(cfg.t_c, (int, float)) and isinstance(cfg.t_t, (int, float))
                       and 0 < cfg.t_c < cfg.t_t) else f"t_c = {cfg.t_c} s must satisfy 0 < t_c < t_t = {cfg.t_t} s",
              check_number("T_dec [s]", cfg.T_dec, 0.0, P.T_MAX),
              check_number("grid", cfg.n, 10, GRID_MAX, integer=True),
              check_number("theta0[0] [rad]", cfg.theta0[0], -10, 10), check_number("theta0[1] [rad]", cfg.theta0[1], -10, 10)]
    errors += [check_number(f"tau_max[{j}] [N m]", t, 0.0, math.inf, lo_open=True) for j, t in enumerate(cfg.tau_max)]
    errors = [e for e in errors if e]
    if errors:
        raise SettingsError("the plan's settings", errors)
    reach = cfg.l1 + cfg.l2
    if abs(cfg.x_e) <= reach:
        raise ValueError(f"mark x_e = {cfg.x_e} m lies within the arm's reach |x| <= {reach:.3f} m: "
                         "the planner throws to a vertical plane x = x_e outside it; move the mark "
                         f"to |x_e| > {reach:.3f} m")


def _no_domain_message(cfg: DesignConfig, b: P.Batch) -> str:
    counts = {P.STATUS_NAMES[s]: int(np.sum(b.status == s)) for s in
              (P.STATUS_NO_SOLUTION, P.STATUS_CONTRADICTS_TIMING)}
    # how long would the task need to be?  Scan t_t upwards at the paper's density.
    hint = ""
    for tt in np.arange(cfg.t_t + 0.05, cfg.t_t + 3.0, 0.05):
        xx = np.linspace(-cfg.l1 - cfg.l2, cfg.l1 + cfg.l2, 61)
        X, Y = np.meshgrid(xx, xx[xx > 0])
        kw = cfg.planner_kwargs() | {"t_t": tt, "t_c": min(cfg.t_c, tt / 2)}
        if np.any(P.solve(X, Y, **kw).status == P.STATUS_OK):
            hint = f"; the first t_t with a throwable domain is about {tt:.2f} s"
            break
    return (f"no release point can throw to the mark [{cfg.x_e}, {cfg.y_e}] m in t_t = {cfg.t_t} s "
            f"with t_c = {cfg.t_c} s (grid points with no real solution: "
            f"{counts['no real solution']}, contradicting the timing: {counts['contradicts timing']})"
            f": t_t is too short or the mark too far; increase t_t or decrease t_c{hint}")


PAPER_POINT = (_D["x_r"], _D["y_r"])
PAPER_T_R = 0.324


def t_t_for_sample_grid(x_r, y_r, *, t_c, Ts=_D["Ts"], k, t_t_range=(0.3, 2.0), **kwargs) -> float:
    """t_t such that t_r = k Ts at fixed t_c (brentq on a scan of t_t); ValueError if none."""
    from scipy.optimize import brentq
    grid = np.linspace(*t_t_range, 341)
    f = P.solve(x_r, y_r, t_t=grid, t_c=t_c, **kwargs).t_r - k * Ts
    fun = lambda tt: float(P.solve(x_r, y_r, t_t=tt, t_c=t_c, **kwargs).t_r) - k * Ts
    for i in range(len(grid) - 1):
        if np.isfinite(f[i]) and np.isfinite(f[i + 1]) and f[i] * f[i + 1] <= 0:
            try:
                root = brentq(fun, grid[i], grid[i + 1], xtol=1e-15, maxiter=200)
            except ValueError:
                continue
            if abs(fun(root)) < 1e-12:
                return float(root)
    raise ValueError(f"no t_t in {t_t_range} s gives t_r = {k} x {Ts} s at p_r = [{x_r}, {y_r}] m "
                     f"with t_c = {t_c} s")


def scenario_report(*, Ts=_D["Ts"], t_c=_D["t_c"], x_e=_D["x_e"], y_e=_D["y_e"]) -> str:
    """The planned t_r at the paper's release point for t_t = 0.7 and 0.8 s (docs/paper.md section 7)."""
    x_r, y_r = PAPER_POINT
    kw = dict(x_e=x_e, y_e=y_e)
    lines = [f"Paper scenario: p_r = [{x_r}, {y_r}] m, mark [{x_e}, {y_e}] m, "
             f"Ts = {Ts * 1e3:g} ms, paper's planned t_r = {PAPER_T_R} s (= {PAPER_T_R / Ts:.0f} samples)"]
    tcs = np.linspace(0.0005, 0.2, 400)
    for t_t in (0.7, 0.8):
        b = P.solve(x_r, y_r, t_t=t_t, t_c=tcs, **kw)
        ok = b.status == P.STATUS_OK
        lines.append(f"  t_t = {t_t} s:")
        if not ok.any():
            lines.append("    no feasible t_c in (0, 0.2] s")
            continue
        lines.append(f"    feasible for t_c in [{tcs[ok].min():.4f}, {tcs[ok].max():.4f}] s, "
                     f"planned t_r in [{np.nanmin(b.t_r):.4f}, {np.nanmax(b.t_r):.4f}] s")
        for tc in (0.01, 0.02, t_c):
            try:
                p = P.plan_throw(x_r, y_r, t_t=t_t, t_c=tc, **kw)
                lines.append(f"    t_c = {tc:.4f} s: t_r = {p.t_r:.6f} s ({p.t_r / Ts:.2f} samples), "
                             f"t_f = {p.t_f:.4f} s, w_r = [{p.omega_r[0]:.3f}, {p.omega_r[1]:.3f}] "
                             f"rad/s, {p.n_solutions} valid root(s)")
            except ValueError as exc:
                lines.append(f"    t_c = {tc:.4f} s: {str(exc).split(';')[0]}")
        k0 = int(round(np.nanmean(b.t_r) / Ts))
        for k in sorted({k0 - 1, k0, k0 + 1, int(round(PAPER_T_R / Ts))}):
            try:
                tck = P.t_c_for_sample_grid(x_r, y_r, Ts=Ts, k=k, t_t=t_t, t_c=t_c, **kw)
                lines.append(f"    t_r = {k} samples = {k * Ts:.3f} s with t_c = {tck:.9f} s")
            except ValueError:
                lines.append(f"    t_r = {k} samples = {k * Ts:.3f} s: no t_c reaches it")
    k = int(round(PAPER_T_R / Ts))
    for tc in (0.02, t_c):
        try:
            tt = t_t_for_sample_grid(x_r, y_r, t_c=tc, Ts=Ts, k=k, **kw)
            lines.append(f"  t_r = {k} samples = {PAPER_T_R} s needs t_t = {tt:.9f} s at t_c = {tc} s")
        except ValueError as exc:
            lines.append(f"  {exc}")
    lines.append("  Why: Eq. 18 has two valid roots at this p_r for t_t = 0.8 s: the chosen one (smallest max "
                 "joint speed, joint 1 limiting) gives t_r ~ 0.30-0.31 s, the other (joint 2 limiting, "
                 "faster joints) ~ 0.35 s; 0.324 s lies between them, so the paper's value implies a "
                 "slightly longer t_t (~0.82 s) or a t_c / theta0 the paper does not state.")
    return "\n".join(lines)


def write_toml(path, plan: P.Plan, *, Ts=None, weight=None):
    """The choice as a scenario file: [scenario] mark and start pose (and the sample period, given
    Ts), [controller] release point and timing, usable directly as --config of a throw."""
    import tomli_w
    scenario = {"mark_x_m": plan.x_e, "mark_y_m": plan.y_e, "theta1_0_rad": plan.theta0[0],
                "theta2_0_rad": plan.theta0[1]}
    if Ts is not None:
        scenario["sample_period_s"] = float(Ts)
    # release_on_grid = 0: the FMU plans with this t_t, t_c (not moved onto the paper's t_r_target)
    controller = {"x_r": plan.x_r, "y_r": plan.y_r, "t_t": plan.t_t, "t_c": plan.t_c, "release_on_grid": 0}
    text = (f"# written by `cosim plan` (weight {weight}); planned t_r = {plan.t_r:.9f} s\n"
            + tomli_w.dumps({"scenario": scenario, "controller": controller}))
    atomic_write(Path(path), lambda f: f.write(text.encode()))


@dataclass(frozen=True)
class Design:
    """What `plan` chose: the maps, the release point minimising J(weight) and the throw planned
    through it (its t_c moved so that t_r lands on the sample grid of `snap`, if given)."""
    maps: Maps
    weight: float
    x_r: float
    y_r: float
    criterion: float              # J at the chosen point
    plan: P.Plan
    snap: float | None = None     # the sample period t_r was put on (None: t_c as given)

    @property
    def sensitivity(self) -> tuple[float, float]:
        """The target error at the chosen point when the release position / velocity shift (m)."""
        iy, ix = int(np.argmin(abs(self.maps.y - self.y_r))), int(np.argmin(abs(self.maps.x - self.x_r)))
        return float(self.maps.e_pos[iy, ix]), float(self.maps.e_vel[iy, ix])

    def write_toml(self, path) -> Path:
        """The choice as a scenario file for --config (write_toml)."""
        write_toml(path, self.plan, Ts=self.snap, weight=self.weight)
        return Path(path)


def plan(config: DesignConfig | None = None, *, weight: float = 0.5, snap: float | None = None,
         **overrides) -> Design:
    """The design maps of a setting (DesignConfig fields as keywords: x_e, y_e, t_t, t_c, n, tau_max,
    theta0, ...), the release point they choose for `weight` (0: the smallest max joint speed, 1:
    the smallest target-error sensitivity) and the throw planned through it; with `snap` (a sample
    period, s) t_c is moved so that the planned release falls on a sample."""
    cfg = dataclasses.replace(config or DesignConfig(), **overrides)
    errors = [check_number("weight", weight, 0.0, 1.0), None if snap is None else check_number("snap [s]", snap, 1e-4, 1.0)]
    errors = [e for e in errors if e]
    if errors:
        raise SettingsError("the plan's settings", errors)
    maps = compute_maps(cfg)
    x_r, y_r, J = maps.choose(weight)
    kw = dict(x_e=cfg.x_e, y_e=cfg.y_e, t_t=cfg.t_t, theta0=cfg.theta0, T_dec=cfg.T_dec, l1=cfg.l1, l2=cfg.l2,
              g=cfg.g)
    t_c = cfg.t_c if snap is None else P.t_c_for_sample_grid(x_r, y_r, Ts=snap, t_c=cfg.t_c, **kw)
    throw = P.plan_throw(x_r, y_r, t_c=t_c, Ts=snap or _D["Ts"], **kw)
    return Design(maps, float(weight), x_r, y_r, J, throw, snap)
