#!/usr/bin/env python3
"""The landing feedback's goals (docs/design.md section 10): the proposed controller at the FMU's
defaults on robots whose hidden facts differ from what the FMU is told, carried series of 10
throws per seed (estimates and learnt landing state carried, the experiment's seeded disturbance),
with and without the landing feedback (landing_feedback = 0 is the open-loop prediction):

- air drag on ([plant] air_drag = true): mean |e| over throws 6-10 at most 1 cm, every seed;
- the solenoid 3 ms slower than the FMU is told ([disturbance] latency_mean_s = 0.005 s, the FMU's
  release_latency 2 ms): the same;
- the paper robot: mean |e| over the 10 throws at most 5.5 mm, seed 1 and over the seeds.

Also printed: how often a landing fell within 2 e_y_pred_sd of its prediction.

    python benchmarks/bench_landing.py [--seeds 1-5]

Exit status 1 when a goal is missed."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim import api  # noqa: E402
from cosim.scenario import parse_seeds  # noqa: E402

ROBOTS = {"paper robot": {}, "air drag": {"plant": {"air_drag": True}},
          "solenoid 3 ms slower": {"disturbance": {"latency_mean_s": 0.005}}}
THROWS = 10


def series(overrides: dict, seed: int, feedback: int) -> list:
    config = {**overrides, "experiment": {"seed": seed}}
    return api.simulate_throws(config, "proposed", throws=THROWS, throw_index=0,
                               parameters={"landing_feedback": feedback})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1-5", help="seeds, as '1-5' or '1,3,7' (default 1-5)")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds, "--seeds")
    t0 = time.perf_counter()
    ok = True
    print("| robot | landing feedback | mean abs(e) throws 1-10 (mm) | throws 6-10 (mm) | per seed, throws 6-10 (mm) "
          "| landed within 2 sd |\n|---|---|---|---|---|---|")
    for name, overrides in ROBOTS.items():
        for feedback in (1, 0):
            full, late, per_seed, within = [], [], [], []
            for seed in seeds:
                rs = series(overrides, seed, feedback)
                e = np.array([r.target_error for r in rs])
                full.append(np.mean(np.abs(e)))
                late.append(np.mean(np.abs(e[5:])))
                within += [abs(r.target_error - r.predicted_error) <= 2 * r.landing["e_y_pred_sd"] for r in rs]
            print(f"| {name} | {'on' if feedback else 'off'} | {np.mean(full) * 1e3:.2f} | {np.mean(late) * 1e3:.2f} | "
                  + " ".join(f"{x * 1e3:.1f}" for x in late) + f" | {np.mean(within):.2f} |")
            if not feedback:
                continue
            if name == "paper robot":
                goal = full[0] <= 0.0055 and np.mean(full) <= 0.0055
                print(f"{'PASS' if goal else 'FAIL'}: paper robot, mean |e| <= 5.5 mm on seed {seeds[0]} "
                      f"({full[0] * 1e3:.2f} mm) and over the seeds ({np.mean(full) * 1e3:.2f} mm)")
            else:
                goal = max(late) <= 0.01
                print(f"{'PASS' if goal else 'FAIL'}: {name}, mean |e| over throws 6-10 <= 10 mm on every seed "
                      f"(largest {max(late) * 1e3:.1f} mm)")
            ok &= bool(goal)
    print(f"{len(seeds) * len(ROBOTS) * 2 * THROWS} throws in {time.perf_counter() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
