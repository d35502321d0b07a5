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

The readers live in :mod:`~zerog.groundtest.csvlog`, :mod:`~zerog.groundtest.tdmslog` and
:mod:`~zerog.groundtest.rosbaglog`, what they share (limits, units, :class:`ColumnMap`, :class:`Log`, the checks
above) in :mod:`~zerog.groundtest.logcore`; every name is importable from here.
"""

from __future__ import annotations

from ..errors import LogError
from .csvlog import read_csv, write_csv
from .logcore import (ANGLE_UNITS, LIMITS, PLAUSIBLE_RATE_HZ, TIME_UNITS, TORQUE_UNITS, ColumnMap, Log, _check_rate,
                      _path, read_column_map_file)
from .rosbaglog import JOINT_STATE, read_rosbag
from .tdmslog import read_tdms

__all__ = ["Log", "ColumnMap", "read_log", "read_csv", "read_tdms", "read_rosbag", "write_csv",
           "ANGLE_UNITS", "TORQUE_UNITS", "TIME_UNITS", "LIMITS", "PLAUSIBLE_RATE_HZ", "read_column_map_file",
           "JOINT_STATE"]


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
