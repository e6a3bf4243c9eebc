"""The run folder's row store (cosim.store.RowStore): an append-only log of checksummed lines,
compacted into sorted Parquet segments. A folder of n rows holds about n / SEGMENT_ROWS files; a
run killed at any moment (SIGKILL of the whole process group, with 2 workers or on Dask) loses at
most the throws in flight and resumes to the results of an uninterrupted run, byte for byte; a
line a kill cut short is cut off; damage (a bad line in the middle, a segment that does not read,
a row twice, a row missing in a series) is refused naming the file; an old run folder (one JSON
file per row) resumes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cosim.api as api
from cosim import store
from cosim.cli import main
from cosim.store import LOCK_FILE, ROWS_DIR, RowStore, read_parquet, read_rows, row_count
from rows_helpers import key, keep_rows, to_old_layout

ROOT = Path(__file__).resolve().parents[2]
GRID = """
[campaign]
controllers = ["nominal", "proposed"]
throws_per_point = 5
seed = 3
[campaign.grid]
"plant.belt_stiffness_Nm_per_rad" = [300.0, 400.0, 500.0]
"nominal_model.scale" = [0.7, 0.9]
"""
N = 6 * 2 * 5


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.toml"
    path.write_text(GRID)
    return path


@pytest.fixture(scope="module")
def whole(grid, fmu_file, tmp_path_factory):
    return api.run_campaign(grid, out=tmp_path_factory.mktemp("whole") / "run", workers=1, progress=False,
                            fmu=fmu_file)


def _status(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


def _same_results(out: Path, whole) -> None:
    for name in ("results.parquet", "summary.csv"):
        assert (out / name).read_bytes() == (whole.folder / name).read_bytes(), name


def _interrupted_copy(whole, tmp_path, name="cut") -> Path:
    import shutil
    out = tmp_path / name
    shutil.copytree(whole.folder, out)
    (out / "run.json").write_text(json.dumps({"status": "interrupted", "fmi_version": 2}))
    return out


def _resume(grid, out) -> int:
    return main(["campaign", "--config", str(grid), "--out", str(out), "--workers", "1", "--no-progress", "--resume"])


def test_a_finished_run_keeps_its_rows_in_one_segment(whole):
    names = sorted(os.listdir(whole.folder / ROWS_DIR))
    assert names == ["FORMAT", "seg-000000.parquet"]
    assert (whole.folder / ROWS_DIR / "FORMAT").read_text() == "cosim-rows 2\n"
    assert row_count(whole.folder) == N and len(read_rows(whole.folder)) == N
    assert read_rows(whole.folder, rank=("nominal", "proposed")) == \
        sorted(read_rows(whole.folder), key=lambda r: (r["point"], r["controller"], r["throw"]))


def test_the_rows_read_back_are_the_rows_written(tmp_path):
    """Every value as written: floats to the bit, NaN, None, bools, ints, strings; the optional
    key 'error' only on the rows that have it; across a compaction and an uncompacted log."""
    rows = [{"point": p, "controller": c, "throw": t, "seed": 2**62 + p, "x.y": 0.1 * p, "planned_release_s": 0.324,
             "release_s": float("nan"), "predicted_error_m": -1e-300, "target_error_m": 1 / 3, "flight_status": "hit",
             "hit": t % 2 == 0, "saturated_samples": t, "final_phi1_M12": None if t == 0 else 0.5}
            for p in range(7) for c in ("nominal", "proposed") for t in range(3)]
    rows[5] = {**rows[5], "flight_status": "refused", "error": "refused: the plan exceeds tau_max"}
    s = RowStore(tmp_path / "rows")
    s.create()
    s.append(rows[:20])
    s.compact()
    s.append(rows[20:])
    got = s.rows(rank=("nominal", "proposed"))
    assert json.dumps(got) == json.dumps(rows)
    assert "error" in got[5] and all("error" not in r for i, r in enumerate(got) if i != 5)
    assert [p.name for p in sorted((tmp_path / "rows").iterdir())] == ["FORMAT", "log-000001.jsonl",
                                                                       "seg-000000.parquet"]
    assert json.dumps(read_rows(tmp_path, rank=("nominal", "proposed"))) == json.dumps(rows)


def test_a_large_store_has_few_files_and_streams_whole_points(tmp_path, monkeypatch):
    monkeypatch.setattr(store, "SEGMENT_ROWS", 1000)
    rows = [{"point": p, "controller": c, "throw": t, "seed": 1, "flight_status": "hit", "target_error_m": 0.01 * t}
            for p in range(500) for c in ("a", "b") for t in range(10)]
    s = RowStore(tmp_path / "rows")
    s.create()
    for i in range(0, len(rows), 7):
        s.append(rows[i:i + 7])
    s.close()
    files = sorted(os.listdir(tmp_path / "rows"))
    assert len(files) == 1 + 10 and not [f for f in files if f.startswith("log-")], files
    s = RowStore(tmp_path / "rows").scan()
    chunks = list(s.tables(rank=("a", "b"), chunk_rows=3000))
    assert [t.num_rows for t in chunks] == [3000] * 3 + [1000]
    last = [t.column("point").to_pylist()[-1] for t in chunks]
    first = [t.column("point").to_pylist()[0] for t in chunks]
    assert all(b == a + 1 for a, b in zip(last, first[1:])), "a chunk holds whole points"
    assert s.progress()[(499, "b")] == (10, 9) and len(s.progress()) == 1000


def test_a_line_cut_short_by_a_kill_is_cut_off_and_its_throw_run_again(grid, whole, tmp_path):
    out = _interrupted_copy(whole, tmp_path)
    lost = keep_rows(out, lambda r: not (r["point"] == 5 and r["throw"] >= 2))
    assert len(lost) == 6
    log = out / ROWS_DIR / "log-000001.jsonl"
    two = [r for r in lost if r["throw"] == 2]
    log.write_bytes(b"".join(store._line(r) for r in two) + store._line(lost[-1])[:-40])   # the kill's cut
    assert row_count(out) == N - 4
    assert _resume(grid, out) == 0
    _same_results(out, whole)
    assert not list((out / ROWS_DIR).glob("log-*")) and len(list((out / ROWS_DIR).glob("seg-*.parquet"))) == 3


@pytest.mark.parametrize("damage, words", [
    ("bad checksum", "line 1: not a complete row (its checksum does not match)"),
    ("not a row", "line 2: not a complete row (no point, controller, throw"),
    ("segment cut", "seg-000000.parquet: not a readable row segment"),
    ("row twice", "is there twice"),
    ("row missing", "has 4 rows but its throws run from 0 to 4"),
])
def test_damage_is_refused_naming_the_file(grid, whole, tmp_path, capsys, damage, words):
    out = _interrupted_copy(whole, tmp_path)
    d = out / ROWS_DIR
    rows = read_rows(out)
    if damage == "bad checksum":
        line = store._line(rows[0])
        (d / "log-000007.jsonl").write_bytes(line[:20] + b"X" + line[21:] + store._line(rows[1]))
    elif damage == "not a row":
        payload = json.dumps({"x": 1}).encode()
        (d / "log-000007.jsonl").write_bytes(store._line(rows[0]) + b"%08x " % store.zlib.crc32(payload) + payload
                                             + b"\n")
    elif damage == "segment cut":
        seg = d / "seg-000000.parquet"
        seg.write_bytes(seg.read_bytes()[:500])
    elif damage == "row twice":
        (d / "log-000007.jsonl").write_bytes(store._line(rows[3]))
    else:
        keep_rows(out, lambda r: not (r["point"] == 2 and r["controller"] == "nominal" and r["throw"] == 1))
    before = sorted(os.listdir(d))
    assert _resume(grid, out) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err and "--force" in err, err
    if damage != "row missing":
        assert str(d) in err
    assert _status(out)["status"] == "interrupted" and not (out / LOCK_FILE).exists()
    if damage in ("bad checksum", "not a row"):
        assert sorted(os.listdir(d)) == before, "a damaged log is left as it is"


def test_a_kill_between_a_segment_and_the_removal_of_its_log_gives_no_row_twice(grid, whole, tmp_path):
    out = _interrupted_copy(whole, tmp_path)
    lost = keep_rows(out, lambda r: r["point"] < 4)
    d = out / ROWS_DIR
    s = RowStore(d).scan()
    s.append(lost[:10])
    log = d / "log-000001.jsonl"
    kept = log.read_bytes()
    s.compact()                              # seg-000001 written and the log removed ...
    log.write_bytes(kept)                    # ... but as if the kill came before the removal
    assert _resume(grid, out) == 0
    _same_results(out, whole)


def test_an_old_run_folder_resumes_to_the_same_results(grid, whole, tmp_path):
    out = _interrupted_copy(whole, tmp_path)
    files = to_old_layout(out)
    for p in files[-7:]:
        p.unlink()
    assert row_count(out) == N - 7
    assert _resume(grid, out) == 0
    _same_results(out, whole)
    assert not list((out / ROWS_DIR).glob("*.json")) and (out / ROWS_DIR / "FORMAT").is_file()


def test_an_old_run_folder_cut_in_its_take_over_resumes(grid, whole, tmp_path):
    """The take-over wrote its segment, then the kill came before it removed the row files."""
    out = _interrupted_copy(whole, tmp_path)
    rows = read_rows(out)
    to_old_layout(out)
    s = RowStore(out / ROWS_DIR)
    s._write_segment(0, rows[:30])           # a segment of the first 30, their files still there
    assert _resume(grid, out) == 0
    _same_results(out, whole)


# --- SIGKILL of the whole run ----------------------------------------------------------------------
def _start(args, tmp) -> subprocess.Popen:
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _kill_after(proc, out: Path, rows: int) -> None:
    t0 = time.monotonic()
    while row_count(out) < rows and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    for _ in range(100):                      # the workers of the group go with it
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)


@pytest.mark.parametrize("engine", ["2 workers", "dask"])
def test_sigkill_of_the_whole_run_loses_only_the_throws_in_flight(grid, whole, tmp_path, engine):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    cluster = None
    if engine == "dask":
        distributed = pytest.importorskip("distributed")
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        how = ["--scheduler", cluster.scheduler_address]
    else:
        how = ["--workers", "2"]
    try:
        for cut in (8, 30):                   # killed twice, each time resumed
            proc = _start(["campaign", "--config", str(grid), "--out", str(out), "--no-progress", *how,
                           *(["--resume"] if cut == 30 else [])], tmp)
            _kill_after(proc, out, cut)
            assert proc.returncode == -signal.SIGKILL
            assert _status(out)["status"] == "running" and (out / LOCK_FILE).exists(), "a kill leaves them"
            assert row_count(out) >= cut - 1
        proc = _start(["campaign", "--config", str(grid), "--out", str(out), "--no-progress", *how, "--resume"], tmp)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    finally:
        if cluster is not None:
            cluster.close()
    assert _status(out)["status"] == "complete" and not (out / LOCK_FILE).exists()
    rows = read_rows(out)
    assert len(rows) == N and len({key(r) for r in rows}) == N
    _same_results(out, whole)
    assert json.dumps(read_parquet(out / "results.parquet")) == json.dumps(read_parquet(whole.folder / "results.parquet"))


# --- the reports from the streamed rows ------------------------------------------------------------
def test_the_point_figures_are_numpys_bit_for_bit():
    """tables._point_stats computes mean, std and mean |e| with numpy's reductions in the order
    ndarray.mean / ndarray.std take them: equal to them to the bit, for any size (pairwise
    summation blocks of 8 and 128 included) and for a slice at any offset of a larger array."""
    import math
    import numpy as np
    from cosim.tables import WITHIN_M, _point_stats

    def numpy_figures(e):
        ok = e[np.isfinite(e)]
        return (len(e), int(np.isfinite(e).sum()), float(ok.mean()) if len(ok) else math.nan,
                float(ok.std(ddof=1)) if len(ok) > 1 else (0.0 if len(ok) else math.nan),
                float(np.abs(ok).mean()) if len(ok) else math.nan,
                float(np.mean(np.abs(np.nan_to_num(e, nan=np.inf)) <= WITHIN_M)) if len(e) else math.nan)
    rng = np.random.default_rng(7)
    for n in [*range(0, 34), 127, 128, 129, 257, 1031]:
        for _ in range(40):
            e = rng.normal(rng.choice([0.0, 0.2, -300.0]), rng.choice([0.01, 0.5, 1e4]), n)
            e[rng.random(n) < 0.15] = np.nan
            big = np.concatenate([rng.normal(size=int(rng.integers(0, 9))), e, rng.normal(size=3)])
            view = big[len(big) - n - 3:len(big) - 3]
            st = _point_stats(view, 0)
            got = (st["throws"], st["hits"], st["mean_m"], st["std_m"], st["mean_abs_m"], st["share_within_5cm"])
            assert repr(got) == repr(numpy_figures(e.copy())), n


def test_the_streamed_summary_is_the_summary_of_the_rows(whole):
    """CampaignDigest over the folder's tables (any chunk size) gives summarise's list."""
    from cosim.campaign_file import parse_campaign
    from cosim.store import RowStore
    from cosim.tables import CampaignDigest, summarise
    import tomllib
    errors = []
    spec = parse_campaign(tomllib.loads(GRID)["campaign"], errors)
    rows = read_rows(whole.folder, rank=spec.controllers)
    want = json.dumps(summarise(rows, spec))
    for chunk in (1, 7, 20, 1000):
        digest = CampaignDigest(spec)
        for t in RowStore(whole.folder / ROWS_DIR).scan().tables(rank=spec.controllers, chunk_rows=chunk):
            digest.add(t)
        assert json.dumps(list(digest.summary())) == want and digest.count == N
    assert json.dumps(list(whole.summary)) == want


def test_rows_of_another_format_are_refused(grid, whole, tmp_path, capsys):
    out = _interrupted_copy(whole, tmp_path)
    (out / ROWS_DIR / "FORMAT").write_text("cosim-rows 3\n")
    assert _resume(grid, out) == 2
    err = capsys.readouterr().err
    assert "'cosim-rows 3'" in err and "'cosim-rows 2'" in err and "--force" in err
    assert _status(out)["status"] == "interrupted"


def test_a_batch_the_disk_has_no_room_for_is_taken_back_and_names_the_log(tmp_path, monkeypatch):
    """A full disk in the middle of a batch: the part written is cut off again (the log holds
    whole batches only), WriteError names the log, and the rows written before stay."""
    import errno
    from cosim.files import WriteError
    rows = [{"point": 0, "controller": "a", "throw": t, "seed": 1, "flight_status": "hit", "target_error_m": 0.1}
            for t in range(6)]
    s = RowStore(tmp_path / "rows")
    s.create()
    s.append(rows[:2])
    log = tmp_path / "rows" / "log-000000.jsonl"
    size = log.stat().st_size
    real = os.write

    def half(fd, data):
        if len(data) > 100:
            real(fd, bytes(data[:len(data) // 2]))
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data)
    monkeypatch.setattr(os, "write", half)
    with pytest.raises(WriteError, match=rf"cannot write {log}: No space left on device"):
        s.append(rows[2:])
    monkeypatch.setattr(os, "write", real)
    assert log.stat().st_size == size and s.count() == 2
    s.append(rows[2:])
    s.close()
    assert [r["throw"] for r in read_rows(tmp_path)] == list(range(6))
