"""The release rule of the `paper` preset: ours (the FMU's) against the forward search the paper's
text also fits, replayed on recorded throws, and why our model moves the release later.

    python studies/release_rule.py               # about 15 s on one core
    python studies/release_rule.py --config examples/paper_robot.toml   # the same on the profile

First e_y along the reference itself (perfect tracking) around the planned release. Then throws:
the paper preset at the gains rule of studies/gamma_sensitivity.py (every gamma* x 0.24) and at
the FMU's default gains (x 1; refused and saturated throws left out), seeds 1-8, 10 carried
throws each, every throw recorded. On each trace (the estimates are frozen
from k_r_plan - 5 on, so the arm's motion before the release does not depend on the rule):

- ours (controller_fmu_src/predictor.c paper_scan + release.c): from k_r - 4 to k_r + 4, at each
  sample the candidates now .. k_r + 4 predicted from the measured state (Eq. 20, exp(A Ts)),
  the smallest |e_y| taken; release when that is now, at k_r + 4 at the latest. Replayed here with
  the numpy predictor of tests/helpers/fmu_helpers.py and checked against the FMU's own release sample;
- A (forward search, one-step look-ahead): from k_r - 4, release at the first sample k where the
  candidate k + 1 predicted at k is no better, |e_y(k+1 | k)| >= |e_y(k | k)|;
- A, k_r-2: A with the search starting two samples before k_r (at the paper's 0.312 s);
- B (forward search on successive predictions): release at the first k > k_r - 4 where
  |e_y(k | k)| >= |e_y(k-1 | k-1)| (the fall has stopped; one sample after the minimum).

The measured error of a release at any sample n: the same throw co-simulated again (same plant
realisation, same carried estimates) with the hand commanded open at sample n; also with the
plant's latency set to 0, which isolates the solenoid's 2 ms that the paper's predictor ignores.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
from scipy.linalg import expm

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import ROOT, fmu_path, gammas, mean_std, run_series, scenario_tables  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
import fmu_helpers  # noqa: E402  (the numpy predictor: predict, target_error)

from cosim import master  # noqa: E402
from cosim.controller_fmu import ControllerFMU, ESTIMATES
from cosim.presets import PRESETS
from cosim.tasks import Series, _scenario, carried_estimates, plant_config

S_RULE = 0.24
SEEDS = range(1, 9)
N_BEFORE = N_AFTER = 4
ESTIMATES = ESTIMATES


def record_of(trace) -> dict:
    """The arrays fmu_helpers.predict reads, from a recorded trace (measured motor state)."""
    cols, _, data = trace
    ix = {c: i for i, c in enumerate(cols)}
    r = {n: data[:, ix[n]] for n in cols}
    r["x"] = data[:, [ix["theta1_m"], ix["theta2_m"], ix["omega1_m"], ix["omega2_m"]]]
    r["phi"] = np.stack([r[n] for n in ESTIMATES], axis=-1).reshape(-1, 2, 5)
    r["Ts"] = float(data[1, ix["time"]] - data[0, ix["time"]])
    return r


def curve(r, k, k_last) -> list:
    """e_y(n | k) for n = k .. k_last: the candidates of fmu_helpers.predict, all of them."""
    q, qdot = r["x"][k, :2], r["x"][k, 2:]
    phi = r["phi"][k]
    m12 = 0.5 * (phi[0, 0] + phi[1, 0]) * np.cos(q[1] - q[0])
    M = np.array([[phi[0, 1], m12], [m12, phi[1, 1]]])
    MK = np.linalg.solve(M, np.diag(fmu_helpers.KD))
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-MK @ np.diag(fmu_helpers.LAM), -np.diag(fmu_helpers.LAM) - MK]])
    Phi = expm(A * r["Ts"])
    qd = np.stack([r["qd1"], r["qd2"]], axis=1)
    qdd = np.stack([r["qd1_dot"], r["qd2_dot"]], axis=1)
    x = np.concatenate([qd[k] - q, qdd[k] - qdot])
    out = []
    for n in range(k, k_last + 1):
        if n > k:
            x = Phi @ x
        out.append(fmu_helpers.target_error(qd[n] - x[:2], qdd[n] - x[2:]))
    return out


def rule_ours(r, k_r):
    k0, k_last = k_r - N_BEFORE, k_r + N_AFTER
    for k in range(k0, k_last + 1):
        c = curve(r, k, k_last)
        best = min(range(len(c)), key=lambda i: abs(c[i]) if c[i] is not None else math.inf)
        if best == 0 or k == k_last:
            return k, c[0]
    raise AssertionError("no release")


def rule_a(r, k_r, n_before=N_BEFORE):
    k0, k_last = k_r - n_before, k_r + N_AFTER
    for k in range(k0, k_last + 1):
        c = curve(r, k, min(k + 1, k_last))
        if k == k_last or abs(c[1]) >= abs(c[0]):
            return k, c[0]
    raise AssertionError("no release")


def rule_b(r, k_r):
    k0, k_last = k_r - N_BEFORE, k_r + N_AFTER
    prev = curve(r, k0, k0)[0]
    for k in range(k0 + 1, k_last + 1):
        now = curve(r, k, k)[0]
        if k == k_last or abs(now) >= abs(prev):
            return k, now
        prev = now
    raise AssertionError("no release")


class Forced:
    """One throw co-simulated with the hand commanded open at a given sample (the controller's
    own release output ignored): the measured target error of releasing there."""

    def __init__(self, tables, fmu):
        self.scenario = _scenario(tables)
        self.ctl = ControllerFMU(fmu, instance_name="forced")
        from plant import ArmPlant
        self.plant = ArmPlant(self.scenario.plant)

    def error(self, preset, carried, seed, throw, k_release, latency=None) -> float:
        params = self.scenario.controller_parameters({**preset, **carried})
        config = plant_config(self.scenario, seed, throw)
        if latency is not None:
            config = dataclasses.replace(config, release_latency_s=latency)
        self.plant.configure(config)
        self.plant.reset(q0=(params.get("theta1_0", 0.0), params.get("theta2_0", 0.0)))
        self.ctl.start_throw(params, self.plant.sensors())
        Ts = self.ctl.Ts
        for k in range(int(2.0 / Ts)):
            tau1, tau2, _, _ = self.ctl.sample(k * Ts, self.plant.sensors())
            self.plant.step((tau1, tau2), k >= k_release, Ts, release_delay=0.0)
            if self.plant.flight_result().status not in ("held", "pending"):
                break
        f = self.plant.flight_result()
        if f.status in ("held", "pending"):
            f = self.plant.finish_flight()
        return f.target_error if f.target_error is not None else math.nan

    def close(self):
        self.ctl.close()


def hand(q, w, l1=0.304, l2=0.304):
    x = l1 * math.cos(q[0]) + l2 * math.cos(q[1])
    y = l1 * math.sin(q[0]) + l2 * math.sin(q[1])
    xd = -l1 * math.sin(q[0]) * w[0] - l2 * math.sin(q[1]) * w[1]
    yd = l1 * math.cos(q[0]) * w[0] + l2 * math.cos(q[1]) * w[1]
    return np.array([x, y]), np.array([xd, yd])


def analyse(scale: float, fmu, tables) -> None:
    preset = {**PRESETS["paper"], **gammas(scale)}
    forced = Forced(tables, fmu)
    per = []
    mismatch = skipped = 0
    left_out = []
    print(f"\n=== paper preset, every gamma* x {scale:g}, seeds 1-8 x 10 carried throws; k = sample, "
          f"k_r = planned release sample")
    for seed in SEEDS:
        rows, traces = run_series(tables, preset, seed, 10, record=True, fmu=fmu)
        carried = {}
        for i, (row, tr) in enumerate(zip(rows, traces)):
            if row["flight_status"] != "hit" or row["saturated_samples"] > 0:
                skipped += 1          # refused or saturated (the runaway of gamma_sensitivity.py)
                if row["flight_status"] == "hit":
                    left_out.append(int(round(row["release_s"] / 0.006)) - int(round(row["planned_release_s"] / 0.006)))
                carried = carried_estimates(Series(0, "paper", preset, seed, 10), row)
                continue
            r = record_of(tr)
            Ts = r["Ts"]
            k_r = int(round(row["planned_release_s"] / Ts))
            k_fmu = int(round(row["release_s"] / Ts))
            k_o, e_o = rule_ours(r, k_r)
            k_h, _ = fmu_helpers.predict(r, k_o, k_r + N_AFTER)
            mismatch += (k_o != k_fmu) or (k_h != k_o)
            k_a, e_a = rule_a(r, k_r)
            k_b, e_b = rule_b(r, k_r)
            k_a2, e_a2 = rule_a(r, k_r, n_before=2)
            c0 = curve(r, k_r - N_BEFORE, k_r + N_AFTER)          # the first prediction of the window
            slope0 = (c0[N_BEFORE + 1] - c0[N_BEFORE - 1]) / (2 * Ts)
            now_kr = curve(r, k_r, k_r + 1)
            slope_kr = (now_kr[1] - now_kr[0]) / Ts
            meas = {n: forced.error(preset, carried, seed, i, n) for n in sorted({k_r - 2, k_r, k_o, k_a, k_b, k_a2})}
            e_kr_nolat = forced.error(preset, carried, seed, i, k_r, latency=0.0)
            lat = plant_config(_scenario(tables), seed, i).release_latency_s
            # lag at the planned release: motor (measured) and link (true) side, hand speed
            qd = np.array([r["qd1"][k_r], r["qd2"][k_r]])
            qdd = np.array([r["qd1_dot"][k_r], r["qd2_dot"][k_r]])
            link = np.array([r["theta1"][k_r], r["theta2"][k_r]])
            wlink = np.array([r["omega1"][k_r], r["omega2"][k_r]])
            p_ref, v_ref = hand(qd, qdd)
            p_true, v_true = hand(link, wlink)
            per.append(dict(seed=seed, throw=i + 1, k_r=k_r, k_fmu=k_fmu, k_ours=k_o, k_a=k_a, k_b=k_b, k_a2=k_a2,
                            pred_ours=e_o, pred_a=e_a, pred_b=e_b, pred_a2=e_a2,
                            meas_ours=meas[k_o], meas_a=meas[k_a], meas_b=meas[k_b], meas_a2=meas[k_a2],
                            meas_kr=meas[k_r], meas_krm2=meas[k_r - 2], meas_kr_nolat=e_kr_nolat,
                            latency=lat, pred_kr_first=c0[N_BEFORE], slope_first=slope0,
                            pred_kr_now=now_kr[0], slope_now=slope_kr,
                            e_motor=qd - r["x"][k_r, :2], e_link=qd - link, edot_motor=qdd - r["x"][k_r, 2:],
                            speed_err=np.linalg.norm(v_true) - np.linalg.norm(v_ref),
                            angle_err=math.degrees(math.atan2(v_true[1], v_true[0]) - math.atan2(v_ref[1], v_ref[0])),
                            w_plan=qdd, curve0=c0,
                            nowcasts=[curve(r, k, k)[0] for k in range(k_r - N_BEFORE, k_r + N_AFTER + 1)],
                            rate2=r["omega2_m"][k_r - N_BEFORE:k_r + N_AFTER + 1] - r["qd2_dot"][k_r - N_BEFORE:k_r + N_AFTER + 1],
                            link2=r["omega2"][k_r - 6:k_r + N_AFTER + 1] - r["qd2_dot"][k_r - 6:k_r + N_AFTER + 1],
                            rotor2=r["rotor2_rate"][k_r - 6:k_r + N_AFTER + 1] - r["qd2_dot"][k_r - 6:k_r + N_AFTER + 1],
                            twist=r["belt_twist"][k_r - 6:k_r + N_AFTER + 1]))
            carried = carried_estimates(Series(0, "paper", preset, seed, 10), row)
    forced.close()

    print(f"throws analysed: {len(per)} (left out, refused or saturated: {skipped}); replay of our rule = "
          f"the FMU's release sample, and = fmu_helpers.predict's choice: {len(per) - mismatch} of {len(per)}")
    if skipped:
        print(f"  the left-out throws that hit (saturated): FMU release offsets from k_r {sorted(left_out)}")
    print("\nper seed (10 throws): release sample offsets from k_r (ours = FMU | rule A | rule B), "
          "mean measured e of each rule")
    for seed in SEEDS:
        p = [x for x in per if x["seed"] == seed]
        off = lambda key: " ".join(f"{x[key] - x['k_r']:+d}" for x in p)  # noqa: E731
        print(f"  seed {seed}: ours {off('k_ours')} | A {off('k_a')} | B {off('k_b')}; "
              f"mean e: ours {np.mean([x['meas_ours'] for x in p]):+.4f}, A {np.mean([x['meas_a'] for x in p]):+.4f}, "
              f"B {np.mean([x['meas_b'] for x in p]):+.4f}, at k_r {np.mean([x['meas_kr'] for x in p]):+.4f}")
    print(f"\npooled seeds 1-8 ({len(per)} throws):")
    for key, name in (("ours", "ours"), ("a", "rule A"), ("a2", "A, k_r-2"), ("b", "rule B")):
        offs = np.array([x[f"k_{key}"] - x["k_r"] for x in per])
        m, s = mean_std([x[f"meas_{key}"] for x in per])
        mp, sp = mean_std([x[f"pred_{key}"] for x in per])
        hist = {int(o): int(np.sum(offs == o)) for o in np.unique(offs)}
        print(f"  {name:8s}: release offset histogram {hist}; mean release {0.324 + 0.006 * offs.mean():.4f} s; "
              f"predicted {mp:+.4f} +- {sp:.4f}; measured {m:+.4f} +- {s:.4f}; "
              f"mean |e| {np.mean(np.abs([x[f'meas_{key}'] for x in per])):.4f}")
    m, s = mean_std([x["meas_kr"] for x in per])
    print(f"  at the planned sample k_r: measured {m:+.4f} +- {s:.4f}; two samples earlier (k_r - 2, the "
          f"paper's 0.312 s): {mean_std([x['meas_krm2'] for x in per])[0]:+.4f}")

    print(f"\nthe mechanism (pooled over the {len(per)} throws, mean ± sd):")
    f = lambda key: mean_std([x[key] for x in per])  # noqa: E731
    print(f"  predicted e_y at k_r, first prediction of the window (k_r - 4): {f('pred_kr_first')[0]:+.4f} ± "
          f"{f('pred_kr_first')[1]:.4f} m; at k_r itself: {f('pred_kr_now')[0]:+.4f} ± {f('pred_kr_now')[1]:.4f} m")
    print(f"  slope d e_y / d t_r of the prediction at k_r: {f('slope_first')[0]:+.2f} ± {f('slope_first')[1]:.2f} m/s "
          f"(from k_r - 4), {f('slope_now')[0]:+.2f} ± {f('slope_now')[1]:.2f} m/s (from k_r) = "
          f"{0.006 * f('slope_now')[0] * 100:+.1f} cm per sample")
    slope_meas = np.array([(x["meas_kr"] - x["meas_krm2"]) / (2 * 0.006) for x in per])
    print(f"  measured slope (e at k_r minus e at k_r - 2)/(2 Ts): {slope_meas.mean():+.2f} ± {slope_meas.std(ddof=1):.2f} m/s")
    pos = sum(1 for x in per if x["pred_kr_first"] > 0)
    print(f"  sign of the predicted e_y at k_r (from k_r - 4): positive in {pos} of {len(per)} throws "
          f"(with a negative slope a positive e_y is reduced by a later release)")
    em, el, ed = (np.array([x[k] for x in per]) for k in ("e_motor", "e_link", "edot_motor"))
    w = per[0]["w_plan"]
    print(f"  planned joint rates at k_r: {w[0]:+.2f}, {w[1]:+.2f} rad/s (positive: e = qd - q > 0 is a lag)")
    print(f"  angle error at k_r, motor encoders: e1 {em[:, 0].mean() * 1e3:+.2f} ± {em[:, 0].std(ddof=1) * 1e3:.2f} mrad, "
          f"e2 {em[:, 1].mean() * 1e3:+.2f} ± {em[:, 1].std(ddof=1) * 1e3:.2f} mrad; link side: e1 "
          f"{el[:, 0].mean() * 1e3:+.2f}, e2 {el[:, 1].mean() * 1e3:+.2f} mrad; rate error (motor): "
          f"{ed[:, 0].mean():+.3f}, {ed[:, 1].mean():+.3f} rad/s")
    print(f"  hand speed (true link) minus planned at k_r: {f('speed_err')[0]:+.4f} ± {f('speed_err')[1]:.4f} m/s; "
          f"direction {f('angle_err')[0]:+.3f} ± {f('angle_err')[1]:.3f} deg")
    lat = np.array([x["meas_kr"] - x["meas_kr_nolat"] for x in per])
    print(f"  the solenoid latency ({f('latency')[0] * 1e3:.2f} ± {f('latency')[1] * 1e3:.2f} ms in the plant, 0 in "
          f"the predictor): measured e at k_r with it minus without it {lat.mean():+.4f} ± {lat.std(ddof=1):.4f} m")
    bias = np.array([x["meas_kr_nolat"] - x["pred_kr_now"] for x in per])
    print(f"  measured (latency 0) minus predicted at k_r (belt twist, rate quantisation, model): "
          f"{bias.mean():+.4f} ± {bias.std(ddof=1):.4f} m")
    now = np.array([x["nowcasts"] for x in per])
    first = np.array([x["curve0"] for x in per])
    rate = np.array([x["rate2"] for x in per])
    print("  per window sample (offset from k_r): e_y(k | k) 'release now' mean, sd | e_y(k | k_r - 4) mean, sd | "
          "motor-2 rate minus reference, mean (rad/s)")
    for j, off in enumerate(range(-N_BEFORE, N_AFTER + 1)):
        print(f"    {off:+d}: {now[:, j].mean():+.4f} {now[:, j].std(ddof=1):.4f} | {first[:, j].mean():+.4f} "
              f"{first[:, j].std(ddof=1):.4f} | {rate[:, j].mean():+.3f}")
    link2, rotor2, twist = (np.array([x[k] for x in per]) for k in ("link2", "rotor2", "twist"))
    print("  offsets -6 .. +4 (true plant state): rotor-2 rate minus reference " +
          " ".join(f"{v:+.3f}" for v in rotor2.mean(0)) + " rad/s;\n    link-2 rate minus reference " +
          " ".join(f"{v:+.3f}" for v in link2.mean(0)) + " rad/s;\n    belt twist " +
          " ".join(f"{v * 1e3:+.2f}" for v in twist.mean(0)) + " mrad")
    up = np.diff(np.abs(now), axis=1) >= 0
    print(f"  throws whose |e_y(k | k)| rises from offset -4 to -3: {up[:, 0].sum()}, from -3 to -2: {up[:, 1].sum()} "
          f"(of {len(per)}); rule B stops at the first rise")
    late = [x for x in per if x["k_ours"] > x["k_r"]]
    early = [x for x in per if x["k_ours"] < x["k_r"]]
    for name, grp in (("released later than k_r", late), ("released earlier than k_r", early)):
        if grp:
            g = lambda key: np.mean([x[key] for x in grp])  # noqa: E731
            print(f"  {len(grp)} throws {name}: predicted e_y at k_r (from k_r - 4) {g('pred_kr_first'):+.4f} m, "
                  f"e1 {np.mean([x['e_motor'][0] for x in grp]) * 1e3:+.2f} mrad, "
                  f"e2 {np.mean([x['e_motor'][1] for x in grp]) * 1e3:+.2f} mrad, "
                  f"rate errors {np.mean([x['edot_motor'][0] for x in grp]):+.3f}, "
                  f"{np.mean([x['edot_motor'][1] for x in grp]):+.3f} rad/s")


def reference_curve(tables, fmu) -> None:
    """e_y along the reference itself (perfect tracking) around the planned release."""
    from cosim.scenario import load_scenario
    sc = load_scenario(overrides=tables)
    params = sc.controller_parameters(PRESETS["nominal"])
    with ControllerFMU(fmu) as ctl:
        from plant import ArmPlant
        res = master.run_throw(ctl, ArmPlant(sc.plant), params)
        t_s1 = ctl.get(["t_S1"])[0]
    qd = np.stack([res.column("qd1"), res.column("qd2")], 1)
    qdd = np.stack([res.column("qd1_dot"), res.column("qd2_dot")], 1)
    k_r = int(round(res.planned_release_time / 0.006))
    ey = {n: fmu_helpers.target_error(qd[n], qdd[n]) for n in range(k_r - 10, k_r + 7)}
    print(f"e_y along the reference (perfect tracking, release at the sample, no latency); t_S1 = {t_s1:.4f} s "
          f"(k = {t_s1 / 0.006:.2f}), k_r = {k_r}:")
    print("  " + " ".join(f"k_r{n - k_r:+d}:{ey[n]:+.3f}" for n in ey))
    print(f"  slope at k_r {(ey[k_r + 1] - ey[k_r - 1]) / 0.012:+.2f} m/s (release stage: the hand's velocity "
          f"turns with the arm); in the acceleration stage at k_r - 6: {(ey[k_r - 5] - ey[k_r - 7]) / 0.012:+.2f} m/s")


def main():
    import argparse
    ap = argparse.ArgumentParser(description="our release rule against the paper-text forward searches")
    ap.add_argument("--config", help="scenario TOML (default: the paper scenario), e.g. examples/paper_robot.toml")
    args = ap.parse_args()
    fmu = fmu_path()
    tables = scenario_tables(args.config)
    reference_curve(tables, fmu)
    for scale in ((S_RULE,) if args.config else (S_RULE, 1.0)):
        analyse(scale, fmu, tables)


if __name__ == "__main__":
    main()
