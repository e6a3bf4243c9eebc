"""Run folders made to order for the tests of the row store (cosim.store): a folder cut back to
some of its rows (as a run killed after them leaves it), an old folder (one JSON file per row)."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from cosim.store import ROWS_DIR, RowStore, read_rows


def key(row: dict) -> str:
    """The row's name in an old run folder (cosim.tasks.Series.key)."""
    return f"p{row['point']:05d}-{row['controller']}-t{row['throw']:04d}"


def keep_rows(folder: Path, keep) -> list[dict]:
    """Rewrite the folder's rows/ with only the rows for which keep(row) holds (the new layout: one
    segment). Returns the rows dropped."""
    rows = read_rows(folder)
    shutil.rmtree(Path(folder) / ROWS_DIR)
    store = RowStore(Path(folder) / ROWS_DIR)
    store.create()
    store.append([r for r in rows if keep(r)])
    store.compact()
    return [r for r in rows if not keep(r)]


def drop_last_rows(folder: Path, n: int) -> None:
    """The last n rows by name dropped (the rows of an old folder's last n files)."""
    names = sorted(key(r) for r in read_rows(folder))
    gone = set(names[-n:])
    keep_rows(folder, lambda r: key(r) not in gone)


def to_old_layout(folder: Path) -> list[Path]:
    """The folder's rows as an old run folder keeps them: rows/<key>.json, one per row."""
    rows = read_rows(folder)
    d = Path(folder) / ROWS_DIR
    shutil.rmtree(d)
    d.mkdir()
    paths = []
    for r in rows:
        p = d / f"{key(r)}.json"
        p.write_text(json.dumps(r, allow_nan=True) + "\n")
        paths.append(p)
    return paths
