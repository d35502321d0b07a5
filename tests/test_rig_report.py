"""What a rig run writes: the ground test is the rig in the loop, the paper's model of the rig beside it,
every rig series in timeseries.csv, a budget that adds up where it is shown."""

import csv
import json
import tomllib

import numpy as np
import pytest

import zerog
from zerog import job
from zerog.scenario import from_data
from zerog.scenario.loading import builtin_path

G = 9.81


def _paper_rig(duration=4.0, samples=201, **run):
    data = tomllib.loads(builtin_path("paper-rig").read_text())
    data["trajectory"]["duration"] = duration
    data["trajectory"]["samples"] = samples
    data.setdefault("run", {}).update({"crosscheck": False, **run})
    return from_data(data, file="paper-rig (shortened)")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The shipped paper-rig, shortened to 4 s and 201 samples, computed once and written once."""
    sc = _paper_rig()
    jr = job.compute(sc, forward_check=False)
    out = tmp_path_factory.mktemp("paper-rig")
    job.write(jr, out)
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    table = np.array(rows[1:], dtype=float)
    return sc, jr, out, json.loads((out / "summary.json").read_text()), header, table


def test_csv_holds_every_rig_series(run):
    """The columns named in the README, one row per sample, all finite (link numbers 1-based: links 2 and 3)."""
    sc, jr, out, s, header, table = run
    expected = []
    for j in (1, 2, 3):
        expected += [f"q{j}_rig_rad", f"tau{j}_rig_Nm", f"tau{j}_paper_model_Nm", f"budget{j}_total_Nm"]
        expected += [f"budget{j}_{p}_Nm" for p in ("residual_gravity", "added_inertia", "cable_angle", "friction",
                                                   "remainder")]
    for k in (2, 3):
        expected += [f"cable{k}_angle_deg", f"cable{k}_tension_N"]
    for tag, u in (("boom", "rad"), ("carriage2", "m"), ("carriage3", "m")):
        expected += [f"{tag}_pos_{u}", f"{tag}_cmd_{u}", f"{tag}_rate_{u}_s", f"{tag}_acc_{u}_s2"]
    missing = sorted(set(expected) - set(header))
    assert not missing
    assert len(header) == len(set(header))  # no column twice
    assert table.shape == (sc.t.size, len(header)) and np.all(np.isfinite(table))
    col = {h: table[:, i] for i, h in enumerate(header)}
    # the columns are what their names say: the budget total is rig − orbit, the angle is in degrees
    assert np.allclose(col["budget2_total_Nm"], col["tau2_rig_Nm"] - col["tau2_orbit_model_Nm"], rtol=0, atol=1e-12)
    assert np.allclose(col["cable3_angle_deg"], np.degrees(jr.rig.cable_angle[:, 1]), rtol=1e-12, atol=0)
    assert 0.0 < col["cable3_angle_deg"].max() < 5.0
    # static tension T_s = (1 + δ)(m + hook)·g plus the beam's dynamic part, which is small on this slow motion
    Ts = (1 - 0.005) * (2.0 + 0.1) * G
    assert np.all(np.abs(col["cable3_tension_N"] - Ts) < 0.01 * Ts)


def test_the_ground_test_is_the_rig_run_and_the_paper_model_stands_beside_it(run):
    """summary.json: ground test = the rig in the loop, with its own peak and its departure from orbit; the
    paper's model of this rig is Rig.field along the reference motion; checked against the CSV and by hand."""
    sc, jr, out, s, header, table = run
    col = {h: table[:, i] for i, h in enumerate(header)}
    assert s["ground_test"]["is"] == "rig in the loop" and s["ground_vs_orbit"]["test_field"] == "rig"
    for j in range(3):
        d = np.max(np.abs(col[f"tau{j + 1}_rig_Nm"] - col[f"tau{j + 1}_orbit_model_Nm"]))
        assert s["ground_vs_orbit"]["max_abs_diff_Nm"][j] == pytest.approx(d, rel=1e-12)
        assert s["ground_test"]["peak_torque_Nm"][j] == pytest.approx(np.max(np.abs(col[f"tau{j + 1}_rig_Nm"])))
    assert s["paper_model"]["suspended_links"] == [2, 3] and s["rig"]["suspended_links"] == [2, 3]
    assert s["scenario"]["field_description"]["suspended_links"] == [2, 3]  # 1-based, as everywhere
    assert s["paper_model"]["field"]["suspended_links"] == [2, 3]
    text = (out / "summary.json").read_text()
    assert "suspended=(" not in text and "link 0" not in text
    assert s["paper_model"]["unloading_error"] == pytest.approx(-0.005, abs=1e-12)
    # the paper's model's residual gravity by hand: −δ·(m + hook)·g·∂z_c/∂q at the reference posture
    q_ref = sc.trajectory(sc.t)[0]
    Jz = zerog.kinematics.com_jacobians(sc.arm, q_ref)[..., :, 2, :]  # (K, n links, n joints)
    hand = 0.005 * G * (np.array([0.0, 3.1, 2.1])[None, :, None] * Jz).sum(axis=1)
    assert np.allclose(jr.rig.budget.model_parts["residual_gravity"], hand, rtol=0, atol=1e-12)
    assert np.max(np.abs(s["budget"]["model_parts"]["residual_gravity"]) - np.max(np.abs(hand), axis=0)) < 1e-12
    # the difference part by part adds up to rig − model
    b = jr.rig.budget
    assert np.max(np.abs(sum(b.difference.values()) - (jr.rig.tau - jr.rig.tau_model))) <= 1e-9
    assert b.closure_error <= 1e-9 and b.model_closure_error <= 1e-12
    for name in ("ground_test_vs_orbit.png", "fields.png", "budget_joint1.png", "cable_angles.png", "servos.png"):
        assert (out / name).stat().st_size > 10_000


def test_budget_at_the_peak_adds_up(run):
    """The budget figure's waterfall numbers (summary.json budget.at_peak): the signed parts at the instant of
    each joint's peak |total| sum to that total; noise-driven parts are named."""
    sc, jr, out, s, header, table = run
    at = s["budget"]["at_peak"]
    for j in range(3):
        parts = sum(v[j] for v in at["parts_Nm"].values())
        assert parts == pytest.approx(at["total_Nm"][j], abs=1e-9)
        assert abs(at["total_Nm"][j]) == pytest.approx(s["budget"]["total_peak_Nm"][j], rel=1e-12)
    assert set(s["budget"]["noise_driven"]) == {"residual_gravity", "added_inertia", "cable_angle", "friction",
                                                "remainder", "total"}
    assert not any(s["budget"]["noise_driven"]["residual_gravity"])  # gravity does not see the measurement


def test_a_noiseless_rig_has_no_noise_bands():
    from zerog.report import rig as report
    from zerog.rig import Measurement, Rig, simulate_rig

    arm = zerog.paper_arm()
    traj = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]),
                                     duration=20.0)
    rr = simulate_rig(arm, Rig.paper(arm, measurement=Measurement(rate_hz=50.0)), traj, np.linspace(0, 1, 21), g=G)
    assert not any(any(v) for v in report.summary(rr)["budget"]["noise_driven"].values())


def test_relative_error_of_a_static_hold_in_orbit_is_not_one():
    """A hold in orbit needs no torque and is made of nothing (no weight, no motion: its scale is 0): MuJoCo's
    ~1e-16 N·m against zerog's 0 is taken relative to the stated 1e-6 N·m floor, not to a zero peak (which
    printed 1.0 before)."""
    data = tomllib.loads(builtin_path("paper").read_text())
    data["field"] = {"type": "orbit"}
    data["trajectory"]["qdd_deg_s2"] = [0.0, 0.0, 0.0]
    data["trajectory"]["samples"] = 11
    data.setdefault("run", {})["crosscheck"] = True
    s = job.summary(job.compute(from_data(data), forward_check=False))
    assert s["crosscheck"]["relative_to"].startswith("max(scale_Nm, 1e-06")
    assert s["crosscheck"]["scale_Nm"] == [0.0, 0.0, 0.0]
    assert max(s["crosscheck"]["max_abs_error_Nm"]) < 1e-12
    assert max(s["crosscheck"]["max_rel_error"]) < 1e-6
