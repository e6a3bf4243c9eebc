"""Running many throws: the unfinished throws of a set of series (cosim.tasks) on this process, a
local process pool or a Dask cluster; every finished throw comes back to this process at once and
is written to the run folder (cosim.store).

`execute` runs the series a throw at a time each, a bounded number of series at once: when a
throw finishes it submits the next throw of its series and writes the row, so an interrupted run
keeps every finished throw; resuming continues each series from its last finished throw with the
estimates stored in that throw's row. SIGINT and SIGTERM stop at the next safe point
(`RunInterrupted`); stopping the workers is bounded whatever they do (a worker killed half-way
through sending a result, stopped, or hanging): the local pool reads results without blocking and kills what does not end.
"""
from __future__ import annotations

import os
import pickle
import shutil
import signal
import struct
import sys
import tempfile
import threading
import time
from collections import deque
from pathlib import Path

from cosim.tasks import (FmuRef, Series, TaskError, TaskResult, ThrowTask, _worker_cleanup, carried_estimates, refused_row,
                         run_task_safe, worker_init)


class ThrowFailed(RuntimeError):
    """A throw failed; the rows of the throws finished before it are written."""

    def __init__(self, series: Series, throw: int, message: str):
        super().__init__(f"{series.controller} throw {throw + 1} (point {series.point}) failed: {message}")
        self.series, self.throw = series, throw


class RunInterrupted(Exception):
    """SIGINT or SIGTERM arrived while throws were running (`complete`: after the last throw, while
    the reports were written; the run is complete all the same)."""

    def __init__(self, signum: int, complete: bool = False):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum, self.complete = signum, complete


class _Signals:
    """While active, SIGINT and SIGTERM only set `pending`: the run stops at the next safe point
    (after the throw in progress), never inside the plant's solver. A second signal stops at once
    (RunInterrupted where the program is), unless `hold()` was called: then it is only noted (the
    last writes of the run folder's status are not cut)."""

    def __enter__(self):
        self._old = {}
        self.pending = None
        self._held = False
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._note)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def _note(self, signum, frame):
        if self.pending is not None and not self._held:
            raise RunInterrupted(signum)
        self.pending = self.pending or signum

    def check(self):
        if self.pending is not None:
            raise RunInterrupted(self.pending)

    def hold(self):
        self._held = True

    def wait_pending(self, seconds: float) -> None:
        """Wait up to `seconds` for a signal: a terminal's Ctrl-C or a `kill` of the process group
        reaches the workers and this process at once, and a worker may be seen to end first."""
        deadline = time.monotonic() + seconds
        while self.pending is None and time.monotonic() < deadline:
            time.sleep(0.02)

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)


class _Inline:
    """Runs the tasks in this process, one at a time, when they are waited for (workers = 1)."""
    slots = 1            # tasks in flight

    def submit(self, fn, task):
        return (fn, task)

    def wait(self, pending):
        fn, task = pending[0]
        return [fn(task)], list(pending[1:])

    def result(self, handle):
        return handle

    def shutdown(self):
        pass


class WorkerLost(RuntimeError):
    """A worker process (or the Dask cluster) went away while throws were running."""


class _Handle:
    """One submitted task of the local pool: its key, and when done its result or the error."""
    __slots__ = ("key", "item", "value", "error")

    def __init__(self, key, item):
        self.key, self.item, self.value, self.error = key, item, None, None


class _Worker:
    __slots__ = ("proc", "tasks", "results", "fd", "buf", "job")

    def __init__(self, proc, tasks, results):
        self.proc, self.tasks, self.results = proc, tasks, results
        self.fd = results.fileno()
        os.set_blocking(self.fd, False)
        self.buf = bytearray()
        self.job = None


_FRAME = struct.Struct("!Q")


def _pool_worker(tasks, results, tmp_root: str) -> None:
    """A local worker process: reads (fn, task) from `tasks`, writes each result to `results` as
    one frame (8-byte length, pickle). Ctrl-C is the client's (ignored here); SIGTERM cleans up
    and exits; the client closing `tasks` ends the loop."""
    os.environ["THROWING_ROBOT_TMP"] = tmp_root
    worker_init()
    fd = results.fileno()
    try:
        while True:
            try:
                item = tasks.recv()
            except (EOFError, OSError):
                break
            if item is None:
                break
            fn, task = item
            data = pickle.dumps(fn(task), protocol=pickle.HIGHEST_PROTOCOL)
            view = memoryview(_FRAME.pack(len(data)) + data)
            try:
                while view:
                    view = view[os.write(fd, view):]
            except OSError:          # the client is gone
                break
    finally:
        _worker_cleanup()


class _Pool:
    """Local worker processes, each with a pipe of its own for its tasks and one for its results.
    The client reads results without blocking (a frame is taken when it is complete), so a worker
    that dies, hangs or is stopped half-way through a result never blocks the client; shutdown
    signals the workers and waits for them a bounded time."""
    STOP_WAIT_S = 5.0          # SIGTERM, then SIGKILL after this long

    def __init__(self, workers: int, tmp_root: Path):
        import multiprocessing
        methods = multiprocessing.get_all_start_methods()
        # forkserver: a clean server process imports the heavy modules once, workers fork from it
        # (fast start, no state inherited from this process); spawn where it does not exist
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(["cosim.executor", "cosim.tasks", "cosim.master", "plant"])
        self._queue: deque = deque()
        self._workers: list[_Worker] = []
        try:
            for i in range(workers):
                task_r, task_w = ctx.Pipe(duplex=False)
                res_r, res_w = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_pool_worker, args=(task_r, res_w, str(tmp_root)), daemon=True,
                                   name=f"throw-worker-{i + 1}")
                proc.start()
                task_r.close()
                res_w.close()
                self._workers.append(_Worker(proc, task_w, res_r))
        except BaseException:
            self.shutdown()
            raise

    @property
    def slots(self) -> int:
        """Tasks in flight: two per worker (one running, one waiting for it in this process)."""
        return 2 * len(self._workers)

    def submit(self, fn, task):
        handle = _Handle(task.series.key(task.throw), (fn, task))
        self._queue.append(handle)
        self._dispatch([])
        return handle

    def _dispatch(self, done: list) -> None:
        for w in self._workers:
            if not self._queue:
                return
            if w.job is None:
                handle = self._queue.popleft()
                w.job = handle
                try:
                    w.tasks.send(handle.item)
                except OSError:
                    self._lost(w, done)

    def _lost(self, w: _Worker, done: list) -> None:
        w.proc.join(0.5)
        code = w.proc.exitcode
        how = ("still running" if code is None else f"killed by {signal.Signals(-code).name}" if code < 0
               else f"exit code {code}")
        if w.job is not None:
            w.job.error = WorkerLost(f"the worker process {w.proc.pid} ended while running throw {w.job.key} "
                                     f"({how})")
            done.append(w.job)
            w.job = None

    def _read(self, w: _Worker, done: list) -> None:
        """Take what the worker's result pipe holds; a complete frame is the job's result."""
        while True:
            try:
                chunk = os.read(w.fd, 1 << 20)
            except BlockingIOError:
                break
            except OSError:
                chunk = b""
            if not chunk:                 # the worker's end is closed: it is gone
                self._lost(w, done)
                return
            w.buf += chunk
        if len(w.buf) >= _FRAME.size:
            (n,) = _FRAME.unpack_from(w.buf)
            if len(w.buf) >= _FRAME.size + n and w.job is not None:
                data = bytes(w.buf[_FRAME.size:_FRAME.size + n])
                del w.buf[:_FRAME.size + n]
                try:
                    w.job.value = pickle.loads(data)
                except Exception as exc:  # noqa: BLE001 - a garbled result: the worker is not to be trusted
                    w.job.error = WorkerLost(f"the result of throw {w.job.key} from worker {w.proc.pid} "
                                             f"cannot be read: {exc}")
                done.append(w.job)
                w.job = None

    def wait(self, pending):
        from multiprocessing.connection import wait
        done: list = []
        busy = [w for w in self._workers if w.job is not None]
        if busy:
            ready = set(wait([w.results for w in busy] + [w.proc.sentinel for w in busy], timeout=0.2))
            for w in busy:
                if w.results in ready:
                    self._read(w, done)
                elif w.proc.sentinel in ready and w.job is not None:
                    self._read(w, done)          # what it wrote before it ended, then its end
        self._dispatch(done)
        finished = {id(h) for h in done}
        return done, [h for h in pending if id(h) not in finished]

    def result(self, handle):
        if handle.error is not None:
            raise handle.error
        return handle.value

    def shutdown(self) -> None:
        """Stop every worker: close their task pipes (an idle worker ends), SIGTERM, wait at most
        STOP_WAIT_S for them, SIGKILL what is left. Bounded whatever the workers do."""
        from multiprocessing.connection import wait
        workers, self._workers = self._workers, []
        self._queue.clear()
        for w in workers:
            w.tasks.close()
            _signal_pid(w.proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + self.STOP_WAIT_S
        left = list(workers)
        while left and time.monotonic() < deadline:
            ready = set(wait([w.proc.sentinel for w in left], timeout=max(0.0, deadline - time.monotonic())))
            left = [w for w in left if w.proc.sentinel not in ready]
        for w in workers:
            if w in left or w.proc.exitcode in (None, 255):   # 255: the forkserver itself is gone
                _signal_pid(w.proc.pid, signal.SIGKILL)
            w.results.close()
        for w in workers:
            w.proc.join(1.0)


def _signal_pid(pid, sig) -> None:
    try:
        os.kill(pid, sig)
    except (ProcessLookupError, PermissionError, TypeError):
        pass


DASK_CONNECT_S = 10.0     # a scheduler must answer within this long
NO_WORKERS_S = 60.0       # a Dask cluster without a worker for this long stops the run
DASK_LOST_S = 20.0        # the scheduler unreachable for this long stops the run


def check_scheduler(address, timeout: float | None = None) -> None:
    """Refuse an address that does not answer as a Dask scheduler within `timeout` seconds (a
    closed port, a silent one, another service), before any run folder is made: a TCP address
    must greet a new connection with Dask's handshake. Other protocols (tls://, ucx://, ...)
    are left to distributed."""
    import socket
    timeout = DASK_CONNECT_S if timeout is None else timeout
    if not isinstance(address, str) or not address.strip() or len(address) > 1000:
        raise ValueError(f"--scheduler {address!r}: give the Dask scheduler's address, e.g. tcp://host:8786")
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        return
    host, _, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--scheduler {address}: not an address host:port (e.g. tcp://host:8786)")
    where = f"--scheduler {address}"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout) as sock:
            sock.settimeout(timeout)
            head = _recv_exactly(sock, 8)
            (n,) = struct.unpack("<Q", head)
            body = _recv_exactly(sock, n) if 0 < n <= 1 << 16 else b""
    except socket.timeout:
        raise WorkerLost(f"{where}: no Dask scheduler answers there within {timeout:g} s") from None
    except OSError as exc:
        raise WorkerLost(f"{where}: cannot connect: {exc.strerror or exc}") from None
    if b"pickle-protocol" not in body:
        raise WorkerLost(f"{where}: what answers there is not a Dask scheduler (its greeting is not Dask's)")


def _recv_exactly(sock, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise OSError(f"the connection was closed after {len(data)} bytes")
        data += chunk
    return data


class _DropDistributedNoise:
    """A logging filter: asyncio's "Task exception was never retrieved" of distributed's own tasks
    (printed when they are collected, after the run has said what happened)."""

    def filter(self, record) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if exc is not None and type(exc).__module__.startswith("distributed"):
            return False
        return "distributed" not in str(record.args) and "distributed" not in str(record.msg)


class _QuietDistributed:
    """While a run uses Dask, distributed's own log lines (its tracebacks when the scheduler or a
    worker goes away) are held back: the run reports what happened in one message of its own."""

    def __enter__(self):
        import logging
        self._saved = []
        for name in ("distributed", "tornado", "asyncio"):
            for h in logging.getLogger(name).handlers + (logging.getLogger().handlers if name == "asyncio" else []):
                self._saved.append((h, h.level))
                h.setLevel(logging.CRITICAL + 1)
        self._last_resort = logging.lastResort
        logging.lastResort = None
        noise = logging.getLogger("asyncio")
        if not any(isinstance(f, _DropDistributedNoise) for f in noise.filters):
            noise.addFilter(_DropDistributedNoise())
        return self

    def __exit__(self, *exc):
        import logging
        for h, level in self._saved:
            h.setLevel(level)
        logging.lastResort = self._last_resort




class _Dask:
    """A Dask distributed cluster: the throws are its tasks. No worker for NO_WORKERS_S, or the
    scheduler unreachable for DASK_LOST_S, stops the run with a message (WorkerLost), as does a
    task distributed gives up on (a worker died running it too often)."""

    def __init__(self, address: str):
        from distributed import Client
        self.address = address
        self._quiet = _QuietDistributed().__enter__()
        try:
            self.client = Client(address, timeout=f"{DASK_CONNECT_S}s")
        except Exception as exc:  # noqa: BLE001 - distributed raises many kinds
            self._quiet.__exit__()
            raise WorkerLost(f"--scheduler {address}: cannot use the Dask scheduler there: {_first_line(exc)}") from None
        self._fetched: dict = {}
        self._next_check = 0.0
        self._no_workers_since = None
        self._lost_since = None
        self._warned = False
        self.slots = max(2, 2 * self._threads())

    def _threads(self) -> int:
        try:
            return sum(self.client.nthreads().values())
        except Exception:  # noqa: BLE001 - the scheduler is gone: counted as no workers
            return 0

    def submit(self, fn, task):
        try:
            return self.client.submit(fn, task, pure=False, key=f"throw-{task.series.key(task.throw)}-{os.getpid()}")
        except Exception as exc:  # noqa: BLE001
            raise WorkerLost(f"--scheduler {self.address}: cannot submit a throw: {_first_line(exc)}") from None

    def _watch(self) -> None:
        """Every 2 s: the cluster's workers and the scheduler's connection."""
        now = time.monotonic()
        if now < self._next_check:
            return
        self._next_check = now + 2.0
        if self.client.status not in ("running", "newly-created"):
            self._lost_since = self._lost_since or now
            if now - self._lost_since > DASK_LOST_S:
                raise WorkerLost(f"lost the Dask scheduler at {self.address} (no answer for {DASK_LOST_S:g} s)")
            return
        self._lost_since = None
        threads = self._threads()
        if threads:
            self._no_workers_since = None
            self.slots = max(self.slots, 2 * threads)
            return
        self._no_workers_since = self._no_workers_since or now
        if not self._warned:
            print(f"cosim: the Dask cluster at {self.address} has no worker; waiting up to {NO_WORKERS_S:g} s for one",
                  file=sys.stderr)
            self._warned = True
        if now - self._no_workers_since > NO_WORKERS_S:
            raise WorkerLost(f"the Dask cluster at {self.address} has had no worker for {NO_WORKERS_S:g} s")

    def wait(self, pending):
        from distributed import wait
        self._watch()
        try:
            res = wait(pending, timeout=0.2, return_when="FIRST_COMPLETED")
        except TimeoutError:        # distributed's TimeoutError is the built-in one
            return [], list(pending)
        except Exception as exc:  # noqa: BLE001 - the connection went away
            self._lost_since = self._lost_since or time.monotonic()
            if time.monotonic() - self._lost_since > DASK_LOST_S:
                raise WorkerLost(f"lost the Dask scheduler at {self.address}: {_first_line(exc)}") from None
            time.sleep(0.2)
            return [], list(pending)
        # a future whose worker died comes back "lost" (distributed runs it again on another
        # worker); a finished one whose data died with its worker is fetched in vain: both stay
        # pending (the watch above stops the run if no worker comes back)
        done, later = [], list(res.not_done)
        for f in res.done:
            if f.status not in ("finished", "error", "cancelled"):
                later.append(f)
                continue
            try:
                self._fetched[f.key] = (f.result(timeout=2.0), None)
            except TimeoutError:
                later.append(f)
                continue
            except Exception as exc:  # noqa: BLE001 - given to result()
                self._fetched[f.key] = (None, exc)
            done.append(f)
        return done, later

    def result(self, handle):
        value, exc = self._fetched.pop(handle.key, (None, None))
        if exc is None:
            return value
        name = type(exc).__name__           # KilledWorker, CancelledError, comm errors
        if name == "KilledWorker":
            why = "workers died running it (distributed gave up on it)"
        elif self.client.status not in ("running", "newly-created") or "Comm" in name or "Cancelled" in name:
            why = "the connection to the scheduler is lost"
        else:
            why = _first_line(exc)
        raise WorkerLost(f"the Dask cluster at {self.address} lost throw {handle.key}: {why}")

    def shutdown(self):
        try:
            self.client.close(timeout=5)
        except Exception:  # noqa: BLE001 - closing a client whose scheduler is gone
            pass
        finally:
            self._quiet.__exit__()


def _head_start(prepare) -> None:
    try:
        prepare()
    except Exception:  # noqa: BLE001 - only a head start: what fails, fails again where it is needed
        pass


def _first_line(exc) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0][:300]}" if text else type(exc).__name__


MAX_ACTIVE = 4096        # series under way at once (their next throws and carried estimates in memory)


def unfinished(series_list, folder) -> list[tuple[Series, int, dict | None]]:
    """(series, throws done, the last finished throw's row or None) of every series with throws
    to run, in the order of `series_list`, from the folder's rows."""
    done = folder.progress()
    todo, need = [], []
    for s in series_list:
        n, last = done.get((s.point, s.controller), (0, -1))
        if n > s.n_throws:
            raise ValueError(f"{folder.path}: {s.controller} at point {s.point} has {n} rows, more than its "
                             f"{s.n_throws} throws; the folder holds another run")
        if n < s.n_throws:
            todo.append((s, n))
            if n:
                need.append((s.point, s.controller, last))
    rows = folder.last_rows(need) if need else {}
    return [(s, n, rows.get((s.point, s.controller, n - 1)) if n else None) for s, n in todo]


def execute(series_list, settings_of, fmu_path: Path, folder, *, workers: int = 1, scheduler: str | None = None,
            t_max: float = 2.0, on_result=None, progress: bool = True, on_error: str = "stop",
            signals: _Signals | None = None, prepare=None) -> int:
    """Run every unfinished throw of `series_list`, writing each row (and `on_result(result)`, e.g.
    its trace) into the RunFolder `folder` as it finishes. Returns the number of throws run.
    A throw the controller refuses to start is written as a "refused" row and its series goes on;
    a throw that fails otherwise raises ThrowFailed (on_error = "stop") or is recorded the same way
    ("record"). Raises RunInterrupted (rows so far kept) on SIGINT/SIGTERM (`signals`: the
    run's handler, else one of its own), WorkerLost when a worker or the cluster goes away.
    With worker processes, `prepare()` (e.g. importing what the reports need) runs in a thread
    while they throw: this process only collects.

    Each series runs one throw at a time; the throws whose series are ready go to the engine in
    turn (first come, first served), at most `engine.slots` at a time. At most MAX_ACTIVE series
    are under way at once: a waiting series is taken up when one ends, so the tasks in flight, the
    estimates carried and the memory stay bounded whatever the number of series (with fewer
    series, every series starts at once: throw 1 of each, then throw 2 of each, ...). The rows
    that finish together are one batch of the folder's row log, written after the next throws are
    submitted."""
    if on_error not in ("stop", "record"):
        raise ValueError(f"on_error = {on_error!r}; allowed: stop, record")
    if signals is None:
        with _Signals() as own:
            return execute(series_list, settings_of, fmu_path, folder, workers=workers, scheduler=scheduler,
                           t_max=t_max, on_result=on_result, progress=progress, on_error=on_error, signals=own,
                           prepare=prepare)
    from tqdm import tqdm
    waiting = deque(unfinished(series_list, folder))
    total = sum(s.n_throws for s in series_list)
    ref = FmuRef.of(fmu_path, ship=scheduler is not None)
    tmp_root = Path(tempfile.mkdtemp(prefix="throw-run-"))
    bar = tqdm(total=total, initial=total - sum(s.n_throws - n for s, n, _ in waiting), unit="throw",
               disable=not progress, dynamic_ncols=True)
    engine = None
    ran = 0
    by_key = {}
    try:
        engine = _Dask(scheduler) if scheduler is not None else (_Pool(workers, tmp_root) if workers > 1 else _Inline())
        signals.check()
        if prepare is not None and not isinstance(engine, _Inline):
            threading.Thread(target=_head_start, args=(prepare,), name="prepare", daemon=True).start()
        pending = []

        ready = deque()          # (series, throw, carried estimates): the next throw of a series under way

        def admit(k: int) -> None:
            for _ in range(min(k, len(waiting))):
                s, n, last = waiting.popleft()
                ready.append((s, n, carried_estimates(s, last) if last else {}))

        def take_up():
            while ready and len(pending) < engine.slots:
                s, n, carried = ready.popleft()
                task = ThrowTask(settings_of(s.point), s, n, carried, ref, t_max)
                by_key[s.key(n)] = task
                pending.append(engine.submit(run_task_safe, task))

        admit(max(MAX_ACTIVE, engine.slots))
        take_up()
        while pending:
            done, pending[:] = engine.wait(pending)
            batch, failed, lost = [], None, None
            for handle in done:
                try:
                    res = engine.result(handle)
                except WorkerLost as exc:
                    lost = lost or exc
                    continue
                task = by_key.pop(res.key)
                if isinstance(res, TaskError):
                    if on_error == "stop" and not res.refused:
                        failed = failed or ThrowFailed(task.series, task.throw, res.message)
                        continue
                    res = TaskResult(res.key, refused_row(task, res.message))
                if task.throw + 1 < task.series.n_throws:
                    ready.append((task.series, task.throw + 1, carried_estimates(task.series, res.row)))
                else:
                    admit(1)                                   # a series ended: the next one starts
                batch.append((task, res))
            if failed is None and lost is None:
                take_up()                                      # the workers first, then the writing
            for task, res in batch:
                if on_result is not None and res.trace is not None:   # the trace before the row
                    on_result(task.series, res)
            folder.write_rows([res.row for _, res in batch])
            ran += len(batch)
            bar.update(len(batch))
            if lost is not None:
                # a Ctrl-C or a kill of the process group ends the workers too: that is an
                # interruption, not a failure
                signals.wait_pending(1.0)
                signals.check()
                raise lost
            if failed is not None:
                raise failed
            if pending:            # a signal after the last throw: the run is complete all the same
                signals.check()
    finally:
        bar.close()
        if engine is not None:
            engine.shutdown()
        if isinstance(engine, _Inline) or engine is None:
            _worker_cleanup()      # this process's FMU instances and plants (it threw too)
        shutil.rmtree(tmp_root, ignore_errors=True)
    return ran


def run_to_folder(folder, settings_toml: str, series_list, settings_of, fmu_path: Path, *, report,
                  what: str = "run", **execute_kw):
    """Open the RunFolder (check, lock, settings), run every unfinished throw (execute), then
    `report(folder)` (the run's reports from the rows written: folder.rows() or folder.tables())
    and mark the folder complete. On a failure or an interruption the reports of the finished
    throws are written and the folder is marked "failed" or "interrupted" before the error goes
    on (a failure as a RuntimeError that says where the finished throws are). SIGINT and SIGTERM
    are held from the opening of the folder to its last status: a first signal while the reports
    are written lets them finish (the run is complete; RunInterrupted(complete=True) follows), a
    second stops them and marks the folder "interrupted". The status is written and the lock
    released on every way out but SIGKILL. Returns (the number of rows, what report returned)."""
    total = sum(s.n_throws for s in series_list)
    if execute_kw.get("scheduler") is not None:
        check_scheduler(execute_kw["scheduler"])     # before the folder is made
    with _Signals() as signals, folder.open(settings_toml, info={"fmi_version": _fmi_version(fmu_path)}):
        failure = None
        try:
            execute(series_list, settings_of, fmu_path, folder, signals=signals, **execute_kw)
        except BaseException as exc:  # noqa: BLE001 - every way out gets its status
            failure = exc
        result, report_error = None, None
        try:
            folder.flush()
            result = report(folder)
        except BaseException as exc:  # noqa: BLE001 - a second signal, a full disk, ...
            report_error = exc
        signals.hold()
        done = folder.row_count()
        if failure is None and report_error is None:
            folder.set_status("complete", done=done, total=total)
            if signals.pending is not None:
                raise RunInterrupted(signals.pending, complete=True)
            return done, result
        exc = failure if failure is not None else report_error
        interrupted = isinstance(exc, (RunInterrupted, KeyboardInterrupt))
        message = _first_message(exc)
        if report_error is not None and failure is not None and report_error is not failure:
            message += f"; the reports could not be written: {_first_message(report_error)}"
        elif report_error is not None:
            message = f"every throw is done but the reports could not be written: {message}"
        _try_status(folder, "interrupted" if interrupted else "failed", done=done, total=total, message=message)
        if interrupted:
            raise exc if isinstance(exc, RunInterrupted) else RunInterrupted(signal.SIGINT)
        if not isinstance(exc, Exception):
            raise exc
        if failure is None:
            raise RuntimeError(f"{exc}\n  all {done} throws are written to {folder.path}/ but not the reports; "
                               f"write them with --resume") from exc
        raise RuntimeError(f"{exc}\n  the {done} throws done before it are written to {folder.path}/; "
                           f"complete the {what} with --resume") from exc


def _fmi_version(fmu_path) -> int:
    """The major FMI version of the controller FMU (kept in run.json: a resume must use the same)."""
    from fmpy import read_model_description
    return int(str(read_model_description(str(fmu_path)).fmiVersion).split(".")[0])


def _first_message(exc) -> str:
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


def _try_status(folder, status: str, **info) -> None:
    try:
        folder.set_status(status, **info)
    except OSError as exc:
        print(f"cosim: cannot write {folder.path}/run.json: {exc.strerror or exc}", file=sys.stderr)
