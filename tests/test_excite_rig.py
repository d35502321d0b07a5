"""`zerog excite` output a rig can run: from rest at the start posture and back, within every limit it prints,
with its figure, and a trajectory.csv that replays as a scenario's [trajectory] type = "table"."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from zerog.cli import app

ARM = """
[arm]
[[arm.links]]
a = 0.5
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.01, 0.05, 0.05]
limits = [-0.9, 1.2]
velocity_limit = 0.6
viscous = 0.1
[[arm.links]]
alpha = 1.5707963267948966
a = 0.4
mass = 1.0
com = [-0.2, 0.0, 0.0]
inertia = [0.01, 0.02, 0.02]
acceleration_limit = 1.5
[field]
type = "offload"
unloading_error = -0.005
[run]
crosscheck = false
"""

EXCITE = ARM + """
[trajectory]
type = "minimum-jerk"
q0 = [0.2, -0.3]
q1 = [0.3, -0.2]
duration = 1.0
samples = 11
"""

REPLAY = ARM + """
[trajectory]
type = "table"
file = "trajectory.csv"
"""


@pytest.fixture(scope="module")
def excited(tmp_path_factory):
    d = tmp_path_factory.mktemp("excite")
    (d / "s.toml").write_text(EXCITE)
    out = d / "out"
    r = CliRunner().invoke(app, ["excite", "--scenario", str(d / "s.toml"), "--out", str(out), "--harmonics", "1",
                                 "--period", "4", "--ramp", "3", "--starts", "1", "--rate-hz", "50",
                                 "--max-joint-speed", "0.8", "--max-joint-acc", "2.5", "--max-excursion-deg", "30"])
    assert r.exit_code == 0, r.output
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    return r.output, out, data


def test_starts_and_ends_at_rest_at_the_start_posture(excited):
    """q = (0.2, −0.3) rad, q̇ = q̈ = 0 at both ends (the blend's w, ẇ, ẅ are 0 there: exact but for rounding)."""
    _, _, d = excited
    assert d["t_s"][0] == 0.0 and d["t_s"][-1] == pytest.approx(2 * 3 + 4, abs=1e-12)
    for row in (0, -1):
        assert [d["q1_rad"][row], d["q2_rad"][row]] == pytest.approx([0.2, -0.3], abs=1e-15)
        for k in ("qd1_rad_s", "qd2_rad_s", "qdd1_rad_s2", "qdd2_rad_s2"):
            assert abs(d[k][row]) <= 1e-15
    assert np.max(np.abs(d["qd1_rad_s"])) > 0.05  # it does move


def _printed_limits(output: str):
    """(name, value, relation, limit, unit, source) of every printed limit line."""
    pat = re.compile(r"^\s+(.+?): (-?[\d.e+-]+) (\S+) (≤|≥) (?:upper limit|lower limit|limit) (-?[\d.e+-]+) \S+ "
                     r"\((.+)\): kept$")
    out = []
    for line in output.splitlines():
        m = pat.match(line)
        if m:
            out.append((m.group(1), float(m.group(2)), m.group(4), float(m.group(5)), m.group(3), m.group(6)))
    return out


def test_stays_within_every_printed_limit_and_names_where_each_came_from(excited):
    output, _, d = excited
    lims = {name: (rel, lim, unit, src) for name, _, rel, lim, unit, src in _printed_limits(output)}
    q = np.column_stack([d["q1_rad"], d["q2_rad"]])
    qd = np.column_stack([d["qd1_rad_s"], d["qd2_rad_s"]])
    qdd = np.column_stack([d["qdd1_rad_s2"], d["qdd2_rad_s2"]])
    expected = {  # name: (data, relation, limit, unit, source), the limits as given in the scenario or the options
        "joint 1 position, highest": (q[:, 0].max(), "≤", 1.2, "rad", "arm.links[1].limits"),
        "joint 1 position, lowest": (q[:, 0].min(), "≥", -0.9, "rad", "arm.links[1].limits"),
        "joint 1 speed |q̇1|": (np.abs(qd[:, 0]).max(), "≤", 0.6, "rad/s", "arm.links[1].velocity_limit"),
        "joint 2 speed |q̇2|": (np.abs(qd[:, 1]).max(), "≤", 0.8, "rad/s", "--max-joint-speed = 0.8"),
        "joint 1 acceleration |q̈1|": (np.abs(qdd[:, 0]).max(), "≤", 2.5, "rad/s²", "--max-joint-acc = 2.5"),
        "joint 2 acceleration |q̈2|": (np.abs(qdd[:, 1]).max(), "≤", 1.5, "rad/s²", "arm.links[2].acceleration_limit"),
    }
    for j, q0 in enumerate((0.2, -0.3)):
        expected[f"joint {j + 1} excursion from the start posture"] = (np.abs(q[:, j] - q0).max(), "≤",
                                                                       np.radians(30), "rad",
                                                                       "--max-excursion-deg = 30")
    for name, (value, rel, lim, unit, src) in expected.items():
        assert name in lims, (name, output)
        prel, plim, punit, psrc = lims[name]
        assert (prel, punit, psrc) == (rel, unit, src) and plim == pytest.approx(lim, rel=1e-3)
        assert value <= lim if rel == "≤" else value >= lim
    assert "BROKEN" not in output


def test_writes_its_figure(excited):
    _, out, _ = excited
    png = (out / "motion.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert "motion.png" in json.loads((out / "summary.json").read_text())["files"]


def test_trajectory_csv_replays_as_a_table_scenario(excited):
    """`zerog check` accepts the replay scenario; its torques (inverse_dynamics along the table) equal those of the
    excite motion rebuilt from summary.json's coefficients (the Fourier series, the ramps), at the CSV's times, to
    rounding (1e-10 of the peak: the quintic meets q, q̇, q̈ at every row, and the CSV holds them to repr)."""
    from zerog.dynamics import inverse_dynamics
    from zerog.scenario import load
    from zerog.groundtest.excitation import FourierTrajectory, RampedExcitation

    _, out, d = excited
    (out / "replay.toml").write_text(REPLAY)
    r = CliRunner().invoke(app, ["check", str(out / "replay.toml")])
    assert r.exit_code == 0, r.output
    sc = load(out / "replay.toml")
    assert sc.kind == "table" and sc.trajectory.spline == "quintic Hermite"
    np.testing.assert_array_equal(sc.t, d["t_s"])
    tau_replay = inverse_dynamics(sc.arm, sc.field, *sc.trajectory(sc.t))
    s = json.loads((out / "summary.json").read_text())["trajectory"]
    f = FourierTrajectory(np.array(s["q0_rad"]), np.array(s["a_rad_s"]), np.array(s["b_rad_s"]), f0=s["f0_hz"],
                          duration=s["period_s"])
    ex = RampedExcitation(f, ramp=s["ramp_s"], cycles=s["cycles"])
    tau_ex = inverse_dynamics(sc.arm, sc.field, *ex(sc.t))
    np.testing.assert_allclose(tau_replay, tau_ex, rtol=0, atol=1e-10 * np.max(np.abs(tau_ex)))
