"""The run folder: results that lose nothing, written throw by throw, locked against a second run, marked
complete or incomplete, resumable.

Layout of a run folder (an experiment's or a campaign's):

    settings.toml      the complete settings (written before the first throw; a resumed run must
                       have the same)
    run.json           {"status": "running" | "interrupted" | "failed" | "complete", ...}: anything
                       but "complete" means the results are a part of the run
    rows/              one JSON file per finished throw (written atomically as it finishes)
    traces/            one trace CSV (+ units) per throw, when traces are kept
    .lock              present while a process writes the folder (its pid and host)

Every file is written to a temporary name in its folder and renamed into place, so a file is
either complete or absent. `RunFolder.open` checks the folder before any throw: it must be a
writable directory, empty unless `resume` or `force`, and not locked by a live process.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import time
from pathlib import Path

from cosim.files import atomic_write, write_text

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


def same_settings(a: str, b: str) -> bool:
    """Two settings files describe the same run: equal tables, apart from comments, layout and the
    output folder itself (which may be spelt differently)."""
    import tomllib
    try:
        ta, tb = tomllib.loads(a), tomllib.loads(b)
    except tomllib.TOMLDecodeError:
        return False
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

    # --- opening -----------------------------------------------------------------------------------
    def open(self, settings_toml: str) -> "RunFolder":
        """Check and lock the folder, then write the settings (or, resuming, compare them)."""
        if self.resume and self.force:
            raise RunFolderError("--resume and --force exclude each other: resume a run, or start it over")
        p = self.path
        if p.exists() and not p.is_dir():
            raise RunFolderError(f"--out {p} is a file, not a folder; choose a folder")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFolderError(f"--out {p}: cannot create the folder: {exc.strerror or exc}") from None
        self._lock()
        try:
            self._check_contents(settings_toml)
            if self.force:
                self._clear()
            (p / ROWS_DIR).mkdir(exist_ok=True)
            if not self.resume or not (p / self.settings_name).exists():
                write_text(p / self.settings_name, settings_toml)
            self.set_status("running")
        except BaseException:
            self.close()
            raise
        return self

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
        write_text(self.path / STATUS_FILE, json.dumps({"status": status, **info}, indent=1) + "\n")

    def rows(self) -> dict[str, dict]:
        """The finished throws' rows by key."""
        out = {}
        for f in sorted((self.path / ROWS_DIR).glob("*.json")):
            out[f.stem] = json.loads(f.read_text())
        return out

    def write_row(self, key: str, row: dict) -> None:
        write_text(self.path / ROWS_DIR / f"{key}.json", json.dumps(row, allow_nan=True) + "\n")

    def file(self, name: str) -> Path:
        return self.path / name

    def close(self) -> None:
        if self._locked:
            (self.path / LOCK_FILE).unlink(missing_ok=True)
            self._locked = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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
