"""Test logs from LabVIEW TDMS files (npTDMS): :func:`read_tdms`. The checks are
:mod:`zerog.groundtest.logcore`'s."""

from __future__ import annotations


import numpy as np

from ..errors import LogError
from ..safeio import open_regular
from .logcore import ANGLE_UNITS, LIMITS, TIME_UNITS, TORQUE_UNITS, ColumnMap, Log, _assemble, _start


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

    p, file, cmap = _start(path, columns, arm, n, rate_hz)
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
