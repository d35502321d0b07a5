"""What every test-log reader shares (:mod:`zerog.groundtest.readers` says what they do): the
documented limits, units, :class:`ColumnMap`, :class:`Log`, and the checks, alignment and resampling of
channels into one uniform time base.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, LogError
from ..safeio import read_regular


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


def _start(path, columns, arm, n: int | None, rate_hz, what: str = "log") -> tuple[Path, str, ColumnMap]:
    """What a file reader does first: (its path, the name messages give it, its column map), the rate checked."""
    p = _path(path, what)
    file = str(path) if isinstance(path, (str, Path)) else str(p)
    cmap = _want(columns, arm, n)
    _check_rate(rate_hz)
    return p, file, cmap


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
