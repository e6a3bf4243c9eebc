"""Gamma sensitivity of the paper's law (the `paper` preset) on the paper robot.

    python studies/gamma_sensitivity.py          # about 3 minutes on one core

1. A common scale s on all ten gamma* parameters (lambda_pen1/2 kept at 1000), s = 2^(k/2) from
   2 down to 0.011 (16 values), seeds 1-16 of the paper experiment, 10 carried throws each: per s
   the throws hit / refused / with a saturated sample, mean |e|, mean e, std, the growth of the
   M22 estimate; the boundary s* (largest s with every throw of every seed a hit and unsaturated,
   and every smaller grid value too), refined by bisection in log s.
2. Why it runs away: the per-sample law (Eq. 14) linearised along a recorded throw together with
   the plant (Exudyn's own accelerations, belt included, ZOH over Ts): the frozen-time spectral
   radius of the sampled closed loop versus s and versus the M22 estimate; the largest eigenvalue
   2 zeta_j' Gamma_j zeta_j of 2 Gamma zeta zeta' per joint; the plant's one-sample rate response.
3. The stated rule s_rule = s* / 4 and what it gives; the `proposed` preset (the FMU defaults,
   robust law) at s = s_rule, 0.5, 1, 2 over the same seeds.
4. The figure docs/gamma_sensitivity.png.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import expm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (GAMMA_DEFAULT, ROOT, fmu_path, gammas, mean_std, run_series,  # noqa: E402
                    scenario_tables)

from cosim.presets import PRESETS  # noqa: E402

SEEDS = range(1, 17)
GRID = [2.0 ** (k / 2) for k in range(2, -14, -1)]      # 2 ... 0.011, factor sqrt(2)
from plant import PlantConfig, rigid_parameters  # noqa: E402

M22_TRUE = rigid_parameters(PlantConfig())["M22"]
MARGIN = 4.0                                            # the rule's margin on s*
ESTIMATES = ("phi1_M12", "phi1_M11", "phi1_Mg1", "phi1_D1", "phi1_F1",
             "phi2_M12", "phi2_M22", "phi2_Mg2", "phi2_D2", "phi2_F2")


def sweep_point(tables, preset: dict, s: float, seeds=SEEDS, fmu=None) -> dict:
    """Every seed's 10 throws at scale s; the numbers of one row of the table."""
    hit = refused = sat = other = 0
    errs, m22 = [], []
    m22_0 = tables_m22_0(tables)
    for seed in seeds:
        rows, _ = run_series(tables, {**preset, **gammas(s)}, seed, 10, fmu=fmu)
        for r in rows:
            st = r["flight_status"]
            hit += st == "hit"
            refused += st == "refused"
            other += st not in ("hit", "refused")
            sat += r["saturated_samples"] > 0
            if st == "hit":
                errs.append(r["target_error_m"])
        m22.append(max(r["final_phi2_M22"] for r in rows if r["final_phi2_M22"] is not None) / m22_0)
    e = np.array(errs)
    m, sd = mean_std(e)
    return {"s": s, "hit": hit, "refused": refused, "other": other, "saturated": sat,
            "mean_abs": float(np.abs(e).mean()) if len(e) else math.nan, "mean": m, "std": sd,
            "m22_med": float(np.median(m22)), "m22_max": float(np.max(m22)),
            "clean": refused == 0 and other == 0 and sat == 0}


def tables_m22_0(tables) -> float:
    from cosim.scenario import load_scenario
    return load_scenario(overrides=tables).nominal_estimates()["phi2_M22_0"]


def print_row(p: dict) -> None:
    print(f"  s={p['s']:8.4f}  hit={p['hit']:3d} refused={p['refused']:3d} saturated={p['saturated']:3d} "
          f"mean|e|={p['mean_abs']:.4f} mean={p['mean']:+.4f} std={p['std']:.4f} "
          f"M22max/M22_0: median={p['m22_med']:.3f} max={p['m22_max']:.3f}", flush=True)


# --- the sampled closed loop, linearised --------------------------------------------------------
class Loop:
    """The paper's law (Eq. 11-14, as control.c) and the plant linearised at the samples of one
    recorded throw; the frozen-time one-sample map of [plant state (6), zeta_j . phi_j (2)]."""

    def __init__(self, trace, params):
        cols, _, data = trace
        self.ix = {c: i for i, c in enumerate(cols)}
        self.data = data
        self.Ts = params["Ts"]
        self.Lam = np.array([params.get("Lambda1", 20.0), params.get("Lambda2", 20.0)])
        self.KD = np.array([params.get("KD1", 2.0), params.get("KD2", 1.0)])
        self.G0 = np.array([GAMMA_DEFAULT[n] for n in GAMMA_DEFAULT]).reshape(2, 5)
        from plant import ArmPlant, PlantConfig
        self.plant = ArmPlant(PlantConfig())
        self.C = np.zeros((4, 6))              # measured: theta1, phi_m2, omega1, rotor rate
        self.C[0, 0] = self.C[1, 2] = self.C[2, 3] = self.C[3, 5] = 1.0
        self._lin = {}

    def col(self, name, k):
        return self.data[k, self.ix[name]]

    def phi(self, k):
        return np.array([self.col(n, k) for n in ESTIMATES]).reshape(2, 5)

    def plant_lin(self, k):
        """(Ad, Bd, x0): the plant's ZOH one-sample map at the true state of sample k."""
        if k not in self._lin:
            x0 = np.array([self.col(n, k) for n in ("theta1", "theta2", "rotor2_angle",
                                                       "omega1", "omega2", "rotor2_rate")])
            u0 = np.array([self.col("tau1", k), self.col("tau2", k)])

            def f(x, u):
                return np.concatenate([x[3:], self.plant.accelerations_at(x[:3], x[3:], u)])
            A, B = np.zeros((6, 6)), np.zeros((6, 2))
            for i in range(6):
                d = np.zeros(6)
                d[i] = 1e-6
                A[:, i] = (f(x0 + d, u0) - f(x0 - d, u0)) / 2e-6
            for i in range(2):
                d = np.zeros(2)
                d[i] = 1e-4
                B[:, i] = (f(x0, u0 + d) - f(x0, u0 - d)) / 2e-4
            M = np.zeros((8, 8))
            M[:6, :6], M[:6, 6:] = A, B
            E = expm(M * self.Ts)
            self._lin[k] = (E[:6, :6], E[:6, 6:], x0)
        return self._lin[k]

    def law(self, xm, k, signs=None):
        """tau_f and zeta at measurement xm = [theta1_m, theta2_m, omega1_m, omega2_m]; the
        Coulomb signs frozen at `signs` (their derivative is no gain)."""
        q, w = xm[:2], xm[2:]
        qd = np.array([self.col("qd1", k), self.col("qd2", k)])
        qdd = np.array([self.col("qd1_dot", k), self.col("qd2_dot", k)])
        qddd = np.array([self.col("qd1_ddot", k), self.col("qd2_ddot", k)])
        e, ed = qd - q, qdd - w
        tf = self.KD * (ed + self.Lam * e)
        qr = qddd + self.Lam * ed
        s, c = math.sin(q[1] - q[0]), math.cos(q[1] - q[0])
        rel = w[1] - w[0]
        sg = signs if signs is not None else (np.sign(w[0]), np.sign(rel))
        z = np.array([[c * qr[1] - s * w[1] ** 2, qr[0], math.cos(q[0]), w[0], sg[0]],
                      [c * qr[0] + s * w[0] ** 2, qr[1], math.cos(q[1]), rel, sg[1]]])
        return tf, z

    def jacobian(self, k, s, phi=None):
        """The frozen one-sample map and g_j = 2 zeta_j' Gamma_j zeta_j (the nonzero eigenvalue
        of 2 Gamma_j zeta_j zeta_j') at sample k, gains s Gamma_default."""
        Ad, Bd, x0 = self.plant_lin(k)
        phi = self.phi(k) if phi is None else phi
        xm0 = self.C @ x0
        _, z0 = self.law(xm0, k)
        signs = (z0[0, 4], z0[1, 4])
        RT, T = np.zeros((2, 4)), np.zeros((2, 4))
        for i in range(4):
            d = np.zeros(4)
            d[i] = 1e-6
            tp, zp = self.law(xm0 + d, k, signs)
            tm, zm = self.law(xm0 - d, k, signs)
            RT[:, i] = ((np.sum(zp * phi, 1) + tp) - (np.sum(zm * phi, 1) + tm)) / 2e-6
            T[:, i] = (tp - tm) / 2e-6
        g = 2.0 * np.sum(z0 * z0 * self.G0 * s, 1)
        RT, T = RT @ self.C, T @ self.C
        J = np.zeros((8, 8))
        J[:6, :6] = Ad + Bd @ (RT + np.diag(g) @ T)
        J[:6, 6:] = Bd
        J[6:, :6] = np.diag(g) @ T
        J[6:, 6:] = np.eye(2)
        return J, g

    def rho_max(self, k_end, s, m22=None):
        """max over samples 0 .. k_end - 1 of the spectral radius, its sample and angle, g_max."""
        best, at, ang, gmax = 0.0, -1, 0.0, np.zeros(2)
        for k in range(k_end):
            phi = None
            if m22 is not None:
                phi = self.phi(k)
                phi[1, 1] = m22
            J, g = self.jacobian(k, s, phi)
            ev = np.linalg.eigvals(J)
            i = int(np.argmax(np.abs(ev)))
            gmax = np.maximum(gmax, g)
            if abs(ev[i]) > best:
                best, at, ang = float(abs(ev[i])), k, float(np.degrees(np.angle(ev[i])))
        return best, at, ang, gmax


def bisect(fun, lo, hi, steps):
    """Largest x in [lo, hi] (log scale) with fun(x) true, given fun(lo) true, fun(hi) false."""
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if fun(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def figure(points, s_star, s_rule, s_frozen, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pts = sorted(points, key=lambda p: p["s"])
    s = np.array([p["s"] for p in pts])
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.semilogx(s, [p["mean_abs"] for p in pts], "o-", color="C0", label="mean |e| of the hits")
    ax.set_xlabel("common scale s on every gamma* (lambda_pen kept)")
    ax.set_ylabel("mean |e| (m)", color="C0")
    ax2 = ax.twinx()
    ax2.semilogx(s, [p["refused"] for p in pts], "s--", color="C3", label="refused throws")
    ax2.semilogx(s, [p["saturated"] for p in pts], "^--", color="C1", label="throws with saturation")
    ax2.set_ylabel("throws of 160 (seeds 1-16 x 10)")
    for x, txt, c in ((s_star, f"s* = {s_star:.3g}", "k"), (s_rule, f"rule s*/4 = {s_rule:.3g}", "g"),
                      (s_frozen, f"frozen loop rho = 1: {s_frozen:.3g}", "m")):
        ax.axvline(x, color=c, lw=1, ls=":")
        ax.text(x, ax.get_ylim()[1] * 0.97, txt, rotation=90, va="top", ha="right", fontsize=8, color=c)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="center left", fontsize=8)
    ax.set_title("Paper's law (Eq. 14) on the paper robot: sensitivity to Gamma", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    fmu = fmu_path()
    tables = scenario_tables()
    paper = PRESETS["paper"]
    pen = 1e-4 * 1000.0
    print("lambda_pen1 = lambda_pen2 = 1000 kept (not scaled); penalty condition "
          "(gamma1_M12 lambda_pen1 + gamma2_M12 lambda_pen2)/2 = "
          f"{pen:.2f} s: {pen * GRID[-1]:.4f} .. {pen * GRID[0]:.2f} over the grid (< 2 everywhere)")
    print("\n1. paper preset, seeds 1-16 x 10 carried throws, every gamma* x s:")
    points = []
    for s in GRID:
        p = sweep_point(tables, paper, s, fmu=fmu)
        points.append(p)
        print_row(p)
    clean = [p["clean"] for p in sorted(points, key=lambda p: p["s"])]
    n_ok = clean.index(False) if False in clean else len(clean)
    grid_sorted = sorted(GRID)
    lo, hi = grid_sorted[n_ok - 1], grid_sorted[n_ok] if n_ok < len(GRID) else None
    print(f"  largest clean grid value {lo:.4f}, first failing {hi:.4f}; refining (bisection in log s):")
    cache = {}

    def ok(s):
        cache[s] = sweep_point(tables, paper, s, fmu=fmu)
        print_row(cache[s])
        return cache[s]["clean"]
    s_star, s_fail = bisect(ok, lo, hi, 4)
    points += list(cache.values())
    print(f"  s* = {s_star:.4f} (first failing {s_fail:.4f}); "
          f"gamma_M at s*: {1e-4 * s_star:.3g} s^4/rad^2, gamma_Mg {1e-2 * s_star:.3g}, gamma_D/F {1e-3 * s_star:.3g}")

    print("\n2. the sampled loop, linearised along throw 1 of seed 1 recorded at s = 0.25 "
          "(estimation window k = 0 .. k_r_plan - 6):")
    rows, traces = run_series(tables, {**paper, **gammas(0.25)}, 1, 1, record=True, fmu=fmu)
    from cosim.scenario import load_scenario
    params = load_scenario(overrides=tables).controller_parameters(paper)
    loop = Loop(traces[0], params)
    k_end = int(round(rows[0]["planned_release_s"] / params["Ts"])) - 5
    Ad, Bd, _ = loop.plant_lin(38)
    print(f"  plant one-sample rate response at k = 38 (rad/s per N m held 6 ms): "
          f"d omega1/d tau1 = {Bd[3, 0]:.4f}, d rotor2_rate/d tau2 = {Bd[5, 1]:.4f}, "
          f"d omega2(link)/d tau2 = {Bd[4, 1]:.4f}; rigid Ts/M22 = {params['Ts'] / M22_TRUE:.4f}, "
          f"bare rotor Ts/J_r2 = {params['Ts'] / 0.01:.4f}")
    for s in (0.1, 0.25, 0.35, 0.5, 0.6, 0.707, 0.84, 1.0, 1.41, 2.0):
        rho, at, ang, g = loop.rho_max(k_end, s)
        print(f"  s={s:5.3f}: max_k rho = {rho:.4f} (k = {at}, angle {ang:+.0f} deg); "
              f"max_k 2 zeta' Gamma zeta: joint 1 {g[0]:.3f}, joint 2 {g[1]:.3f}")
    s_frozen, _ = bisect(lambda s: loop.rho_max(k_end, s)[0] <= 1.0, 0.1, 1.0, 10)
    print(f"  frozen-loop threshold (max_k rho = 1): s = {s_frozen:.4f}")
    for m22 in (0.041, 0.051, 0.06, 0.07, 0.08, 0.09, 0.10, 0.12):
        r1 = loop.rho_max(k_end, 1.0, m22)[0]
        r0 = loop.rho_max(k_end, 1e-12, m22)[0]
        print(f"  M22 estimate {m22:.3f} ({m22 / M22_TRUE:.2f} x true): max rho at s=1 {r1:.4f}, "
              f"with adaptation off (s->0) {r0:.4f}")
    m22_crit, _ = bisect(lambda m: loop.rho_max(k_end, 1e-12, m)[0] <= 1.0, 0.05, 0.2, 10)
    print(f"  M22 estimate at which the loop is unstable with the adaptation frozen: {m22_crit:.4f} "
          f"({m22_crit / M22_TRUE:.2f} x true, {m22_crit / tables_m22_0(tables):.2f} x initial)")

    print("\n  the M22 drift in the runaway of seed 1 at s = 1 (throws 5, 6): the update of phi2_M22 is "
          "2 gamma (qd2'' + Lambda2 e2') KD2 (e2' + Lambda2 e2);\n  its part 2 gamma Lambda2 KD2 e2'^2 is >= 0 "
          "whatever the sign of e2' (a sample-to-sample oscillation of the rate error drives M22 up):")
    rows1, tr1 = run_series(tables, paper, 1, 6, record=True, fmu=fmu)
    g22, lam2, kd2 = GAMMA_DEFAULT["gamma2_M22"], loop.Lam[1], loop.KD[1]
    for i in (4, 5):
        cols, _, data = tr1[i]
        ix = {c: j for j, c in enumerate(cols)}
        est = data[:, ix["estimating"]] > 0.5
        ed = data[:, ix["e2_dot"]]
        dphi = np.diff(np.concatenate([[data[0, ix["phi2_M22"]]], data[:, ix["phi2_M22"]]]))
        sq = 2 * g22 * lam2 * kd2 * ed ** 2 * est
        alt = np.sum(np.sign(ed[est][1:]) * np.sign(ed[est][:-1]) < 0)
        print(f"  throw {i + 1}: phi2_M22 {data[0, ix['phi2_M22']]:.4f} -> {data[est, ix['phi2_M22']][-1]:.4f} "
              f"(sum of updates {np.sum(dphi[1:] * est[1:]):+.4f}; of the e2'^2 part {np.sum(sq[1:]):+.4f}); "
              f"sign changes of e2' between estimating samples: {alt} of {est.sum() - 1}; "
              f"saturated samples {rows1[i]['saturated_samples']}")

    s_rule = s_star / MARGIN
    print(f"\n3. rule: s_rule = s* / {MARGIN:g} = {s_rule:.4f} -> gamma_M {1e-4 * s_rule:.3g}, "
          f"gamma_Mg {1e-2 * s_rule:.3g}, gamma_D/F {1e-3 * s_rule:.3g}")
    p = sweep_point(tables, paper, s_rule, fmu=fmu)
    points.append(p)
    print("  paper preset at s_rule:")
    print_row(p)
    print("  proposed preset (robust law, FMU defaults otherwise), seeds 1-16 x 10:")
    for s in (s_rule, 0.5, 1.0, 2.0):
        print_row(sweep_point(tables, PRESETS["proposed"], s, fmu=fmu))

    out = ROOT / "docs" / "gamma_sensitivity.png"
    figure(points, s_star, s_rule, s_frozen, out)
    print(f"\nfigure: {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
