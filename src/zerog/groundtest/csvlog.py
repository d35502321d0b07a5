"""Test logs as CSV text (:func:`read_csv`, pyarrow's parser with a line-by-line fallback that names the
row; ISO 8601 time stamps) and :func:`write_csv`. The checks are :mod:`zerog.groundtest.logcore`'s."""

from __future__ import annotations

import csv
import datetime as _dt
import re

import numpy as np

from ..errors import LogError
from ..safeio import read_regular
from .logcore import LIMITS, TIME_UNITS, ColumnMap, Log, _assemble, _start


# ---------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------


def read_csv(path, *, arm=None, n: int | None = None, columns: ColumnMap | str | None = None,
             rate_hz: float | None = None, max_gap: float = 5.0, max_nan_run: int = 3) -> Log:
    """Read a CSV log (header row first; ``#`` lines are comments; delimiter , ; or tab).

    Only a regular file of at most ``LIMITS["log_bytes"]`` with at most ``LIMITS["log_samples"]`` data rows is
    read (both refused before any number is parsed). The numbers are parsed by pyarrow's CSV reader; a cell it
    cannot take is looked up row by row for the message. The time column holds numbers (in the map's unit) or
    ISO 8601 time stamps (``2024-05-01T12:00:00.125Z``), which become seconds since the first.
    """
    p, file, cmap = _start(path, columns, arm, n, rate_hz)
    raw = read_regular(p, max_bytes=LIMITS["log_bytes"], error=LogError, expected="a CSV log file")
    try:
        raw.decode("utf-8-sig")  # checked whole; the text itself is made only where lines are needed
    except UnicodeDecodeError as e:
        raise LogError(f"{file}: byte {e.start}: not UTF-8 text; expected a CSV file", file=file) from None
    body = raw[3:] if raw.startswith(b"\xef\xbb\xbf") else raw
    del raw
    whole = body

    def all_lines():
        return [(i, ln) for i, ln in enumerate(whole.decode("utf-8").splitlines(), 1)
                if ln.strip() and not ln.lstrip().startswith("#")]

    if (not body or body[:1] in (b"\n", b" ", b"\t") or b"#" in body or b"\r" in body or b"\n\n" in body
            or b"\n " in body or b"\n\t" in body):
        lines = all_lines()  # comments or blank lines: each row's line number from the list
        if not lines:
            raise LogError(f"{file}: no header row; expected a CSV file with columns such as {cmap.time[0]}, "
                           f"{cmap.q[0][0]}, {cmap.tau[0][0]}", file=file)
        head_line, head_text = lines[0]
        first_text = lines[1][1] if len(lines) > 1 else ""
        row_lines = np.array([ln for ln, _ in lines[1:]], dtype=np.int64)
        body = "\n".join(ln for _, ln in lines).encode("utf-8")
    else:  # the common case: a header and one row a line; row k is line k + 1, no list of lines is made
        lines = None
        end = body.find(b"\n")
        head_line, head_text = 1, body[: end if end >= 0 else len(body)].decode("utf-8")
        nrows = body.count(b"\n") - (1 if body.endswith(b"\n") else 0) if end >= 0 else 0
        end2 = body.find(b"\n", end + 1) if end >= 0 else -1
        first_text = body[end + 1: end2 if end2 >= 0 else len(body)].decode("utf-8") if end >= 0 else ""
        row_lines = np.arange(2, nrows + 2, dtype=np.int64)
    if row_lines.size > LIMITS["log_samples"]:
        raise LogError(f"{file}: {row_lines.size} data rows; expected at most {LIMITS['log_samples']} (split the log)",
                       file=file)
    try:
        dialect = csv.Sniffer().sniff(head_text, delimiters=",;\t")
    except csv.Error:
        dialect = csv.excel
    header = [h.strip() for h in next(csv.reader([head_text], dialect))]
    idx = {h: k for k, h in enumerate(header)}
    need = [cmap.time[0]] + [c for c, _ in cmap.q] + [c for c, _ in cmap.tau]
    missing = [c for c in need if c not in idx]
    if missing:
        what = []
        for c in missing:
            if c == cmap.time[0]:
                what.append(f"{c!r} (time)")
            else:
                k = [x for x, _ in cmap.q].index(c) + 1 if c in [x for x, _ in cmap.q] else None
                what.append(f"{c!r} (joint {k}'s angle)" if k else
                            f"{c!r} (joint {[x for x, _ in cmap.tau].index(c) + 1}'s torque)")
        raise LogError(f"{file}:{head_line}: missing column(s) {', '.join(what)}; the header has {header}. "
                       f"Expected the default columns t_s, q<k>_rad, tau<k>_Nm or a column map saying which is which",
                       file=file, channel=missing[0], row=head_line)
    if row_lines.size < 2:
        raise LogError(f"{file}: {row_lines.size} data row(s); expected at least 2", file=file)
    unique = [c for c in dict.fromkeys(need)]
    cols = _csv_columns(file, body, first_text, row_lines, lambda: lines or all_lines(), header, idx, unique,
                        dialect)
    del body, whole
    notes: list[str] = []
    tcol = cmap.time[0]
    tv = cols[tcol]
    time_unit: str | None = cmap.time[1]
    if tv.dtype.kind == "M":  # ISO 8601 stamps
        ts = (tv - tv[0]) / np.timedelta64(1, "ns") * 1e-9
        notes.append(f"{tcol}: ISO 8601 time stamps converted to s since the first ({np.datetime_as_string(tv[0])})"
                     + (f"; the map's unit {cmap.time[1]!r} does not apply to stamps" if cmap.time[1] != "s" else ""))
        time_unit = None
    else:
        ts = tv * TIME_UNITS[cmap.time[1]]
        if cmap.time[1] != "s":
            notes.append(f"{tcol}: time converted from {cmap.time[1]} to s")
    chans = [(c, ts, cols[c], row_lines) for c in need[1:]]
    return _assemble(file, "csv", chans, cmap, arm, rate_hz=rate_hz, max_gap=max_gap, max_nan_run=max_nan_run,
                     notes=notes, time=(tcol, time_unit))


_NULLS = ["", "nan", "NaN", "NAN", "na", "NA", "Na", "null", "NULL", "Null"]


def _csv_columns(file: str, body: bytes, first_text: str, row_lines, get_lines, header, idx, need, dialect) -> dict:
    """The columns ``need`` of the CSV ``body`` (header line first, then one row a line) as float arrays (NaN for an
    empty or NA cell; the time column as datetime64[ns] if it holds ISO 8601 stamps). pyarrow parses; a cell it
    cannot take is found row by row (:func:`_csv_columns_slow` over ``get_lines()``: (line number, text), header
    first), which gives the message or the numbers. ``row_lines``: each row's line in the file."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    if len(set(header)) != len(header):
        return _csv_columns_slow(file, get_lines(), idx, need, dialect, row_lines)
    tcol = need[0]
    first = next(csv.reader([first_text], dialect))
    t0 = first[idx[tcol]].strip() if idx[tcol] < len(first) else ""
    stamps = _is_stamp(t0)
    types = {c: pa.float64() for c in need}
    if stamps:
        types[tcol] = pa.string()
    try:
        tab = pacsv.read_csv(
            pa.BufferReader(body),
            read_options=pacsv.ReadOptions(column_names=header, skip_rows=1, block_size=1 << 24),
            parse_options=pacsv.ParseOptions(delimiter=dialect.delimiter, quote_char=dialect.quotechar or False),
            convert_options=pacsv.ConvertOptions(column_types=types, include_columns=list(need), null_values=_NULLS,
                                                 strings_can_be_null=True))
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return _csv_columns_slow(file, get_lines(), idx, need, dialect, row_lines)
    if tab.num_rows != row_lines.size:
        return _csv_columns_slow(file, get_lines(), idx, need, dialect, row_lines)
    out = {}
    for c in need:
        if c == tcol and stamps:
            out[c] = _stamps(file, tab.column(c).to_pylist(), c, row_lines)
        else:
            chunks = [_float_chunk(ch) for ch in tab.column(c).chunks]
            out[c] = np.concatenate(chunks) if chunks else np.zeros(0)
    return out


def _float_chunk(ch) -> np.ndarray:
    """A pyarrow float64 array as numpy, a null as NaN: read from its buffers (Arrow's columnar layout: a validity
    bitmap, least significant bit first, and the values), which imports nothing more (to_numpy would load pandas)."""
    validity, data = ch.buffers()[:2]
    v = np.frombuffer(data, dtype=np.float64, count=len(ch) + ch.offset)[ch.offset:].copy()
    if ch.null_count:
        bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")[ch.offset:ch.offset + len(ch)]
        v[bits == 0] = np.nan
    return v


def _csv_columns_slow(file: str, lines, idx, need, dialect, row_lines) -> dict:
    """:func:`_csv_columns` cell by cell with the csv module: a short row's missing cells are empty; a cell that is
    no number is a LogError naming its line and column."""
    rows = list(csv.reader([ln for _, ln in lines[1:]], dialect))
    tcol = need[0]
    first = rows[0][idx[tcol]].strip() if idx[tcol] < len(rows[0]) else ""
    stamps = _is_stamp(first)
    out = {}
    for c in need:
        k = idx[c]
        cells = [row[k].strip() if k < len(row) else "" for row in rows]
        if c == tcol and stamps:
            out[c] = _stamps(file, cells, c, row_lines)
            continue
        v = np.full(len(cells), np.nan)
        for r, cell in enumerate(cells):
            if cell == "" or cell.lower() in ("nan", "na", "null"):
                continue
            try:
                v[r] = float(cell)
            except ValueError:
                line = lines[r + 1][0]
                raise LogError(f"{file}:{line}: column {c!r} = {cell!r}; expected a number",
                               file=file, channel=c, row=line) from None
        out[c] = v
    return out


_STAMP = re.compile(r"\d{4}-\d\d-\d\d[T ]\d\d:\d\d(:\d\d(\.\d+)?)?(Z|[+-]\d\d:?\d\d)?")


def _is_stamp(cell: str) -> bool:
    return bool(_STAMP.fullmatch(cell.strip()))


def _stamps(file: str, cells, col: str, row_lines) -> np.ndarray:
    """ISO 8601 time stamps (all with a UTC offset or all without) as datetime64[ns] (UTC where an offset is given)."""
    out = np.empty(len(cells), dtype="datetime64[ns]")
    aware = None
    epoch = {False: _dt.datetime(1970, 1, 1), True: _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)}
    for r, cell in enumerate(cells):
        line = int(row_lines[r])
        try:
            d = _dt.datetime.fromisoformat(cell.strip()) if cell is not None else None
        except ValueError:
            d = None
        if d is None:
            raise LogError(f"{file}:{line}: column {col!r} = {cell!r}; expected an ISO 8601 time stamp like the first "
                           "row's (2024-05-01T12:00:00.125Z)", file=file, channel=col, row=line)
        a = d.tzinfo is not None
        if aware is None:
            aware = a
        elif a != aware:
            raise LogError(f"{file}:{line}: column {col!r} = {cell!r}: a time stamp {'with' if a else 'without'} a UTC "
                           f"offset among stamps {'without' if a else 'with'} one; expected all of one kind",
                           file=file, channel=col, row=line)
        delta = d - epoch[a]
        out[r] = np.datetime64(delta.days * 86400 * 10**6 + delta.seconds * 10**6 + delta.microseconds, "us")
    return out


def write_csv(path, t, q, tau, *, header_note: str = "") -> None:
    """Write a log in the default columns (``t_s``, ``q<k>_rad``, ``tau<k>_Nm``) with the csv module."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    tau = np.asarray(tau, float)
    n = q.shape[1]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        if header_note:
            for ln in header_note.splitlines():
                fh.write(f"# {ln}\n")
        w = csv.writer(fh)
        w.writerow(["t_s"] + [f"q{k}_rad" for k in range(1, n + 1)] + [f"tau{k}_Nm" for k in range(1, n + 1)])
        for i in range(t.size):
            w.writerow([repr(float(t[i]))] + [repr(float(x)) for x in q[i]] + [repr(float(x)) for x in tau[i]])
