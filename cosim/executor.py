"""Running many throws: the unfinished throws of a set of series (cosim.tasks) on this process, a
local process pool or a Dask cluster; every finished throw comes back to this process at once and
is written to the run folder (cosim.store).

`execute` submits the first unfinished throw of every series, and when one finishes it writes the
row and submits the next throw of that series, so an interrupted run keeps every finished throw;
resuming continues each series from its last finished throw with the estimates stored in that
throw's row. SIGINT and SIGTERM stop at the next safe point (`RunInterrupted`).
"""
from __future__ import annotations

import os
import shutil
import signal
import tempfile
from pathlib import Path

from cosim.tasks import (FmuRef, Series, TaskError, TaskResult, ThrowTask, _worker_cleanup, carried_estimates, refused_row,
                         run_task_safe, warm_worker, worker_init)


class ThrowFailed(RuntimeError):
    """A throw failed; the rows of the throws finished before it are written."""

    def __init__(self, series: Series, throw: int, message: str):
        super().__init__(f"{series.controller} throw {throw + 1} (point {series.point}) failed: {message}")
        self.series, self.throw = series, throw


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
            ctx.set_forkserver_preload(["cosim.tasks", "cosim.master", "plant"])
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


class _Handle:
    """A throw given to _WarmingPool: run here (result) or sent on to the pool (future)."""
    __slots__ = ("fn", "task", "future", "done", "result")

    def __init__(self, fn, task):
        self.fn, self.task, self.future, self.done, self.result = fn, task, None, False, None


class _WarmingPool:
    """workers > 1: the process pool (_Pool), started in a thread while this process runs the
    throws itself, so that its start (the forkserver's imports, the workers' forks, each worker's
    FMU and plant: warm_worker) overlaps with throws instead of delaying them. Until every worker
    has done its warm-up, wait() runs the first queued throw here; then the queued throws go to
    the pool and this process only collects. `on_ready()` (e.g. the report's imports) then runs
    in a thread: this process is idle while the workers throw."""

    def __init__(self, workers: int, tmp_root: Path, warm_args: tuple, on_ready=None):
        import threading
        os.environ["THROWING_ROBOT_TMP"] = str(tmp_root)   # (also for this process's throws)
        self.pool = None
        self.error = None
        self.on_ready = on_ready
        self.switched = False
        self.ready = threading.Event()
        self.starter = threading.Thread(target=self._start, args=(workers, tmp_root, warm_args),
                                        name="pool-start", daemon=True)
        self.starter.start()

    def _start(self, workers, tmp_root, warm_args):
        try:
            self.pool = _Pool(workers, tmp_root)
            warm = [self.pool.submit(warm_worker, warm_args) for _ in range(workers)]
            for f in warm:
                f.result()
        except BaseException as exc:  # noqa: BLE001 - raised by wait() in the main thread
            self.error = exc
        finally:
            self.ready.set()

    def submit(self, fn, task):
        h = _Handle(fn, task)
        if self.switched:
            h.future = self.pool.submit(fn, task)
        return h

    def _switch(self, pending):
        if self.error is not None:
            raise RuntimeError(f"the worker processes did not start: {self.error}") from self.error
        for h in pending:
            if h.future is None and not h.done:
                h.future = self.pool.submit(h.fn, h.task)
        self.switched = True
        if self.on_ready is not None:
            import threading
            threading.Thread(target=self._prepare, name="prepare", daemon=True).start()

    def _prepare(self):
        try:
            self.on_ready()
        except Exception:  # noqa: BLE001 - only a head start: what fails, fails again where it is needed
            pass

    def wait(self, pending):
        if not self.switched and self.ready.is_set():
            self._switch(pending)
        if not self.switched:
            h = pending[0]
            h.result, h.done = h.fn(h.task), True
            return [h], list(pending[1:])
        from concurrent.futures import FIRST_COMPLETED, wait
        by_future = {h.future: h for h in pending}
        done, _ = wait(list(by_future), timeout=0.2, return_when=FIRST_COMPLETED)
        return [by_future[f] for f in done], [h for f, h in by_future.items() if f not in done]

    def result(self, handle):
        return handle.result if handle.future is None else handle.future.result()

    def shutdown(self):
        # the pool exists (or failed) once its start is over; a start that hangs is left to the
        # process's exit (its thread is a daemon)
        self.starter.join(timeout=START_TIMEOUT_S)
        if self.pool is not None:
            self.pool.shutdown()


#: How long shutting down waits for a local pool that is still starting (s).
START_TIMEOUT_S = 120.0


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
            t_max: float = 2.0, on_result=None, progress: bool = True, on_error: str = "stop",
            prepare=None) -> int:
    """Run every unfinished throw of `series_list`, writing each row (and `on_result(result)`, e.g.
    its trace) into the RunFolder `folder` as it finishes. Returns the number of throws run.
    A throw the controller refuses to start is written as a "refused" row and its series goes on;
    a throw that fails otherwise raises ThrowFailed (on_error = "stop") or is recorded the same way
    ("record"). Raises RunInterrupted (rows so far kept) on SIGINT/SIGTERM. With local workers,
    this process throws until they have started (_WarmingPool) and `prepare()` (e.g. importing
    what the report needs) runs in a thread once they throw."""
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
            first = next_tasks(series_list, rows, settings_of, ref, t_max)
            if scheduler:
                engine = _Dask(scheduler)
            elif workers > 1 and first:
                engine = _WarmingPool(workers, tmp_root, (ref, first[0].settings), on_ready=prepare)
            else:
                engine = _Inline()
            pending = []
            for task in first:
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
        if isinstance(engine, (_Inline, _WarmingPool)) or engine is None:
            _worker_cleanup()      # this process's FMU instances and plants (it threw too)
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
