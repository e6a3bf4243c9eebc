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
                         run_task_safe, worker_init)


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
