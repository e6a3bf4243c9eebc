"""The local pool's start overlapped with throws (cosim.executor._WarmingPool): until its workers
have started, the throws run in this process; then in the workers; `on_ready` runs in a thread
once they throw; shutting down while it still starts waits for the start and leaves nothing."""
import os
import threading

import psutil

from cosim import executor
from cosim.tasks import FmuRef
from executor_helpers import slow_pid


def _drain(engine, pending):
    got = []
    while pending:
        done, pending = engine.wait(pending)
        got += [engine.result(h) for h in done]
    return got


def test_throws_run_here_until_the_workers_have_started_then_in_them(fmu_file, tmp_path):
    ready = []
    engine = executor._WarmingPool(2, tmp_path, (FmuRef.of(fmu_file), {}),
                                   on_ready=lambda: ready.append(threading.current_thread().name))
    try:
        got = _drain(engine, [engine.submit(slow_pid, i) for i in range(80)])
    finally:
        engine.shutdown()
    assert sorted(x for x, _ in got) == list(range(80))
    here = [x for x, pid in got if pid == os.getpid()]
    there = {pid for _, pid in got} - {os.getpid()}
    assert here and here == list(range(len(here))), "the first throws, in order, ran here"
    assert there, "the rest ran in the workers"
    assert all(pid != os.getpid() for x, pid in got if x >= len(here))
    assert ready == ["prepare"]


def test_shutting_down_while_the_pool_starts_leaves_no_process(fmu_file, tmp_path):
    before = {c.pid for c in psutil.Process().children(recursive=True)}
    engine = executor._WarmingPool(2, tmp_path, (FmuRef.of(fmu_file), {}))
    got = _drain(engine, [engine.submit(slow_pid, 1)])       # done here, before the pool is up
    engine.shutdown()
    assert got == [(1, os.getpid())]
    assert engine.pool is not None and not engine.starter.is_alive()
    left = []
    for c in psutil.Process().children(recursive=True):
        try:
            if c.pid not in before and c.status() != psutil.STATUS_ZOMBIE:
                left.append(" ".join(c.cmdline()))
        except psutil.NoSuchProcess:
            pass
    # the forkserver (one per session, shared by every pool) and the resource tracker may stay
    assert all("forkserver" in cmd or "resource_tracker" in cmd for cmd in left), left
