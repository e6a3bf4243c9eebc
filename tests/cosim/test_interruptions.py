"""Interruptions as a terminal and `kill` send them: Ctrl-C or SIGTERM to the whole process group
(os.killpg, the command started in a session of its own) and to the command's process alone.
Whatever moment the signal comes at, the command ends within a bounded time, with 130 / 143, no
traceback, run.json never left "running", the lock released, and no process of its group left
behind (the workers, the forkserver).

- a 2-worker campaign with traces (large results, so a worker is often stopped half-way through
  sending one): 20 Ctrl-Cs at random moments, none may hang;
- SIGTERM to a 2-worker campaign: 143 and "interrupted" (it was exit 2, "A child process
  terminated abruptly");
- a signal while the reports are written (after the last row): the reports are finished, the run
  is complete; a second signal stops them, the folder is "interrupted" and --resume writes them.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.store import LOCK_FILE, row_count

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = """
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = 6
seed = 7
traces = true
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [300.0, 500.0]
"nominal_model.scale" = [0.7, 0.9]
"""


def _start(args, tmp: Path) -> subprocess.Popen:
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_rows(proc, out: Path, n: int, limit: float = 120.0) -> None:
    t0 = time.monotonic()
    while row_count(out) < n and proc.poll() is None and time.monotonic() - t0 < limit:
        time.sleep(0.005)


def _group_gone(pgid: int, limit: float = 15.0) -> bool:
    """Every process of the command's group (its workers, the forkserver) has ended."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _status(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


@pytest.fixture
def campaign_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    return path


def test_ctrl_c_of_a_2_worker_campaign_with_traces_never_hangs(tmp_path, campaign_file, fmu_file):
    """20 tries, each a Ctrl-C to the process group at a random moment after the first rows:
    every one exits 130 within 60 s, "interrupted", lock released, the group gone."""
    rng = random.Random(20)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    for attempt in range(20):
        out = tmp_path / f"run{attempt}"
        proc = _start(["campaign", "--config", str(campaign_file), "--out", str(out), "--workers", "2",
                       "--no-progress"], tmp)
        try:
            _wait_rows(proc, out, 1 + attempt % 4)
            time.sleep(rng.uniform(0.0, 0.3))
            os.killpg(proc.pid, signal.SIGINT)
            try:
                _, err = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                pytest.fail(f"try {attempt}: the campaign did not end within 60 s of Ctrl-C; "
                            f"run.json: {_status(out)}")
            assert proc.returncode == 130, (attempt, err)
            assert "Traceback" not in err and "--resume" in err, err
            status = _status(out)
            assert status["status"] == "interrupted" and status["done"] == row_count(out), status
            assert not (out / LOCK_FILE).exists()
            assert _group_gone(proc.pid), f"try {attempt}: processes of the group are left"
        finally:
            _kill_group(proc.pid)
    assert list(tmp.iterdir()) == [], "temporary folders removed"


@pytest.mark.parametrize("to_group", [True, False], ids=["process group", "parent alone"])
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_a_signal_to_a_2_worker_campaign_is_an_interruption(tmp_path, campaign_file, fmu_file, sig, code, to_group):
    """SIGTERM to the group reaches the workers too; the one that ends first is not a failure
    (it was exit 2, "A child process terminated abruptly"): 143 and "interrupted". To the parent
    alone, the parent stops the workers itself."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    proc = _start(["campaign", "--config", str(campaign_file), "--out", str(out), "--workers", "2", "--no-progress"],
                  tmp)
    try:
        _wait_rows(proc, out, 3)
        (os.killpg if to_group else os.kill)(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        assert f"interrupted by {sig.name}" in err and "terminated abruptly" not in err and "Traceback" not in err
        assert _status(out)["status"] == "interrupted"
        assert not (out / LOCK_FILE).exists()
        assert _group_gone(proc.pid)
    finally:
        _kill_group(proc.pid)
    # and it resumes to a complete run
    proc = _start(["campaign", "--config", str(campaign_file), "--out", str(out), "--workers", "2", "--no-progress",
                   "--resume"], tmp)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert _status(out)["status"] == "complete" and row_count(out) == 48
    assert list(tmp.iterdir()) == []


def _signal_in_the_reports(tmp_path, args, total: int, send) -> tuple[subprocess.Popen, str, Path]:
    """Run `args`, and once every row is written (the reports are being written: run.json still
    says "running") call send(pid). Retried when the run is too quick to catch there."""
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    for attempt in range(4):
        out = tmp_path / f"run{attempt}"
        proc = _start([*args, "--out", str(out), "--no-progress"], tmp)
        try:
            _wait_rows(proc, out, total)
            if proc.poll() is None and _status(out)["status"] == "running":
                send(proc.pid)
                _, err = proc.communicate(timeout=120)
                return proc, err, out
            proc.communicate(timeout=120)
        finally:
            _kill_group(proc.pid)
    pytest.skip("the reports were always written before the signal could be sent")


@pytest.mark.parametrize("to_group", [True, False], ids=["process group", "parent alone"])
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_reports_are_written_lets_them_finish(tmp_path, fmu_file, sig, code, to_group):
    """It was: run.json left "running", the lock behind, no report.html. Now the reports are
    finished (they take a second or two), the run is complete, and the exit status says that a
    signal came."""
    proc, err, out = _signal_in_the_reports(tmp_path, ["experiment", "--throws", "3"], 9,
                                            lambda pid: (os.killpg if to_group else os.kill)(pid, sig))
    assert proc.returncode == code, err
    assert "after the last throw" in err and "complete" in err and "Traceback" not in err
    assert _status(out)["status"] == "complete"
    assert (out / "report.html").is_file() and (out / "table1.md").is_file()
    assert not (out / LOCK_FILE).exists()


def test_a_second_signal_stops_the_reports_and_resume_writes_them(tmp_path, fmu_file):
    def twice(pid):
        os.killpg(pid, signal.SIGINT)
        time.sleep(0.15)
        os.killpg(pid, signal.SIGINT)
    proc, err, out = _signal_in_the_reports(tmp_path, ["experiment", "--throws", "3"], 9, twice)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    status = _status(out)
    assert status["status"] == "interrupted" and status["done"] == 9, status
    assert not (out / LOCK_FILE).exists()
    proc = _start(["experiment", "--resume", "--no-progress", "--out", str(out)], tmp_path / "tmp")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert _status(out)["status"] == "complete" and (out / "report.html").is_file()
