"""Benchmark (run on purpose, not collected by pytest): time to compute the design maps of
Figs. 4-7 on a 200 x 200 grid -- planner, max joint speed, both target-error sensitivities, the
torque check along every trajectory and the weighted choice for 5 weights -- for t_t = 0.7 s
(Figs. 4-6 and one Fig. 7 panel) and t_t = 0.8 s (the other Fig. 7 panel).  Prints medians of
several runs; figure rendering (matplotlib) is timed separately.

    python benchmarks/bench_design.py [--runs 7] [--grid 200]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from cosim import trajectory as P
from cosim.figures import figure4, figure5, figure6a, figure6b, figure7
from cosim.maps import DesignConfig, WEIGHTS, compute_maps, position_shift_error, velocity_shift_error


def timed(fn, runs):
    fn()  # warm-up
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out), min(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--grid", type=int, default=200)
    args = ap.parse_args()
    n = args.grid
    cfg = DesignConfig(n=n)

    def all_maps():
        maps = [compute_maps(cfg, t_t=tt) for tt in (0.7, 0.8)]
        for m in maps:
            for w in WEIGHTS:
                m.choose(w)
        return maps

    m7 = compute_maps(cfg, t_t=0.7)
    b = m7.batch
    kw = dict(x_e=cfg.x_e, y_e=cfg.y_e, g=cfg.g)
    parts = {
        "planner (solve) only, t_t = 0.7": lambda: P.solve(b.x_r, b.y_r, **cfg.planner_kwargs()),
        "sensitivities 6a + 6b": lambda: (position_shift_error(b, **kw), velocity_shift_error(b, **kw)),
        f"torque check ({cfg.torque_nodes} nodes/trajectory)": lambda: P.batch_max_torque(b, n_nodes=cfg.torque_nodes),
        "one map set (t_t = 0.7)": lambda: compute_maps(cfg, t_t=0.7),
        "ALL maps (t_t = 0.7 and 0.8, 5 weights each)": all_maps,
    }
    print(f"design maps on a {n} x {n} grid ({n * n} release points), median (min) of {args.runs} runs")
    for name, fn in parts.items():
        med, best = timed(fn, args.runs)
        print(f"  {name:48s} {med * 1e3:8.1f} ms  ({best * 1e3:.1f} ms)")
    m8 = compute_maps(cfg, t_t=0.8)
    with tempfile.TemporaryDirectory() as d:
        def figures():
            figure4(m7, f"{d}/4.png")
            figure5(m7, f"{d}/5.png")
            figure6a(m7, f"{d}/6a.png")
            figure6b(m7, f"{d}/6b.png")
            figure7([m7, m8], WEIGHTS, f"{d}/7.png")
        med, best = timed(figures, max(1, args.runs // 2))
        print(f"  {'rendering the five figures (not part of the goal)':48s} {med * 1e3:8.1f} ms  ({best * 1e3:.1f} ms)")


if __name__ == "__main__":
    main()
