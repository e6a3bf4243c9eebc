"""Benchmark (run on purpose, not collected by pytest): wall and CPU time of one 0.8 s throw of the
plant stepped in 6 ms chunks (134 step() calls), median of several runs, with the figures before
and after each speed change measured side by side in one run:

- automatic numerics (1.2 ms for the paper robot) against the former fixed 0.5 ms / 0.025 rad/s;
- with non-ideal encoders: one SolveSteps call per chunk (now) against the former two (the
  chunk split before its last internal step, emulated by two step() calls);
- reset() restarting the solver (now) against rebuilding the Exudyn system (before);
- Exudyn's checked module against its fast module (two child processes, interleaved).

    python benchmarks/bench_plant.py [--runs 15] [--fast-rounds 4]
"""

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "helpers"))

from plant import EXUDYN_MODULE, ArmPlant, PlantConfig, rigid_parameters  # noqa: E402
from plant_helpers import DemoThrow, Reference, pd_throw  # noqa: E402

OLD_NUMERICS = dict(internal_step_s=0.0005, friction_regularisation_rad_per_s=0.025)
NOISY = dict(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5)


def pd_only_throw(plant, ref, p, k_r, n=134, kp=(150.0, 40.0), kd=(6.0, 1.0), split=False):
    """Gravity compensation + PD on the reference: the cheapest sensible torque law. split: each
    chunk as two step() calls (all but the last 0.5 ms, then 0.5 ms), as the plant did before."""
    plant.reset()
    Ts = plant.config.sample_period_s
    w = plant.numerics.internal_step_s
    for k in range(n):
        m = plant.sensors()
        q, qd, _ = ref(k * Ts)
        t1 = p["Mg1"] * math.cos(m[0]) + kp[0] * (q[0] - m[0]) + kd[0] * (qd[0] - m[2])
        t2 = p["Mg2"] * math.cos(m[1]) + kp[1] * (q[1] - m[1]) + kd[1] * (qd[1] - m[3])
        if split:
            plant.step((t1, t2), release=(k == k_r), h=Ts - w)
            plant.step((t1, t2), h=w)
        else:
            plant.step((t1, t2), release=(k == k_r))
    return plant.flight_result()


def median_ms(fn, runs):
    """Median and minimum wall time and median CPU time of this process (ms); the CPU time is
    the better figure on a machine shared with other jobs."""
    fn()  # warm-up
    ts, cs = [], []
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return 1e3 * statistics.median(ts), 1e3 * min(ts), 1e3 * statistics.median(cs)


def pd_setup():
    """The paper robot's plant, the demo reference, its rigid parameters and release sample."""
    cfg = PlantConfig()
    ref = Reference(cfg, DemoThrow())
    return ArmPlant(cfg), ref, rigid_parameters(cfg), round(ref.t_r / cfg.sample_period_s)


def one_throw_figure(runs):
    """Child process of the fast-module comparison: CPU median of the PD throw, and its result."""
    plant, ref, p, k_r = pd_setup()
    r = pd_only_throw(plant, ref, p, k_r)
    cpu = median_ms(lambda: pd_only_throw(plant, ref, p, k_r), runs)[2]
    print(json.dumps({"module": EXUDYN_MODULE, "cpu_ms": cpu, "y_hit": r.y_hit}))


def fast_module_comparison(runs, rounds):
    """Checked and fast module in alternating child processes; medians over the rounds."""
    figs = {"0": [], "1": []}
    hits = {}
    for _ in range(rounds):
        for fast in ("0", "1"):
            env = dict(os.environ, PLANT_EXUDYN_FAST=fast)
            out = subprocess.run([sys.executable, __file__, "--child", "--runs", str(runs)],
                                 env=env, capture_output=True, text=True, check=True).stdout
            row = json.loads(out.strip().splitlines()[-1])
            figs[fast].append(row["cpu_ms"])
            hits[row["module"]] = row["y_hit"]
    a, b = statistics.median(figs["0"]), statistics.median(figs["1"])
    print(f"\nExudyn module, PD throw CPU median over {rounds} alternating processes: checked "
          f"{a:.2f} ms, fast {b:.2f} ms (fast / checked = {b / a:.2f})")
    if len(hits) == 2:
        y0, y1 = hits.get("exudynCPP"), hits.get("exudynCPPfast")
        print(f"hit height checked {y0!r} m, fast {y1!r} m (difference {y1 - y0:.2g} m)")
    else:
        print(f"only {list(hits)} could be loaded (the fast module needs AVX2)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--fast-rounds", type=int, default=4)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return one_throw_figure(a.runs)
    plant, ref, p, k_r = pd_setup()
    r = pd_only_throw(plant, ref, p, k_r)
    print(f"PD throw: {r.status}, target error {r.target_error:+.4f} m" if r.hit else r)
    print(f"numerics: {plant.numerics.describe()}")
    print(f"Exudyn module: {EXUDYN_MODULE}")
    old = ArmPlant(PlantConfig(**OLD_NUMERICS))
    noisy = ArmPlant(PlantConfig(**NOISY))
    noisy_old = ArmPlant(PlantConfig(**NOISY, **OLD_NUMERICS))
    n_int = round(0.804 / plant.numerics.internal_step_s)

    def integration_only():
        plant.reset()
        plant._advance(n_int)

    rows = [
        ("PD law, 134 x step(6 ms), incl. reset", lambda: pd_only_throw(plant, ref, p, k_r)),
        ("  before: given 0.5 ms / 0.025 rad/s", lambda: pd_only_throw(old, ref, p, k_r)),
        ("Eq.1 feedforward + PD (pd_throw)", lambda: pd_throw(plant)),
        (f"integration alone, one SolveSteps of {n_int} steps", integration_only),
        ("encoders 2^17 + noise, one SolveSteps per chunk", lambda: pd_only_throw(noisy, ref, p, k_r)),
        ("  before: two per chunk", lambda: pd_only_throw(noisy, ref, p, k_r, split=True)),
        ("  before, at 0.5 ms: two per chunk",
         lambda: pd_only_throw(noisy_old, ref, p, k_r, split=True)),
        ("reset(): restart the solver", plant.reset),
        ("  before: rebuild the Exudyn system", lambda: plant._build([0.0] * 3, [0.0] * 3)),
    ]
    print(f"{'case':52s} {'wall median ms':>15s} {'wall min ms':>12s} {'CPU median ms':>14s}")
    for name, fn in rows:
        med, mn, cpu = median_ms(fn, a.runs)
        print(f"{name:52s} {med:15.3f} {mn:12.3f} {cpu:14.3f}")
    plant.reset()
    if a.fast_rounds > 0:
        fast_module_comparison(a.runs, a.fast_rounds)
    print("goal: <= 15 ms per throw with the default belt")


if __name__ == "__main__":
    main()
