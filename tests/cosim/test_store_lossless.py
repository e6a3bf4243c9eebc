"""Runs that lose nothing: an interrupted experiment keeps every finished throw in a valid folder
marked incomplete, `--resume` completes it to the same bytes, and a folder is checked and locked
before the first throw."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.store import LOCK_FILE, RunFolder, RunFolderError, row_count

ROOT = Path(__file__).resolve().parents[2]
THROWS = "12"   # per controller: 36 throws, about 2 s


def _cli(args, tmp, **kw):
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _rows(out: Path) -> int:
    return row_count(out)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, fmu_file):
    out = tmp_path_factory.mktemp("whole") / "run"
    assert main(["experiment", "--throws", THROWS, "--no-progress", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_experiment_keeps_every_finished_throw_and_resumes_to_the_same_bytes(
        tmp_path, uninterrupted, sig, code):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    proc = _cli(["experiment", "--throws", THROWS, "--no-progress", "--out", str(out)], tmp)
    t0 = time.monotonic()
    while _rows(out) < 5 and time.monotonic() - t0 < 60 and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "--resume" in err and "Traceback" not in err
    status = json.loads((out / "run.json").read_text())
    done = _rows(out)
    assert status["status"] == "interrupted" and status["done"] == done and 5 <= done < 36
    # every finished throw has its row and its trace, and no half-written file is left
    assert len(list((out / "traces").glob("*.csv"))) == done
    assert not list(out.rglob("*.tmp")) and not (out / LOCK_FILE).exists()
    assert json.loads((out / "summary.json").read_text())["throws"], "partial reports are written"
    assert list(tmp.iterdir()) == [], "temporary folders removed"
    # resume: completes the rest; the summary and Table 1 equal the uninterrupted run's bytes
    proc = _cli(["experiment", "--resume", "--no-progress", "--out", str(out)], tmp)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert json.loads((out / "run.json").read_text())["status"] == "complete"
    for name in ("summary.json", "table1.md", "table1.csv", "fig9.png", "errors.png", "flights.png"):
        assert (out / name).read_bytes() == (uninterrupted / name).read_bytes(), name
    # the report too, but for the folder's path in the settings it shows
    page = (out / "report.html").read_text().replace(str(out), "RUN")
    assert page == (uninterrupted / "report.html").read_text().replace(str(uninterrupted), "RUN")
    assert "status incomplete" not in page and "status complete" in page
    assert list(tmp.iterdir()) == []


def test_a_non_empty_out_is_refused_before_any_throw_unless_resume_or_force(tmp_path, capsys, fmu_file):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["experiment", "--throws", "1", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "--resume" in err and "--force" in err
    assert not (out / "rows").exists() and not (out / LOCK_FILE).exists()
    assert main(["experiment", "--throws", "1", "--no-progress", "--out", str(out), "--force"]) == 0
    assert (out / "notes.txt").read_text() == "mine", "--force removes only what a run writes"
    assert _rows(out) == 3


def test_an_out_that_is_a_file_or_read_only_fails_before_the_first_throw(tmp_path, capsys, fmu_file, monkeypatch):
    ran = []
    from cosim import master
    monkeypatch.setattr(master, "run_throw", lambda *a, **k: ran.append(1))
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["experiment", "--no-progress", "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        # root may write a read-only folder; no one may create a folder in /proc
        target = ro / "run" if not os.access(ro, os.W_OK) else Path("/proc/self/throwing-robot-run")
        assert main(["experiment", "--no-progress", "--out", str(target)]) == 2
        assert "cannot create" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)
    assert ran == []


def test_a_second_run_on_a_locked_folder_is_refused_and_a_stale_lock_is_taken_over(tmp_path, fmu_file):
    out = tmp_path / "run"
    with RunFolder(out).open("[experiment]\n"):
        with pytest.raises(RunFolderError, match="being written by another run"):
            RunFolder(out, resume=True).open("[experiment]\n")
    # a lock left by a process that is gone (killed with SIGKILL) does not block a resume
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / LOCK_FILE).write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename}))
    with RunFolder(out, resume=True).open("[experiment]\n") as folder:
        assert json.loads((out / LOCK_FILE).read_text())["pid"] == os.getpid()
        assert folder.status()["status"] == "running"
    assert not (out / LOCK_FILE).exists()


def test_two_runs_started_at_once_on_one_folder_cannot_both_write(tmp_path, fmu_file):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    procs = [_cli(["experiment", "--throws", "2", "--no-progress", "--out", str(out)], tmp) for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 2], results
    loser = next(e for c, e in results if c == 2)
    assert "being written by another run" in loser or "not empty" in loser
    assert _rows(out) == 6 and json.loads((out / "run.json").read_text())["status"] == "complete"


def test_resume_with_other_settings_is_refused(tmp_path, capsys, fmu_file):
    out = tmp_path / "run"
    assert main(["experiment", "--throws", "1", "--no-progress", "--out", str(out), "--seed", "3"]) == 0
    (out / "run.json").write_text(json.dumps({"status": "interrupted"}))
    assert main(["experiment", "--throws", "1", "--no-progress", "--out", str(out), "--seed", "4", "--resume"]) == 2
    assert "other settings" in capsys.readouterr().err
