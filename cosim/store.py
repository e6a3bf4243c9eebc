"""The run folder: results that lose nothing, written throw by throw, locked against a second run, marked
complete or incomplete, resumable.

Layout of a run folder (an experiment's or a campaign's):

    settings.toml      the complete settings (written before the first throw; a resumed run must
                       have the same)
    run.json           {"status": "running" | "interrupted" | "failed" | "complete", ...}: anything
                       but "complete" means the results are a part of the run
    rows/              the finished throws' rows: an append-only log (a checksummed line per row,
                       written as the throws finish) compacted into sorted Parquet segments of
                       SEGMENT_ROWS rows (RowStore, below)
    traces/            one trace CSV (+ units) per throw, when traces are kept
    .lock              present while a process writes the folder (its pid and host)

Every file but the row log is written to a temporary name in its folder and renamed into place,
so a file is either complete or absent; the log's lines carry a checksum, so a line a kill cut
short is seen and cut off. `RunFolder.open` checks the folder before any throw: it must be a
writable directory, empty unless `resume` or `force`, and not locked by a live process; resuming,
it reads every row (a damaged file is named) and compacts what a killed run left.
"""
from __future__ import annotations

import json
import operator
import os
import re
import shutil
import socket
import time
import zlib
from pathlib import Path

import numpy as np

from cosim.files import atomic_write, write_error, write_text

STATUS_FILE = "run.json"
SETTINGS_FILE = "settings.toml"
LOCK_FILE = ".lock"
ROWS_DIR = "rows"


TRACES_DIR = "traces"


def trace_path(folder: Path, controller: str, throw: int, seed: int | None = None) -> Path:
    """The trace of an experiment's throw `throw` (0-based) of a controller: traces/nominal_01.csv,
    and in an experiment over several seeds traces/seed_<seed>/nominal_01.csv."""
    sub = Path(folder) / TRACES_DIR if seed is None else Path(folder) / TRACES_DIR / f"seed_{seed}"
    return sub / f"{controller}_{throw + 1:02d}.csv"


def seed_folder(folder: Path, seed: int) -> Path:
    """Where an experiment over several seeds writes one seed's tables: seeds/<seed>/."""
    return Path(folder) / "seeds" / str(seed)


def campaign_trace_path(folder: Path, point: int, controller: str, throw: int) -> Path:
    """The trace of a campaign's throw: traces/p00012_proposed_0003.csv (point, controller, throw + 1)."""
    return Path(folder) / TRACES_DIR / f"p{point:05d}_{controller}_{throw + 1:04d}.csv"


class RunFolderError(ValueError):
    """The output folder cannot be used for this run (the message says why and what to do)."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def same_settings(stored: str, new: str) -> bool:
    """Two settings files describe the same run: equal tables, apart from comments, layout and the
    output folder itself (which may be spelt differently). A campaign.toml written before it held
    [experiment] (it then ran with the [experiment] t_max of its campaign file) is compared without it."""
    import tomllib
    try:
        ta, tb = tomllib.loads(stored), tomllib.loads(new)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False
    if "campaign" in ta and "experiment" not in ta:
        tb.pop("experiment", None)
    for t in (ta, tb):
        t.get("experiment", {}).pop("out", None)
    return ta == tb



class RunFolder:
    """One run's output folder. Use as a context manager: `open()` on entry, `close()` on exit
    (the lock is released on every exit path)."""

    def __init__(self, path: str | Path, *, resume: bool = False, force: bool = False,
                 outputs: tuple[str, ...] = (), settings_name: str = SETTINGS_FILE):
        self.path = Path(path)
        self.resume, self.force = resume, force
        self.settings_name = settings_name
        # the files and folders this kind of run writes (removed by --force)
        self.outputs = (STATUS_FILE, settings_name, ROWS_DIR, *outputs)
        self._locked = False
        self._info: dict = {}
        self.store = RowStore(self.path / ROWS_DIR)

    # --- opening -----------------------------------------------------------------------------------
    def open(self, settings_toml: str, info: dict | None = None) -> "RunFolder":
        """Check and lock the folder, then write the settings (or, resuming, compare them).
        `info` (e.g. {"fmi_version": 2}) is kept in run.json; a resumed run must have the same."""
        if self.resume and self.force:
            raise RunFolderError("--resume and --force exclude each other: resume a run, or start it over")
        p = self.path
        if p.exists() and not p.is_dir():
            raise RunFolderError(f"--out {p} is a file, not a folder; choose a folder")
        if self.resume and not p.exists():
            raise RunFolderError(f"--resume: {p} does not exist; there is no run to resume (start it without "
                                 "--resume)")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFolderError(f"--out {p}: cannot create the folder: {exc.strerror or exc}") from None
        self._lock()
        try:
            self._check_contents(settings_toml)
            self._check_info(info or {})
            if self.force:
                self._clear()
            if self.resume:
                self.store.scan()   # every row readable, logs of killed runs compacted: before "running"
            else:
                self.store.create()
            if not self.resume or not (p / self.settings_name).exists():
                write_text(p / self.settings_name, settings_toml)
            self._info = dict(info or {})
            self.set_status("running")
        except BaseException:
            self.close()
            raise
        return self

    def _check_info(self, info: dict) -> None:
        if not self.resume:
            return
        stored = self.status()
        for key, value in info.items():
            if key in stored and stored[key] != value:
                option = {"fmi_version": "--fmi"}.get(key, key)
                raise RunFolderError(f"--resume: the run in {self.path} was made with {key} = {stored[key]!r}, "
                                     f"this command has {value!r}; resume it with {option} {stored[key]}, or "
                                     "start over with --force")

    def _lock(self) -> None:
        lock = self.path / LOCK_FILE
        info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()})
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                if not self._stale(lock):
                    holder = lock.read_text(errors="replace").strip()
                    raise RunFolderError(f"--out {self.path} is being written by another run ({holder}); "
                                         "wait for it or choose another folder") from None
                lock.unlink(missing_ok=True)
                continue
            except OSError as exc:
                raise RunFolderError(f"--out {self.path} is not writable: {exc.strerror or exc}") from None
            with os.fdopen(fd, "w") as f:
                f.write(info)
            self._locked = True
            return
        raise RunFolderError(f"--out {self.path}: could not take the lock {lock}")

    @staticmethod
    def _stale(lock: Path) -> bool:
        """A lock left by a process that no longer runs on this host (killed, machine restarted)."""
        try:
            info = json.loads(lock.read_text())
        except (OSError, ValueError):
            return True
        if info.get("host") != socket.gethostname():
            return False
        return not _pid_alive(int(info.get("pid", -1)))

    def _check_contents(self, settings_toml: str) -> None:
        p = self.path
        present = [x.name for x in p.iterdir() if x.name != LOCK_FILE]
        if self.resume:
            if not (p / self.settings_name).exists():
                raise RunFolderError(f"--resume: {p} holds no run to resume (no {self.settings_name})")
            if self.status().get("status") == "complete":
                raise RunFolderError(f"--resume: the run in {p} is complete; nothing to resume")
            if not same_settings((p / self.settings_name).read_text(), settings_toml):
                raise RunFolderError(f"--resume: {p}/{self.settings_name} holds other settings than this command's; "
                                     "resume with the same settings, or start over with --force")
        elif present and not self.force:
            raise RunFolderError(f"--out {p} is not empty ({', '.join(sorted(present)[:5])}"
                                 f"{', ...' if len(present) > 5 else ''}); use --resume to complete the run in it, "
                                 "--force to start it over, or another folder")

    def _clear(self) -> None:
        for name in self.outputs:
            target = self.path / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()

    # --- writing -----------------------------------------------------------------------------------
    def status(self) -> dict:
        try:
            return json.loads((self.path / STATUS_FILE).read_text())
        except (OSError, ValueError):
            return {}

    def set_status(self, status: str, **info) -> None:
        """run.json: the status, the run's info (open) and `info`. Written atomically; when that
        fails (a full disk has no room for the temporary file) it is overwritten in place, which
        needs no new space for a file of one block."""
        if "message" in info and isinstance(info["message"], str) and len(info["message"]) > 1000:
            info["message"] = info["message"][:970] + " ... (cut)"
        text = json.dumps({"status": status, **self._info, **info}, indent=1) + "\n"
        path = self.path / STATUS_FILE
        try:
            write_text(path, text)
        except OSError as first:
            try:
                with open(path, "r+b") as f:
                    f.write(text.encode())
                    f.truncate()
            except OSError:
                raise first from None

    # --- the rows (RowStore) -------------------------------------------------------------------
    def write_rows(self, rows: list[dict]) -> None:
        """A batch of finished throws' rows (throw_row / refused_row dicts), in one write."""
        self.store.append(rows)

    def write_row(self, key: str, row: dict) -> None:
        self.store.append([row])

    def flush(self) -> None:
        """Compact the rows written so far (before the reports read them)."""
        self.store.compact()

    def row_count(self) -> int:
        return self.store.count()

    def progress(self) -> dict:
        """(point, controller) -> (throws done, index of the last one)."""
        return self.store.progress()

    def last_rows(self, keys) -> dict:
        """The rows of (point, controller, throw) keys, by key."""
        return self.store.get(keys)

    def tables(self, rank=(), columns=None):
        """The rows sorted (point, controller by `rank`, throw) as Arrow tables of whole points."""
        return self.store.tables(rank, columns)

    def rows(self, rank=()) -> list[dict]:
        """Every row, sorted like tables() (for runs whose rows fit in memory: an experiment)."""
        return self.store.rows(rank)

    def file(self, name: str) -> Path:
        return self.path / name

    def close(self) -> None:
        if self._locked:
            self.store.close()
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            self._locked = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --- the rows of a run folder ------------------------------------------------------------------------
#
# rows/FORMAT              "cosim-rows 2": this layout
# rows/log-NNNNNN.jsonl    the active log: every finished row appended as it comes, one line each,
#                          "<crc32 of the JSON, 8 hex digits> <JSON>\n"; a batch (the rows that
#                          finished together) is one write
# rows/seg-NNNNNN.parquet  a compacted log: the same rows, sorted by point, controller and throw,
#                          in row groups of ROW_GROUP_ROWS (written to a temporary name and renamed,
#                          then its log is removed)
#
# A log is compacted when it holds SEGMENT_ROWS rows and when the run closes the folder; a log
# left by a killed run is compacted when the folder is opened again (a line cut short by the kill,
# the only thing a kill can leave, is cut off first). So a run folder of n rows holds about
# n / SEGMENT_ROWS + (runs) files of about 150 bytes a row, and opening it reads three columns of
# each segment. Old run folders (one JSON file per row in rows/) are taken over when resumed:
# their rows become a segment.

ROWS_FORMAT_FILE = "FORMAT"
ROWS_FORMAT = "cosim-rows 2"
SEGMENT_ROWS = 8192           # rows of a log before it is compacted into a segment
ROW_GROUP_ROWS = 1024         # rows of a Parquet row group in a segment
CHUNK_ROWS = 32768            # rows of one table the readers stream (whole points)
ROW_KEYS = ("point", "controller", "throw", "seed", "flight_status", "target_error_m")
OPTIONAL_KEYS = ("error",)    # a key only some rows have (refused rows); absent when None
_LOG = re.compile(r"^log-(\d{6,})\.jsonl$")
_SEG = re.compile(r"^seg-(\d{6,})\.parquet$")


def _log_name(n: int) -> str:
    return f"log-{n:06d}.jsonl"


def _seg_name(n: int) -> str:
    return f"seg-{n:06d}.parquet"


def _line(row: dict) -> bytes:
    payload = json.dumps(row, allow_nan=True, separators=(",", ":")).encode()
    return b"%08x " % zlib.crc32(payload) + payload + b"\n"


def _missing(row) -> str | None:
    """Why `row` is not a row (None if it is one)."""
    if not isinstance(row, dict):
        return f"a JSON {type(row).__name__}, not an object"
    missing = [k for k in ROW_KEYS if k not in row]
    if missing:
        return f"no {', '.join(missing)}"
    for k in ("point", "throw"):
        v = row[k]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**31:
            return f"{k} = {v!r} is not a count"
    if not isinstance(row["controller"], str):
        return f"controller = {row['controller']!r} is not a name"
    return None


def _parse_line(line: bytes):
    """(row, None) of one complete log line, or (None, why)."""
    if len(line) < 10 or line[8:9] != b" ":
        return None, "not a checksum and a row"
    try:
        crc = int(line[:8], 16)
    except ValueError:
        return None, "not a checksum and a row"
    payload = line[9:]
    if zlib.crc32(payload) != crc:
        return None, "its checksum does not match"
    try:
        row = json.loads(payload)
    except ValueError as exc:
        return None, f"not valid JSON: {exc}"
    why = _missing(row)
    return (None, why) if why else (row, None)


def _read_log(path: Path):
    """The rows of a log and the length of its complete lines (a line cut short at the end, by a
    kill in the middle of a write, is not a row). RunFolderError naming the file and the line if
    a complete line is not a row: that is damage, not an interruption."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    rows, good = [], 0
    lines = data.split(b"\n")
    for i, line in enumerate(lines[:-1]):
        row, why = _parse_line(line)
        if row is None:
            raise RunFolderError(f"{path}, line {i + 1}: not a complete row ({why}); the run folder is damaged: "
                                 "start it over with --force")
        rows.append(row)
        good += len(line) + 1
    return rows, good


def rows_table(rows: list[dict]):
    """The rows as an Arrow table: the columns are the union of the rows' keys in first-seen
    order (a key a row lacks is null there), the types inferred per column."""
    import pyarrow as pa
    if not rows:
        return pa.table({})
    first = rows[0].keys()
    if all(r.keys() == first for r in rows):           # the usual case: one set of keys
        names = list(first)
        columns = zip(*map(operator.itemgetter(*names), rows)) if len(names) > 1 else \
            [[r[names[0]] for r in rows]]
        return pa.table(dict(zip(names, map(list, columns))))
    keys: dict = {}
    for r in rows:
        for k in r:
            keys.setdefault(k, None)
    return pa.table({c: [r.get(c) for r in rows] for c in keys})


def _as_row(d: dict) -> dict:
    """A row as it was written: an optional key that a table column gave every row (None there)
    is dropped again."""
    for k in OPTIONAL_KEYS:
        if k in d and d[k] is None:
            del d[k]
    return d


class _Segment:
    """One sorted segment of rows: a Parquet file (or the rows of the active log, in memory)."""

    def __init__(self, path: Path | None, table=None, written=None):
        import pyarrow.parquet as pq
        self.path, self._table = path, table
        if written is not None:          # just written from this table: its keys need no reading
            keys, self.schema = written.select(["point", "controller", "throw"]), written.schema
            self._starts = np.append(np.arange(0, written.num_rows, ROW_GROUP_ROWS), written.num_rows).astype(np.int64)
        elif table is None:
            try:
                f = pq.ParquetFile(path)
                keys = f.read(columns=["point", "controller", "throw"])
            except Exception as exc:  # noqa: BLE001 - pyarrow's errors: the file is damaged
                raise RunFolderError(f"{path}: not a readable row segment ({type(exc).__name__}: "
                                     f"{str(exc)[:200]}); the run folder is damaged: start it over with --force") from None
            self.schema = f.schema_arrow
            sizes = [f.metadata.row_group(i).num_rows for i in range(f.metadata.num_row_groups)]
            self._starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        else:
            keys, self.schema = table, table.schema
        self.n = keys.num_rows
        try:    # int64: the keys of _sorted_keys are products of them
            self.points = np.asarray(keys.column("point").to_numpy(zero_copy_only=False), dtype=np.int64)
            enc = keys.column("controller").combine_chunks().dictionary_encode()
            self.names = [str(x) for x in enc.dictionary.to_pylist()]       # a segment's controllers
            self.codes = np.asarray(enc.indices.to_numpy(zero_copy_only=False), dtype=np.int32)
            self.throws = np.asarray(keys.column("throw").to_numpy(zero_copy_only=False), dtype=np.int64)
        except Exception as exc:  # noqa: BLE001 - keys of another type: not this store's segment
            raise RunFolderError(f"{path}: not a readable row segment (its keys: {type(exc).__name__}: "
                                 f"{str(exc)[:200]}); the run folder is damaged: start it over with --force") from None

    def controller(self, i: int) -> str:
        return self.names[self.codes[i]]

    def read(self, lo: int, hi: int, columns=None):
        """Rows lo..hi-1 (of the sorted segment) as a table."""
        if self._table is not None:
            t = self._table.slice(lo, hi - lo)
            return t.select([c for c in columns if c in t.column_names]) if columns else t
        import pyarrow.parquet as pq
        first = int(np.searchsorted(self._starts, lo, side="right") - 1)
        last = int(np.searchsorted(self._starts, hi, side="left"))
        cols = [c for c in columns if c in self.schema.names] if columns else None
        t = pq.ParquetFile(self.path).read_row_groups(list(range(first, last)), columns=cols)
        return t.slice(lo - int(self._starts[first]), hi - lo)

    def take(self, positions, columns=None):
        if self._table is not None:
            t = self._table
        else:
            import pyarrow.parquet as pq
            cols = [c for c in columns if c in self.schema.names] if columns else None
            t = pq.read_table(self.path, columns=cols)
        return t.take(np.asarray(positions, dtype=np.int64))


def _sorted(table):
    return table.sort_by([("point", "ascending"), ("controller", "ascending"), ("throw", "ascending")])


class RowStore:
    """The rows of one run folder (layout above). The writer appends batches and compacts; the
    readers stream the rows sorted, a chunk of whole points at a time, so neither needs all rows
    in memory."""

    def __init__(self, folder: Path):
        self.dir = Path(folder)
        self._segments: list[_Segment] = []
        self._seq = 0                 # the number of the active log
        self._buffer: list[dict] = []  # the rows of the active log
        self._fd = None

    # --- opening ---------------------------------------------------------------------------------
    def create(self) -> None:
        self.dir.mkdir(exist_ok=True)
        write_text(self.dir / ROWS_FORMAT_FILE, ROWS_FORMAT + "\n")

    def scan(self) -> "RowStore":
        """Read the folder's rows: every segment (its keys), every log left by a run that did not
        close it (compacted now; a line cut short by a kill is cut off), the row files of an old run
        folder (taken over into a segment). RunFolderError naming the file for damage: a line or a
        file that is not a row, a segment that does not read, a row that is there twice."""
        d = self.dir
        if not d.is_dir():
            self.create()
            return self
        fmt = d / ROWS_FORMAT_FILE
        if fmt.is_file() and fmt.read_text(errors="replace").strip() != ROWS_FORMAT:
            raise RunFolderError(f"{d}: its rows are kept as {fmt.read_text(errors='replace').strip()[:60]!r}, which "
                                 f"this version does not read (it reads {ROWS_FORMAT!r}); resume it with the version "
                                 "that wrote it, or start over with --force")
        for f in d.glob(".*.tmp"):           # a temporary file of a write a kill cut short
            f.unlink(missing_ok=True)
        names = sorted(os.listdir(d))
        segs = {int(m.group(1)): d / n for n in names if (m := _SEG.match(n))}
        logs = {int(m.group(1)): d / n for n in names if (m := _LOG.match(n))}
        old = [d / n for n in names if n.endswith(".json")]
        self._segments = [_Segment(segs[n]) for n in sorted(segs)]
        self._seq = max([*segs, *logs, -1]) + 1
        for n in sorted(logs):
            if n in segs:                      # compacted, but the log was not removed yet
                logs[n].unlink()
                continue
            rows, good = _read_log(logs[n])
            if good < logs[n].stat().st_size:  # the cut line of a kill
                os.truncate(logs[n], good)
            if rows:
                self._write_segment(n, rows)
            logs[n].unlink()
        if old:
            self._take_over(old)
        self._check_unique()
        self.progress()                        # a row missing in a series is damage too
        _release()
        if not (d / ROWS_FORMAT_FILE).is_file():
            write_text(d / ROWS_FORMAT_FILE, ROWS_FORMAT + "\n")
        return self

    def _take_over(self, files: list[Path]) -> None:
        """An old run folder's row files (one JSON file per row) into a segment; a file whose row
        is already in a segment (the take-over was cut short) is only removed."""
        have = {(p, s.names[c], t) for s in self._segments
                for p, c, t in zip(s.points.tolist(), s.codes.tolist(), s.throws.tolist())}
        rows = []
        for f in files:
            row = _read_row(f)
            if (row["point"], row["controller"], row["throw"]) not in have:
                rows.append(row)
        if rows:
            self._write_segment(self._seq, rows)
            self._seq += 1
        for f in files:
            f.unlink()

    def _check_unique(self) -> None:
        if not self._segments:
            return
        keys, C, T, names = self._sorted_keys(self._segments)
        same = np.flatnonzero(np.diff(keys) == 0)
        if len(same):
            k = int(keys[same[0]])
            p, c, t = k // T // C, k // T % C, k % T
            where = [str(s.path) for s in self._segments if s.path is not None]
            raise RunFolderError(f"{self.dir}: the row of point {p}, {names[c]}, throw {t} is there twice "
                                 f"(in {', '.join(where[:4])}{', ...' if len(where) > 4 else ''}); the run folder "
                                 "is damaged: start it over with --force")

    def _sorted_keys(self, segments):
        """Every row's (point, controller, throw) as one sorted int64 ((point C + code) T + throw)."""
        points, codes, throws, names = self._keys(segments)
        C = max(len(names), 1)
        T = int(throws.max()) + 1 if len(throws) else 1
        keys = (points * C + codes) * T + throws
        del points, codes, throws
        keys.sort()
        return keys, C, T, names

    def _keys(self, segments=None):
        """point, controller code, throw of every row (segments in order), and the controller names."""
        segments = self._segments if segments is None else segments
        names: dict = {}
        codes = [np.array([names.setdefault(c, len(names)) for c in s.names], dtype=np.int64)[s.codes]
                 if s.n else np.zeros(0, np.int64) for s in segments]
        if not segments:
            return (np.zeros(0, np.int64),) * 3 + ([],)
        return (np.concatenate([s.points for s in segments]), np.concatenate(codes),
                np.concatenate([s.throws for s in segments]), list(names))

    # --- writing ---------------------------------------------------------------------------------
    def append(self, rows: list[dict]) -> None:
        """Append a batch of rows to the active log in one write; compact at SEGMENT_ROWS. A batch
        that cannot be written (a full disk) is taken back off the log and raises WriteError."""
        if not rows:
            return
        data = b"".join(_line(r) for r in rows)
        path = self.dir / _log_name(self._seq)
        try:
            if self._fd is None:
                self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            size = os.fstat(self._fd).st_size
            view = memoryview(data)
            try:
                while view:
                    view = view[os.write(self._fd, view):]
            except OSError:
                os.ftruncate(self._fd, size)
                raise
        except OSError as exc:
            raise write_error(path, exc) from None
        self._buffer.extend(rows)
        if len(self._buffer) >= SEGMENT_ROWS:
            self.compact()

    def compact(self) -> None:
        """The active log into a segment (renamed into place before the log is removed)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        log = self.dir / _log_name(self._seq)
        if self._buffer:
            self._write_segment(self._seq, self._buffer)
            self._buffer = []
        if log.exists():
            log.unlink()
            self._seq += 1

    def _write_segment(self, n: int, rows: list[dict]) -> None:
        import pyarrow.parquet as pq
        table = _sorted(rows_table(rows))
        path = self.dir / _seg_name(n)
        atomic_write(path, lambda f: pq.write_table(table, f, row_group_size=ROW_GROUP_ROWS, compression="zstd"))
        self._segments.append(_Segment(path, written=table))
        _release()

    def close(self) -> None:
        """Compact what the active log holds; on a failure (a full disk) the log stays, complete,
        for the next opening to compact."""
        try:
            self.compact()
        except OSError:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None

    # --- reading ---------------------------------------------------------------------------------
    def _all(self) -> list[_Segment]:
        """The segments, and the active log's rows as one more (in memory)."""
        return self._segments + ([_Segment(None, _sorted(rows_table(self._buffer)))] if self._buffer else [])

    def count(self) -> int:
        return sum(s.n for s in self._segments) + len(self._buffer)

    def schema(self, segments=None):
        """The columns of all rows: every segment's, types unified (an int column of one segment
        and a float column of another are floats), in the order of the first segment's columns,
        the optional ones (error) last."""
        import pyarrow as pa
        segments = self._all() if segments is None else segments
        if not segments:
            return pa.schema([])
        try:
            unified = pa.unify_schemas([s.schema for s in segments], promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise RunFolderError(f"{self.dir}: the segments' columns do not agree ({exc})") from None
        first = [n for n in segments[0].schema.names if n not in OPTIONAL_KEYS]
        rest = sorted(n for n in unified.names if n not in first and n not in OPTIONAL_KEYS)
        order = first + rest + [n for n in OPTIONAL_KEYS if n in unified.names]
        return pa.schema([unified.field(n) for n in order])

    def progress(self) -> dict:
        """(point, controller) -> (throws done, the last throw's index); RunFolderError if the
        throws of a series are not 0, 1, ..., n - 1 (a row missing in between)."""
        keys, C, T, names = self._sorted_keys(self._all())
        if not len(keys):
            return {}
        series, throws = keys // T, keys % T
        del keys
        starts = np.flatnonzero(np.concatenate([[True], np.diff(series) != 0]))
        ends = np.concatenate([starts[1:], [len(series)]])
        n, first, last = ends - starts, throws[starts], throws[ends - 1]
        bad = np.flatnonzero((first != 0) | (last != n - 1))
        if len(bad):
            i = int(bad[0])
            p, c = divmod(int(series[starts[i]]), C)
            raise RunFolderError(f"{self.dir}: point {p}, {names[c]} has {int(n[i])} rows but its throws run "
                                 f"from {int(first[i])} to {int(last[i])}; the run folder is damaged: start it "
                                 "over with --force")
        sp = series[starts]
        return {(p, names[c]): (k, t) for p, c, k, t in zip((sp // C).tolist(), (sp % C).tolist(), n.tolist(),
                                                               last.tolist())}

    def get(self, wanted, columns=None) -> dict:
        """The rows of the (point, controller, throw) keys in `wanted`, by key (those present)."""
        wanted = set(wanted)
        some = np.array(sorted({p for p, _, _ in wanted}), dtype=np.int64)
        out = {}
        for s in self._all():
            maybe = np.flatnonzero(np.isin(s.points, some))
            pos = [i for i in maybe.tolist() if (int(s.points[i]), s.controller(i), int(s.throws[i])) in wanted]
            if pos:
                for d in s.take(pos, columns).to_pylist():
                    out[(d["point"], d["controller"], d["throw"])] = _as_row(d)
        return out

    def tables(self, rank=(), columns=None, chunk_rows: int = CHUNK_ROWS):
        """Every row, sorted by point, then controller (in the order of `rank`, others after it
        by name), then throw, as Arrow tables of whole points and about `chunk_rows` rows, all
        with one schema (self.schema, or its `columns`)."""
        import pyarrow as pa
        import pyarrow.compute as pc
        segments = self._all()
        if not segments:
            return
        schema = self.schema(segments)
        if columns is not None:
            schema = pa.schema([schema.field(c) for c in columns if c in schema.names])
        points = np.sort(np.concatenate([s.points for s in segments]))
        cuts = [0]
        while cuts[-1] < len(points):
            nxt = min(cuts[-1] + chunk_rows, len(points))
            if nxt < len(points):                    # whole points: on to the end of this one
                nxt = int(np.searchsorted(points, points[nxt - 1], side="right"))
            cuts.append(nxt)
        ranked = pa.array(list(rank), type=pa.string())
        for a, b in zip(cuts, cuts[1:]):
            lo_p, hi_p = points[a], points[b - 1]
            pieces = []
            for s in segments:
                lo = int(np.searchsorted(s.points, lo_p, side="left"))
                hi = int(np.searchsorted(s.points, hi_p, side="right"))
                if lo < hi:
                    pieces.append(_conform(s.read(lo, hi, schema.names), schema))
            t = pa.concat_tables(pieces)
            r = pc.index_in(t.column("controller"), value_set=ranked)
            t = t.append_column("__rank", pc.fill_null(r, len(rank)))
            t = t.sort_by([("point", "ascending"), ("__rank", "ascending"), ("controller", "ascending"),
                           ("throw", "ascending")]).drop_columns(["__rank"])
            del pieces
            yield t
            del t
            _release()

    def rows(self, rank=()) -> list[dict]:
        """Every row as a dict, sorted as by tables() (for runs whose rows fit in memory)."""
        return [_as_row(d) for t in self.tables(rank) for d in t.to_pylist()]


def _release() -> None:
    """Give the memory Arrow's allocator keeps for reuse back to the system (it otherwise holds
    on to the largest chunk a reader or a compaction ever had)."""
    import pyarrow as pa
    pa.default_memory_pool().release_unused()


def _conform(table, schema):
    """`table` with the columns of `schema`, in its order and types (a missing column is null)."""
    import pyarrow as pa
    cols = []
    for field in schema:
        if field.name in table.column_names:
            col = table.column(field.name)
            cols.append(col if col.type == field.type else col.cast(field.type))
        else:
            cols.append(pa.nulls(table.num_rows, type=field.type))
    return pa.Table.from_arrays(cols, schema=schema)


def _read_row(f: Path) -> dict:
    """One row file of an old run folder; RunFolderError naming it when it is not a complete row."""
    def bad(why: str):
        return RunFolderError(f"{f} is not a complete row ({why}); the run folder is damaged: move that file "
                              "away to run its throw again with --resume, or start over with --force")
    try:
        text = f.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise bad("not UTF-8 text") from None
    except OSError as exc:
        raise RunFolderError(f"{f}: cannot be read: {exc.strerror or exc}") from None
    if not text.strip():
        raise bad("empty")
    try:
        row = json.loads(text)
    except ValueError as exc:
        raise bad(f"not valid JSON: {exc}") from None
    why = _missing(row)
    if why:
        raise bad(why)
    return row


def read_rows(folder: str | Path, rank=()) -> list[dict]:
    """Every row of a run folder, sorted (point, controller by `rank`, throw), read without its
    lock and without changing it: the segments, the complete lines of the logs, the row files of
    an old folder (for looking into a folder; a run reads its rows through RunFolder)."""
    d = Path(folder) / ROWS_DIR
    names = sorted(os.listdir(d)) if d.is_dir() else []
    segs = {m.group(1): d / n for n in names if (m := _SEG.match(n))}
    store = RowStore(d)
    store._segments = [_Segment(segs[k]) for k in sorted(segs)]
    for n in names:
        m = _LOG.match(n)
        if m and m.group(1) not in segs:
            store._buffer.extend(_read_log(d / n)[0])
        elif n.endswith(".json"):
            store._buffer.append(_read_row(d / n))
    return store.rows(rank)


def row_count(folder: str | Path) -> int:
    """How many finished throws a run folder holds, read while a run writes it (without its lock):
    the rows of its segments, the complete lines of its logs, the row files of an old folder."""
    import pyarrow.parquet as pq
    d = Path(folder) / ROWS_DIR
    try:
        names = os.listdir(d)
    except OSError:
        return 0
    segs = {m.group(1) for n in names if (m := _SEG.match(n))}
    n_rows = 0
    for name in names:
        try:
            if _SEG.match(name):
                n_rows += pq.ParquetFile(d / name).metadata.num_rows
            elif (m := _LOG.match(name)) and m.group(1) not in segs:
                n_rows += (d / name).read_bytes().count(b"\n")
            elif name.endswith(".json"):
                n_rows += 1
        except Exception:  # noqa: BLE001 - compacted or removed while counting
            continue
    return n_rows


def write_parquet_tables(tables, path: Path) -> Path | None:
    """results.parquet from a stream of Arrow tables of one schema (RowStore.tables), a row group
    each, never more than one of them in memory; None (no file) when there is no row."""
    import pyarrow.parquet as pq
    tables = iter(tables)
    first = next(tables, None)
    if first is None:
        return None

    def write(f):
        with pq.ParquetWriter(f, first.schema) as w:
            w.write_table(first)
            for t in tables:
                w.write_table(t)
    atomic_write(Path(path), write)
    return Path(path)


def write_parquet(rows: list[dict], path: Path) -> Path:
    """One row per throw; the columns are the union of the rows' keys in first-seen order (a key
    a row lacks is null there)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    columns: list[str] = []
    for r in rows:
        for k in r:
            if k not in columns:
                columns.append(k)
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    atomic_write(Path(path), lambda f: pq.write_table(table, f))
    return Path(path)


def read_parquet(path: Path) -> list[dict]:
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pylist()
