"""A study's folder: what is kept, and how it is read back.

::

    OUT/study.json              the study file (text and SHA-256), zerog's version, the seed, the plan's
                                size, the chunk size and the columns; written first
    OUT/chunks/chunk-NNNNNN.parquet   one per completed chunk of scenarios, each written atomically
    OUT/chunks/ledger.jsonl     one line per chunk written: the study's SHA-256, the file's name, its first
                                and last id, row count, schema (column name and Arrow type) and SHA-256
    OUT/results.parquet         at the end: one row per scenario, sorted by id
    OUT/results.csv             the same table as CSV
    OUT/summary.json            the analysis (:mod:`zerog.study.analysis`); written last

Every file is written to a temporary name and renamed into place
(:func:`zerog.report.files.write_bytes`), so a file is whole or absent: a
study stopped at any moment keeps every completed chunk, and ``--resume``
runs only the chunks that have no file. A chunk file is used only if the
ledger lists it for this study with the same SHA-256, ids, row count and
schema (:func:`check_chunk`); any other is recomputed (a file edited, replaced,
appended to, or copied in from another study). The ledger is appended to
after the chunk's file is in place, and a line cut short by a kill is
ignored: the worst a kill does is one chunk recomputed.
"""

from __future__ import annotations

import io
import json
import re

import numpy as np
from dataclasses import dataclass
from pathlib import Path
import hashlib
import os

from ..errors import ArgumentError, StudyError
from ..safeio import read_regular
from ..report.files import write_bytes
from ..report.outdir import write_run
from .objectives import OBJECTIVES
from ..tables import html_summary, html_table

__all__ = ["chunk_path", "write_chunk", "adopt_chunk", "read_chunks", "write_results", "results_outputs", "OUTPUT_PATTERNS",
           "done_chunks", "read_record", "LEDGER", "read_ledger", "check_chunk", "has_chunk_files", "StudyResults",
           "read_results"]

#: Name patterns of what a study puts in its folder (a file zerog did not write matching one is refused before the
#: study runs: :func:`zerog.report.outdir.claim`); ``chunks`` is a folder of zerog's manifest, its files are
#: vouched for by the ledger.
OUTPUT_PATTERNS = ("study.json", "results.parquet", "results.csv", "summary.json", "*.png", "chunks")

#: the chunk ledger's path inside a study folder
LEDGER = "chunks/ledger.jsonl"


def chunk_path(out: Path, k: int, prefix: str = "chunk") -> Path:
    return Path(out) / "chunks" / f"{prefix}-{k:06d}.parquet"


def _table(cols: dict):
    import pyarrow as pa

    return pa.table(cols)


def _schema(table) -> list[list[str]]:
    return [[f.name, str(f.type)] for f in table.schema]


def write_chunk(out: Path, k: int, cols: dict, prefix: str = "chunk", study_sha256: str | None = None) -> Path:
    """Write one chunk's rows (a dict of columns, ``id`` consecutive) as Parquet, atomically; with
    ``study_sha256``, then record it in the ledger (ids, rows, schema, SHA-256)."""
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    t = _table(cols)
    pq.write_table(t, buf)
    data = buf.getvalue()
    p = chunk_path(out, k, prefix)
    p.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(p, data)
    if study_sha256 is not None:
        _append_ledger(out, _ledger_entry(study_sha256, p.name, t, data))
    return p


def _ledger_entry(study_sha256: str, name: str, table, data: bytes) -> dict:
    ids = [int(i) for i in table.column("id").to_pylist()]
    return {"study": study_sha256, "file": name, "ids": [ids[0], ids[-1]] if ids else [], "rows": table.num_rows,
            "schema": _schema(table), "sha256": hashlib.sha256(data).hexdigest()}


def adopt_chunk(out: Path, path: Path, study_sha256: str, ids: np.ndarray, values: dict[str, np.ndarray],
                columns) -> str | None:
    """A chunk file of a study folder written before the ledger existed: checked as far as study.json and the
    plan allow (a readable regular Parquet file; its ids the plan's ``ids`` for this chunk, once each, in order;
    the ``columns`` the study makes; each parameter column equal to the plan's ``values``), then recorded in the
    ledger as if just written. Returns why it is not used (None: adopted). Its objective values cannot be
    checked: nothing recorded them."""
    import pyarrow.parquet as pq

    try:
        data = read_regular(path, max_bytes=1 << 34, error=StudyError, expected="a chunk file")
    except StudyError as e:
        return str(e).split(": ", 1)[-1]
    try:
        t = pq.read_table(io.BytesIO(data))
    except Exception as e:  # noqa: BLE001 - any unreadable Parquet is a chunk to recompute
        return f"is not readable Parquet ({e})"
    if "id" not in t.column_names or t.column("id").to_pylist() != [int(i) for i in ids]:
        return f"its ids are not the plan's ids {int(ids[0])}..{int(ids[-1])} for this chunk"
    missing = [c for c in list(values) + list(columns) if c not in t.column_names]
    if missing:
        return f"it lacks the column(s) {missing[:5]} the study makes"
    for name, want in values.items():
        got = np.asarray(t.column(name).to_pylist(), dtype=float)
        if got.shape != np.shape(want) or not np.array_equal(got, np.asarray(want, dtype=float)):
            return f"its parameter column {name!r} is not the plan's values for these ids"
    _append_ledger(out, _ledger_entry(study_sha256, path.name, t, data))
    return None


def _append_ledger(out: Path, entry: dict) -> None:
    line = (json.dumps(entry, separators=(",", ":")) + "\n").encode("utf-8")
    fd = os.open(Path(out) / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    try:
        os.write(fd, line)
        os.fsync(fd)
    finally:
        os.close(fd)


def read_ledger(out: Path, study_sha256: str) -> dict[str, dict]:
    """The ledger's entries of this study, by chunk file name (the last line for a name wins; lines of another
    study, or cut short, are ignored)."""
    p = Path(out) / LEDGER
    found: dict[str, dict] = {}
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return found
    for line in text.splitlines():
        try:
            e = json.loads(line)
        except ValueError:
            continue
        if isinstance(e, dict) and e.get("study") == study_sha256 and isinstance(e.get("file"), str):
            found[e["file"]] = e
    return found


def check_chunk(path: Path, entry: dict | None, first: int, last: int) -> str | None:
    """Why the chunk file at ``path`` cannot be used for ids ``first..last``; None if it can.

    ``entry`` is its ledger line (:func:`read_ledger`). The file must have the SHA-256 recorded, and the record
    the ids expected; the file's own ids, row count and schema are read back as well.
    """
    import pyarrow.parquet as pq

    if entry is None:
        return "not in the study's ledger (not written by this study)"
    if entry.get("ids") != [first, last] or entry.get("rows") != last - first + 1:
        return f"the ledger records ids {entry.get('ids')}, expected [{first}, {last}]"
    try:  # only a regular file (a FIFO would block)
        data = read_regular(path, max_bytes=1 << 34, error=StudyError, expected="a chunk file")
    except StudyError as e:
        return str(e).split(": ", 1)[-1]
    if hashlib.sha256(data).hexdigest() != entry.get("sha256"):
        return "its content changed since it was written (SHA-256 differs from the ledger's)"
    try:
        t = pq.read_table(io.BytesIO(data))
    except Exception as e:  # noqa: BLE001 - any unreadable Parquet is a chunk to recompute
        return f"is not readable Parquet ({e})"
    if _schema(t) != entry.get("schema") or t.num_rows != entry["rows"] or \
            t.column("id").to_pylist() != list(range(first, last + 1)):
        return "its rows or columns differ from the ledger's"
    return None


def has_chunk_files(out: Path) -> bool:
    """Whether the folder holds any chunk file or a ledger."""
    d = Path(out) / "chunks"
    return d.is_dir() and (any(d.glob("*.parquet")) or (Path(out) / LEDGER).exists())


def done_chunks(out: Path, prefix: str = "chunk") -> set[int]:
    d = Path(out) / "chunks"
    if not d.is_dir():
        return set()
    return {int(p.stem.split("-")[-1]) for p in d.glob(f"{prefix}-*.parquet")}


def read_chunks(out: Path, prefixes=("chunk",), files=None):
    """Every chunk file's rows (or those of the chunk ``files`` given) as one pyarrow Table sorted by id (None if
    there are none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if files is None:
        files = sorted(p for pre in prefixes for p in (Path(out) / "chunks").glob(f"{pre}-*.parquet"))
    if not files:
        return None
    t = pa.concat_tables([pq.read_table(p) for p in files])
    return t.sort_by("id")


def results_outputs(table) -> list[tuple[str, bytes]]:
    """results.parquet and results.csv as (name, bytes)."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf)
    cbuf = io.BytesIO()
    pcsv.write_csv(table, cbuf)
    return [("results.parquet", buf.getvalue()), ("results.csv", cbuf.getvalue())]


def write_results(out: Path, table) -> list[Path]:
    """results.parquet and results.csv, each atomically, added to zerog's manifest in ``out``
    (:func:`zerog.report.outdir.write_run`; a file there zerog did not write is refused, not replaced)."""
    return write_run(out, results_outputs(table), whole=False)


def read_record(out: Path) -> dict | None:
    p = Path(out) / "study.json"
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


_PER = re.compile(r"^(?P<name>.+)_(?P<kind>j|link)(?P<k>\d+)$")


@dataclass(frozen=True, eq=False)
class StudyResults:
    """A study's folder read back: its table (one row per scenario), its summary and its record.

    ``table``: the pyarrow Table of results.parquet (columns as in results.csv: ``id``, every varied
    parameter named as its key in the study file's units, every objective per joint ``NAME_j1``… or per
    cable ``NAME_link2``… (the link it holds, 1-based; a servo objective ``NAME_rotation`` and
    ``NAME_link2``…), ``status``, ``integration_error_est``, ``engine_dt_s``, ``wall_time_s``, ``engine``,
    ``origin``); ``summary``: summary.json (derived requirement, percentiles, Sobol indices) or None;
    ``record``: study.json.

    >>> StudyResults.__name__
    'StudyResults'
    """

    out: Path
    table: object
    summary: dict | None
    record: dict | None

    @classmethod
    def read(cls, out) -> "StudyResults":
        """Read the folder a study wrote (:func:`zerog.study.run`); raises StudyError where there is no table."""
        import pyarrow.parquet as pq

        out = Path(out)
        p = out / "results.parquet"
        if not p.is_file():
            raise StudyError(f"{out}: no results.parquet; expected the folder of a finished study (zerog study NAME "
                             "--out DIR)", file=str(out))
        summ = None
        if (out / "summary.json").is_file():
            summ = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        return cls(out, pq.read_table(p), summ, read_record(out))

    @property
    def parameters(self) -> list[str]:
        """The varied parameters' names (the study file's keys)."""
        rec = self.record or {}
        names = (self.summary or {}).get("parameters") or rec.get("parameters") or []
        return [x if isinstance(x, str) else x.get("name") for x in names]

    def to_dataframe(self, form: str = "wide"):
        """The table as a pandas DataFrame indexed by ``id``, the columns of results.csv (``form="wide"``), or tidy
        (``form="long"``): one row per scenario and objective value, with columns ``id``, every parameter,
        ``objective``, ``joint``, ``cable``, ``servo``, ``unit``, ``column``, ``value``."""
        import pandas as pd

        df = self.table.to_pandas().set_index("id")
        if form == "wide":
            return df
        if form != "long":
            raise ArgumentError(f"form = {form!r}; expected 'wide' or 'long'")
        params = [p for p in self.parameters if p in df.columns]
        rows = []
        for c in df.columns:
            obj, joint, cable, servo = _objective_of(c)
            if obj is None:
                continue
            rows.append(pd.DataFrame({"id": df.index, **{p: df[p].to_numpy() for p in params}, "objective": obj,
                                      "joint": pd.array([joint] * len(df), dtype="Int64"),
                                      "cable": pd.array([cable] * len(df), dtype="Int64"), "servo": servo,
                                      "unit": OBJECTIVES[obj][1], "column": c, "value": df[c].to_numpy(float)}))
        return pd.concat(rows, ignore_index=True)

    def to_xarray(self):
        """The table as an xarray Dataset over ``scenario`` (the ids), ``joint`` and ``cable``: one variable per
        objective, the parameters, ``status`` and the engine's columns as variables over ``scenario``; units as
        attributes (``1`` for a fraction)."""
        import xarray as xr

        df = self.to_dataframe()
        ids = df.index.to_numpy()
        per: dict[str, dict] = {}
        plain = {}
        for c in df.columns:
            obj, joint, cable, servo = _objective_of(c)
            if obj is None:
                plain[c] = (("scenario",), df[c].to_numpy())
                continue
            e = per.setdefault(obj, {})
            e[joint if joint is not None else cable if cable is not None else servo] = df[c].to_numpy(float)
        data = dict(plain)
        coords: dict = {"scenario": ("scenario", ids, {"long_name": "scenario id"})}
        for obj, cells in per.items():
            kind = OBJECTIVES[obj][0]
            keys = list(cells)
            if kind == "scenario":
                data[obj] = (("scenario",), cells[None], {"units": OBJECTIVES[obj][1]})
                continue
            dim = {"joint": "joint", "cable": "cable", "servo": "servo"}[kind]
            if dim in coords and list(coords[dim][1]) != keys:
                keys = list(coords[dim][1])
            coords.setdefault(dim, (dim, np.array(keys, dtype=object if dim == "servo" else int)))
            data[obj] = (("scenario", dim), np.stack([cells[k] for k in keys], axis=1), {"units": OBJECTIVES[obj][1]})
        return xr.Dataset(data, coords=coords, attrs={"study": (self.summary or {}).get("study", ""),
                                                      "folder": str(self.out)})

    def _repr_html_(self) -> str:
        s = self.summary or {}
        lines = [f"study {s.get('study', self.out.name)}: plan {s.get('plan', '?')}, "
                 f"{self.table.num_rows} scenarios over {', '.join(self.parameters) or 'no parameter'}"]
        sc = s.get("scenarios")
        if sc:
            lines.append(f"{sc['ok']} ok, {sc['failed']} failed")
        if "admissible" in s:
            a = s["admissible"]
            lines.append(f"{a['scenarios']} of {a['of']} scenarios meet {' and '.join(a['requirements'])}")
        tables = []
        req = s.get("requirement")
        if req:
            rows = [[k, *(v.get(x, "") for x in ("threshold", "admissible", "threshold_bisection", "note"))]
                    for k, v in req.get("parameters", {}).items()]
            if rows:
                tables.append(html_table(rows, ["parameter", "threshold (grid)", "admissible", "threshold (bisection)",
                                                "note"],
                                         caption="derived requirement"))
        objs = s.get("objectives", {})
        if objs:
            keys = sorted({k for e in objs.values() for k in e})
            tables.append(html_table([[c, *(e.get(k, "") for k in keys)] for c, e in objs.items()],
                                     ["objective", *keys], caption="objectives over the scenarios"))
        return html_summary("zerog StudyResults", lines, tables)


def _objective_of(column: str):
    """(objective, joint, cable, servo) of a results column; objective None for a column that is no objective."""
    if column in OBJECTIVES:
        return column, None, None, None
    if column.endswith("_rotation") and column[:-len("_rotation")] in OBJECTIVES:
        return column[:-len("_rotation")], None, None, "rotation"
    m = _PER.match(column)
    if m is None or m["name"] not in OBJECTIVES:
        return None, None, None, None
    kind = OBJECTIVES[m["name"]][0]
    k = int(m["k"])
    if kind == "joint":
        return m["name"], k, None, None
    if kind == "cable":
        return m["name"], None, k, None
    return m["name"], None, None, f"link{k}"


def read_results(out) -> StudyResults:
    """A finished study's folder as a :class:`StudyResults` (its table, summary.json and study.json)."""
    return StudyResults.read(out)
