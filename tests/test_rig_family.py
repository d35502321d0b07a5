"""The MuJoCo rig agrees with a tight zerog reference over a seeded random family of rigs, and a user's arm on a
rig passes its cross-check with trapezoidal, quintic and minimum-jerk motions.

Reference: :func:`zerog.rig.simulate_rig` at rtol = atol = 1e-12 (its default 1e-10 differs from it by at most
7.6e-7 of a joint's peak on fast rigs, at servo speed-limit kinks; see :mod:`zerog.crosscheck.mujoco_rig`).
The two engines share only the experiment (controller, command law, sample instants and noise draws, the motion's
breakpoints); MuJoCo integrates its own model of the arm, boom, carriages, cables and beams.
"""

import math

import numpy as np
import pytest

import zerog
from zerog.crosscheck import mujoco_rig as zmr
from zerog.report import rig as report
from zerog.rig import BalanceBeam, ConstantForce, Measurement, Rig, Servo, Suspension, simulate_rig

G = 9.81
ARM = zerog.paper_arm()
FAMILY = 20
T_RUN = np.linspace(0.0, 0.6, 4)  # short motions, coarse output: the engines integrate every step between


def family_member(seed: int):
    """One rig of the family and its motion (the paper arm; fast uniform accelerations of up to 30 °/s²).

    δ in ±3 %, hooks up to 0.2·m, reflected masses 0.3–2·m, one cable in five a constant-force unloader;
    servos 0.5–5 Hz, ζ 0.5–1; seed % 4 picks none / speed limits / acceleration limits / both, set below what
    the motion asks (the boom saturates and lags); measurement continuous or 20/50/100 Hz with latency up to
    20 ms and noise up to 1e-4 rad.
    """
    rng = np.random.default_rng(1000 + seed)
    q0 = np.radians([-50.0, 40.0, -100.0]) + rng.uniform(-0.3, 0.3, 3)
    qdd = np.radians(rng.uniform(10.0, 30.0, 3) * rng.choice([-1.0, 1.0], 3))
    traj = zerog.UniformAcceleration(q0=q0, qdd=qdd, duration=20.0)
    delta = rng.uniform(-0.03, 0.03)
    sus = []
    for k in (1, 2):
        m = ARM.links[k].mass
        hook = rng.uniform(0.0, 0.2) * m
        if rng.uniform() < 0.2:
            unloader = ConstantForce((1 + delta) * (m + hook) * G)
        else:
            unloader = BalanceBeam.matching(m + hook, rng.uniform(0.3, 2.0) * m, unloading_error=delta)
        sus.append(Suspension(k, unloader, hook_mass=hook))
    kind = seed % 4
    a1 = abs(qdd[0])
    rot = Servo(rng.uniform(0.5, 5.0), rng.uniform(0.5, 1.0), v_max=0.5 * a1 * T_RUN[-1] if kind in (1, 3) else math.inf,
                a_max=0.5 * a1 if kind in (2, 3) else math.inf)
    lin = Servo(rng.uniform(0.5, 5.0), rng.uniform(0.5, 1.0), v_max=0.01 if kind == 3 else math.inf,
                a_max=0.05 if kind in (2, 3) else math.inf)
    rate = [None, 20.0, 50.0, 100.0][int(rng.integers(4))]
    meas = (Measurement() if rate is None else
            Measurement(rate_hz=rate, latency_s=rng.uniform(0.0, 0.02), noise_rad=rng.uniform(0.0, 1e-4), seed=seed))
    return Rig(tuple(sus), boom_height=rng.uniform(2.5, 3.5), rotation=rot, linear=lin, measurement=meas), traj


@pytest.fixture(scope="module")
def family():
    out = []
    for seed in range(FAMILY):
        rig, traj = family_member(seed)
        ref = simulate_rig(ARM, rig, traj, T_RUN, g=G, rtol=1e-12, atol=1e-12)
        out.append((rig, ref, zmr.run_rig(ARM, rig, traj, T_RUN, g=G)))
    return out


def test_family_covers_what_a_real_rig_has(family):
    """The family is not twenty easy rigs: servos saturate (boom at its acceleration limit, at its speed limit),
    the measurement is sampled with latency and noise, both unloaders appear."""
    rigs = [f[0] for f in family]
    at_a = [np.max(np.abs(r.boom_acc)) >= rig.rotation.a_max * (1 - 1e-9) for rig, r, _ in family]
    at_v = [np.max(np.abs(r.boom_rate)) >= rig.rotation.v_max * (1 - 1e-3) for rig, r, _ in family]
    assert sum(at_a) >= 3 and sum(at_v) >= 3, (at_a, at_v)
    assert sum(1 for g in rigs if g.measurement.rate_hz and g.measurement.latency_s > 0 and g.measurement.noise_rad > 0) >= 5
    assert any(g.measurement.rate_hz is None for g in rigs)
    kinds = {type(s.unloader) for g in rigs for s in g.suspensions}
    assert kinds == {BalanceBeam, ConstantForce}


def test_family_agrees_within_the_stated_tolerance(family):
    """Every member: max |Δτ| within TOLERANCES['torque_rel'] (1e-6) of each joint's own peak |τ| (stricter than the
    check's physical scale), every cable angle within TOLERANCES['cable_angle_rad']. Measured over this family
    (MuJoCo 4.2, 0.5 ms RK4): Δτ/peak ≤ 4.5e-7 (2.2× inside), Δ cable angle ≤ 1.4e-8 rad (module docstring of
    zerog.crosscheck.mujoco_rig for the error sources: drive compliance, RK4 at servo kinks)."""
    worst = []
    for rig, r, o in family:
        rel = np.max(np.abs(r.tau - o["tau"]), axis=0) / np.max(np.abs(r.tau), axis=0)
        dang = np.max(np.abs(r.cable_angle - o["cable_angle"]))
        worst.append((float(rel.max()), float(dang)))
        assert np.all(rel <= zmr.TOLERANCES["torque_rel"]), (rig, rel)
        assert dang <= zmr.TOLERANCES["cable_angle_rad"], (rig, dang)
    assert max(w[0] for w in worst) > 1e-12  # the engines are independent: they do differ


def _user_arm(n: int) -> zerog.Arm:
    """A user's n-joint arm: an upright on a vertical joint 1, then n − 1 pitch links, lighter towards the tip."""
    lim = (-math.pi, math.pi)
    links = [zerog.Link(a=0.0, alpha=math.pi / 2, d=0.3, mass=4.0, com=(0.0, -0.15, 0.0),
                        inertia=(0.03, 0.005, 0.03), limits=lim, name="base")]
    for k, (l, m) in enumerate([(0.5, 3.0), (0.4, 2.0), (0.25, 1.0), (0.12, 0.4), (0.08, 0.2), (0.05, 0.1)][: n - 1]):
        links.append(zerog.Link(a=l, mass=m, com=(-l / 2, 0.0, 0.0), inertia=(min(1e-4, m * l * l / 12), m * l * l / 12, m * l * l / 12),
                                limits=lim, name=f"link {k + 2}"))
    return zerog.Arm(links, convention="standard", name=f"user-{n}")


# Each profile once, each size once (4–7 joints): a (4, minimum-jerk) case ran the same code path as (7, minimum-jerk)
# (a smooth profile, no breakpoint) on an arm (4, trapezoidal) already covers.
@pytest.mark.parametrize("n, profile", [(4, "trapezoidal"), (5, "quintic"), (6, "trapezoidal"), (7, "minimum-jerk")])
def test_user_arm_on_a_rig_passes_its_check(n, profile):
    """A user's 4–7 joint arm hung at links 2..n on the paper-rig's servos (speed and acceleration limits, 50 Hz,
    5 ms latency, noise): the check `zerog run` makes (simulate_rig at its default tolerance against run_rig,
    judged by zerog.report.rig.crosscheck) passes. The trapezoid's q̈ jumps at 7 instants, none on a sample instant;
    both engines end a step there (zerog.rig.sim.motion_breakpoints). Before that, the same run failed at
    1e-4 of peak; the soft MuJoCo cable at 6e-4."""
    arm = _user_arm(n)
    q0 = np.radians([-50.0, 40.0, -100.0, 30.0, -20.0, 15.0, -10.0][:n])
    dq = np.radians([20.0, -15.0, 25.0, -20.0, 30.0, -25.0, 20.0][:n])
    if profile == "trapezoidal":
        traj = zerog.Trapezoidal(q0=q0, q1=q0 + dq, v_max=np.radians(25.0), a_max=np.radians(40.0))
    elif profile == "quintic":
        traj = zerog.Quintic(times=[0.0, 0.5, 1.0], waypoints=[q0, q0 + 0.4 * dq, q0 + dq])
    else:
        traj = zerog.MinimumJerk(q0=q0, q1=q0 + dq, duration=1.0)
    t = np.linspace(0.0, 1.0, 11)
    rig = Rig.paper(arm, rotation=Servo(2.0, 0.9, v_max=math.radians(30.0), a_max=math.radians(60.0)),
                    linear=Servo(3.0, 0.9, v_max=0.5, a_max=2.0),
                    measurement=Measurement(rate_hz=50.0, latency_s=0.005, noise_rad=1.7e-5))
    r = simulate_rig(arm, rig, traj, t, g=G)
    o = zmr.run_rig(arm, rig, traj, t, g=G)
    cc = report.crosscheck(r, o)
    assert cc["passed"], cc
    assert np.all(np.array(cc["torque_scale_Nm"]) >= np.max(np.abs(o["tau"]), axis=0))
    assert max(cc["max_torque_rel_diff"]) > 0.0


def test_breakpoints_and_the_reference_inside_a_piece():
    """A trapezoid's q̈ jumps at its blend ends (hand derivation in zerog.trajectory.Trapezoidal: t_b = v/a, and
    T − t_b); motion_breakpoints lists exactly those inside the run, and piece_reference gives, at a piece's ends,
    the piece's own segment (a profile alone gives the next segment's value at a breakpoint), with q and q̇
    continuous there to round-off."""
    from zerog.rig.sim import motion_breakpoints, piece_reference

    tr = zerog.Trapezoidal(q0=[0.0, 0.0], q1=[2.0, -1.0], v_max=1.0, a_max=2.0)  # T = 2.5, t_b = 0.5, 0.219224
    tb = tr.blend_time
    expected = np.sort([tb[0], tb[1], 2.5 - tb[0], 2.5 - tb[1]])
    np.testing.assert_allclose(motion_breakpoints(tr, 0.0, 3.0), np.append(expected, 2.5), rtol=0, atol=1e-15)
    np.testing.assert_allclose(motion_breakpoints(tr, 0.0, 1.0), expected[:1 + int(expected[1] < 1.0)], atol=1e-15)
    a, b = expected[0], expected[1]  # joint 2 ends its blend at a: q̈2 = −2 before, 0 after
    q_in, qd_in, qdd_in = piece_reference(tr, np.array([a, b]), a, b)  # the piece after a
    q_before, qd_before, qdd_before = piece_reference(tr, a, 0.0, a)  # the piece before a
    assert qdd_in[0, 1] == 0.0 and qdd_before[1] == -2.0 and tr(a)[2][1] == 0.0
    np.testing.assert_allclose(q_in[0], tr(a)[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(qd_before, tr(a)[1], rtol=0, atol=1e-15)
    assert qdd_in[1, 0] == 2.0  # joint 1 still accelerating at b (its blend ends at 0.5)
