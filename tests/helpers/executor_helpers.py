"""Functions the executor's tests run in worker processes (importable there: tests/helpers is on
the workers' sys.path as on the test session's)."""
import os
import time


def slow_pid(x):
    """(x, the pid of the process that ran it), after 20 ms of work."""
    time.sleep(0.02)
    return x, os.getpid()
