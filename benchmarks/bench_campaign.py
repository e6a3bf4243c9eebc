"""Benchmark (run on purpose, not collected by pytest): campaign throughput on 1 and 2 local
workers (ratio taken in the same run) and the wall time of a 1,000-throw campaign without traces.

    python benchmarks/bench_campaign.py [--throws 1000] [--runs 3]

The campaign: the paper scenario with its disturbance, a 1-key grid over the belt stiffness
(5 points), nominal and proposed controllers, throws_per_point chosen to give --throws throws.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from cosim.api import run_campaign
from cosim.fmus import controller_fmu


def campaign_file(folder: Path, throws: int) -> Path:
    points, controllers = 5, 2
    per = max(1, throws // (points * controllers))
    path = folder / "bench.toml"
    path.write_text(f"""
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = {per}
seed = 1
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [250.0, 325.0, 400.0, 475.0, 550.0]
""")
    return path


def one_run(path: Path, workers: int) -> tuple[float, int]:
    out = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        t0 = time.perf_counter()
        res = run_campaign(path, out=out / "run", workers=workers, progress=False, fmu=controller_fmu())
        return time.perf_counter() - t0, len(res.rows)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--throws", type=int, default=1000)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-campaign-cfg-"))
    try:
        path = campaign_file(folder, a.throws)
        times = {1: [], 2: []}
        n = 0
        for _ in range(a.runs):          # interleaved, so a slow spell hits both alike
            for w in (1, 2):
                dt, n = one_run(path, w)
                times[w].append(dt)
        med = {w: statistics.median(t) for w, t in times.items()}
        print(f"campaign of {n} throws (5 belts x 2 controllers), no traces, median of {a.runs} runs")
        for w in (1, 2):
            print(f"  {w} worker{'s' if w > 1 else ' '}: {med[w]:7.2f} s wall   {n / med[w]:7.1f} throws/s")
        print(f"  speed-up with 2 workers: {med[1] / med[2]:.2f}x (goal >= 1.8x); "
              f"{n} throws on 2 workers in {med[2]:.1f} s (goal <= 10 s for 1,000)")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
