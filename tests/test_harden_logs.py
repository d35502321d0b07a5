"""Issue #21 items 8-11, test logs and excitation options: time stamps converted as time, implausible time steps
named, FIFOs and oversized logs refused before they are read, bounded options, clear errors instead of tracebacks.

Each test writes its input with the format's own library (csv, npTDMS, rosbags) in its own tmp folder."""

import contextlib
import csv
import math
import os
import threading

import numpy as np
import pytest

import zerog
from zerog.errors import ArgumentError, IdentificationError, LogError
from zerog.groundtest import read_log
from zerog.groundtest import readers

N = 3
RATE = 100.0
K = 201


def _signals():
    t = np.arange(K) / RATE
    q = np.column_stack([0.3 * np.sin(2 * np.pi * 0.5 * t + k) for k in range(N)])
    tau = np.column_stack([2.0 * np.cos(2 * np.pi * 0.7 * t + k) + k for k in range(N)])
    return t, q, tau


def _write_csv(path, tcells, q, tau, header=None):
    header = header or ["t_s"] + [f"q{k}_rad" for k in range(1, N + 1)] + [f"tau{k}_Nm" for k in range(1, N + 1)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(tcells)):
            w.writerow([tcells[i]] + [repr(float(x)) for x in q[i]] + [repr(float(x)) for x in tau[i]])


@contextlib.contextmanager
def fifo_with_writer(path, data: bytes):
    """A FIFO at ``path`` whose writer (a thread) hands ``data`` to whoever opens it for reading, so that code which
    reads it gets the data rather than blocking. On exit the FIFO is opened here (non-blocking) to release the writer
    if nobody read it."""
    os.mkfifo(path)

    def feed():
        with open(path, "wb") as fh:  # blocks until a reader opens the FIFO
            fh.write(data)

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    try:
        yield path
    finally:
        if th.is_alive():
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
            th.join()
            os.close(fd)


# ---------------------------------------------------------------------------------------------------------------
# item 8: time stamps as time, implausible steps named
# ---------------------------------------------------------------------------------------------------------------


def test_tdms_labview_timestamps_are_time(tmp_path):
    """A TDMS time channel of LabVIEW timestamps (npTDMS writes and reads them as datetime64) at 100 Hz: the log's
    time is seconds since the first stamp (0, 0.01, ...), 100 Hz, and a note says so."""
    from nptdms import ChannelObject, TdmsWriter

    t, q, tau = _signals()
    start = np.datetime64("2024-05-01T12:00:00", "us")
    stamps = start + (t * 1e6).round().astype("timedelta64[us]")
    p = tmp_path / "stamps.tdms"
    chans = [ChannelObject("log", "t_s", stamps)]
    chans += [ChannelObject("log", f"q{k + 1}_rad", q[:, k]) for k in range(N)]
    chans += [ChannelObject("log", f"tau{k + 1}_Nm", tau[:, k]) for k in range(N)]
    with TdmsWriter(p) as w:
        w.write_segment(chans)
    log = read_log(p, n=N)
    assert log.rate_hz == pytest.approx(RATE, rel=1e-9)
    np.testing.assert_allclose(log.t, t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-12)
    assert any("LabVIEW time stamps" in s and "2024-05-01T12:00:00" in s for s in log.notes), log.notes


def test_csv_iso_timestamps_are_time(tmp_path):
    """ISO 8601 stamps with a UTC offset (Z) in the time column: seconds since the first, at 100 Hz."""
    import datetime as dt

    t, q, tau = _signals()
    t0 = dt.datetime(2024, 5, 1, 12, 0, 0, tzinfo=dt.timezone.utc)
    cells = [(t0 + dt.timedelta(milliseconds=10 * i)).isoformat().replace("+00:00", "Z") for i in range(K)]
    p = tmp_path / "iso.csv"
    _write_csv(p, cells, q, tau)
    log = read_log(p, n=N)
    assert log.rate_hz == pytest.approx(RATE, rel=1e-9)
    np.testing.assert_allclose(log.t, t, rtol=0, atol=1e-9)
    assert any("ISO 8601" in s for s in log.notes), log.notes


def test_time_column_in_ms_declared_as_s_is_named(tmp_path):
    """t_s written in milliseconds (a 100 Hz log has a median step of 10 "s"): read_log refuses it, naming the column
    and the unit that fits (t=t_s[ms])."""
    t, q, tau = _signals()
    p = tmp_path / "ms.csv"
    _write_csv(p, [repr(float(x)) for x in t * 1e3], q, tau)
    with pytest.raises(LogError) as e:
        read_log(p, n=N)
    msg = str(e.value)
    assert "'t_s'" in msg and "t=t_s[ms]" in msg and "milliseconds" in msg, msg
    assert e.value.channel == "t_s"
    assert read_log(p, n=N, columns="t=t_s[ms]").rate_hz == pytest.approx(RATE)  # the unit it suggests works


def test_all_equal_stamps_are_said(tmp_path):
    """Item 11: every stamp the same: the message says so (not "median time step is nan s")."""
    _, q, tau = _signals()
    p = tmp_path / "same.csv"
    _write_csv(p, ["5.0"] * K, q, tau)
    with pytest.raises(LogError, match=r"all 201 time stamps .* are equal") as e:
        read_log(p, n=N)
    assert "nan" not in str(e.value)


# ---------------------------------------------------------------------------------------------------------------
# item 9: FIFOs, sizes, bounded work
# ---------------------------------------------------------------------------------------------------------------


def _csv_bytes():
    t, q, tau = _signals()
    rows = ["t_s," + ",".join(f"q{k}_rad" for k in range(1, N + 1)) + "," + ",".join(f"tau{k}_Nm" for k in range(1, N + 1))]
    rows += [",".join(repr(float(x)) for x in (t[i], *q[i], *tau[i])) for i in range(K)]
    return ("\n".join(rows) + "\n").encode()


@pytest.mark.parametrize("suffix", [".csv", ".tdms", ".mcap"])
def test_fifo_log_is_refused(tmp_path, suffix):
    """A FIFO as the log (CSV, TDMS, a bag file) is refused as a named pipe, not read (it would block)."""
    with fifo_with_writer(tmp_path / f"pipe{suffix}", _csv_bytes()) as p:
        with pytest.raises(LogError, match=r"named pipe \(FIFO\), not a regular file"):
            read_log(p, n=N)


def test_fifo_and_non_utf8_column_map_files_are_refused(tmp_path):
    """--columns @FILE: a FIFO is refused (not read); a file of other bytes than UTF-8 is a LogError naming it
    (item 10, was UnicodeDecodeError)."""
    from zerog.groundtest.commands import read_column_map

    with fifo_with_writer(tmp_path / "map.txt", b"q1=a[deg]\n") as p:
        with pytest.raises(LogError, match="named pipe"):
            read_column_map(f"@{p}", N)
    bad = tmp_path / "latin1.txt"
    bad.write_bytes("q1=Winkel_\xb0[deg]\n".encode("latin-1"))
    with pytest.raises(LogError, match=r"latin1.txt: byte 10 .* not UTF-8"):
        read_column_map(f"@{bad}", N)


def test_log_size_and_rows_are_bounded(tmp_path, monkeypatch):
    """A log over the byte limit (a sparse file) and one over the row limit are refused before any number is
    parsed, naming the limit; limits lowered for the test (README "Limits" gives the shipped ones)."""
    p = tmp_path / "big.csv"
    with open(p, "wb") as fh:
        fh.truncate(readers.LIMITS["log_bytes"] + 1)  # sparse: no data written
    with pytest.raises(LogError, match=r"more than the 1 GiB zerog reads"):
        read_log(p, n=N)
    small = tmp_path / "rows.csv"
    small.write_bytes(_csv_bytes())
    monkeypatch.setitem(readers.LIMITS, "log_samples", 100)
    with pytest.raises(LogError, match=r"201 data rows; expected at most 100"):
        read_log(small, n=N)


def test_rates_are_bounded_and_zero_is_not_default(tmp_path):
    """rate_hz = 0 is refused rather than meaning "the log's own" (item 11); 1e9 Hz is refused up front (item 9)."""
    p = tmp_path / "log.csv"
    p.write_bytes(_csv_bytes())
    for bad in (0, 0.0, -5.0, 1e9, math.inf, math.nan):
        with pytest.raises(LogError, match="rate_hz"):
            read_log(p, n=N, rate_hz=bad)
    assert read_log(p, n=N, rate_hz=50.0).rate_hz == pytest.approx(50.0)


@pytest.mark.parametrize("kw, match", [
    (dict(harmonics=1000), r"harmonics = 1000; expected a whole number of harmonics from 1 to 20"),
    (dict(rate_hz=1e9), r"rate_hz = 1000000000.0 Hz; expected a finite number > 0 and at most 10000 Hz"),
    (dict(period=1e6, rate_hz=1e4), r"samples; expected at most 200001"),
    (dict(starts=0), r"starts = 0; expected a whole number of optimiser starts from 1 to 100"),
    (dict(period=0.0), r"period = 0.0 s"),
])
def test_excitation_options_are_bounded_up_front(tmp_path, kw, match):
    """Refused before the scenario is even read (a path that does not exist shows it is not): items 9 and 10."""
    from zerog.groundtest.excitation import design_excitation

    with pytest.raises(IdentificationError, match=match):
        design_excitation(tmp_path / "no-such-scenario.toml", **kw)


# ---------------------------------------------------------------------------------------------------------------
# item 10: tracebacks become LogErrors / ArgumentErrors
# ---------------------------------------------------------------------------------------------------------------


def _bag(path, msgs):
    """A ROS 2 bag (MCAP) with a JointState topic holding ``msgs``: (ns, bytes) pairs; [] for an empty topic."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for ns, raw in msgs:
            w.write(conn, ns, raw)


def _joint_state(ns, q, tau):
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS, Header, Time = (ts.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                              "builtin_interfaces/msg/Time"))
    msg = JS(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""), name=["a", "b", "c"],
             position=np.asarray(q, np.float64), velocity=np.zeros(0), effort=np.asarray(tau, np.float64))
    return ts.serialize_cdr(msg, JS.__msgtype__)


def test_rosbag_empty_topic_and_corrupt_message(tmp_path):
    """A JointState topic with no messages (was a TypeError), and one damaged message among good ones (was
    rosbags' error): LogErrors naming the topic, and the message's number."""
    _bag(tmp_path / "empty", [])
    with pytest.raises(LogError, match=r"topic /joint_states .* holds no messages"):
        read_log(tmp_path / "empty", n=N)
    t, q, tau = _signals()
    msgs = [(10**9 + i * 10**7, _joint_state(10**9 + i * 10**7, q[i], tau[i])) for i in range(20)]
    msgs[7] = (msgs[7][0], b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a CDR header, then a string length of 2^31
    _bag(tmp_path / "corrupt", msgs)
    with pytest.raises(LogError, match=r"message 8 on /joint_states .* is damaged") as e:
        read_log(tmp_path / "corrupt", n=N)
    assert e.value.row == 8


def test_absurd_torque_is_a_corrupt_sample(tmp_path):
    """A torque of 1e300 N·m (it made identification die with LinAlgError): a LogError naming channel and line."""
    t, q, tau = _signals()
    tau = tau.copy()
    tau[50, 1] = 1e300
    p = tmp_path / "huge.csv"
    _write_csv(p, [repr(float(x)) for x in t], q, tau)
    with pytest.raises(LogError, match=r"row 52: channel 'tau2_Nm' is 1e\+300") as e:
        read_log(p, n=N)
    assert e.value.channel == "tau2_Nm" and e.value.row == 52  # line 52 of the file: header, then row 51


def test_bytes_path_and_complex_input_are_argument_errors():
    with pytest.raises(ArgumentError, match=r"b'x.csv' \(bytes\); expected a str or pathlib.Path"):
        read_log(b"x.csv", n=N)
    arm = zerog.paper_arm()
    q = np.array([0.1, 0.2 + 1e-3j, 0.3])
    with pytest.raises(ArgumentError, match="q holds complex numbers"):
        zerog.inverse_dynamics(arm, zerog.Orbit(), q, np.zeros(3), np.zeros(3))
    with pytest.raises(ArgumentError, match="qdd holds complex numbers"):
        zerog.inverse_dynamics(arm, zerog.Orbit(), np.zeros(3), np.zeros(3), [0, 1j, 0])


# ---------------------------------------------------------------------------------------------------------------
# item 11: column maps
# ---------------------------------------------------------------------------------------------------------------


def test_duplicate_column_map_entries_are_refused():
    """q1 given twice: refused naming both (it was: the last one won)."""
    with pytest.raises(LogError, match=r"q1 is given twice \('q1=a\[deg\]' and 'q1=b'\)"):
        readers.ColumnMap.parse("q1=a[deg], q2=x, q1=b", N)
    with pytest.raises(LogError, match="t is given twice"):
        readers.ColumnMap.parse("t=time[ms]\nt=clock", N)


# ---------------------------------------------------------------------------------------------------------------
# the command line: these are bad input, exit 2, one clear line, no traceback
# ---------------------------------------------------------------------------------------------------------------


def test_cli_exit_status_2_for_a_fifo_log_and_unbounded_excite(tmp_path):
    from typer.testing import CliRunner

    from zerog.cli import app

    with fifo_with_writer(tmp_path / "pipe.csv", _csv_bytes()) as p:
        r = CliRunner().invoke(app, ["analyse", str(p), "--scenario", "paper", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert "named pipe" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["excite", "--scenario", "paper", "--harmonics", "1000", "--out", str(tmp_path / "e")])
    assert r.exit_code == 2, r.output
    assert "harmonics = 1000" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists() and not (tmp_path / "e").exists()
