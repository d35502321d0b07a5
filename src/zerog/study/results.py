"""A study's folder: what is kept, and how it is read back.

::

    OUT/study.json              the study file (text and SHA-256), zerog's version, the seed, the plan's
                                size, the chunk size and the columns; written first
    OUT/chunks/chunk-NNNNNN.parquet   one per completed chunk of scenarios, each written atomically
    OUT/results.parquet         at the end: one row per scenario, sorted by id
    OUT/results.csv             the same table as CSV
    OUT/summary.json            the analysis (:mod:`zerog.study.analysis`); written last

Every file is written to a temporary name and renamed into place
(:func:`zerog.report.files.write_bytes`), so a file is whole or absent: a
study stopped at any moment keeps every completed chunk, and ``--resume``
runs only the chunks that have no file.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

__all__ = ["chunk_path", "write_chunk", "read_chunks", "write_results", "done_chunks", "read_record"]


def chunk_path(out: Path, k: int, prefix: str = "chunk") -> Path:
    return Path(out) / "chunks" / f"{prefix}-{k:06d}.parquet"


def _table(cols: dict):
    import pyarrow as pa

    return pa.table(cols)


def write_chunk(out: Path, k: int, cols: dict, prefix: str = "chunk") -> Path:
    """Write one chunk's rows (a dict of columns) as Parquet, atomically."""
    import pyarrow.parquet as pq

    from ..report.files import write_bytes

    buf = io.BytesIO()
    pq.write_table(_table(cols), buf)
    p = chunk_path(out, k, prefix)
    p.parent.mkdir(parents=True, exist_ok=True)
    return write_bytes(p, buf.getvalue())


def done_chunks(out: Path, prefix: str = "chunk") -> set[int]:
    d = Path(out) / "chunks"
    if not d.is_dir():
        return set()
    return {int(p.stem.split("-")[-1]) for p in d.glob(f"{prefix}-*.parquet")}


def read_chunks(out: Path, prefixes=("chunk",)):
    """Every chunk file's rows as one pyarrow Table sorted by id (None if there are none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted(p for pre in prefixes for p in (Path(out) / "chunks").glob(f"{pre}-*.parquet"))
    if not files:
        return None
    t = pa.concat_tables([pq.read_table(p) for p in files])
    return t.sort_by("id")


def write_results(out: Path, table) -> list[Path]:
    """results.parquet and results.csv, atomically."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    from ..report.files import write_bytes

    buf = io.BytesIO()
    pq.write_table(table, buf)
    p1 = write_bytes(Path(out) / "results.parquet", buf.getvalue())
    cbuf = io.BytesIO()
    pcsv.write_csv(table, cbuf)
    p2 = write_bytes(Path(out) / "results.csv", cbuf.getvalue())
    return [p1, p2]


def read_record(out: Path) -> dict | None:
    p = Path(out) / "study.json"
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
