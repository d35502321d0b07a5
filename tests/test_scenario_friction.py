"""Joint friction, torque offsets and speed/acceleration limits in scenarios, and the [log] column map.

The torques ``zerog run`` reports for every field are the rigid-body torques plus the joint law
τ_f = b·q̇ + τc·tanh(q̇/ε) + o (ε = 1e-3 rad/s, zerog.arm.COULOMB_SMOOTHING): the tests take the difference of
the same scenario with and without the friction keys and compare it with that formula written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from zerog.errors import ScenarioError
from zerog.scenario import loads_text

TWO_LINKS = """
[arm]
[[arm.links]]
a = 0.5
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.01, 0.05, 0.05]
{first}
[[arm.links]]
a = 0.4
mass = 1.0
com = [-0.2, 0.0, 0.0]
inertia = [0.01, 0.02, 0.02]
{second}
[field]
type = "ground"
[trajectory]
type = "minimum-jerk"
q0 = [0.0, 0.2]
q1 = [1.0, -0.5]
duration = 2.0
samples = 41
[run]
crosscheck = false
{extra}
"""

FRICTION_1 = "viscous = 0.3\ncoulomb = 0.2\ntorque_offset = -0.1"
FRICTION_2 = "viscous = 0.05\ntorque_offset = 0.25\nvelocity_limit = 2.0\nacceleration_limit = 4.0"


def _text(first="", second="", extra=""):
    return TWO_LINKS.format(first=first, second=second, extra=extra)


def test_friction_keys_reach_the_links_and_the_design_values():
    sc = loads_text(_text(FRICTION_1, FRICTION_2))
    l1, l2 = sc.arm.links
    assert (l1.viscous, l1.coulomb, l1.torque_offset) == (0.3, 0.2, -0.1)
    assert (l2.viscous, l2.coulomb, l2.torque_offset) == (0.05, 0.0, 0.25)
    assert l2.velocity_limit == 2.0 and l2.acceleration_limit == 4.0 and math.isinf(l1.velocity_limit)
    d = sc.design_joint_params()
    assert d == {("j", 0, "viscous"): 0.3, ("j", 0, "coulomb"): 0.2, ("j", 0, "offset"): -0.1,
                 ("j", 1, "viscous"): 0.05, ("j", 1, "coulomb"): 0.0, ("j", 1, "offset"): 0.25}


def test_every_fields_torques_change_by_exactly_the_friction_law():
    """τ(with the keys) − τ(without), for the test field (ground) and the orbit and 1 g comparisons, equals
    b·q̇ + τc·tanh(q̇/ε) + o per joint, with ε = 1e-3 rad/s, to rounding of the torques (1e-12 of their size)."""
    from zerog.job import compute

    plain = compute(loads_text(_text()), crosscheck=False, forward_check=False)
    fric = compute(loads_text(_text(FRICTION_1, FRICTION_2)), crosscheck=False, forward_check=False)
    qd = plain.test.qd
    b, c, o = np.array([0.3, 0.05]), np.array([0.2, 0.0]), np.array([-0.1, 0.25])
    hand = b * qd + c * np.tanh(qd / 1e-3) + o
    assert np.max(np.abs(hand)) > 0.2  # the law is not negligible along this motion
    scale = np.max(np.abs(plain.test.tau))
    np.testing.assert_allclose(fric.test.tau - plain.test.tau, hand, rtol=0, atol=1e-12 * scale)
    for key in ("orbit", "ground"):
        np.testing.assert_allclose(fric.compare[key].tau - plain.compare[key].tau, hand, rtol=0, atol=1e-12 * scale)
    from zerog.job import summary

    peaks = summary(fric)["ground"]["parts_peak_Nm"]
    assert peaks["joint_friction_offset"] == pytest.approx(np.max(np.abs(hand), axis=0).tolist(), rel=1e-12)
    assert "joint_friction_offset" not in summary(plain)["ground"]["parts_peak_Nm"]


def test_a_catalogue_arm_takes_one_value_per_joint():
    text = """
[arm]
catalogue = "paper"
viscous = [0.1, 0.2, 0.3]
coulomb = [0.0, 0.5, 0.0]
torque_offset = [0.0, 0.0, -0.3]
velocity_limit = [0.5, 0.6, 0.7]
[field]
type = "orbit"
[trajectory]
type = "minimum-jerk"
q0 = [0.0, 0.2, -0.4]
q1 = [0.1, 0.3, -0.3]
duration = 2.0
samples = 11
[run]
crosscheck = false
"""
    sc = loads_text(text, file="cat.toml")
    assert [lk.viscous for lk in sc.arm.links] == [0.1, 0.2, 0.3]
    assert sc.arm.links[1].coulomb == 0.5 and sc.arm.links[2].torque_offset == -0.3
    assert sc.arm.qd_max.tolist() == [0.5, 0.6, 0.7] and np.all(np.isinf(sc.arm.qdd_max))
    with pytest.raises(ScenarioError) as e:
        loads_text(text.replace("viscous = [0.1, 0.2, 0.3]", "viscous = [0.1, 0.2]"), file="cat.toml")
    assert e.value.key == "arm.viscous" and e.value.line == 4 and "3 numbers" in str(e.value)


@pytest.mark.parametrize("first, extra, key, words", [
    ("viscous = -0.3", "", "arm.links[1].viscous", "≥ 0"),
    ("coulomb = nan", "", "arm.links[1].coulomb", "expected"),
    ("velocity_limit = 0.0", "", "arm.links[1].velocity_limit", "> 0"),
    ("friction = 0.3", "", "arm.links[1].friction", "unknown key"),
    ("", "[log.columns]\nspeed1 = \"v1\"", "log.columns.speed1", "unknown key"),
    ("", "[log.columns]\nq3 = \"enc3[deg]\"", "log.columns.q3", "unknown key"),
    ("", "[log.columns]\nq1 = \"enc1[furlong]\"", "log.columns.q1", "furlong"),
    ("", "[log.columns]\nq1 = 3", "log.columns.q1", "channel name"),
    ("", "[log]\ncolumn = 3", "log.column", "did you mean columns"),
])
def test_bad_keys_are_refused_with_file_line_and_key(first, extra, key, words):
    text = _text(first, "", extra)
    with pytest.raises(ScenarioError) as e:
        loads_text(text, file="bad.toml")
    assert e.value.key == key, str(e.value)
    lines = text.splitlines()
    table = "[arm.links]]" if key.startswith("arm.links[1]") else f"[{key.rsplit('.', 1)[0]}]"
    first_line = next(i for i, ln in enumerate(lines) if ln.strip().endswith(table))
    line = next(i for i, ln in enumerate(lines[first_line:], start=first_line + 1)
                if ln.split("=")[0].strip() == key.rsplit(".", 1)[-1])
    assert str(e.value).startswith(f"bad.toml:{line}: {key}") and words in str(e.value), str(e.value)


def test_per_joint_arm_keys_are_refused_beside_links():
    with pytest.raises(ScenarioError) as e:
        loads_text(_text(extra="").replace("[arm]\n", "[arm]\nviscous = [0.1, 0.2]\n"), file="x.toml")
    assert e.value.key == "arm.viscous" and "arm.links[k].viscous" in str(e.value)


def test_log_columns_are_the_analyse_column_map():
    from zerog.groundtest.readers import ColumnMap

    sc = loads_text(_text(extra='[log.columns]\nt = "time[ms]"\nq2 = "enc2[deg]"\ntau1 = "trq1[mN*m]"'))
    assert sc.columns == ColumnMap.parse("t=time[ms], q2=enc2[deg], tau1=trq1[mN*m]", 2)
    assert loads_text(_text()).columns is None


def test_analyse_reads_the_log_with_the_scenarios_column_map(tmp_path):
    """A log whose channels are named and scaled as the scenario's [log.columns] says (time in ms, angles in
    degrees, torques in mN·m): zerog analyse without --columns reads it through the map (its summary records the
    log's span in s and the channels read), and the same scenario without [log.columns] refuses it (no t_s column: exit 2)."""
    import json

    from typer.testing import CliRunner

    from zerog.cli import app
    from zerog.dynamics import inverse_dynamics

    offload = 'type = "offload"\nunloading_error = -0.005'
    base = _text(FRICTION_1, FRICTION_2).replace('type = "ground"', offload)
    sc = loads_text(base)
    t = np.linspace(0.0, 2.0, 201)
    q, qd, qdd = sc.trajectory(t)
    tau = inverse_dynamics(sc.arm, sc.field, q, qd, qdd)
    log = tmp_path / "log.csv"
    rows = ["time,enc1,enc2,trq1,trq2"] + [",".join(repr(float(x)) for x in (1e3 * t[k], *np.degrees(q[k]),
                                                                           *(1e3 * tau[k]))) for k in range(t.size)]
    log.write_text("\n".join(rows) + "\n")
    cols = '[log.columns]\nt = "time[ms]"\nq1 = "enc1[deg]"\nq2 = "enc2[deg]"\ntau1 = "trq1[mN*m]"\ntau2 = "trq2[mN*m]"'
    (tmp_path / "with.toml").write_text(_text(FRICTION_1, FRICTION_2, cols).replace('type = "ground"', offload))
    (tmp_path / "without.toml").write_text(base)
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", str(tmp_path / "without.toml"),
                                 "--out", str(tmp_path / "o1")])
    assert r.exit_code == 2 and "t_s" in r.output, r.output
    r = CliRunner().invoke(app, ["analyse", str(log), "--scenario", str(tmp_path / "with.toml"),
                                 "--out", str(tmp_path / "o2")])
    assert r.exit_code in (0, 1, 4), r.output  # read and analysed (1, 4: verdicts on the fit, not on the input)
    s = json.loads((tmp_path / "o2" / "summary.json").read_text())
    assert s["log"]["span_s"] == pytest.approx([0.0, 2.0]) and s["log"]["channels"] == ["enc1", "enc2", "trq1", "trq2"]
