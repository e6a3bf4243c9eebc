"""Rows of finished throws as one Parquet table (pyarrow), written atomically."""
from __future__ import annotations

from pathlib import Path


def write_parquet(rows: list[dict], path: Path) -> Path:
    """One row per throw; the columns are the union of the rows' keys in first-seen order (a key
    a row lacks is null there)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from cosim.master import atomic_write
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
