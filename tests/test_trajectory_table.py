"""[trajectory] type = "table": a motion from a CSV, interpolated by a stated spline.

Reference motion: q(t) = A·sin(ωt) per joint, known analytically with every derivative. Error bounds used:

- cubic spline through q (not-a-knot): away from the two end segments, the error of a cubic spline
  interpolant with exact end slopes is ≤ 5/384·h⁴·max|q⁗| (Hall & Meyer, J. Approx. Theory 16, 1976);
  not-a-knot ends perturb it by a term that decays geometrically (factor 2 − √3 ≈ 0.27 per knot) into the
  interior, so 3 segments in the bound holds to within that factor: checked with a factor 2 on the interior;
  q̇ and q̈ converge as h³ and h², checked by halving h (error ratio > 2³/2 and 2²/2).
- quintic Hermite through q, q̇, q̈: the remainder q⁽⁶⁾(ξ)/6!·τ³(h − τ)³ gives ≤ h⁶/23040·max|q⁽⁶⁾|.
"""

from __future__ import annotations

import numpy as np
import pytest

from zerog.errors import ScenarioError, TrajectoryError
from zerog.scenario import load
from zerog.trajectory import Table

A, W = np.array([0.8, -0.5]), np.array([1.3, 2.1])  # amplitude rad, angular frequency rad/s


def _exact(t):
    t = np.asarray(t, float)[:, None]
    return A * np.sin(W * t), A * W * np.cos(W * t), -A * W**2 * np.sin(W * t)


def _cubic_errors(h, T=3.0):
    t = np.arange(0.0, T + h / 2, h)
    tb = Table(t, _exact(t)[0])
    inner = np.linspace(t[3], t[-4], 2001)
    return [np.max(np.abs(a - b)) for a, b in zip(tb(inner), _exact(inner))], tb, t


def test_cubic_table_meets_the_rows_and_the_analytic_motion_between():
    (eq, eqd, eqdd), tb, t = _cubic_errors(0.05)
    assert tb.spline == "not-a-knot cubic"
    np.testing.assert_allclose(tb(t)[0], _exact(t)[0], rtol=0, atol=1e-15)  # the rows themselves
    q4 = np.max(np.abs(A) * W**4)
    assert eq <= 2 * 5 / 384 * 0.05**4 * q4
    (eq2, eqd2, eqdd2), _, _ = _cubic_errors(0.025)
    assert eq / eq2 > 8 and eqd / eqd2 > 4 and eqdd / eqdd2 > 2  # orders 4, 3, 2 (with a factor 2 to spare)
    assert eqd2 < 1e-5 and eqdd2 < 1e-3


def test_quintic_table_meets_q_qd_qdd_at_the_rows_and_between():
    h = 0.1
    t = np.arange(0.0, 3.0 + h / 2, h)
    q, qd, qdd = _exact(t)
    tb = Table(t, q, qd=qd, qdd=qdd)
    assert tb.spline == "quintic Hermite"
    for got, want in zip(tb(t), (q, qd, qdd)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    mid = np.linspace(0.0, 3.0, 3001)
    bound = h**6 / 23040 * np.max(np.abs(A) * W**6)
    assert np.max(np.abs(tb(mid)[0] - _exact(mid)[0])) <= bound + 1e-15


def test_table_refuses_velocities_without_accelerations():
    t = np.linspace(0, 1, 5)
    with pytest.raises(TrajectoryError, match="qd but not qdd"):
        Table(t, _exact(t)[0], qd=_exact(t)[1])


SCENARIO = """
[arm]
[[arm.links]]
a = 0.5
mass = 2.0
com = [-0.25, 0.0, 0.0]
limits = [-1.0, 1.0]
[[arm.links]]
a = 0.4
mass = 1.0
com = [-0.2, 0.0, 0.0]
[field]
type = "ground"
[trajectory]
type = "table"
file = "{file}"
{extra}
[run]
crosscheck = false
"""


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")


def test_a_scenario_replays_a_table_relative_to_its_folder(tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    q, qd, qdd = _exact(t)
    _write(tmp_path / "m.csv", ["t_s", "q1_rad", "q2_deg", "other"],
           np.column_stack([t, q[:, 0], np.degrees(q[:, 1]), t]))
    (tmp_path / "s.toml").write_text(SCENARIO.format(file="m.csv", extra=""))
    sc = load(tmp_path / "s.toml")
    np.testing.assert_array_equal(sc.t, t)  # the table's own times by default
    np.testing.assert_allclose(sc.trajectory(t)[0], q, rtol=0, atol=1e-14)
    assert sc.trajectory.spline == "not-a-knot cubic" and sc.kind == "table"
    (tmp_path / "s2.toml").write_text(SCENARIO.format(file="m.csv", extra="samples = 11"))
    assert load(tmp_path / "s2.toml").t.size == 11


@pytest.mark.parametrize("header, change, words", [
    (["t_s", "q1_rad"], None, "q1 … q2"),
    (["t_s", "q1_rad", "q2_rad", "qd1_rad_s", "qd2_rad_s"], None, "both velocity and acceleration"),
    (["t_s", "q1_rad", "q2_rad", "qd1_rad_s"], None, "qd for every joint"),
    (["time", "q1_rad", "q2_rad"], None, "t_s"),
    (["t_s", "q1_rad", "q2_rad"], (3, 0, 0.0), "m.csv:5: t_s"),
    (["t_s", "q1_rad", "q2_rad"], (5, 1, "x"), "m.csv:7: q1_rad = 'x'"),
    (["t_s", "q1_rad", "q2_rad"], (2, 1, 1.5), "joint limits"),
])
def test_bad_tables_are_refused_at_the_file_key(tmp_path, header, change, words):
    t = np.linspace(0.0, 1.0, 11)
    cols = [t] + [0.1 * np.sin(t + k) for k in range(len(header) - 1)]
    rows = [list(r) for r in np.column_stack(cols)]
    if change:
        rows[change[0]][change[1]] = change[2]
    (tmp_path / "m.csv").write_text(",".join(header) + "\n" + "\n".join(",".join(str(x) for x in r) for r in rows))
    (tmp_path / "s.toml").write_text(SCENARIO.format(file="m.csv", extra=""))
    with pytest.raises(ScenarioError) as e:
        load(tmp_path / "s.toml")
    line = 1 + (tmp_path / "s.toml").read_text().splitlines().index('file = "m.csv"')
    assert e.value.key == "trajectory.file" and e.value.line == line and words in str(e.value), str(e.value)


def test_a_table_outside_the_scenarios_folder_is_refused(tmp_path):
    (tmp_path / "sub").mkdir()
    t = np.linspace(0.0, 1.0, 5)
    _write(tmp_path / "m.csv", ["t_s", "q1_rad", "q2_rad"], np.column_stack([t, 0 * t, 0 * t]))
    for name in ("../m.csv", str(tmp_path / "m.csv")):
        (tmp_path / "sub" / "s.toml").write_text(SCENARIO.format(file=name, extra=""))
        with pytest.raises(ScenarioError) as e:
            load(tmp_path / "sub" / "s.toml")
        assert e.value.key == "trajectory.file" and "inside the scenario's folder" in str(e.value)
    (tmp_path / "sub" / "s.toml").write_text(SCENARIO.format(file="nothere.csv", extra=""))
    with pytest.raises(ScenarioError, match="No such file"):
        load(tmp_path / "sub" / "s.toml")
