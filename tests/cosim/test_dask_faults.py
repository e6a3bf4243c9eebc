"""--scheduler when the cluster is not what it should be: an address that does not answer as a
Dask scheduler (another service: it was "Unable to allocate 3.01 EiB for an array"; a silent
port; a closed one) is refused before any run folder is made; a cluster whose every worker is
gone stops the run after NO_WORKERS_S with a message (it waited forever without a word); a
scheduler that is killed stops it with one message of ours (it added three tracebacks from
distributed). The finished throws are kept and the folder is marked "failed"."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import cosim.api as api
from cosim import executor
from cosim.store import LOCK_FILE, row_count

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = """
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = 20
seed = 7
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [300.0, 500.0]
"""


@pytest.fixture
def campaign_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    return path


class _Server:
    """A TCP server on a free local port: `greeting` is sent to each connection (None: silent)."""

    def __init__(self, greeting: bytes | None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen()
        self.port = self.sock.getsockname()[1]
        self.greeting = greeting
        self.conns = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.greeting is not None:
                c.sendall(self.greeting)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("greeting, words", [
    (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", "is not a Dask scheduler"),
    (b"SSH-2.0-OpenSSH_9.6\r\n" + b"x" * 100, "is not a Dask scheduler"),
    (None, "no Dask scheduler answers there within 1 s"),
])
def test_an_address_that_is_not_a_dask_scheduler_is_refused_before_the_folder(
        tmp_path, campaign_file, fmu_file, monkeypatch, greeting, words):
    monkeypatch.setattr(executor, "DASK_CONNECT_S", 1.0)
    server = _Server(greeting)
    try:
        t0 = time.monotonic()
        with pytest.raises(RuntimeError) as info:
            api.run_campaign(campaign_file, out=tmp_path / "out", scheduler=f"tcp://127.0.0.1:{server.port}",
                             progress=False, fmu=fmu_file)
        assert time.monotonic() - t0 < 10
    finally:
        server.close()
    text = str(info.value)
    assert f"--scheduler tcp://127.0.0.1:{server.port}" in text and words in text, text
    assert "EiB" not in text
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address, words", [
    ("bogus", "not an address host:port"),
    ("tcp://127.0.0.1:notaport", "not an address host:port"),
    ("", "give the Dask scheduler's address"),
])
def test_a_malformed_or_closed_address_is_refused(tmp_path, campaign_file, fmu_file, address, words):
    with pytest.raises((ValueError, RuntimeError), match=words):
        api.run_campaign(campaign_file, out=tmp_path / "out", scheduler=address, progress=False, fmu=fmu_file)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()                                     # nothing listens there now
    with pytest.raises(RuntimeError, match=rf"--scheduler 127.0.0.1:{port}: cannot connect"):
        api.run_campaign(campaign_file, out=tmp_path / "out", scheduler=f"127.0.0.1:{port}", progress=False,
                         fmu=fmu_file)
    assert not (tmp_path / "out").exists()


def test_a_cluster_without_workers_stops_the_run_with_a_message(tmp_path, campaign_file, fmu_file, monkeypatch,
                                                                 capfd):
    import distributed
    monkeypatch.setattr(executor, "NO_WORKERS_S", 3.0)
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        t0 = time.monotonic()
        with pytest.raises(RuntimeError) as info:
            api.run_campaign(campaign_file, out=out, scheduler=cluster.scheduler_address, progress=False,
                             fmu=fmu_file)
        assert time.monotonic() - t0 < 30
    text = str(info.value)
    assert "has had no worker for 3 s" in text and "--resume" in text, text
    assert "has no worker; waiting up to 3 s" in capfd.readouterr().err
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "failed" and "no worker" in status["message"]
    assert not (out / LOCK_FILE).exists()


# --- a real cluster in processes of its own: its workers or its scheduler killed in the run ------
def _cluster(tmp: Path):
    """A scheduler and one worker process (each in a session of its own), the scheduler's address."""
    info = tmp / "scheduler.json"
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--scheduler-file", str(info),
                              "--port", "0", "--no-dashboard"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True, cwd=tmp)
    t0 = time.monotonic()
    while not info.is_file() and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    time.sleep(0.3)
    address = json.loads(info.read_text())["address"]
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
                               "--nthreads", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True, cwd=ROOT,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
    return sched, worker, address


def _campaign(campaign_file, out: Path, address: str, tmp: Path) -> subprocess.Popen:
    """The campaign command with the waits made short (NO_WORKERS_S, DASK_LOST_S = 4 s)."""
    code = ("import sys, cosim.executor as e; e.NO_WORKERS_S = 4.0; e.DASK_LOST_S = 4.0; "
            "from cosim.cli import main; sys.exit(main(sys.argv[1:]))")
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-c", code, "campaign", "--config", str(campaign_file), "--out", str(out),
                             "--scheduler", address, "--no-progress"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _kill(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


@pytest.mark.parametrize("what", ["every worker", "the scheduler"])
def test_a_cluster_that_dies_in_the_run_stops_it_with_one_message(tmp_path, campaign_file, fmu_file, what):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    sched, worker, address = _cluster(tmp_path)
    out = tmp_path / "out"
    proc = None
    try:
        proc = _campaign(campaign_file, out, address, tmp)
        t0 = time.monotonic()
        while row_count(out) < 3 and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.02)
        assert row_count(out) >= 3, proc.communicate(timeout=5)
        _kill(worker if what == "every worker" else sched)
        _, err = proc.communicate(timeout=90)
    finally:
        for p in (proc, worker, sched):
            if p is not None:
                _kill(p)
    assert proc.returncode == 2, err
    words = "has had no worker for 4 s" if what == "every worker" else "the Dask cluster at"
    assert words in err and "--resume" in err, err
    assert "Traceback" not in err and err.count("\n") <= 4, err
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "failed" and status["done"] == row_count(out) >= 3
    assert not (out / LOCK_FILE).exists()
