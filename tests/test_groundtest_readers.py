"""Test logs in: each format written by its own library (csv, npTDMS, rosbags) reads back to the same arrays;
bad logs give messages that name the file, the channel and the row."""

import csv
import math

import numpy as np
import pytest

import zerog
from zerog.errors import LogError, ZerogError
from zerog.groundtest import ColumnMap, read_log

N = 3
K = 201
RATE = 100.0


@pytest.fixture(scope="module")
def signals():
    """A smooth 3-joint log: q in rad, tau in N·m, 100 Hz, 2 s."""
    t = np.arange(K) / RATE
    q = np.column_stack([0.3 * np.sin(2 * np.pi * 0.5 * t + k) for k in range(N)])
    tau = np.column_stack([2.0 * np.cos(2 * np.pi * 0.7 * t + k) + k for k in range(N)])
    return t, q, tau


def write_default_csv(path, t, q, tau, *, header=None, rows=None):
    header = header or ["t_s"] + [f"q{k}_rad" for k in range(1, N + 1)] + [f"tau{k}_Nm" for k in range(1, N + 1)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(t.size) if rows is None else rows:
            w.writerow([repr(float(t[i]))] + [repr(float(x)) for x in q[i]] + [repr(float(x)) for x in tau[i]])


def test_csv_round_trip(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "log.csv"
    write_default_csv(p, t, q, tau)
    log = read_log(p, n=N)
    assert log.format == "csv" and log.rate_hz == pytest.approx(RATE)
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.tau, tau)
    assert log.notes == ()


def test_csv_column_map_units(tmp_path, signals):
    """Degrees, milliseconds and mN·m under other names come back in SI (factors by hand: π/180, 1e-3, 1e-3)."""
    t, q, tau = signals
    p = tmp_path / "lab.csv"
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh, delimiter=";")
        w.writerow(["time_ms", "trq_c", "ang_a", "ang_b", "ang_c", "trq_a", "trq_b"])
        for i in range(K):
            w.writerow([t[i] * 1000.0, tau[i, 2] * 1000.0, math.degrees(q[i, 0]), math.degrees(q[i, 1]),
                        math.degrees(q[i, 2]), tau[i, 0] * 1000.0, tau[i, 1] * 1000.0])
    cmap = "t=time_ms[ms], q1=ang_a[deg], q2=ang_b[deg], q3=ang_c[deg], tau1=trq_a[mNm], tau2=trq_b[mNm], tau3=trq_c[mNm]"
    log = read_log(p, n=N, columns=cmap)
    np.testing.assert_allclose(log.t, t, atol=1e-12)
    np.testing.assert_allclose(log.q, q, atol=1e-12)
    np.testing.assert_allclose(log.tau, tau, atol=1e-12)
    assert any("deg" in s for s in log.notes)


def test_tdms_round_trip(tmp_path, signals):
    """Written with npTDMS as waveforms (wf_increment), read back to the same arrays."""
    from nptdms import ChannelObject, TdmsWriter

    t, q, tau = signals
    p = tmp_path / "log.tdms"
    props = {"wf_start_offset": 0.0, "wf_increment": 1.0 / RATE}
    with TdmsWriter(p) as w:
        objs = [ChannelObject("joints", f"q{k + 1}_rad", q[:, k], properties=dict(props, unit_string="rad"))
                for k in range(N)]
        objs += [ChannelObject("joints", f"tau{k + 1}_Nm", tau[:, k], properties=dict(props, unit_string="N*m"))
                 for k in range(N)]
        w.write_segment(objs)
    log = read_log(p, n=N)
    assert log.format == "tdms"
    np.testing.assert_allclose(log.t, t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.tau, tau)


def test_tdms_time_channel_and_unit_string(tmp_path, signals):
    """A time channel; a channel whose unit_string says deg is converted (π/180)."""
    from nptdms import ChannelObject, TdmsWriter

    t, q, tau = signals
    p = tmp_path / "log.tdms"
    with TdmsWriter(p) as w:
        objs = [ChannelObject("g", "t_s", t)]
        objs += [ChannelObject("g", f"q{k + 1}_rad", np.degrees(q[:, k]), properties={"unit_string": "deg"})
                 for k in range(N)]
        objs += [ChannelObject("g", f"tau{k + 1}_Nm", tau[:, k]) for k in range(N)]
        w.write_segment(objs)
    log = read_log(p, n=N)
    np.testing.assert_allclose(log.q, q, atol=1e-12)
    assert any("unit_string" in s for s in log.notes)


def _write_bag(path, t, q, tau, storage, names=("j1", "j2", "j3")):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState, Header, Time = (ts.types[k] for k in
                                ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conn = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for i in range(t.size):
            ns = int(round(t[i] * 1e9)) + 1_000_000_000
            msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                             name=list(names), position=q[i].astype(np.float64), velocity=np.zeros(0),
                             effort=tau[i].astype(np.float64))
            w.write(conn, ns, ts.serialize_cdr(msg, JointState.__msgtype__))


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbag_round_trip(tmp_path, signals, storage):
    t, q, tau = signals
    p = tmp_path / f"bag_{storage}"
    _write_bag(p, t, q, tau, storage)
    log = read_log(p, n=N)
    assert log.format == "ros2"
    np.testing.assert_allclose(log.t, t - t[0], rtol=0, atol=1e-9)  # s since the first stamp (1 s after the epoch)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-6 * 0.3)  # resampled over ns-rounded stamps
    assert any("since the first (1970-01-01T00:00:01.000000 UTC)" in s for s in log.notes), log.notes
    np.testing.assert_allclose(log.tau, tau, rtol=0, atol=1e-6 * 2.0)


def _bag_of(path, recorded_ns, stamp_ns, q, tau):
    """A ROS 2 bag (MCAP) written by rosbags: message i recorded at recorded_ns[i] (the bag's log time), its
    header stamped stamp_ns[i] (both integer ns since the Unix epoch)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState, Header, Time = (ts.types[k] for k in
                                ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for i, (rec, ns) in enumerate(zip(recorded_ns, stamp_ns)):
            msg = JointState(header=Header(stamp=Time(sec=int(ns) // 10**9, nanosec=int(ns) % 10**9), frame_id=""),
                             name=["j1", "j2", "j3"], position=np.asarray(q[i], np.float64), velocity=np.zeros(0),
                             effort=np.asarray(tau[i], np.float64))
            w.write(conn, int(rec), ts.serialize_cdr(msg, JointState.__msgtype__))


#: 2024-05-01T12:00:00Z in s since the Unix epoch (date -u -d 2024-05-01T12:00:00Z +%s)
EPOCH_2024 = 1_714_564_800


def test_rosbag_absolute_stamps_keep_the_nanosecond(tmp_path):
    """Header stamps of 2024 at 1 kHz, 123 ns past each millisecond: read as integer ns, the time is s since the
    first stamp, exactly k·1 ms, and the rate 1000 Hz. (As floats, sec + nanosec·1e-9 near 1.7e9 s has a
    resolution of 2^-22 s ≈ 0.24 µs: the steps came out jittered by that much, and the time 1.7e9 s.) The note
    gives the first stamp's UTC date."""
    k = np.arange(1001)
    stamps = EPOCH_2024 * 10**9 + k * 1_000_000 + 123
    q = np.column_stack([0.2 * np.sin(2 * np.pi * 1.0 * k / 1000 + j) for j in range(N)])
    tau = np.column_stack([np.cos(2 * np.pi * 0.5 * k / 1000 + j) for j in range(N)])
    _bag_of(tmp_path / "bag", stamps + 40_000, stamps, q, tau)  # recorded 40 µs after each stamp
    log = read_log(tmp_path / "bag", n=N)
    np.testing.assert_allclose(log.t, k * 1e-3, rtol=0, atol=1e-12)  # a few ulps of 1 s
    assert log.rate_hz == pytest.approx(1000.0, rel=1e-12)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-12)  # on the stamps: nothing to interpolate
    assert any("header stamps" in s and "(2024-05-01T12:00:00.000000 UTC)" in s for s in log.notes), log.notes


def test_rosbag_unstamped_messages_take_the_recording_time(tmp_path, signals):
    """A driver that leaves every header stamp 0: the bag's recording times (100 Hz, 2024) are the time, for
    every message, and the note says so."""
    t, q, tau = signals
    rec = EPOCH_2024 * 10**9 + np.arange(K) * 10_000_000
    _bag_of(tmp_path / "bag", rec, np.zeros(K, np.int64), q, tau)
    log = read_log(tmp_path / "bag", n=N)
    np.testing.assert_allclose(log.t, np.arange(K) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-12)
    assert any("recording time" in s and "every JointState header stamp" in s for s in log.notes), log.notes


def test_rosbag_partly_stamped_messages_never_mix_the_clocks(tmp_path, signals):
    """Header stamps 0.5 s behind the recording time on every other message, 0 on the rest: mixing the two clocks
    (the reader did, message by message) would give a time that jumps back and forth by 0.5 s. The recording time
    of every message is the time, and the note counts the unstamped ones."""
    t, q, tau = signals
    rec = EPOCH_2024 * 10**9 + np.arange(K) * 10_000_000
    stamps = np.where(np.arange(K) % 2 == 0, rec - 500_000_000, 0)
    _bag_of(tmp_path / "bag", rec, stamps, q, tau)
    log = read_log(tmp_path / "bag", n=N)
    np.testing.assert_allclose(log.t, np.arange(K) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.tau, tau, rtol=0, atol=1e-12)
    assert any(f"{K // 2} of the {K} JointState header stamps" in s and "(the first: message 2)" in s
               for s in log.notes), log.notes


def test_rosbag_messages_recorded_out_of_stamp_order(tmp_path, signals):
    """Two messages recorded in the other order than their stamps (transport delay): the log follows the stamps,
    and a note says it."""
    t, q, tau = signals
    stamps = EPOCH_2024 * 10**9 + np.arange(K) * 10_000_000
    order = np.arange(K)
    order[[50, 51]] = [51, 50]  # message 51 reached the recorder before message 50
    _bag_of(tmp_path / "bag", stamps[np.arange(K)] + 1000, stamps[order], q[order], tau[order])
    log = read_log(tmp_path / "bag", n=N)
    np.testing.assert_allclose(log.t, np.arange(K) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.q, q, rtol=0, atol=1e-12)
    assert any("1 message(s) on /joint_states were recorded after a later-stamped one" in s for s in log.notes)


def test_rosbag_joint_names_map(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "bag"
    _write_bag(p, t, q, tau, "mcap", names=("c", "a", "b"))  # stored order c, a, b = joints 1, 2, 3's data
    log = read_log(p, n=N, columns="q1=a, q2=b, q3=c, tau1=a, tau2=b, tau3=c")
    np.testing.assert_allclose(log.q[:, 0], q[:, 1], atol=1e-6)
    np.testing.assert_allclose(log.tau[:, 2], tau[:, 0], atol=1e-5)
    with pytest.raises(LogError, match=r"no joint 'elbow' \(joint 2\)"):
        read_log(p, n=N, columns="q2=elbow")


# ---------------------------------------------------------------------------
# bad logs
# ---------------------------------------------------------------------------


def test_missing_joint(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "short.csv"
    header = ["t_s", "q1_rad", "q2_rad", "q4_rad", "tau1_Nm", "tau2_Nm", "tau3_Nm"]
    write_default_csv(p, t, q, tau, header=header)
    with pytest.raises(LogError) as e:
        read_log(p, n=N)
    msg = str(e.value)
    assert str(p) in msg and "'q3_rad' (joint 3's angle)" in msg and e.value.channel == "q3_rad"
    assert isinstance(e.value, ZerogError) and isinstance(e.value, ValueError)


def test_unsorted_time(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "unsorted.csv"
    rows = list(range(K))
    rows[50], rows[51] = 51, 50
    write_default_csv(p, t, q, tau, rows=rows)
    with pytest.raises(LogError, match=r"row 53: time runs backwards in channel 'q1_rad'") as e:
        read_log(p, n=N)
    assert e.value.row == 53 and str(p) in str(e.value)  # header is line 1, sample 51 (t = 0.50 s after 0.51 s) line 53


def test_nan_run(tmp_path, signals):
    t, q, tau = signals
    q = q.copy()
    q[100:110, 1] = np.nan
    p = tmp_path / "nan.csv"
    write_default_csv(p, t, q, tau)
    with pytest.raises(LogError, match=r"rows 102–111: channel 'q2_rad' is NaN \(or empty\) for 10 samples") as e:
        read_log(p, n=N)
    assert e.value.channel == "q2_rad"


def test_single_nan_interpolated(tmp_path, signals):
    t, q, tau = signals
    q2 = q.copy()
    q2[100, 1] = np.nan
    p = tmp_path / "nan1.csv"
    write_default_csv(p, t, q2, tau)
    log = read_log(p, n=N)
    assert abs(log.q[100, 1] - 0.5 * (q[99, 1] + q[101, 1])) < 1e-15
    assert any("NaN" in s and "102" in s for s in log.notes)


def test_degrees_in_radian_column(tmp_path, signals):
    t, q, tau = signals
    qd = q.copy()
    qd[:, 2] = np.degrees(q[:, 2]) + 20.0  # up to ~37: more than a full turn in rad
    p = tmp_path / "deg.csv"
    write_default_csv(p, t, qd, tau)
    with pytest.raises(LogError, match=r"'q3_rad' \(joint 3\) is declared in rad .* looks like degrees") as e:
        read_log(p, n=N)
    assert e.value.channel == "q3_rad"


def test_degrees_by_joint_limits(tmp_path, signals):
    """Small angles in degrees (under a turn) are caught by the joint limits: 3° read as 3 rad is past ±1 rad."""
    import dataclasses

    t, q, tau = signals
    arm = zerog.Arm([dataclasses.replace(lk, limits=(-1.0, 1.0)) for lk in zerog.paper_arm().links])
    qs = q.copy()
    qs[:, 1] = 3.0 + 0.5 * np.sin(t)  # degrees, written into the rad column
    p = tmp_path / "deg2.csv"
    write_default_csv(p, t, qs, tau)
    with pytest.raises(LogError, match="'q2_rad' .* outside the joint limits; it looks like degrees"):
        read_log(p, arm=arm)
    write_default_csv(p, t, q, tau)
    assert read_log(p, arm=arm).n == 3  # the same arm accepts the log in radians


def test_gap_and_duplicates(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "gap.csv"
    write_default_csv(p, t, q, tau, rows=list(range(0, 80)) + list(range(120, K)))
    with pytest.raises(LogError, match=r"rows 81–82: channel 'q1_rad' has a gap of 0.41 s"):
        read_log(p, n=N)
    p2 = tmp_path / "dup.csv"
    write_default_csv(p2, t, q, tau, rows=list(range(0, 80)) + [79] + list(range(80, K)))
    log = read_log(p2, n=N)
    np.testing.assert_array_equal(log.q, q)
    assert any("duplicate time stamp" in s and "82" in s for s in log.notes)


def test_non_number_and_bad_map(tmp_path, signals):
    t, q, tau = signals
    p = tmp_path / "txt.csv"
    write_default_csv(p, t, q, tau)
    lines = p.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[2], "abc", 1)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=r"txt.csv:6: column 'q2_rad' = 'abc'; expected a number"):
        read_log(p, n=N)
    with pytest.raises(LogError, match=r"angle unit 'grad'"):
        ColumnMap.parse("q1=x[grad]", 3)
    with pytest.raises(LogError, match=r"joint 4; expected a joint number in 1..3"):
        ColumnMap.parse("q4=x", 3)


def test_irregular_sampling_resampled(tmp_path, signals):
    """Jittered stamps of a linear signal resample exactly onto the uniform base (linear interpolation of a line)."""
    rng = np.random.default_rng(3)
    t = np.arange(K) / RATE + rng.uniform(-0.2, 0.2, K) / RATE
    q = np.column_stack([0.1 * t + k for k in range(N)])
    tau = np.column_stack([-0.5 * t + k for k in range(N)])
    p = tmp_path / "jitter.csv"
    write_default_csv(p, t, q, tau)
    log = read_log(p, n=N)
    np.testing.assert_allclose(np.diff(log.t), 1.0 / log.rate_hz, rtol=1e-9)
    np.testing.assert_allclose(log.q, np.column_stack([0.1 * log.t + k for k in range(N)]), atol=1e-12)
    assert any("resampled" in s for s in log.notes)


def test_rows_are_file_lines_past_comments(tmp_path, signals):
    """A comment line inside the data shifts the lines: the NaN run is reported at its lines in the file."""
    t, q, tau = signals
    q = q.copy()
    q[100:106, 0] = np.nan
    p = tmp_path / "c.csv"
    write_default_csv(p, t, q, tau)
    lines = p.read_text().splitlines()
    lines.insert(10, "# operator note: valve opened")
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=r"rows 103–108: channel 'q1_rad'"):  # samples 100-105: lines 102-107, +1
        read_log(p, n=N)


def test_tdms_unit_string_disagreeing_with_the_map(tmp_path, signals):
    from nptdms import ChannelObject, TdmsWriter

    t, q, tau = signals
    p = tmp_path / "u.tdms"
    props = {"wf_start_offset": 0.0, "wf_increment": 1.0 / RATE}
    with TdmsWriter(p) as w:
        objs = [ChannelObject("g", f"q{k + 1}_rad", q[:, k], properties=dict(props, unit_string="mrad")) for k in range(N)]
        objs += [ChannelObject("g", f"tau{k + 1}_Nm", tau[:, k], properties=dict(props, unit_string="deg"))
                 for k in range(N)]
        w.write_segment(objs)
    with pytest.raises(LogError, match=r"channel 'q1_rad' has unit_string 'mrad' but the column map says 'deg'"):
        read_log(p, n=N, columns="q1=q1_rad[deg]")
    with pytest.raises(LogError, match=r"channel 'tau1_Nm' has unit_string 'deg'"):
        read_log(p, n=N)
