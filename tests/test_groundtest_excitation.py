"""Excitation design: the Fourier-series trajectory (Swevers et al. 1997) against its formula, and a designed
motion whose regressor condition number beats the paper's uniformly accelerated motion with every limit held,
checked again by the coupled rig simulation (servo lag and cable angle simulated, not estimated)."""

import math

import numpy as np
import pytest

from zerog.scenario import load
from zerog.groundtest.excitation import FourierTrajectory, design_excitation, regressor_condition
from zerog.groundtest.identification import RigDesign, regressor


def test_fourier_series_formula():
    """q, q̇, q̈ against the series written out by hand for one joint, two harmonics, and numeric derivatives."""
    f0 = 0.25
    w = 2 * math.pi * f0
    a, b, q0 = [0.3, -0.1], [0.2, 0.05], 0.4
    tr = FourierTrajectory([q0], [a], [b], f0=f0)
    t = np.linspace(0, 4, 801)
    q_ref = q0 + sum(a[l] / (w * (l + 1)) * np.sin(w * (l + 1) * t) - b[l] / (w * (l + 1)) * np.cos(w * (l + 1) * t)
                     for l in range(2))
    q, qd, qdd = tr(t)
    np.testing.assert_allclose(q[:, 0], q_ref, atol=1e-14)
    np.testing.assert_allclose(qd[1:-1, 0], np.gradient(q[:, 0], t)[1:-1], atol=2e-4)
    np.testing.assert_allclose(qdd[1:-1, 0], np.gradient(qd[:, 0], t)[1:-1], atol=2e-4)
    np.testing.assert_allclose(q[0], q[-1], atol=1e-12)  # one period: periodic
    np.testing.assert_allclose(qd[0], qd[-1], atol=1e-12)


@pytest.fixture(scope="module")
def designed():
    sc = load("paper-rig")
    ex = design_excitation(sc, harmonics=2, samples=48, maxiter=10, starts=1, period=10.0, ramp=2.0)  # 14 s in all
    return sc, ex


def test_condition_beats_the_paper_motion(designed):
    """Condition number of the regressor (unit-norm columns) along the designed motion is lower than along the
    paper's uniform acceleration (recomputed here from the scenario's own trajectory samples)."""
    sc, ex = designed
    design = RigDesign.from_scenario(sc)
    q, qd, qdd = sc.trajectory(sc.t)
    c_paper = regressor_condition(regressor(sc.arm, design, q, qd, qdd)[0])
    tp = np.arange(0.0, ex.periodic.duration, 0.05)  # the periodic part (the ramps only lead into it)
    c_ex = regressor_condition(regressor(sc.arm, design, *ex.periodic(tp))[0])
    assert c_ex < c_paper and c_ex < 100
    assert ex.condition == pytest.approx(c_ex, rel=0.05) and ex.reference_condition == pytest.approx(c_paper, rel=1e-9)


def test_every_limit_holds(designed):
    """Joint limits and excursion on the written samples; servo speed/acceleration, carriage speeds and the cable
    angle from zerog.rig.simulate_rig running the motion on the scenario's (lagging) rig."""
    from zerog.rig import simulate_rig

    sc, ex = designed
    assert ex.within_limits
    arm, rig = sc.arm, sc.rig
    lim = arm.qlim
    assert np.all(ex.q >= lim[:, 0]) and np.all(ex.q <= lim[:, 1])
    assert np.all(np.abs(ex.qd) <= 1.0) and np.all(np.abs(ex.qdd) <= 2.0)
    res = simulate_rig(arm, rig, ex.trajectory, np.arange(0.0, ex.trajectory.duration, 0.05), g=9.81, rtol=1e-7,
                       atol=1e-8)
    assert np.max(np.abs(res.boom_rate)) <= rig.rotation.v_max * 1.001
    assert np.max(np.abs(res.carriage_rate)) <= rig.linear.v_max * 1.001
    assert np.max(res.cable_angle) <= math.radians(1.0)  # simulated: lag of the 2-3 Hz servos, 50 Hz sampling
    assert np.max(np.abs(res.q - res.q_ref)) < math.radians(0.5)  # the arm followed it


def test_excite_command(tmp_path):
    import json

    from typer.testing import CliRunner

    from zerog.cli import app

    out = tmp_path / "ex"
    r = CliRunner().invoke(app, ["excite", "--scenario", "paper-rig", "--out", str(out), "--harmonics", "1",
                                 "--period", "8", "--starts", "1"])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["within_limits"] and s["condition_number"] < s["reference_condition_number"]
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,q1_rad") and len(rows) == 1 + 2401  # ramp 8 s, a period of 8 s, ramp 8 s at 100 Hz, both ends
