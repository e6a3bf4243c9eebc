"""Benchmark (run on purpose, not collected by pytest): the run folder's row store (cosim.store)
with a million rows, without a simulation.

    python benchmarks/bench_store.py [--rows 1000000] [--kills 5] [--seed 1] [--keep DIR]

A writer process runs the campaign machinery itself (cosim.executor.run_to_folder: the folder's
checks and lock, the scan of a resumed folder, the executor's scheduling and batches, the reports
of cosim.campaign.write_reports), with the engine replaced by one that makes up each throw's row
at once (the row of cosim.tasks.throw_row with values that look random, its final estimates the
carried ones plus such a number, so a wrong carry after a resume shows). The writer is SIGKILLed --kills times at random moments and resumed
each time; the last run completes the campaign and writes its reports. Then:

- every row is there exactly once, each series' throws 0..n-1, and every row's values are those
  of an uninterrupted run (the made-up values, and the carried estimates counted up throw by throw);
- the figures: files and bytes of rows/, rows per second of the writer, the resume scan (a fresh
  process: open the folder and read its progress), the summary of all rows (a fresh process:
  cosim.tables.CampaignDigest over the streamed tables), the complete reports, and the peak memory
  (ru_maxrss) of each of these processes.

Goals: at most 1,000 files for 10^6 rows, resume scan under 10 s, summary under 10 s, peak memory
under 500 MB.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONTROLLERS = ["adaptive", "proposed"]        # both carry their estimates from throw to throw
THROWS = 10


def spec_of(n_rows: int):
    from cosim.campaign_file import CampaignSpec
    points = n_rows // (len(CONTROLLERS) * THROWS)
    table = {"controllers": CONTROLLERS, "throws_per_point": THROWS, "seed": 1,
             "sample": {"n": points, "plant.object_mass_kg": {"dist": "uniform", "low": 0.01, "high": 0.02}}}
    return CampaignSpec(CONTROLLERS, THROWS, 1, False, ["plant.object_mass_kg"],
                        [{"plant.object_mass_kg": 0.01 + 1e-7 * i} for i in range(points)], "sample", table)


def _noise(*ints) -> list[float]:
    """Twelve numbers in [0, 1) that look random, a function of `ints` (splitmix64): the made-up
    values are as incompressible as measured ones."""
    x = 0
    for i in ints:
        x = (x * 0x9E3779B97F4A7C15 + i + 1) & 0xFFFFFFFFFFFFFFFF
    out = []
    for _ in range(12):
        x = (x + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
        z = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
        out.append(((z ^ (z >> 31)) >> 11) / 2.0**53)
    return out


def made_up_row(task) -> dict:
    """The row a throw would leave (cosim.tasks.throw_row's keys), from its series, index and the
    estimates carried into it: the final estimates are the carried ones plus a number of (0, 1)."""
    from cosim.controller_fmu import ESTIMATES
    s, t = task.series, task.throw
    u = _noise(s.point, CONTROLLERS.index(s.controller), t)
    hit = u[0] > 0.05
    row = {"point": s.point, "controller": s.controller, "throw": t, "seed": s.seed, **s.values,
           "planned_release_s": 0.324, "release_s": 0.318 + 0.006 * int(3 * u[1]), "release_instant_s": 0.3 + 0.05 * u[2],
           "predicted_error_m": 0.3 * u[3] - 0.15, "target_error_m": 0.4 * u[4] - 0.2 if hit else float("nan"),
           "flight_status": "hit" if hit else "landed", "hit": hit, "saturated_samples": int(5 * u[5]) * (u[6] > 0.8)}
    row.update({f"final_{k}": task.carried.get(f"{k}_0", 0.0) + u[7 + j % 5] for j, k in enumerate(ESTIMATES)})
    return row


class MadeUpEngine:
    """An engine whose throws finish at once, in batches of 1 to 8 (as results come back)."""
    slots = 64

    def __init__(self, *args, **kwargs):
        self.rng = random.Random(os.getpid())

    def submit(self, fn, task):
        return task

    def wait(self, pending):
        k = self.rng.randint(1, 8)
        return pending[:k], pending[k:]

    def result(self, task):
        from cosim.tasks import TaskResult
        return TaskResult(task.series.key(task.throw), made_up_row(task))

    def shutdown(self):
        pass


def writer(folder: Path, n_rows: int) -> None:
    """One run of the campaign into `folder` (resumed if it holds one)."""
    from cosim import campaign, executor
    from cosim.campaign_file import campaign_series
    from cosim.fmus import controller_fmu
    from cosim.store import RunFolder
    executor._Inline = MadeUpEngine
    spec = spec_of(n_rows)
    resume = (folder / "campaign.toml").is_file()
    rf = RunFolder(folder, resume=resume, outputs=campaign.OUTPUTS, settings_name="campaign.toml")
    t0 = time.perf_counter()
    before = None

    def report(f):
        nonlocal before
        before = time.perf_counter()
        return campaign.write_reports(folder, f, spec, point_scenario=lambda i: None)
    n, _ = executor.run_to_folder(rf, "[campaign]\nbench = 1\n", campaign_series(spec), lambda p: {},
                                  controller_fmu(), report=report, what="campaign", workers=1, progress=False,
                                  on_error="record")
    end = time.perf_counter()
    print(json.dumps({"rows": n, "run_s": before - t0, "reports_s": end - before,
                      "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}), flush=True)


def scan(folder: Path) -> None:
    """Open the folder as a resume does and read its progress (a fresh process)."""
    from cosim.store import RunFolder
    t0 = time.perf_counter()
    rf = RunFolder(folder, resume=True, settings_name="campaign.toml")
    rf._check_contents = lambda toml: None        # (a complete run is not resumed: only its scan is timed)
    with rf.open((folder / "campaign.toml").read_text()):
        progress = rf.progress()
        dt = time.perf_counter() - t0
        rf.set_status("complete")
    print(json.dumps({"scan_s": dt, "series": len(progress),
                      "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}), flush=True)


def summary(folder: Path, n_rows: int) -> None:
    """The summary per point and controller of every row, streamed (a fresh process, timed)."""
    from cosim.store import RowStore
    from cosim.tables import CampaignDigest
    spec = spec_of(n_rows)
    t0 = time.perf_counter()
    store = RowStore(folder / "rows").scan()
    digest = CampaignDigest(spec)
    for t in store.tables(rank=CONTROLLERS, columns=["point", "controller", "throw", "target_error_m",
                                                     "flight_status"]):
        digest.add(t)
    summ = digest.summary()
    print(json.dumps({"summary_s": time.perf_counter() - t0, "summary_rows": len(summ),
                      "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}), flush=True)


def check(folder: Path, n_rows: int) -> None:
    """Every row against the values of an uninterrupted run: its made-up values, and its final
    estimates = those of the throw before it in its series + its number (a fresh process)."""
    from cosim.controller_fmu import ESTIMATES
    from cosim.store import RowStore
    from cosim.tasks import Series
    store = RowStore(folder / "rows").scan()
    bad, seen, last = 0, 0, {}
    for t in store.tables(rank=CONTROLLERS):
        for r in t.to_pylist():
            r.pop("error", None)
            s = Series(r["point"], r["controller"], {}, r["seed"], THROWS, {"plant.object_mass_kg": r["plant.object_mass_kg"]})
            prev = last.pop((r["point"], r["controller"]), None) if r["throw"] else None
            if r["throw"] and prev is None:
                bad += 1
                continue

            class T:
                series, throw = s, r["throw"]
                carried = {f"{k}_0": prev[f"final_{k}"] for k in ESTIMATES} if prev else {}
            if json.dumps(made_up_row(T), sort_keys=True) != json.dumps(r, sort_keys=True):
                bad += 1
            if r["throw"] + 1 < THROWS:
                last[(r["point"], r["controller"])] = r
            seen += 1
    progress = store.progress()
    complete = sum(1 for v in progress.values() if v == (THROWS, THROWS - 1))
    print(json.dumps({"checked": seen, "wrong": bad, "complete_series": complete, "series": len(progress)}),
          flush=True)


def _child(args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _last_json(text: str) -> dict:
    lines = [ln for ln in text.splitlines() if ln.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", type=Path, default=None, help="the run folder (default: a temporary one, removed)")
    ap.add_argument("--writer", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--scan", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--check", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--summary", type=Path, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.writer:
        return writer(a.writer, a.rows)
    if a.scan:
        return scan(a.scan)
    if a.summary:
        return summary(a.summary, a.rows)
    if a.check:
        return check(a.check, a.rows)
    from cosim.store import row_count
    rng = random.Random(a.seed)
    root = a.keep or Path(tempfile.mkdtemp(prefix="bench-store-"))
    folder = root / "run"
    try:
        kills = []
        targets = sorted(rng.uniform(0.02, 0.9) * a.rows for _ in range(a.kills))
        for i, target in enumerate(targets):        # killed at random moments, resumed each time
            p = _child(["--writer", str(folder), "--rows", str(a.rows)])
            while row_count(folder) < target and p.poll() is None:
                time.sleep(0.02)
            time.sleep(rng.uniform(0.0, 0.3))
            before = row_count(folder)
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
            kills.append(row_count(folder))
            print(f"kill {i + 1}: SIGKILL at about {before} rows; {kills[-1]} rows kept", flush=True)
        t0 = time.perf_counter()
        start = row_count(folder)
        p = _child(["--writer", str(folder), "--rows", str(a.rows)])
        out, err = p.communicate()
        if p.returncode != 0:
            sys.exit(f"the last writer failed:\n{err[-3000:]}")
        w = _last_json(out)
        rate = (a.rows - start) / w["run_s"]
        files = list((folder / "rows").iterdir())
        size = sum(f.stat().st_size for f in files)
        p = _child(["--scan", str(folder)])
        out, err = p.communicate()
        s = _last_json(out) or sys.exit(err[-3000:])
        p = _child(["--summary", str(folder), "--rows", str(a.rows)])
        out, err = p.communicate()
        m = _last_json(out) or sys.exit(err[-3000:])
        p = _child(["--check", str(folder), "--rows", str(a.rows)])
        out, err = p.communicate()
        c = _last_json(out) or sys.exit(err[-3000:])
        ok = (c["checked"] == a.rows and c["wrong"] == 0 and c["complete_series"] == c["series"]
              == a.rows // THROWS)
        res = {"rows": a.rows, "kills": a.kills, "rows at the kills": kills, "files in rows/": len(files),
               "bytes in rows/": size, "bytes per row": round(size / a.rows, 1),
               "writer rows per second (last run)": round(rate), "last run: rows written": a.rows - start,
               "reports s (10^6 rows: results.parquet, summary.csv, errors.png, report.html)": round(w["reports_s"], 2),
               "writer peak MB (incl. reports)": round(w["maxrss_mb"]), "resume scan s": round(s["scan_s"], 2),
               "resume scan peak MB": round(s["maxrss_mb"]), "summary s": round(m["summary_s"], 2),
               "summary peak MB": round(m["maxrss_mb"]), "rows checked": c["checked"],
               "rows wrong": c["wrong"], "every row exactly once": ok,
               "results.parquet MB": round((folder / "results.parquet").stat().st_size / 2**20, 1)}
        print(json.dumps(res, indent=1))
        goals = {"files <= 1000": len(files) <= 1000, "resume scan < 10 s": s["scan_s"] < 10,
                 "summary < 10 s": m["summary_s"] < 10,
                 "peak < 500 MB": max(w["maxrss_mb"], s["maxrss_mb"], m["maxrss_mb"]) < 500, "exactly once": ok}
        print("goals:", ", ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in goals.items()))
        sys.exit(0 if all(goals.values()) else 1)
    finally:
        if a.keep is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
