"""Benchmark (run on purpose, not collected by pytest): campaign wall time on 1 and 2 local
workers, the speed-up taken in the same run, for a campaign of --throws throws without traces.

    python benchmarks/bench_campaign.py [--throws 1000] [--runs 3] [--fresh]

The campaign: the paper scenario with its disturbance, a 1-key grid over the belt stiffness
(5 points), nominal and proposed controllers, throws_per_point chosen to give --throws throws.
Runs are interleaved (1 worker, 2 workers, 1 worker, ...), medians printed. By default every
campaign runs in this process after one untimed run of each (the imports, the pool's forkserver
already there: a long-lived process such as a notebook); with --fresh each runs in a new Python
process, timed there from the call of run_campaign (a command line's cold start: the forkserver's
imports and the report's imports included, the interpreter's own start not).
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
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


CPU: list = []          # (workers, this process's CPU time, the workers' CPU time) per in-process run
WORKER_CPU: list = []


def _count_worker_cpu():
    """Record the pool workers' CPU time (psutil, a test dependency) before the pool stops them."""
    try:
        import psutil
    except ImportError:
        return
    from cosim import executor
    shutdown = executor._Pool.shutdown

    def counting(self):
        for w in list(getattr(self, "_workers", [])):
            try:
                t = psutil.Process(w.proc.pid).cpu_times()
                WORKER_CPU.append(t.user + t.system)
            except psutil.Error:
                pass
        shutdown(self)
    executor._Pool.shutdown = counting


def one_run(path: Path, workers: int, fresh: bool = False) -> tuple[float, int]:
    out = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        if fresh:
            code = ("import sys, time\nfrom pathlib import Path\nfrom cosim.api import run_campaign\n"
                    "from cosim.fmus import controller_fmu\nif __name__ == '__main__':\n"
                    "    fmu = controller_fmu()\n    t0 = time.perf_counter()\n"
                    f"    res = run_campaign(Path({str(path)!r}), out=Path({str(out / 'run')!r}), workers={workers},"
                    " progress=False, fmu=fmu)\n"
                    "    print(time.perf_counter() - t0, len(res.rows))\n")
            script = out / "run_one.py"
            script.write_text(code)
            res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
            dt, n = res.stdout.split()[-2:]
            return float(dt), int(n)
        c0 = time.process_time()
        WORKER_CPU.clear()
        t0 = time.perf_counter()
        res = run_campaign(path, out=out / "run", workers=workers, progress=False, fmu=controller_fmu())
        dt = time.perf_counter() - t0
        CPU.append((workers, time.process_time() - c0, sum(WORKER_CPU)))
        return dt, res.n_rows
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--throws", type=int, default=1000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--fresh", action="store_true", help="each campaign in a new Python process")
    a = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-campaign-cfg-"))
    try:
        path = campaign_file(folder, a.throws)
        if not a.fresh:
            _count_worker_cpu()
            for w in (1, 2):
                one_run(path, w)         # untimed: the imports, the forkserver
        times = {1: [], 2: []}
        n = 0
        for _ in range(a.runs):          # interleaved, so a slow spell hits both alike
            for w in (1, 2):
                dt, n = one_run(path, w, a.fresh)
                times[w].append(dt)
        med = {w: statistics.median(t) for w, t in times.items()}
        how = "each in a new process" if a.fresh else "in this process after a warm-up run"
        print(f"campaign of {n} throws (5 belts x 2 controllers), no traces, {how}, median of {a.runs} runs")
        for w in (1, 2):
            print(f"  {w} worker{'s' if w > 1 else ' '}: {med[w]:7.2f} s wall   {n / med[w]:7.1f} throws/s   "
                  f"(runs: {', '.join(f'{t:.2f}' for t in times[w])})")
        if CPU[2:]:
            cpu = {w: [(m, k) for ww, m, k in CPU[2:] if ww == w] for w in (1, 2)}
            m1 = statistics.median(m for m, _ in cpu[1])
            m2, k2 = (statistics.median(x) for x in zip(*cpu[2]))
            print(f"  CPU time (medians): 1 worker {m1:.2f} s; 2 workers: this process {m2:.2f} s, the workers "
                  f"{k2:.2f} s together (on two free cores about max({m2:.2f}, {k2 / 2:.2f}) s of throwing)")
        print(f"  speed-up with 2 workers: {med[1] / med[2]:.2f}x (goal for 1,000 throws >= 1.85x, for 100 "
              f">= 1.5x); {n} throws on 2 workers in {med[2]:.1f} s (goal <= 6 s for 1,000)")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
