"""Benchmark (run on purpose, not collected by pytest): wall time of one 0.8 s throw of the plant
stepped in 6 ms chunks (134 step() calls) under a simple PD torque law, median of several runs.

    python tests/bench_plant.py [--runs 15]
"""

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from plant import ArmPlant, PlantConfig, rigid_parameters  # noqa: E402
from plant_helpers import DemoThrow, Reference, pd_throw  # noqa: E402


def pd_only_throw(plant, ref, p, k_r, n=134, kp=(150.0, 40.0), kd=(6.0, 1.0)):
    """Gravity compensation + PD on the reference: the cheapest sensible torque law."""
    plant.reset()
    Ts = plant.config.sample_period_s
    for k in range(n):
        m = plant.sensors()
        q, qd, _ = ref(k * Ts)
        t1 = p["Mg1"] * math.cos(m[0]) + kp[0] * (q[0] - m[0]) + kd[0] * (qd[0] - m[2])
        t2 = p["Mg2"] * math.cos(m[1]) + kp[1] * (q[1] - m[1]) + kd[1] * (qd[1] - m[3])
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=15)
    a = ap.parse_args()
    cfg = PlantConfig()
    plant = ArmPlant(cfg)
    ref = Reference(cfg, DemoThrow())
    p = rigid_parameters(cfg)
    k_r = round(ref.t_r / cfg.sample_period_s)
    r = pd_only_throw(plant, ref, p, k_r)
    print(f"PD throw: {r.status}, target error {r.target_error:+.4f} m" if r.hit else r)

    def integration_only():
        plant.reset()
        plant._advance(round(0.804 / plant.numerics.internal_step_s))

    rows = [
        ("PD law, 134 x step(6 ms), incl. reset", lambda: pd_only_throw(plant, ref, p, k_r)),
        ("Eq.1 feedforward + PD (plant_helpers.pd_throw)", lambda: pd_throw(plant)),
        ("reset() alone (rebuilds the Exudyn system)", lambda: plant.reset()),
        ("integration alone, one SolveSteps of 1608 steps", integration_only),
        ("PD law, encoders 2^17 counts + noise", None),
    ]
    noisy = ArmPlant(PlantConfig(encoder_counts_per_rev=2**17, encoder_noise_rad=1e-5))
    rows[-1] = (rows[-1][0], lambda: pd_only_throw(noisy, ref, p, k_r))
    old = ArmPlant(PlantConfig(internal_step_s=0.0005, friction_regularisation_rad_per_s=0.025))
    rows.append(("PD law, given step 0.5 ms (1608 RK4 steps)", lambda: pd_only_throw(old, ref, p, k_r)))
    print(f"{'case':52s} {'wall median ms':>15s} {'wall min ms':>12s} {'CPU median ms':>14s}")
    for name, fn in rows:
        med, mn, cpu = median_ms(fn, a.runs)
        print(f"{name:52s} {med:15.2f} {mn:12.2f} {cpu:14.2f}")
    print(f"numerics: {plant.numerics.describe()}")
    print("goal: <= 15 ms per throw with the default belt")


if __name__ == "__main__":
    main()
