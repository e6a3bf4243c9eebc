"""Running many throws: series of throws (estimates carried from throw to throw within a series)
as picklable one-throw tasks, on this process, a local process pool or a Dask cluster; every
finished throw comes back to this process at once and is written to the run folder.

A series is one controller at one point of a campaign (the experiment is a campaign of one point).
Throw i of a series depends on throw i - 1 only through the carried estimates, so each throw is a
task of its own: `execute` submits the first unfinished throw of every series, and when one
finishes it writes the row and submits the next throw of that series. Results therefore do not
depend on the number of workers, their order or the engine, and an interrupted run keeps every
finished throw; resuming continues each series from its last finished throw with the estimates
stored in that throw's row.
"""
from __future__ import annotations

import atexit
import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim import master
from cosim.master import ESTIMATES

# a controller preset: the FMU parameters that make the controller (on top of the scenario).
# "paper" is the paper's proposed controller exactly (adapt_robust off: Eq. 11-14 and the
# predictor as published; release_latency keeps its default 0); "proposed" is ours, the FMU's
# defaults with every extension that is on by default.
PRESETS = {
    "nominal": {"mode": 0},
    "adaptive": {"mode": 1},
    "paper": {"mode": 2, "adapt_robust": False, "release_subsample": 0, "release_latency": 0.0,
              "link_state_source": 0},
    "proposed": {"mode": 2},
}


@dataclass(frozen=True)
class Series:
    """`n_throws` throws of one controller at one point, estimates carried between them."""
    point: int
    controller: str
    preset: dict
    seed: int                      # the point's seed: throw i sees the realisation of rng([seed, i])
    n_throws: int
    values: dict = field(default_factory=dict)   # the point's varied keys (dotted) -> value
    record: bool = False           # keep the trace of each throw

    def key(self, throw: int) -> str:
        return f"p{self.point:05d}-{self.controller}-t{throw:04d}"


@dataclass(frozen=True)
class FmuRef:
    """The controller FMU for the workers: a path on this machine, and for remote workers its
    bytes (materialised once per worker process)."""
    path: str
    sha256: str
    data: bytes | None = None

    @classmethod
    def of(cls, path: Path, ship: bool = False) -> "FmuRef":
        raw = Path(path).read_bytes()
        return cls(str(path), hashlib.sha256(raw).hexdigest(), raw if ship else None)


@dataclass(frozen=True)
class ThrowTask:
    settings: dict                 # the point's complete scenario tables
    series: Series
    throw: int                     # 0-based index in the series
    carried: dict                  # initial estimates carried from the previous throw (FMU names)
    fmu: FmuRef
    t_max: float


@dataclass
class TaskResult:
    key: str
    row: dict
    trace: tuple | None = None     # (columns, units, data) when the series records traces


# --- the worker side -----------------------------------------------------------------------------
_WORKER: dict = {"fmus": {}, "plants": {}, "scenarios": {}, "tmp": None}


def _worker_tmp() -> Path:
    if _WORKER["tmp"] is None:
        root = os.environ.get("THROWING_ROBOT_TMP")
        _WORKER["tmp"] = Path(tempfile.mkdtemp(prefix="throw-worker-", dir=root if root and os.path.isdir(root) else None))
        atexit.register(_worker_cleanup)
    return _WORKER["tmp"]


def _worker_cleanup() -> None:
    for ctl in _WORKER["fmus"].values():
        try:
            ctl.close()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass
    _WORKER["fmus"].clear()
    _WORKER["plants"].clear()
    if _WORKER["tmp"] is not None:
        shutil.rmtree(_WORKER["tmp"], ignore_errors=True)
        _WORKER["tmp"] = None


def worker_init() -> None:
    """Process-pool worker start: Ctrl-C goes to the client only (which stops the workers);
    SIGTERM exits cleanly, so the worker's temporary folder is removed."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: (_worker_cleanup(), os._exit(143)))


def _controller(ref: FmuRef) -> master.ControllerFMU:
    """This worker thread's instance of the FMU (threads of one Dask worker must not share one)."""
    key = (ref.sha256, threading.get_ident())
    ctl = _WORKER["fmus"].get(key)
    if ctl is None:
        path = Path(ref.path)
        if ref.data is not None and not (path.is_file() and _sha(path) == ref.sha256):
            path = _worker_tmp() / f"{ref.sha256[:16]}.fmu"
            path.write_bytes(ref.data)
        ctl = master.ControllerFMU(path, instance_name="campaign", tmp_dir=_worker_tmp())
        _WORKER["fmus"][key] = ctl
    return ctl


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _scenario(settings: dict):
    from cosim.scenario import load_scenario
    key = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()
    sc = _WORKER["scenarios"].get(key)
    if sc is None:
        if len(_WORKER["scenarios"]) > 256:
            _WORKER["scenarios"].clear()
        sc = _WORKER["scenarios"][key] = load_scenario(overrides=settings)
    return sc


def plant_config(scenario, seed: int | None, throw: int | None):
    """The plant configuration of one throw: the scenario's with the seeded disturbance of throw
    `throw` of a point with seed `seed` (None: undisturbed). Throw i of every controller at a point
    sees the same realisation, so the comparison between controllers is paired."""
    if throw is None or seed is None:
        return scenario.plant
    rng = np.random.default_rng([seed, throw])
    return scenario.disturbance.sample(rng).apply(scenario.plant)


def make_plant(scenario, seed: int | None, throw: int | None):
    """A new plant for one throw (plant_config)."""
    from plant import ArmPlant
    return ArmPlant(plant_config(scenario, seed, throw))


def _plant(config):
    """This worker thread's plant, reconfigured for the throw (built once, then reused)."""
    from plant import ArmPlant
    key = threading.get_ident()
    p = _WORKER["plants"].get(key)
    if p is None:
        p = _WORKER["plants"][key] = ArmPlant(config)
    else:
        p.configure(config)
    return p


def throw_row(series: Series, throw: int, result: master.ThrowResult) -> dict:
    """The numbers a campaign keeps of one throw (one Parquet row)."""
    flight = result.flight
    row = {"point": series.point, "controller": series.controller, "throw": throw, "seed": series.seed}
    row.update(series.values)
    row.update({
        "planned_release_s": result.planned_release_time,
        "release_s": result.release_time,
        "release_instant_s": flight.get("release_time") if flight.get("release_time") is not None else math.nan,
        "predicted_error_m": result.predicted_error,
        "target_error_m": result.target_error,
        "flight_status": flight["status"],
        "hit": flight["status"] == "hit",
        "saturated_samples": result.saturated_samples,
    })
    row.update({f"final_{k}": float(v) for k, v in result.final_estimates.items()})
    return row


def carried_estimates(series: Series, row: dict) -> dict:
    """The initial estimates of the next throw: the final ones of this throw, for the adaptive
    controllers; nothing for the nominal compensator (its model never changes). A refused throw
    passes on what it was given (nothing: the nominal model)."""
    if series.preset.get("mode", 2) == 0 or row.get(f"final_{ESTIMATES[0]}") is None:
        return {}
    return {f"{k}_0": row[f"final_{k}"] for k in ESTIMATES}


def refused_row(task: ThrowTask, message: str) -> dict:
    """The row of a throw the controller or the plant refused (on_error = "record")."""
    s = task.series
    row = {"point": s.point, "controller": s.controller, "throw": task.throw, "seed": s.seed, **s.values,
           "planned_release_s": math.nan, "release_s": math.nan, "release_instant_s": math.nan,
           "predicted_error_m": math.nan, "target_error_m": math.nan, "flight_status": "refused",
           "hit": False, "saturated_samples": 0}
    row.update({f"final_{k}": task.carried.get(f"{k}_0") for k in ESTIMATES})
    row["error"] = message
    return row


@dataclass
class TaskError:
    """A throw that failed in a worker: its key and the error (as text, so any error pickles);
    `refused`: the controller refused to start it (a recorded outcome, not a fault)."""
    key: str
    message: str
    refused: bool = False


class ThrowFailed(RuntimeError):
    """A throw failed; the rows of the throws finished before it are written."""

    def __init__(self, series: Series, throw: int, message: str):
        super().__init__(f"{series.controller} throw {throw + 1} (point {series.point}) failed: {message}")
        self.series, self.throw = series, throw


def run_task_safe(task: ThrowTask):
    """run_task, with an error returned as a TaskError instead of raised."""
    try:
        return run_task(task)
    except master.ThrowRefused as exc:
        return TaskError(task.series.key(task.throw), str(exc), refused=True)
    except Exception as exc:  # noqa: BLE001 - reported by the client with the throw it belongs to
        return TaskError(task.series.key(task.throw), f"{type(exc).__name__}: {exc}")


def run_task(task: ThrowTask) -> TaskResult:
    """One throw (runs in a worker, or in this process)."""
    scenario = _scenario(task.settings)
    params = scenario.controller_parameters({**task.series.preset, **task.carried})
    plant = _plant(plant_config(scenario, task.series.seed, task.throw))
    result = master.run_throw(_controller(task.fmu), plant, params, t_max=task.t_max, record=task.series.record)
    row = throw_row(task.series, task.throw, result)
    trace = (result.columns, result.units, result.data) if task.series.record else None
    return TaskResult(task.series.key(task.throw), row, trace)


# --- the client side -----------------------------------------------------------------------------
class RunInterrupted(Exception):
    """SIGINT or SIGTERM arrived while throws were running."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


class _Signals:
    """While active, SIGINT and SIGTERM only set `pending`: the run stops at the next safe point
    (after the throw in progress), never inside the plant's solver. A second signal stops at once."""

    def __enter__(self):
        self._old = {}
        self.pending = None
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._note)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def _note(self, signum, frame):
        if self.pending is not None:
            raise RunInterrupted(signum)
        self.pending = signum

    def check(self):
        if self.pending is not None:
            raise RunInterrupted(self.pending)

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)


class _Inline:
    """Runs the tasks in this process, one at a time, when they are waited for (workers = 1)."""

    def submit(self, fn, task):
        return (fn, task)

    def wait(self, pending):
        fn, task = pending[0]
        return [fn(task)], list(pending[1:])

    def result(self, handle):
        return handle

    def shutdown(self):
        pass


class _Pool:
    def __init__(self, workers: int, tmp_root: Path):
        from concurrent.futures import ProcessPoolExecutor
        import multiprocessing
        os.environ["THROWING_ROBOT_TMP"] = str(tmp_root)
        # forkserver: a clean server process imports the heavy modules once, workers fork from it
        # (fast start, no state inherited from this process); spawn where it does not exist
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(["cosim.runner", "cosim.master", "plant"])
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init)

    def submit(self, fn, task):
        return self.pool.submit(fn, task)

    def wait(self, pending):
        from concurrent.futures import FIRST_COMPLETED, wait
        done, rest = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
        return list(done), list(rest)

    def result(self, handle):
        return handle.result()

    def shutdown(self):
        procs = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


class _Dask:
    def __init__(self, address: str):
        from distributed import Client
        self.client = Client(address, timeout="20s")

    def submit(self, fn, task):
        return self.client.submit(fn, task, pure=False)

    def wait(self, pending):
        from distributed import wait
        from distributed import TimeoutError as DaskTimeout
        try:
            res = wait(pending, timeout=0.2, return_when="FIRST_COMPLETED")
        except (DaskTimeout, TimeoutError):
            return [], list(pending)
        return list(res.done), list(res.not_done)

    def result(self, handle):
        return handle.result()

    def shutdown(self):
        self.client.close()


def next_tasks(series_list, rows: dict, settings_of, fmu: FmuRef, t_max: float) -> list[ThrowTask]:
    """The first unfinished throw of every series, with the estimates its finished throws carry."""
    tasks = []
    for s in series_list:
        done = 0
        while done < s.n_throws and s.key(done) in rows:
            done += 1
        if done < s.n_throws:
            carried = carried_estimates(s, rows[s.key(done - 1)]) if done else {}
            tasks.append(ThrowTask(settings_of(s.point), s, done, carried, fmu, t_max))
    return tasks


def execute(series_list, settings_of, fmu_path: Path, folder, *, workers: int = 1, scheduler: str | None = None,
            t_max: float = 2.0, on_result=None, progress: bool = True, on_error: str = "stop") -> int:
    """Run every unfinished throw of `series_list`, writing each row (and `on_result(result)`, e.g.
    its trace) into the RunFolder `folder` as it finishes. Returns the number of throws run.
    A throw the controller refuses to start is written as a "refused" row and its series goes on;
    a throw that fails otherwise raises ThrowFailed (on_error = "stop") or is recorded the same way
    ("record"). Raises RunInterrupted (rows so far kept) on SIGINT/SIGTERM."""
    if on_error not in ("stop", "record"):
        raise ValueError(f"on_error = {on_error!r}; allowed: stop, record")
    from tqdm import tqdm
    rows = folder.rows()
    total = sum(s.n_throws for s in series_list)
    ref = FmuRef.of(fmu_path, ship=scheduler is not None)
    tmp_root = Path(tempfile.mkdtemp(prefix="throw-run-"))
    bar = tqdm(total=total, initial=sum(1 for s in series_list for i in range(s.n_throws) if s.key(i) in rows),
               unit="throw", disable=not progress, dynamic_ncols=True)
    engine = None
    ran = 0
    by_key = {}
    try:
        with _Signals() as signals:
            engine = _Dask(scheduler) if scheduler else (_Pool(workers, tmp_root) if workers > 1 else _Inline())
            pending = []
            for task in next_tasks(series_list, rows, settings_of, ref, t_max):
                by_key[task.series.key(task.throw)] = task
                pending.append(engine.submit(run_task_safe, task))
            while pending:
                done, pending = engine.wait(pending)
                for handle in done:
                    res = engine.result(handle)
                    task = by_key.pop(res.key)
                    if isinstance(res, TaskError):
                        if on_error == "stop" and not res.refused:
                            raise ThrowFailed(task.series, task.throw, res.message)
                        res = TaskResult(res.key, refused_row(task, res.message))
                    elif on_result is not None:    # e.g. the trace, before the row that marks the throw done
                        on_result(task.series, res)
                    folder.write_row(res.key, res.row)
                    rows[res.key] = res.row
                    ran += 1
                    bar.update(1)
                    if task.throw + 1 < task.series.n_throws:
                        nxt = ThrowTask(task.settings, task.series, task.throw + 1,
                                        carried_estimates(task.series, res.row), ref, t_max)
                        by_key[task.series.key(nxt.throw)] = nxt
                        pending.append(engine.submit(run_task_safe, nxt))
                signals.check()
    finally:
        bar.close()
        if engine is not None:
            engine.shutdown()
        if isinstance(engine, _Inline) or engine is None:
            _worker_cleanup()
        shutil.rmtree(tmp_root, ignore_errors=True)
    return ran


def run_to_folder(folder, settings_toml: str, series_list, settings_of, fmu_path: Path, *, report,
                  what: str = "run", **execute_kw):
    """Open the RunFolder (check, lock, settings), run every unfinished throw (execute), then
    `report(rows)` (the run's reports from the rows written) and mark the folder complete. On a
    failure or an interruption the reports of the finished throws are written and the folder is
    marked "failed" or "interrupted" before the error goes on (a failure as a RuntimeError that
    says where the finished throws are). Returns (rows, what report returned)."""
    total = sum(s.n_throws for s in series_list)
    with folder.open(settings_toml):
        try:
            execute(series_list, settings_of, fmu_path, folder, **execute_kw)
        except BaseException as exc:
            rows = list(folder.rows().values())
            report(rows)
            interrupted = isinstance(exc, (RunInterrupted, KeyboardInterrupt))
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            folder.set_status("interrupted" if interrupted else "failed", done=len(rows), total=total,
                              message=message)
            if interrupted or not isinstance(exc, Exception):
                raise
            raise RuntimeError(f"{exc}\n  the {len(rows)} throws done before it are written to {folder.path}/; "
                               f"complete the {what} with --resume") from exc
        rows = list(folder.rows().values())
        result = report(rows)
        folder.set_status("complete", done=len(rows), total=total)
    return rows, result
