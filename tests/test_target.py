"""Target environments (issue #24, Deliver 3): a rig that offloads to the Moon or Mars, not to zero g.

The physics, by hand. Link k of mass m_k, hung at its centre of mass c_k by a cable that pulls up with
T_k, with a hook of mass h_k at the same point. At a hold (q̇ = q̈ = 0) the joints carry the net weight

    τ = Σ_k J_kᵀ·(m_k + h_k)·g·(−ẑ) + Σ_k J_kᵀ·T_k·ẑ      (J_k: the Jacobian of the point c_k)

with the sign convention τ = G(q). An ideal unloader to the target gravity g_t carries the weight the
target does not have, T_k = (m_k + h_k)·g − m_k·g_t, so the net force at c_k is m_k·g_t down, the arm's own
weight in the target: τ = G_t(q), the holding torque at g_t. With an error δ against that load,
T_k = (1 + δ)·((m_k + h_k)·g − m_k·g_t), the net force grows by −δ·((m_k + h_k)·g − m_k·g_t), so
τ − G_t(q) = −δ × (the holding torque of the target load). The reference G_t(q) comes from MuJoCo (its
own inverse dynamics of the bare arm under gravity g_t at rest), the target load's holding torque from
MuJoCo too, with gravity 1 and each link's mass replaced by its target load in kg·(m/s²).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import zerog
from zerog import job
from zerog.crosscheck import mujoco as zm
from zerog.errors import ZerogError
from zerog.fields import Ground, TARGETS, target_error, weight_error
from zerog.scenario import describe, loads_text

G, G_MOON = 9.72, 1.62  # 1/6 g exactly: the test's gravity chosen so that the Moon is g/6
Q_HOLD = [-0.7, 0.5, -1.4]

RIG_HOLD = f"""
name = "moon-hold"
[arm]
catalogue = "paper"
[target]
gravity = "moon"
[field]
type = "offload"
g = {G}
[trajectory]
type = "uniform-acceleration"
q0 = {Q_HOLD}
qdd = [0.0, 0.0, 0.0]
duration = 1.0
samples = 11
[run]
crosscheck = false
[rig]
boom_height = 3.0
[rig.measurement]
noise_rad = 0.0
[[rig.suspension]]
link = 2
unloader = "balance-beam"
hook_mass = 0.1
reflected_mass = 3.0
unloading_error = DELTA
[[rig.suspension]]
link = 3
unloader = "balance-beam"
hook_mass = 0.1
reflected_mass = 2.0
unloading_error = DELTA
"""


def _mujoco_hold(arm, g: float) -> np.ndarray:
    """MuJoCo's holding torques of the bare arm at gravity g, at Q_HOLD (its own inverse dynamics at rest)."""
    model = zm.build(arm, Ground(g))
    z = np.zeros((1, arm.n))
    return zm.inverse(model, np.array([Q_HOLD]), z, z)[0]


def _run(delta: float):
    sc = loads_text(RIG_HOLD.replace("DELTA", repr(delta)))
    return sc, job.compute(sc, crosscheck=False, forward_check=False)


def test_moon_hold_on_an_ideal_offload_to_the_moon_feels_the_moons_weight():
    """δ = 0 against the lunar load: the rig in the loop holds with the 1.62 m/s² holding torques (docstring)."""
    sc, jr = _run(0.0)
    tau_moon = _mujoco_hold(sc.arm, G_MOON)
    scale = float(np.max(np.abs(tau_moon)))
    assert scale > 1.0  # a real load, not a hold of nothing
    want = np.broadcast_to(tau_moon, jr.rig.tau.shape)
    # the paper's model of this rig (no integration): the lunar holding torques to rounding
    np.testing.assert_allclose(jr.rig.tau_model, want, rtol=0, atol=1e-12 * scale)
    # the rig in the loop, integrated by DOP853 at rtol 1e-10 under a stiff PD hold: its arm drifts by ~1e-9 rad
    # and the PD answers with ~2e-7 of the peak (measured the same for an offload to orbit), so it is held to
    # the rig check's 1e-6 of the peak (zerog.crosscheck.mujoco_rig.TOLERANCES["torque_rel"])
    np.testing.assert_allclose(jr.rig.tau, want, rtol=0, atol=1e-6 * scale)
    # the comparison is with the Moon, and the budget against it is empty
    np.testing.assert_allclose(jr.compare["target"].tau, want, rtol=0, atol=1e-12 * scale)
    assert np.max(np.abs(jr.rig.budget.total)) < 1e-6 * scale
    assert np.max(np.abs(jr.rig.budget.model_total)) < 1e-12 * scale
    summ = job.summary(jr)
    assert summ["scenario"]["target"] == "moon" and summ["scenario"]["target_g_m_s2"] == G_MOON
    assert max(summ["ground_vs_target"]["max_abs_diff_Nm"]) < 1e-6 * scale
    assert summ["budget"]["against"] == "moon"
    # ... and far from orbit: the Moon's weight is what the test is for
    assert max(summ["ground_vs_orbit"]["max_abs_diff_Nm"]) == pytest.approx(float(np.max(np.abs(tau_moon))),
                                                                             rel=1e-6)


def test_delta_is_the_error_against_the_target_load():
    """δ = −1 % against the lunar load: τ − G_t = −δ × the holding torque of the target load (docstring),
    and the budget puts all of it in residual gravity."""
    delta = -0.01
    sc, jr = _run(delta)
    arm = sc.arm
    tau_moon = _mujoco_hold(arm, G_MOON)
    # the target load of each suspended link, as a weight in N: (m + h)·g − m·g_t at the centre of mass
    links = []
    for k, lk in enumerate(arm.links):
        w = (lk.mass + 0.1) * G - lk.mass * G_MOON if k in (1, 2) else 0.0
        links.append(zerog.Link(a=lk.a, alpha=lk.alpha, d=lk.d, theta=lk.theta, joint=lk.joint, mass=w,
                                com=lk.com, inertia=np.zeros((3, 3))))  # at rest only the weight counts
    load_arm = zerog.Arm(tuple(links), name="target-load")
    load_hold = _mujoco_hold(load_arm, 1.0)
    expected = tau_moon - delta * load_hold
    scale = float(np.max(np.abs(tau_moon)))
    np.testing.assert_allclose(jr.rig.tau_model[-1], expected, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(jr.rig.tau[-1], expected, rtol=0, atol=1e-6 * scale)  # see the test above
    np.testing.assert_allclose(jr.rig.budget.parts["residual_gravity"][-1], -delta * load_hold, rtol=0,
                               atol=1e-6 * scale)
    np.testing.assert_allclose(jr.rig.budget.model_parts["residual_gravity"][-1], -delta * load_hold, rtol=0,
                               atol=1e-12 * scale)
    # the file's δ is what check prints and what the field reports against the target
    assert [round(d, 12) for d in jr.scenario.field.target_errors(arm)[1:]] == [delta, delta]
    assert "δ = -1 %" in describe(sc)


def test_offload_field_to_mars_holds_with_mars_weight():
    """An offload field (no rig) with added mass "match" and δ = 0 against the Martian load holds with the
    3.71 m/s² torques: each cable carries (m + M)·g − m·g_t and M sits at the centre of mass."""
    text = f"""
[arm]
catalogue = "paper"
[target]
gravity = "mars"
[field]
type = "offload"
g = 9.81
unloading_error = 0.0
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0 = {Q_HOLD}
qdd = [0.0, 0.0, 0.0]
duration = 1.0
samples = 3
[run]
crosscheck = false
"""
    sc = loads_text(text)
    assert sc.target_g == TARGETS["mars"] == 3.71
    jr = job.compute(sc, crosscheck=False, forward_check=False)
    tau_mars = _mujoco_hold(sc.arm, 3.71)
    np.testing.assert_allclose(jr.test.tau[0], tau_mars, rtol=0, atol=1e-12 * float(np.max(np.abs(tau_mars))))


def test_conversions_invert_and_orbit_changes_nothing():
    """weight_error and target_error are inverses; with g_t = 0 both are the identity (orbit: today's δ)."""
    for d in (-0.3, -0.005, 0.0, 0.02):
        for m, M, g_t in ((3.0, 0.0, 1.62), (2.0, 2.0, 3.71), (1.0, 0.5, 0.0)):
            w = weight_error(d, m, M, 9.81, g_t)
            assert target_error(w, m, M, 9.81, g_t) == pytest.approx(d, abs=1e-15)
            if g_t == 0:
                assert w == d
    # an ideal lunar offload of a hookless link carries 1 − g_t/g of its weight
    assert 1 + weight_error(0.0, 3.0, 0.0, 9.72, 1.62) == pytest.approx(5 / 6, rel=1e-15)
    assert math.isclose(TARGETS["moon"], 1.62) and math.isclose(TARGETS["mars"], 3.71)


@pytest.mark.parametrize("target, words", [
    ('"venus"', "target.gravity"),
    ("-1.0", "target.gravity"),
    ("12.0", "field.g"),  # a target heavier than the test's gravity: an offload cannot add weight
])
def test_bad_targets_are_refused_with_the_key(target, words):
    text = RIG_HOLD.replace('gravity = "moon"', f"gravity = {target}").replace("DELTA", "0.0")
    with pytest.raises(ZerogError) as e:
        loads_text(text)
    assert words in str(e.value)


def test_a_study_of_a_moon_rig_takes_its_budget_against_the_moon():
    """The batched study engine on paper-rig offloading to the Moon (δ −1 % against the lunar load, 1.5 s):
    its torques and budget parts equal simulate_rig's taken against the Moon (against_target) within the
    batched engine's stated agreement (zerog.study.batched.AGREEMENT of each joint's peak), and the
    parts close on τ − τ_moon. The independent part: the Moon's own torques of the reference motion are
    MuJoCo's (its inverse dynamics of the bare arm at 1.62 m/s²)."""
    from helpers import paper_rig_variant

    from zerog.rig import against_target, simulate_rig
    from zerog.study.batched import AGREEMENT, budget_of, run_batch

    sc = paper_rig_variant({"target__gravity": "moon", "rig__suspension__0__unloading_error": -0.01},
                           duration=1.5, samples=151, file="moon-study")
    assert sc.target_g == 1.62
    rr = against_target(simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g), sc.target_g)
    q, qd, qdd = sc.trajectory(sc.t)
    mj = zm.build(sc.arm, Ground(1.62))
    tau_moon = zm.inverse(mj, q, qd, qdd)
    peak = np.max(np.abs(rr.tau), axis=0)
    np.testing.assert_allclose(rr.tau_reference, tau_moon, rtol=0, atol=1e-9 * float(peak.max()))
    br = run_batch([sc])
    np.testing.assert_array_less(np.max(np.abs(br.tau[0] - rr.tau), axis=0), AGREEMENT * peak)
    np.testing.assert_allclose(br.tau_orbit[0], tau_moon, rtol=0, atol=1e-9 * float(peak.max()))
    parts, total, closure = budget_of(br, 0)
    assert closure < 1e-9
    np.testing.assert_allclose(total, br.tau[0] - tau_moon, rtol=0, atol=1e-9 * float(peak.max()))
    for name, ref in rr.budget.parts.items():
        np.testing.assert_array_less(np.max(np.abs(parts[name] - ref), axis=0), AGREEMENT * peak)


def test_rig_sizing_bounds_delta_against_the_moon():
    """`size_rig` to the Moon: |δ| ≤ min_j f·peak|τ_moon,j| / max_t |hold_j|, hold the holding torque of the
    target load (m + hook)·g − m·g_t (module docstring of zerog.rig.sizing). At the δ it gives, the field's
    residual gravity along the motion (RNEA of the rig's field at rest less the Moon's weight, a second code
    path) peaks at exactly f × the Moon's peak torque on the joint it names; the orbit sizing's bound is
    another (the target load is lighter, the reference torques heavier)."""
    from helpers import paper_rig_variant

    from zerog.dynamics import inverse_dynamics
    from zerog.fields import target_field
    from zerog.rig.sizing import size_rig

    sc = paper_rig_variant({"target__gravity": "moon"}, duration=4.0, samples=401, file="moon-size")
    f = 0.01
    s = size_rig(sc.arm, sc.rig, sc.trajectory, sc.t, max_cable_angle_deg=2.0, g=sc.field.g, torque_fraction=f,
                 target_g=sc.target_g)
    s0 = size_rig(sc.arm, sc.rig, sc.trajectory, sc.t, max_cable_angle_deg=2.0, g=sc.field.g, torque_fraction=f)
    assert s.max_abs_delta != pytest.approx(s0.max_abs_delta, rel=1e-3)
    d = s.max_abs_delta
    assert 0 < d < 0.1
    rig = paper_rig_variant({"target__gravity": "moon", "rig__suspension__0__unloading_error": d,
                             "rig__suspension__1__unloading_error": d}, duration=4.0, samples=401,
                            file="moon-size-at-bound")
    q, qd, qdd = rig.trajectory(rig.t)
    z = np.zeros_like(q)
    residual = (inverse_dynamics(rig.arm, rig.field, q, z, z, method="rnea")
                - inverse_dynamics(rig.arm, target_field(rig.target_g), q, z, z, method="rnea"))
    peak_moon = np.max(np.abs(inverse_dynamics(rig.arm, target_field(rig.target_g), q, qd, qdd, method="rnea")), axis=0)
    j = s.limiting_joint
    assert np.max(np.abs(residual[:, j])) == pytest.approx(f * peak_moon[j], rel=1e-9)
    for k in range(rig.arm.n):  # no other joint is over its share
        assert np.max(np.abs(residual[:, k])) <= f * peak_moon[k] * (1 + 1e-9)


MOON_ANALYSE = f"""
name = "moon-analyse"
[arm]
catalogue = "paper"
[target]
gravity = "moon"
[field]
type = "offload"
g = {G}
unloading_error = -0.01
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0 = {Q_HOLD}
qdd = [0.0, 0.0, 0.0]
duration = 1.0
samples = 3
[run]
crosscheck = false
"""


def test_analyse_predicts_the_moons_torques_from_a_moon_rig_log():
    """`zerog analyse` of a log from a rig offloading to the Moon predicts the Moon's torques.

    By hand: the test's orbit torques are τ̂_orbit = τ_meas − G(q) − Y·θ̂ (no gravity, no rig); on the Moon the same
    motion also carries the arm's own weight at g_t, whose joint torque is the holding torque G_t(q) (gravity
    torques are linear in g: G_t = (g_t/g)·G), so τ̂_moon = τ̂_orbit + G_t(q). Checked: (1) τ̂_moon − τ̂_orbit equals
    MuJoCo's holding torque of the bare arm at 1.62 m/s² at the analysed angles, to rounding (1e-12 of its peak);
    (2) the error of τ̂_moon against MuJoCo's inverse dynamics of the true motion at 1.62 m/s² is the orbit
    prediction's error against MuJoCo's at 0 g plus G_t(analysed angles) − G_t(true angles), to rounding (the
    weight added is exact, nothing else changes);
    (3) that error is small beside the Moon's weight (the differentiator's q̈, 3 orders below the weight's
    torque), so the prediction is the Moon's, not orbit's; (4) target_torques.csv and summary.json carry it.

    The log: the paper arm under the offload field to the Moon (δ −1 % against the lunar load) along a
    two-harmonic motion at 200 Hz, torques by zerog's inverse dynamics in that field (the ground test), no noise.
    """
    from zerog.groundtest.excitation import FourierTrajectory
    from zerog.groundtest.outputs import analysis_outputs
    from zerog.groundtest.prediction import analyse
    from zerog.groundtest.readers import Log

    sc = loads_text(MOON_ANALYSE)
    arm = sc.arm
    traj = FourierTrajectory(np.radians([0.0, 60.0, -90.0]), [[0.5, 0.1], [0.6, -0.15], [-0.7, 0.2]],
                             [[0.1, 0.1], [-0.2, 0.1], [0.2, -0.1]], f0=0.2)
    t = np.arange(0.0, 5.0, 1.0 / 200.0)
    q, qd, qdd = traj(t)
    tau = zerog.inverse_dynamics(arm, sc.field, q, qd, qdd)
    log = Log(t=t, q=q, tau=tau, rate_hz=200.0, file="moon.csv", format="csv",
              channels=tuple(f"q{j}" for j in (1, 2, 3)) + tuple(f"tau{j}" for j in (1, 2, 3)))
    a = analyse(log, sc)
    o = a.orbit
    assert o.target_g == G_MOON
    d = a.derivatives
    z = np.zeros_like(d.q)
    hold = zm.inverse(zm.build(arm, Ground(G_MOON)), d.q, z, z)
    scale = float(np.max(np.abs(hold)))
    assert scale > 1.0
    np.testing.assert_allclose(o.tau_target - o.tau_orbit, hold, rtol=0, atol=1e-12 * scale)
    i = d.index
    moon = zm.inverse(zm.build(arm, Ground(G_MOON)), q[i], qd[i], qdd[i])
    orbit = zm.inverse(zm.build(arm, zerog.Orbit()), q[i], qd[i], qdd[i])
    err_moon, err_orbit = o.tau_target - moon, o.tau_orbit - orbit
    # the weight is added at the analysed (smoothed) angles d.q, the reference has it at the true ones
    moved = hold - zm.inverse(zm.build(arm, Ground(G_MOON)), q[i], np.zeros_like(q[i]), np.zeros_like(q[i]))
    np.testing.assert_allclose(err_moon, err_orbit + moved, rtol=0, atol=1e-11 * scale)
    v = o.valid
    assert np.max(np.abs(err_moon[v])) < 1e-3 * scale
    np.testing.assert_allclose(o.tau_target_model, moon, rtol=0, atol=1e-3 * scale)  # zerog's model beside it
    files = dict(analysis_outputs(a))
    assert files["target_torques.csv"].decode().splitlines()[0].startswith("t_s,tau1_target_Nm")
    import json

    summ = json.loads(files["summary.json"])
    assert summ["target"]["gravity_m_s2"] == G_MOON
    peak = [j["peak_target_Nm"] for j in summ["target"]["joints"]]
    np.testing.assert_allclose(peak, np.max(np.abs(o.tau_target[v]), axis=0), rtol=1e-12)
