"""Files that are either complete or absent: every file cosim writes (traces, rows, tables,
figures, settings, FMUs' digests) goes through `atomic_write` (a temporary file in the same
folder, renamed into place)."""
from __future__ import annotations

import os
from pathlib import Path


def atomic_write(path: Path, write) -> None:
    """Write a file so that it is either complete or absent: `write(f)` fills a temporary file in
    the same folder (binary mode), which is then renamed over `path`; the temporary file is removed
    on every failure."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path, text: str) -> None:
    atomic_write(Path(path), lambda f: f.write(text.encode()))
