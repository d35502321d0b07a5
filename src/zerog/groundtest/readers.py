"""Measured test logs in: CSV, LabVIEW TDMS (npTDMS), ROS 2 bags (rosbags; sqlite3 and MCAP storage).

Every reader returns one :class:`Log`: joint angles ``q`` and joint torques
``tau`` on one uniform time base, in SI units (rad or m, N·m or N, s), with
the notes of everything that was done to the data on the way (unit
conversions, resampling, interpolated NaNs, dropped duplicate stamps).
What cannot be repaired without inventing data is a :class:`~zerog.errors.LogError`
that names the file, the channel and the row.

Channels
--------
By default a log for an n-joint arm has the channels ``t_s`` (time, s),
``q<k>_rad`` (joint k's angle, rad; a prismatic joint's value in m) and
``tau<k>_Nm`` (joint k's torque, N·m; a prismatic joint's force in N),
k = 1..n. Anything else is told by a :class:`ColumnMap`, written as text
``"t=time[ms], q1=enc_a[deg], tau1=trq_a[N*m]"`` (on the command line or in a
file), which says which channel is which joint's angle or torque, in which
unit, and which channel is the time. For a ROS 2 bag the names are the joint
names of ``sensor_msgs/msg/JointState`` (position → q, effort → τ; the time
is each message's header stamp) and the default is the joints in the order of
the first message.

Checks (in this order, per channel)
-----------------------------------
1. time is finite and never runs backwards (LogError at the first row where it does);
2. duplicate stamps: the later sample is dropped and the rows are noted;
3. NaNs: a run of at most ``max_nan_run`` samples is interpolated linearly
   and noted; a longer run is a LogError (rows and channel);
4. units: converted to SI; an angle channel declared in rad whose magnitude
   exceeds a full turn (2π) is a LogError that says it looks like degrees;
5. gaps: a step over ``max_gap`` sample intervals is a LogError; shorter
   irregular steps are resampled over;
6. alignment: all channels are cut to their common span and, unless they
   already share one uniform time base (jitter under 1 % of the interval),
   interpolated linearly onto ``t0 + k/rate`` (rate: the median rate of the
   angle channels unless given).
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
import stat as _stat

import numpy as np

from ..errors import ArgumentError, LogError
from ..safeio import check_regular, open_regular, read_regular, size_text

__all__ = ["Log", "ColumnMap", "read_log", "read_csv", "read_tdms", "read_rosbag", "write_csv",
           "ANGLE_UNITS", "TORQUE_UNITS", "TIME_UNITS", "LIMITS", "PLAUSIBLE_RATE_HZ", "read_column_map_file"]

#: The documented limits of a log (README "Limits"); read at call time, so a test may lower them.
LIMITS = {
    "log_bytes": 1024**3,  # a log file (CSV, TDMS) or a ROS 2 bag's files together
    "log_samples": 5_000_000,  # samples of a channel, and of the uniform time base (over 1 h at 1 kHz)
    "column_map_bytes": 64 * 1024,  # a column map file (--columns @FILE)
    "abs_value": 1e9,  # |angle| in rad (m), |torque| in N·m (N): beyond it a sample is corrupt, not measured
}
#: a ground test's sample rate must lie within these, Hz, for its time column to be taken in its stated unit
PLAUSIBLE_RATE_HZ = (2.0, 1e5)

#: unit name → factor to SI, for joint values (rad for revolute, m for prismatic joints)
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0, "°": math.pi / 180.0, "mrad": 1e-3, "m": 1.0, "mm": 1e-3}
#: unit name → factor to N·m (revolute) or N (prismatic)
TORQUE_UNITS = {"N*m": 1.0, "Nm": 1.0, "N·m": 1.0, "N.m": 1.0, "mN*m": 1e-3, "mNm": 1e-3, "N*cm": 1e-2,
                "Ncm": 1e-2, "N": 1.0, "mN": 1e-3}
#: unit name → factor to s
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
_ANGULAR = {"rad", "deg", "°", "mrad"}


@dataclass(frozen=True)
class ColumnMap:
    """Which channel holds the time and each joint's angle and torque, and in which unit.

    Parameters
    ----------
    time : (channel, unit) of the time; for a ROS 2 bag the channel is ignored
        (header stamps are the time).
    q, tau : one (channel, unit) per joint, joint 1 first.
    topic : ROS 2 topic of the JointState messages (default: the only one).
    group : TDMS group (default: the first group that has the channels).

    >>> m = ColumnMap.parse("t=time[ms], q1=a[deg], q2=b, tau1=ta[mN*m], tau2=tb", 2)
    >>> m.time, m.q, m.tau
    (('time', 'ms'), (('a', 'deg'), ('b', 'rad')), (('ta', 'mN*m'), ('tb', 'N*m')))
    """

    time: tuple[str, str]
    q: tuple[tuple[str, str], ...]
    tau: tuple[tuple[str, str], ...]
    topic: str | None = None
    group: str | None = None

    @property
    def n(self) -> int:
        return len(self.q)

    @classmethod
    def default(cls, n: int, *, topic: str | None = None, group: str | None = None) -> "ColumnMap":
        """``t_s``, ``q<k>_rad``, ``tau<k>_Nm`` for k = 1..n."""
        return cls(("t_s", "s"), tuple((f"q{k}_rad", "rad") for k in range(1, n + 1)),
                   tuple((f"tau{k}_Nm", "N*m") for k in range(1, n + 1)), topic, group)

    @classmethod
    def parse(cls, text: str, n: int, *, where: str = "column map") -> "ColumnMap":
        """Read ``"t=NAME[UNIT], q<k>=NAME[UNIT], tau<k>=NAME[UNIT], topic=..., group=..."`` (commas or new lines).

        Entries not given keep their default (``t_s``, ``q<k>_rad``, ``tau<k>_Nm``);
        a unit left out is the SI one (s, rad, N*m).
        """
        base = cls.default(n)
        time, q, tau = base.time, list(base.q), list(base.tau)
        topic = group = None
        seen: dict[str, str] = {}
        for raw in re.split(r"[,\n]", text):
            item = raw.strip()
            if not item or item.startswith("#"):
                continue
            m = re.fullmatch(r"([A-Za-z_]+)(\d*)\s*=\s*(.+?)\s*(?:\[([^\]]+)\])?", item)
            if not m:
                raise LogError(f"{where}: {item!r}; expected KEY=CHANNEL[UNIT], e.g. q1=enc1[deg] or t=time[ms]")
            key, idx, name, unit = m.group(1).lower(), m.group(2), m.group(3).strip().strip("\"'"), m.group(4)
            unit = unit.strip() if unit else None
            entry = key + (str(int(idx)) if idx else "")
            if entry in seen:
                raise LogError(f"{where}: {entry} is given twice ({seen[entry]!r} and {item!r}); expected each of "
                               f"t, q1..q{n}, tau1..tau{n}, topic and group at most once")
            seen[entry] = item
            if key in ("topic", "group") and not idx:
                if key == "topic":
                    topic = name
                else:
                    group = name
                continue
            if key == "t" and not idx:
                u = unit or "s"
                if u not in TIME_UNITS:
                    raise LogError(f"{where}: {item!r}: time unit {u!r}; expected one of {', '.join(TIME_UNITS)}")
                time = (name, u)
                continue
            if key not in ("q", "tau") or not idx:
                raise LogError(f"{where}: {item!r}: key {key + idx!r}; expected t, q1..q{n}, tau1..tau{n}, topic or group")
            k = int(idx)
            if not 1 <= k <= n:
                raise LogError(f"{where}: {item!r}: joint {k}; expected a joint number in 1..{n}")
            if key == "q":
                u = unit or "rad"
                if u not in ANGLE_UNITS:
                    raise LogError(f"{where}: {item!r}: angle unit {u!r}; expected one of {', '.join(ANGLE_UNITS)}")
                q[k - 1] = (name, u)
            else:
                u = unit or "N*m"
                if u not in TORQUE_UNITS:
                    raise LogError(f"{where}: {item!r}: torque unit {u!r}; expected one of {', '.join(TORQUE_UNITS)}")
                tau[k - 1] = (name, u)
        return cls(time, tuple(q), tuple(tau), topic, group)

    def text(self) -> str:
        """The map in the form :meth:`parse` reads."""
        parts = [f"t={self.time[0]}[{self.time[1]}]"]
        parts += [f"q{k}={c}[{u}]" for k, (c, u) in enumerate(self.q, 1)]
        parts += [f"tau{k}={c}[{u}]" for k, (c, u) in enumerate(self.tau, 1)]
        parts += [f"topic={self.topic}"] if self.topic else []
        parts += [f"group={self.group}"] if self.group else []
        return ", ".join(parts)


@dataclass(frozen=True, eq=False)
class Log:
    """A measured test: K uniform samples of n joints, SI units.

    Attributes
    ----------
    t : (K,) s, uniform, starting where the log's channels all have data
    q : (K, n) joint angles, rad (m for a prismatic joint)
    tau : (K, n) joint torques, N·m (N)
    rate_hz : sample rate of ``t``, Hz
    file, format : where it came from ("csv", "tdms", "ros2")
    channels : the source channel of q1..qn then tau1..taun
    notes : what was done to the data, one sentence each
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    rate_hz: float
    file: str
    format: str
    channels: tuple[str, ...]
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return self.q.shape[1]


# ---------------------------------------------------------------------------
# the checks every format shares
# ---------------------------------------------------------------------------


def _rows(idx, rows: np.ndarray) -> str:
    idx = [int(rows[int(i)]) for i in idx]
    return ", ".join(str(i) for i in idx[:5]) + (f" … ({len(idx)} in all)" if len(idx) > 5 else "")


def _clean_channel(file: str, name: str, t: np.ndarray, v: np.ndarray, rows: np.ndarray, max_nan_run: int,
                   notes: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 1–3 of the module docstring for one channel; ``rows``: the row number of each sample (CSV: its line).

    Returns t, v and the rows of the samples kept."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    if t.size < 2:
        raise LogError(f"{file}: channel {name!r} has {t.size} sample(s); expected at least 2", file=file, channel=name)
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        r = int(rows[bad_t[0]])
        raise LogError(f"{file}: row {r}: time of channel {name!r} is {t[bad_t[0]]!r}; expected a finite time",
                       file=file, channel=name, row=r)
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        i = int(back[0]) + 1
        raise LogError(f"{file}: row {rows[i]}: time runs backwards in channel {name!r} "
                       f"({t[i]:.9g} s after {t[i - 1]:.9g} s); expected non-decreasing time stamps (sort the log)",
                       file=file, channel=name, row=int(rows[i]))
    dup = np.flatnonzero(dt == 0) + 1
    if dup.size:
        keep = np.ones(t.size, bool)
        keep[dup] = False
        both = np.isfinite(v[dup]) & np.isfinite(v[dup - 1])
        spread = float(np.max(np.abs(v[dup] - v[dup - 1])[both])) if both.any() else 0.0
        notes.append(f"{name}: {dup.size} duplicate time stamp(s) at row(s) {_rows(dup, rows)}; kept the first sample "
                     f"of each (values differed by up to {spread:.3g})")
        t, v, rows = t[keep], v[keep], rows[keep]
        if t.size < 2:
            raise LogError(f"{file}: all {dup.size + 1} time stamps of channel {name!r} are equal ({t[0]:.9g} s); "
                           "expected time stamps that advance from sample to sample", file=file, channel=name)
    nan = ~np.isfinite(v)
    if nan.all():
        raise LogError(f"{file}: channel {name!r} holds no finite value; expected numbers", file=file, channel=name)
    if nan.any():
        edges = np.diff(np.concatenate([[0], nan.astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        longest = int(np.argmax(ends - starts))
        if ends[longest] - starts[longest] > max_nan_run:
            a, b = int(rows[starts[longest]]), int(rows[ends[longest] - 1])
            raise LogError(f"{file}: rows {a}–{b}: channel {name!r} is NaN (or empty) for {ends[longest] - starts[longest]} "
                           f"samples in a row; expected at most {max_nan_run} (cut the log there or fill them)",
                           file=file, channel=name, row=a)
        v = v.copy()
        v[nan] = np.interp(t[nan], t[~nan], v[~nan])
        notes.append(f"{name}: {int(nan.sum())} NaN sample(s) at row(s) {_rows(np.flatnonzero(nan), rows)} interpolated linearly")
    big = np.flatnonzero(np.abs(v) > LIMITS["abs_value"])
    if big.size:
        r = int(rows[big[0]])
        raise LogError(f"{file}: row {r}: channel {name!r} is {v[big[0]]:.6g}; expected a measured value of magnitude "
                       f"at most {LIMITS['abs_value']:g} (a corrupt sample: cut it out or fill it)",
                       file=file, channel=name, row=r)
    return t, v, rows


def _check_time_step(file: str, h: float, time: tuple[str, str | None]) -> None:
    """Refuse a median time step ``h`` (s) implausible for a ground test in the time's stated unit, naming the
    column and the unit that would make it plausible. ``time``: (column, unit as declared; None for stamps)."""
    lo, hi = PLAUSIBLE_RATE_HZ
    rate = 1.0 / h
    if lo <= rate <= hi:
        return
    col, unit = time
    if unit is None:
        raise LogError(f"{file}: the time stamps of {col} are {h:.6g} s apart (a sample rate of {rate:.6g} Hz); "
                       f"expected a ground test sampled at {lo:g} Hz to {hi:g} Hz", file=file, channel=col)
    raw = h / TIME_UNITS[unit]
    fits = [u for u in ("s", "ms", "us", "ns") if u != unit and lo <= 1.0 / (raw * TIME_UNITS[u]) <= hi]
    guess = {"ms": " (a time column in milliseconds?)", "us": " (a time column in microseconds?)",
             "ns": " (a time column in nanoseconds?)", "s": " (a time column in seconds?)"}
    hint = (guess[fits[0]] + f": declare its unit in the column map, t={col}[{fits[0]}] (e.g. t=time[ms])") if fits \
        else " (a time column in minutes or hours?): convert it to s or declare its unit in the column map (e.g. t=time[ms])"
    raise LogError(f"{file}: the median time step of column {col!r} is {raw:.6g} {unit}, a sample rate of {rate:.6g} Hz"
                   f"{hint}; expected a ground test sampled at {lo:g} Hz to {hi:g} Hz in the unit stated ({unit})",
                   file=file, channel=col)


def _check_angle(file: str, name: str, unit: str, v: np.ndarray, joint: int, revolute: bool, lim) -> None:
    """Step 4's magnitude test: radians beyond a full turn, or beyond the joint's limits where degrees would not be."""
    if not revolute or unit != "rad":
        return
    peak = float(np.max(np.abs(v)))
    looks_deg = peak > 2 * math.pi
    lo, hi = lim
    if not looks_deg and math.isfinite(lo) and math.isfinite(hi):
        out = (v.min() < lo - 0.05 * (hi - lo)) or (v.max() > hi + 0.05 * (hi - lo))
        in_deg = np.radians(v).min() >= lo and np.radians(v).max() <= hi
        looks_deg = out and in_deg
    if looks_deg:
        i = int(np.argmax(np.abs(v)))
        raise LogError(
            f"{file}: channel {name!r} (joint {joint}) is declared in rad but reaches {v[i]:.6g}"
            f"{' — more than a full turn' if peak > 2 * math.pi else ', outside the joint limits'}; it looks like degrees: "
            f"declare its unit (column map q{joint}={name}[deg]) or convert the column",
            file=file, channel=name, row=None)


def _assemble(file: str, fmt: str, chans: list[tuple[str, np.ndarray, np.ndarray, int]], cmap: ColumnMap, arm,
              *, rate_hz: float | None, max_gap: float, max_nan_run: int, notes: list[str],
              time: tuple[str, str | None] | None = None) -> Log:
    """chans: (name, t in s, values in declared units, row of each sample) for q1..qn then tau1..taun.
    ``time``: the time's column and declared unit (None: stamps, whose unit is their own), for messages."""
    n = cmap.n
    time = time or cmap.time
    for name, t, _, _ in chans:
        if len(t) > LIMITS["log_samples"]:
            raise LogError(f"{file}: channel {name!r} has {len(t)} samples; expected at most {LIMITS['log_samples']} "
                           "(split the log)", file=file, channel=name)
    units = [u for _, u in cmap.q] + [u for _, u in cmap.tau]
    rev = np.ones(n, bool) if arm is None else np.asarray(arm.revolute, bool)
    lims = [(-math.inf, math.inf)] * n if arm is None else [tuple(x) for x in arm.qlim]
    clean = []
    for j, (name, t, v, rows) in enumerate(chans):
        t, v, rows = _clean_channel(file, name, t, v, np.asarray(rows), max_nan_run, notes)
        unit = units[j]
        if j < n:
            if rev[j] and unit in ("m", "mm") or (not rev[j] and unit in _ANGULAR):
                kind = "revolute" if rev[j] else "prismatic"
                raise LogError(f"{file}: channel {name!r} (joint {j + 1}, {kind}) has unit {unit!r}; expected "
                               f"{'an angle unit (rad, deg, mrad)' if rev[j] else 'a length unit (m, mm)'}",
                               file=file, channel=name)
            _check_angle(file, name, unit, v, j + 1, bool(rev[j]), lims[j])
            factor = ANGLE_UNITS[unit]
        else:
            factor = TORQUE_UNITS[unit]
        if factor != 1.0:
            notes.append(f"{name}: converted from {unit} to SI (× {factor:.9g})")
        clean.append((name, t, v * factor, rows))

    # gaps and the common time base
    steps = [np.median(np.diff(t)) for _, t, _, _ in clean[:n]]
    h_log = float(np.median(steps))
    if not h_log > 0:  # more than half the stamps repeat
        raise LogError(f"{file}: the angle channels' median time step is 0 s (most time stamps repeat the one "
                       f"before); expected time stamps that advance from sample to sample", file=file)
    _check_time_step(file, h_log, time)
    h = 1.0 / rate_hz if rate_hz is not None else h_log
    for name, t, _, rows in clean:
        d = np.diff(t)
        med = float(np.median(d))
        big = np.flatnonzero(d > max_gap * med)
        if big.size:
            i = int(big[0])
            raise LogError(f"{file}: rows {rows[i]}–{rows[i + 1]}: channel {name!r} has a gap of {d[i]:.6g} s "
                           f"({d[i] / med:.1f} sample intervals of {med:.6g} s); expected at most {max_gap:g} intervals "
                           f"(split the log at the gap)", file=file, channel=name, row=int(rows[i]))
    t0 = max(c[1][0] for c in clean)
    t1 = min(c[1][-1] for c in clean)
    if not t1 > t0:
        raise LogError(f"{file}: the channels share no common time span (latest start {t0:.6g} s, earliest end {t1:.6g} s)",
                       file=file)
    ref = clean[0][1]
    same = all(c[1].shape == ref.shape and np.array_equal(c[1], ref) for c in clean)
    uniform = same and np.max(np.abs(np.diff(ref) - h)) <= 0.01 * h
    if uniform:
        t = ref.copy()
        vals = [c[2] for c in clean]
    else:
        K = int(math.floor((t1 - t0) / h * (1 + 1e-12))) + 1
        if K > LIMITS["log_samples"]:
            raise LogError(f"{file}: resampling {t1 - t0:.6g} s at {1 / h:.6g} Hz makes {K} samples; expected at most "
                           f"{LIMITS['log_samples']} (a lower rate_hz, or split the log)", file=file)
        t = t0 + h * np.arange(K)
        vals = [np.interp(t, ct, cv) for _, ct, cv, _ in clean]
        notes.append(f"resampled by linear interpolation onto a uniform {1 / h:.6g} Hz time base "
                     f"({t0:.6g} s to {t[-1]:.6g} s, {K} samples)")
    V = np.column_stack(vals)
    return Log(t=t, q=V[:, :n], tau=V[:, n:], rate_hz=1.0 / h, file=file, format=fmt,
               channels=tuple(c[0] for c in clean), notes=tuple(notes))


def read_column_map_file(path, n: int) -> ColumnMap:
    """A column map from a text file (``--columns @FILE``): a regular UTF-8 file of at most
    ``LIMITS["column_map_bytes"]``; anything else (a FIFO, a device, other bytes) is a LogError naming it."""
    p = _path(path, "column map file")
    data = read_regular(p, max_bytes=LIMITS["column_map_bytes"], error=LogError,
                        expected="a column map text file (q1=enc1[deg], ...)")
    try:
        body = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise LogError(f"column map file {p}: byte {e.start} ({data[e.start:e.start + 1]!r}) is not UTF-8 text; "
                       "expected a UTF-8 text file (q1=enc1[deg], ...)", file=str(p)) from None
    return ColumnMap.parse(body, n, where=str(p))


def _path(path, what: str = "log") -> Path:
    """``path`` as a Path: a str or an os.PathLike giving a str; anything else (bytes too) is an ArgumentError."""
    if isinstance(path, Path):
        return path
    fs = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
    if not isinstance(fs, str):
        raise ArgumentError(f"{what} path {path!r} ({type(path).__name__}); expected a str or pathlib.Path"
                            + (" (decode bytes with os.fsdecode)" if isinstance(path, bytes) or isinstance(fs, bytes)
                               else ""))
    return Path(fs)


def _check_rate(rate_hz) -> None:
    """``rate_hz`` is None (the angle channels' median rate) or a finite rate within PLAUSIBLE_RATE_HZ's upper end."""
    if rate_hz is None:
        return
    hi = PLAUSIBLE_RATE_HZ[1]
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float, np.integer, np.floating)) or not (
            math.isfinite(rate_hz) and 0 < rate_hz <= hi):
        raise LogError(f"rate_hz = {rate_hz!r}: expected a sample rate > 0 and at most {hi:g} Hz to resample onto, "
                       "or None for the log's own (median) rate")


def _want(cmap: ColumnMap | str | None, arm, n: int | None) -> ColumnMap:
    if n is None:
        if arm is None and not isinstance(cmap, ColumnMap):
            raise LogError("reading a log needs the number of joints: pass arm= or n=")
        n = arm.n if arm is not None else cmap.n
    if cmap is None:
        return ColumnMap.default(n)
    if isinstance(cmap, str):
        return ColumnMap.parse(cmap, n)
    if cmap.n != n:
        raise LogError(f"column map names {cmap.n} joint(s); expected {n}, one per joint of the arm")
    return cmap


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
    p = _path(path)
    file = str(path) if isinstance(path, (str, Path)) else str(p)
    cmap = _want(columns, arm, n)
    _check_rate(rate_hz)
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


# ---------------------------------------------------------------------------
# TDMS
# ---------------------------------------------------------------------------


def read_tdms(path, *, arm=None, n: int | None = None, columns: ColumnMap | str | None = None,
              rate_hz: float | None = None, max_gap: float = 5.0, max_nan_run: int = 3) -> Log:
    """Read a LabVIEW TDMS log with npTDMS.

    Channels are found by name in one group (``group=`` in the map, else the
    first group that has them all). Time: the time channel if the group has it,
    else each channel's waveform time track (``wf_start_offset``, ``wf_increment``).
    A channel's ``unit_string`` property, when present, must agree with the map's unit.
    """
    from nptdms import TdmsFile

    p = _path(path)
    file = str(path) if isinstance(path, (str, Path)) else str(p)
    cmap = _want(columns, arm, n)
    _check_rate(rate_hz)
    fh = open_regular(p, max_bytes=LIMITS["log_bytes"], error=LogError, expected="a TDMS log file")
    try:
        with fh:
            tdms = TdmsFile.read(fh)
    except Exception as e:  # npTDMS raises plain ValueError/KeyError on a damaged file
        raise LogError(f"{file}: not a readable TDMS file ({type(e).__name__}: {e})", file=file) from None
    names = [c for c, _ in cmap.q] + [c for c, _ in cmap.tau]
    groups = tdms.groups()
    if cmap.group is not None:
        group = next((g for g in groups if g.name == cmap.group), None)
        if group is None:
            raise LogError(f"{file}: no TDMS group {cmap.group!r}; the file has {[g.name for g in groups]}",
                           file=file, channel=cmap.group)
    else:
        have = [(g, sum(c.name in names for c in g.channels())) for g in groups]
        if not have:
            raise LogError(f"{file}: the TDMS file has no group; expected one with channels {names}", file=file)
        group = max(have, key=lambda x: x[1])[0]
    chan_names = [c.name for c in group.channels()]
    missing = [c for c in names if c not in chan_names]
    if missing:
        raise LogError(f"{file}: group {group.name!r} has no channel(s) {missing}; it has {chan_names}. Expected "
                       f"q<k>_rad and tau<k>_Nm or a column map", file=file, channel=missing[0])
    units = [u for _, u in cmap.q] + [u for _, u in cmap.tau]
    tcol = cmap.time[0]
    tshared = None
    notes: list[str] = []
    time: tuple[str, str | None] = (tcol, cmap.time[1])
    if tcol in chan_names:
        raw_t = np.asarray(group[tcol][:])
        if raw_t.dtype.kind == "M":  # LabVIEW timestamps (npTDMS: datetime64)
            if raw_t.size == 0:
                raise LogError(f"{file}: time channel {tcol!r} is empty; expected a time stamp per sample", file=file,
                               channel=tcol)
            tshared = (raw_t - raw_t[0]) / np.timedelta64(1, "ns") * 1e-9
            notes.append(f"{tcol}: LabVIEW time stamps converted to s since the first "
                         f"({np.datetime_as_string(raw_t[0])} UTC)"
                         + (f"; the map's unit {cmap.time[1]!r} does not apply to stamps" if cmap.time[1] != "s"
                            else ""))
            time = (f"time channel {tcol!r}", None)
        elif raw_t.dtype.kind in "iuf":
            tshared = raw_t.astype(float) * TIME_UNITS[cmap.time[1]]
            if cmap.time[1] != "s":
                notes.append(f"{tcol}: time converted from {cmap.time[1]} to s")
        else:
            raise LogError(f"{file}: time channel {tcol!r} holds {raw_t.dtype} values; expected numbers (in the map's "
                           "unit) or LabVIEW time stamps", file=file, channel=tcol)
    else:
        time = (f"the waveform time track (wf_increment) of group {group.name!r}", None)
    chans = []
    for name, unit in zip(names, units):
        ch = group[name]
        data = np.asarray(ch[:], dtype=float)
        declared = ch.properties.get("unit_string")
        if declared not in (None, "") and declared != unit and not (
                declared in TORQUE_UNITS and unit in TORQUE_UNITS and TORQUE_UNITS[declared] == TORQUE_UNITS[unit]):
            is_q = name in [c for c, _ in cmap.q]
            if unit == ("rad" if is_q else "N*m") and declared in (ANGLE_UNITS if is_q else TORQUE_UNITS):
                notes.append(f"{name}: unit taken from the channel's unit_string {declared!r}")
                units_i = names.index(name)
                if units_i < cmap.n:
                    cmap = ColumnMap(cmap.time, tuple((c, declared) if c == name else (c, u) for c, u in cmap.q),
                                     cmap.tau, cmap.topic, cmap.group)
                else:
                    cmap = ColumnMap(cmap.time, cmap.q, tuple((c, declared) if c == name else (c, u) for c, u in cmap.tau),
                                     cmap.topic, cmap.group)
            else:
                raise LogError(f"{file}: channel {name!r} has unit_string {declared!r} but the column map says {unit!r}; "
                               f"expected them to agree", file=file, channel=name)
        if tshared is not None:
            t = tshared
        elif "wf_increment" in ch.properties:
            t = np.asarray(ch.time_track(), dtype=float)
        else:
            raise LogError(f"{file}: channel {name!r} has no time: no channel {tcol!r} in group {group.name!r} and no "
                           f"waveform properties (wf_increment); expected one of them", file=file, channel=name)
        if t.size != data.size:
            raise LogError(f"{file}: channel {name!r} has {data.size} values but its time has {t.size}; expected equal "
                           f"lengths", file=file, channel=name)
        chans.append((name, t, data, np.arange(1, t.size + 1)))
    return _assemble(file, "tdms", chans, cmap, arm, rate_hz=rate_hz, max_gap=max_gap, max_nan_run=max_nan_run,
                     notes=notes, time=time)


# ---------------------------------------------------------------------------
# ROS 2 bags
# ---------------------------------------------------------------------------

JOINT_STATE = "sensor_msgs/msg/JointState"


def read_rosbag(path, *, arm=None, n: int | None = None, columns: ColumnMap | str | None = None,
                rate_hz: float | None = None, max_gap: float = 5.0, max_nan_run: int = 3) -> Log:
    """Read ``sensor_msgs/msg/JointState`` messages from a ROS 2 bag (a folder; sqlite3 or MCAP storage) with rosbags.

    Time: each message's header stamp, an absolute time (``builtin_interfaces/Time``: whole seconds since the
    Unix epoch + nanoseconds), read as integer nanoseconds and returned as s since the first stamp (float seconds
    since 1970 would keep only ~0.2 µs); the first stamp's UTC date is in the notes. Where every header stamp is
    0 (a driver that does not stamp), the bag's recording time (also ns since the epoch) is the time instead, for
    every message: the two clocks are never mixed. Messages are put in stamp order. Joint k's channel name is a
    joint name of the messages (map ``q1=shoulder``; by default the names in the order of the first message,
    which must have n of them); position → q, effort → τ.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = _path(path, "bag")
    file = str(path) if isinstance(path, (str, Path)) else str(p)
    _check_rate(rate_hz)
    _check_bag_files(p, file)
    nn = n if n is not None else (arm.n if arm is not None else None)
    if nn is None and isinstance(columns, ColumnMap):
        nn = columns.n
    if nn is None:
        raise LogError("reading a log needs the number of joints: pass arm= or n=")
    given = columns if isinstance(columns, ColumnMap) else (ColumnMap.parse(columns, nn) if columns else None)
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except FileNotFoundError:
        raise LogError(f"{file}: no such bag", file=file) from None
    except Exception as e:  # rosbags' reader errors
        raise LogError(f"{file}: not a readable ROS 2 bag ({type(e).__name__}: {e})", file=file) from None
    try:
        conns = [c for c in reader.connections if c.msgtype == JOINT_STATE]
        topic = given.topic if given else None
        if topic:
            conns = [c for c in conns if c.topic == topic]
        topics = sorted({c.topic for c in conns})
        if not conns:
            have = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            raise LogError(f"{file}: no {JOINT_STATE} messages{f' on topic {topic!r}' if topic else ''}; the bag has {have}",
                           file=file, channel=topic or "")
        if len(topics) > 1:
            raise LogError(f"{file}: JointState on several topics {topics}; expected one: say which (topic=...)",
                           file=file)
        count = sum(c.msgcount for c in conns)
        if count == 0:
            raise LogError(f"{file}: topic {topics[0]} ({JOINT_STATE}) holds no messages; expected at least 2 "
                           "JointState messages", file=file, channel=topics[0])
        if count > LIMITS["log_samples"]:
            raise LogError(f"{file}: topic {topics[0]} holds {count} messages; expected at most {LIMITS['log_samples']} "
                           "(split the bag)", file=file, channel=topics[0])
        stamps, recorded, names0 = [], [], None
        rows: list[dict] = []
        for k, (conn, ts, raw) in enumerate(reader.messages(connections=conns), 1):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
                st = msg.header.stamp
                sec, nsec = int(st.sec), int(st.nanosec)
                names = list(msg.name)
                position = np.asarray(msg.position, float).tolist()
                effort = np.asarray(msg.effort, float).tolist()
            except Exception as e:  # rosbags' deserializers raise plain errors on damaged bytes
                raise LogError(f"{file}: message {k} on {conn.topic} (recorded at {ts * 1e-9:.9f} s) is damaged and "
                               f"cannot be read ({type(e).__name__}: {e}); expected a {JOINT_STATE} message (cut the "
                               "bag before it or re-record)", file=file, channel=conn.topic, row=k) from None
            if not 0 <= nsec < 1_000_000_000:
                raise LogError(f"{file}: message {k} on {conn.topic} has header stamp nanosec = {nsec}; expected "
                               "0 to 999999999 ns (a builtin_interfaces/Time)", file=file, channel=conn.topic, row=k)
            if names0 is None:
                names0 = names
            rows.append(dict(zip(names, zip(position + [math.nan] * len(names), effort + [math.nan] * len(names)))))
            stamps.append(sec * 1_000_000_000 + nsec)
            recorded.append(int(ts))
    finally:
        reader.close()
    t, time_notes = _bag_time(stamps, recorded, topics[0])
    order_t = np.argsort(t, kind="stable")
    if np.any(np.diff(order_t) != 1):
        late = int(np.sum(np.diff(t) < 0))
        time_notes.append(f"time: {late} message(s) on {topics[0]} were recorded after a later-stamped one; the "
                          "messages are taken in stamp order")
        t, rows = t[order_t], [rows[i] for i in order_t]
    if given is None:
        if arm is not None and all(lk.name in names0 for lk in arm.links) and len({lk.name for lk in arm.links}) == nn:
            order = [lk.name for lk in arm.links]
        elif len(names0) == nn:
            order = names0
        else:
            raise LogError(f"{file}: the JointState messages name {len(names0)} joint(s) {names0}; expected {nn}, or a "
                           f"column map saying which joint is which (q1=NAME, ...)", file=file)
        cmap = ColumnMap(("header.stamp", "s"), tuple((nm, "rad") for nm in order), tuple((nm, "N*m") for nm in order),
                         topics[0], None)
    else:  # joints the map leaves at the CSV default names take the messages' order
        dq = ColumnMap.default(nn)
        fill = lambda spec, dflt: tuple(  # noqa: E731
            (names0[k], u) if (c, u) == dflt[k] and k < len(names0) else (c, u) for k, (c, u) in enumerate(spec))
        cmap = ColumnMap(("header.stamp", "s"), fill(given.q, dq.q), fill(given.tau, dq.tau), topics[0], None)
    chans = []
    for part, spec in ((0, cmap.q), (1, cmap.tau)):
        for k, (nm, _) in enumerate(spec, 1):
            present = [nm in r for r in rows]
            if not any(present):
                raise LogError(f"{file}: no joint {nm!r} (joint {k}) in the JointState messages on {topics[0]}; they name "
                               f"{names0}", file=file, channel=nm)
            vals = np.array([r[nm][part] if nm in r else math.nan for r in rows])
            label = f"{nm}.{'position' if part == 0 else 'effort'}"
            chans.append((label, t, vals, np.arange(1, t.size + 1)))
    return _assemble(file, "ros2", chans, cmap, arm, rate_hz=rate_hz, max_gap=max_gap, max_nan_run=max_nan_run,
                     notes=time_notes, time=(f"the header stamps on {topics[0]}", None))


def _bag_time(stamps: list[int], recorded: list[int], topic: str) -> tuple[np.ndarray, list[str]]:
    """(K,) s since the first stamp from the messages' header stamps (integer ns since the Unix epoch), or from the
    bag's recording times (the same unit) when every header stamp is 0; and the note that says which, with the
    first stamp's UTC date."""
    ns = np.asarray(stamps, dtype=np.int64)
    zero = int(np.sum(ns == 0))
    if zero == ns.size:
        ns = np.asarray(recorded, dtype=np.int64)
        what = (f"the bag's recording time of each message (every JointState header stamp on {topic} is 0), "
                "ns since the Unix epoch")
    elif zero:
        first = int(np.flatnonzero(ns == 0)[0]) + 1
        ns = np.asarray(recorded, dtype=np.int64)
        what = (f"the bag's recording time of each message, ns since the Unix epoch: {zero} of the {ns.size} "
                f"JointState header stamps on {topic} are 0 (the first: message {first}), and header stamps and "
                "recording times are different clocks, never mixed")
    else:
        what = "the JointState header stamps (sec + nanosec: integer ns since the Unix epoch)"
    start = np.datetime_as_string(np.datetime64(int(ns.min()), "ns"), unit="us")
    t = (ns - ns.min()).astype(np.float64) * 1e-9  # exact to the ns below 2**53 ns (104 days)
    return t, [f"time: {what}, converted to s since the first ({start} UTC)"]


def _check_bag_files(p: Path, file: str) -> None:
    """A bag is a folder (or one .mcap/.db3 file) of regular files within ``LIMITS["log_bytes"]`` together."""
    try:
        st = os.stat(p)
    except OSError:
        raise LogError(f"{file}: no such bag", file=file) from None

    parts = [p] if not _stat.S_ISDIR(st.st_mode) else [f for f in sorted(p.iterdir())
                                                       if f.suffix in (".mcap", ".db3", ".yaml")]
    total = 0
    for f in parts:
        total += check_regular(f, expected="a ROS 2 bag's file (metadata.yaml, .db3 or .mcap)", error=LogError)
    if total > LIMITS["log_bytes"]:
        raise LogError(f"{file}: the bag's files hold {size_text(total)}; expected at most "
                       f"{size_text(LIMITS['log_bytes'])} (split the bag)", file=file)


def read_log(path, *, arm=None, n: int | None = None, columns: ColumnMap | str | None = None,
             rate_hz: float | None = None, max_gap: float = 5.0, max_nan_run: int = 3) -> Log:
    """Read a log, the format told by the path: ``.csv``/``.txt``, ``.tdms``, a ROS 2 bag folder (or its ``.mcap``/``.db3``)."""
    p = _path(path)
    _check_rate(rate_hz)
    kw = dict(arm=arm, n=n, columns=columns, rate_hz=rate_hz, max_gap=max_gap, max_nan_run=max_nan_run)
    if p.is_dir() or p.suffix.lower() in (".mcap", ".db3"):
        if not p.is_dir():
            p = p.parent if (p.parent / "metadata.yaml").exists() else p
        return read_rosbag(p, **kw)
    suffix = p.suffix.lower()
    if suffix == ".tdms":
        return read_tdms(p, **kw)
    if suffix in (".csv", ".txt", ".tsv"):
        return read_csv(p, **kw)
    if not p.exists():
        raise LogError(f"{path}: no such file or folder", file=str(path))
    raise LogError(f"{path}: unknown log format {p.suffix!r}; expected .csv, .tdms or a ROS 2 bag folder (sqlite3 or MCAP)",
                   file=str(path))
