"""A simulated robot as noisy as the paper's: the profile examples/paper_robot.toml.

    python studies/paper_robot.py                # the nominal row (seeds 1-4) and the table (seeds 1-8)
    python studies/paper_robot.py --mechanisms   # what each mechanism gives the nominal compensator
    python studies/paper_robot.py --fit          # the fit of the two fitted parameters

The profile is fitted to the paper's NOMINAL row only (mean -0.29 m, sd 0.09 m of the 40 throws
of seeds 1-4 pooled); two parameters are fitted, the nominal model's scale (it sets the mean) and
the release kick's sd (it sets the scatter); everything else is set by physics (the defaults of
plant.Disturbance, see the file). The proposed rows are whatever they come out as.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, errors, fmu_path, gammas, mean_std, run_series, scenario_tables  # noqa: E402

from cosim.tables import PAPER_TABLE1  # noqa: E402
from cosim.presets import PRESETS  # noqa: E402
from cosim.controller_fmu import ControllerFMU  # noqa: E402

PROFILE = ROOT / "examples" / "paper_robot.toml"
S_RULE = 0.24                       # the gains rule of studies/gamma_sensitivity.py (s* / 4)
TARGET_MEAN, TARGET_SD = -0.29, 0.09
CONTROLLERS = {"nominal": PRESETS["nominal"], "paper (gamma x 0.24)": {**PRESETS["paper"], **gammas(S_RULE)},
               "proposed": PRESETS["proposed"]}


def series_rows(tables, preset, seeds, fmu):
    out = []
    for seed in seeds:
        rows, _ = run_series(tables, preset, seed, 10, fmu=fmu)
        out.append(rows)
    return out


def pooled(rows_by_seed) -> dict:
    e = np.concatenate([errors(rows) for rows in rows_by_seed])
    slopes = []
    for rows in rows_by_seed:
        v = errors(rows)
        ok = np.isfinite(v)
        if ok.sum() >= 3:
            slopes.append(np.polyfit(np.flatnonzero(ok), v[ok], 1)[0])
    flat = [r for rows in rows_by_seed for r in rows]
    m, s = mean_std(e)
    mp, sp = mean_std([r["predicted_error_m"] for r in flat])
    return {"mean": m, "std": s, "mean_abs": float(np.nanmean(np.abs(e))), "n_hit": int(np.isfinite(e).sum()),
            "n": len(flat), "refused": sum(r["flight_status"] == "refused" for r in flat),
            "saturated": sum(r["saturated_samples"] > 0 for r in flat),
            "release": float(np.nanmean([r["release_s"] for r in flat])),
            "release_values": sorted({round(r["release_s"], 4) for r in flat if np.isfinite(r["release_s"])}),
            "pred_mean": mp, "pred_std": sp, "slope": float(np.mean(slopes)) if slopes else math.nan}


def nominal_row(tables, fmu, seeds=range(1, 5)) -> dict:
    return pooled(series_rows(tables, PRESETS["nominal"], seeds, fmu))


def mechanisms(fmu) -> None:
    """The nominal compensator, seeds 1-4 pooled, each mechanism alone or added to the defaults."""
    d0 = {"payload_mass_sd_rel": 0.0, "latency_sd_s": 0.0, "encoder_counts_per_rev": 0,
          "encoder_noise_rad": 0.0, "friction_spread_rel": 0.0}

    def only(**keep):
        return {"disturbance": {**d0, **keep}}
    cases = [
        ("no disturbance", {"disturbance": {"enabled": False}}),
        ("latency 2 ms, no jitter, nothing else", only()),
        ("friction +-20 % (default)", only(friction_spread_rel=0.2)),
        ("payload 5 % (default)", only(payload_mass_sd_rel=0.05)),
        ("latency jitter 0.5 ms (default)", only(latency_sd_s=0.0005)),
        ("encoders 2^17, noise 10 urad (default)", only(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5)),
        ("all defaults", {}),
        ("defaults + latency jitter 1 ms", {"disturbance": {"latency_sd_s": 0.001}}),
        ("defaults + encoders 2^14 counts/rev", {"disturbance": {"encoder_counts_per_rev": 2**14}}),
        ("defaults + encoder noise 50 urad", {"disturbance": {"encoder_noise_rad": 5e-5}}),
        ("defaults + friction spread +-50 %", {"disturbance": {"friction_spread_rel": 0.5}}),
        ("defaults + friction drift -3 %/throw", {"disturbance": {"friction_drift_per_throw_rel": -0.03}}),
        ("defaults + friction drift -10 %/throw", {"disturbance": {"friction_drift_per_throw_rel": -0.1}}),
        ("defaults + release kick sd 0.1 m/s", {"disturbance": {"release_kick_sd_m_per_s": 0.1}}),
        ("defaults + nominal model scale 0.7", {"nominal_model": {"scale": 0.7}}),
    ]
    print("nominal compensator, seeds 1-4 x 10 throws pooled (40): each mechanism")
    for name, over in cases:
        p = nominal_row(scenario_tables(overrides=over), fmu)
        print(f"  {name:42s} mean {p['mean']:+.4f}  sd {p['std']:.4f}  trend {p['slope'] * 100:+.3f} cm/throw")
    c = scenario_tables(overrides={"disturbance": {"enabled": False}})
    from cosim import master
    from cosim.scenario import load_scenario
    from plant import ArmPlant
    sc = load_scenario(overrides=c)
    with ControllerFMU(fmu) as ctl:
        res = master.run_throw(ctl, ArmPlant(sc.plant), sc.controller_parameters(PRESETS["nominal"]), record=False)
    x, y, vx, vy = res.flight["release_state"]
    tf = (sc.plant.target_x_m - x) / vx
    de_dvy, de_dvx = -tf, -(vy - 9.81 * tf) * (-tf / vx)
    print(f"  ballistics of the undisturbed nominal throw: release at ({x:.3f}, {y:.3f}) m with ({vx:.3f}, {vy:.3f}) m/s, "
          f"flight {tf:.4f} s; de/dv_y = {de_dvy:+.4f} s, de/dv_x = {de_dvx:+.4f} s: an isotropic kick of sd k gives "
          f"sd(e) = {math.hypot(de_dvx, de_dvy):.4f} k (speed {math.hypot(vx, vy):.3f} m/s)")


def fit(fmu) -> None:
    """Two fitted parameters: [nominal_model] scale (the mean) and [disturbance]
    release_kick_sd_m_per_s (the scatter); a secant step on each, common random numbers."""
    scale, kick = 0.8, 0.16
    rest = nominal_row(scenario_tables(overrides={"nominal_model": {"scale": scale}}), fmu)["std"]
    print(f"fit to the paper's nominal row (mean {TARGET_MEAN}, sd {TARGET_SD}), seeds 1-4 pooled; "
          f"sd without the kick {rest:.4f} m")
    prev = None
    for it in range(8):
        over = {"nominal_model": {"scale": scale}, "disturbance": {"release_kick_sd_m_per_s": kick}}
        p = nominal_row(scenario_tables(overrides=over), fmu)
        print(f"  iteration {it}: scale {scale:.5f}, kick sd {kick:.5f} m/s -> mean {p['mean']:+.4f}, sd {p['std']:.4f}")
        if abs(p["mean"] - TARGET_MEAN) < 5e-4 and abs(p["std"] - TARGET_SD) < 5e-4:
            break
        slope = 0.82 if prev is None or prev[0] == scale else (p["mean"] - prev[1]) / (scale - prev[0])
        prev = (scale, p["mean"])
        scale += (TARGET_MEAN - p["mean"]) / slope
        kick *= math.sqrt(max(TARGET_SD ** 2 - rest ** 2, 1e-12) / max(p["std"] ** 2 - rest ** 2, 1e-12))
    print(f"  rounded for the profile: scale {scale:.3g}, release_kick_sd_m_per_s {kick:.3g}")


def table(fmu) -> None:
    tables = scenario_tables(PROFILE)
    p = nominal_row(tables, fmu)
    pn = PAPER_TABLE1
    print(f"profile {PROFILE.relative_to(ROOT)}: nominal compensator, seeds 1-4 pooled ({p['n_hit']} of {p['n']} hit): "
          f"mean {p['mean']:+.4f} m, sd {p['std']:.4f} m (goal {TARGET_MEAN} +- 0.03, {TARGET_SD} +- 0.03; "
          f"paper {np.mean(pn['nominal']):+.3f}, {np.std(pn['nominal'], ddof=1):.3f}); trend {p['slope'] * 100:+.2f} cm/throw")
    print("\nseeds 1-8 x 10 carried throws (80 per controller), pooled:")
    print("| controller | hit / refused / saturated | release (s) mean | predicted (m) | measured (m) | mean abs (m) | trend (cm/throw) |")
    print("|---|---|---|---|---|---|---|")
    for name, preset in CONTROLLERS.items():
        q = pooled(series_rows(tables, preset, range(1, 9), fmu))
        pred = "" if name == "nominal" else f"{q['pred_mean']:+.3f} ± {q['pred_std']:.3f}"
        print(f"| {name} | {q['n_hit']} / {q['refused']} / {q['saturated']} | {q['release']:.4f} | {pred} | "
              f"{q['mean']:+.3f} ± {q['std']:.3f} | {q['mean_abs']:.3f} | {q['slope'] * 100:+.2f} |")
    sd = lambda v: np.std(v, ddof=1)  # noqa: E731
    slope = lambda v: np.polyfit(np.arange(10), v, 1)[0] * 100  # noqa: E731
    print(f"| paper: nominal | 10 | 0.324 | | {np.mean(pn['nominal']):+.3f} ± {sd(pn['nominal']):.3f} | "
          f"{np.mean(np.abs(pn['nominal'])):.3f} | {slope(pn['nominal']):+.2f} |")
    print(f"| paper: proposed | 10 | 0.312 | {np.mean(pn['proposed_predicted']):+.3f} ± {sd(pn['proposed_predicted']):.3f} | "
          f"{np.mean(pn['proposed_measured']):+.3f} ± {sd(pn['proposed_measured']):.3f} | "
          f"{np.mean(np.abs(pn['proposed_measured'])):.3f} | {slope(pn['proposed_measured']):+.2f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mechanisms", action="store_true", help="what each mechanism gives the nominal compensator")
    ap.add_argument("--fit", action="store_true", help="the fit of the two fitted parameters")
    args = ap.parse_args()
    fmu = fmu_path()
    if args.mechanisms:
        mechanisms(fmu)
    if args.fit:
        fit(fmu)
    if not (args.mechanisms or args.fit):
        table(fmu)


if __name__ == "__main__":
    main()
