"""Files that are either complete or absent: every file cosim writes (traces, rows, tables,
figures, settings, FMUs' digests) goes through `atomic_write` (a temporary file in the same
folder, renamed into place)."""
from __future__ import annotations

import errno
import os
from pathlib import Path


class WriteError(OSError):
    """A file could not be written (a full disk, no permission, ...): the message names the file."""

    def __str__(self) -> str:
        return f"cannot write {self.filename}: {self.strerror}" + (
            " (the disk is full: free some space)" if self.errno == errno.ENOSPC else "")


def write_error(path: Path, exc: OSError) -> WriteError:
    """The OSError of writing `path` as a WriteError whose message names the file and the cause."""
    if isinstance(exc, WriteError):
        return exc
    return WriteError(exc.errno, exc.strerror or str(exc), str(path))


def atomic_write(path: Path, write) -> None:
    """Write a file so that it is either complete or absent: `write(f)` fills a temporary file in
    the same folder (binary mode), which is then renamed over `path`; the temporary file is removed
    on every failure. An OSError (a full disk, ...) comes out as a WriteError naming `path`."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        try:
            tmp.unlink()
        except OSError:
            pass


def write_text(path: Path, text: str) -> None:
    atomic_write(Path(path), lambda f: f.write(text.encode()))
