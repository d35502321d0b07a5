"""Test logs from ROS 2 bags (rosbags; sqlite3 and MCAP storage): :func:`read_rosbag`, the
``sensor_msgs/msg/JointState`` messages of one topic. The checks are :mod:`zerog.groundtest.logcore`'s."""

from __future__ import annotations

import math
import os
from pathlib import Path
import stat as _stat

import numpy as np

from ..errors import LogError
from ..safeio import check_regular, size_text
from .logcore import LIMITS, ColumnMap, Log, _assemble, _check_rate, _path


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
