"""The suspension rig built in MuJoCo (MjSpec) agrees with zerog's coupled rig run.

Both runs: the paper arm on the paper's motion (0.5, −0.5, 1 °/s² from
(−50°, 40°, −100°)), 3 s, 31 samples, the same controller and servo command law
evaluated from each engine's own state. The tolerances come from measured error
sources; see :mod:`zerog.crosscheck.mujoco_rig` for what is modelled how; the seeded family of rigs and user
arms is in ``tests/test_rig_family.py``.
"""

import numpy as np
import pytest

import zerog
from zerog.crosscheck import mujoco_rig as zmr
from zerog.crosscheck.mujoco import CrosscheckError
from zerog.rig import BalanceBeam, ConstantForce, Measurement, Rig, Servo, Suspension, simulate_rig

G = 9.81
ARM = zerog.paper_arm()
TRAJ = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]), duration=20.0)
T = np.linspace(0.0, 3.0, 31)
DELTA = -0.005


def near_ideal_rig():
    """50 Hz servos (zerog's ideal=True cannot be a servo), constant-force unloaders carrying (1 + δ)(m + hook)·g."""
    fast = Servo(bandwidth_hz=50.0, damping=0.7)
    sus = tuple(Suspension(k, ConstantForce((1 + DELTA) * 1.2 * ARM.links[k].mass * G), hook_mass=0.2 * ARM.links[k].mass)
                for k in (1, 2))
    return Rig(sus, rotation=fast, linear=fast)


def lagging_rig():
    return Rig.paper(ARM, rotation=Servo(1.0, 0.7), linear=Servo(1.0, 0.7))


@pytest.fixture(scope="module")
def lagging():
    rig = lagging_rig()
    return rig, simulate_rig(ARM, rig, TRAJ, T, g=G), zmr.run_rig(ARM, rig, TRAJ, T, g=G)


def _diff(r, o):
    peak = np.max(np.abs(r.tau), axis=0)
    return dict(
        angle=np.max(np.abs(r.cable_angle - o["cable_angle"])),
        tau=np.max(np.abs(r.tau - o["tau"]), axis=0) / peak,
        tension=np.max(np.abs(r.tension - o["tension"])),
        q=np.max(np.abs(r.q - o["q"])),
        boom=np.max(np.abs(r.boom - o["boom"])),
        carriage=np.max(np.abs(r.carriage - o["carriage"])),
        length=np.max(np.abs(r.cable_length - o["cable_length"])),
    )


def test_near_ideal_rig_agrees():
    """Constant-force cables (no MuJoCo constraint), 50 Hz servos, hooks at the points.

    Measured: Δ cable angle 1.9e-11 rad (angles ≤ 7.6e-5 rad), Δτ/peak ≤ 2.7e-10 per joint, tension
    identical, Δq 3e-14 rad. Sources: RK4 (halving dt moves Δτ/peak by 2e-10), drive compliance (1/I, below
    1e-11 rad here: the cables hang almost vertically), zerog's solve_ivp (rtol 1e-10: 4e-12 rad, 1e-12 N·m).
    Tolerances: 1e-9 rad, 1e-8 of peak τ, 1e-10 rad of q (≥ 30× the measurement)."""
    rig = near_ideal_rig()
    r = simulate_rig(ARM, rig, TRAJ, T, g=G)
    o = zmr.run_rig(ARM, rig, TRAJ, T, g=G)
    d = _diff(r, o)
    assert np.max(r.cable_angle) > 3e-5  # the cables do tilt: there is something to compare
    assert d["angle"] < 1e-9, d
    assert np.all(d["tau"] < 1e-8), d
    assert d["q"] < 1e-10 and d["boom"] < 1e-9 and d["carriage"] < 1e-9 and d["length"] < 1e-9, d
    assert d["tension"] <= 1e-12 * np.max(r.tension), d


def test_lagging_rig_agrees(lagging):
    """Balance beams (MuJoCo equality constraints, held hard by run_rig), 1 Hz servos: cables tilt up to 3.7e-3 rad.

    Measured (reference simulate_rig at rtol 1e-12): Δ cable angle 9.0e-10 rad, Δτ/peak (1.8e-7, 4.7e-8, 1.0e-7),
    ΔT 9e-12 N (of 29 N; 7e-8 N with MuJoCo's soft cable, hard=False), Δq 3e-11 rad, boom 1.5e-9 rad, carriages
    1.2e-9 m. The source left is the drive compliance (MuJoCo's servos feel the cable loads, ∝ 1/drive inertia:
    100× the inertia takes τ1 from 1.8e-7 to 2e-9 of peak and the angle to 9e-12 rad).
    Tolerances: 2e-6 of peak τ, 1e-8 rad, 1e-9 N, 1e-9 rad of q, 1e-8 rad/m of boom/carriage (≥ 8×)."""
    rig, r, o = lagging
    d = _diff(r, o)
    assert np.max(r.cable_angle) > 3e-3 and np.max(r.offset) > 5e-3  # a real lag
    assert d["angle"] < 1e-8, d
    assert np.all(d["tau"] < 2e-6), d
    assert d["tension"] < 1e-9, d
    assert d["q"] < 1e-9 and d["boom"] < 1e-8 and d["carriage"] < 1e-8 and d["length"] < 1e-8, d
    # the balance beams do work: the dynamic tension moves, and MuJoCo's beam angle is the cable's pay-out / a
    assert np.ptp(r.tension[:, 0]) > 5e-4
    a = np.array([s.unloader.cable_arm for s in rig.suspensions])
    assert np.allclose(o["beam"] * a, o["cable_length"] - o["cable_length"][0], rtol=0, atol=1e-9)


def test_straight_lever_departs_from_zerogs_beam_beyond_small_angles(lagging):
    """zerog's BalanceBeam (T = T_s + M_r·s̈) is a beam on sector drums. A straight steelyard (both forces
    hanging vertically, s = a·sin φ) reflects M_r/cos²φ: by Lagrange in s,
    T = T_s + M_r·[s̈/(1 − (s/a)²) + s·ṡ²/(a²·(1 − (s/a)²)²)], plus T_s·(cos φ/(1 − φ²/2) − 1) from the cubic
    sin in the MuJoCo equality. MuJoCo's lever run less its drum run follows that to 1 % (ṡ, s̈ by finite
    differences at 0.1 s), and the difference, 6.6e-5 N after 3 s (6.7e-4 of peak τ), is what zerog leaves out."""
    rig, r, drum = lagging
    lever = zmr.run_rig(ARM, rig, TRAJ, T, g=G, beam="lever")
    a = np.array([s.unloader.cable_arm for s in rig.suspensions])
    Mr = np.array([s.unloader.reflected_mass for s in rig.suspensions])
    Ts = np.array([s.unloader.static_force(G) for s in rig.suspensions])
    s = lever["cable_length"] - lever["cable_length"][0]
    sd = np.gradient(s, T, axis=0, edge_order=2)
    sdd = np.gradient(sd, T, axis=0, edge_order=2)
    phi = lever["beam"]
    x = (s / a) ** 2
    predicted = Ts * (np.cos(phi) / (1 - phi**2 / 2) - 1) + Mr * (x / (1 - x) * sdd + s * sd**2 / (a**2 * (1 - x) ** 2))
    dT = lever["tension"] - drum["tension"]
    assert np.max(np.abs(dT)) > 3e-5
    assert np.max(np.abs(dT - predicted)) < 0.01 * np.max(np.abs(dT))
    assert np.max(np.abs(r.tau - lever["tau"]) / np.max(np.abs(r.tau), axis=0)) > 1e-4  # visible beside the drum's 2e-7


def test_arm_at_rest_on_the_mujoco_rig():
    """Held still, the MuJoCo cables hang vertically with the static tensions and the joints hold −δ × the 1 g
    torque, as in zerog (the cable constraint is held hard from the first sample; its tension drifts by 1.6e-9 N
    in 1 s)."""
    rig = Rig.paper(ARM)
    hold = zerog.UniformAcceleration(q0=TRAJ.q0, qdd=np.zeros(3), duration=2.0)
    t = np.linspace(0.0, 0.5, 6)
    o = zmr.run_rig(ARM, rig, hold, t, g=G)
    Ts = [s.unloader.static_force(G) for s in rig.suspensions]
    assert np.allclose(o["tension"], Ts, rtol=1e-9, atol=0)
    assert np.max(o["cable_angle"]) < 1e-9 and np.max(np.abs(o["q"] - TRAJ.q0)) < 1e-10
    hold_1g = zerog.gravity_torque(ARM, zerog.Ground(), o["q"])
    assert np.allclose(o["tau"][:, 1:], -DELTA * hold_1g[:, 1:], rtol=1e-7, atol=1e-12)


def test_servo_gains_and_start_posture():
    """kp = I·ω², kv = 2·I·ζ·ω on the servo joints' own inertia; carriages start right above their points on
    tracks at zerog's lateral offsets (−d3 for arm 2)."""
    import mujoco

    rig = Rig.paper(ARM, rotation=Servo(2.0, 0.9), linear=Servo(3.0, 0.6, a_max=0.5))
    mj = zmr.build_rig(ARM, rig, g=G, q0=TRAJ.q0)
    m = mj.model
    for act, I, servo in zip([mj.boom_actuator, *mj.carriage_actuators], mj.servo_inertia,
                             [rig.rotation] + [rig.linear] * 2):
        w = servo.omega
        assert m.actuator_gainprm[act, 0] == pytest.approx(I * w * w, rel=1e-12)
        assert m.actuator_biasprm[act, 2] == pytest.approx(-2 * I * servo.damping * w, rel=1e-12)
        assert I == pytest.approx(zmr.DRIVE_INERTIA, rel=1e-4)
    assert np.allclose(m.actuator_forcerange[mj.carriage_actuators], [[-mj.servo_inertia[1] * 0.5,
                                                                      mj.servo_inertia[1] * 0.5]] * 2)
    assert mj.lateral[1] == pytest.approx(-0.1, abs=1e-12) and mj.lateral[0] == pytest.approx(0.0, abs=1e-12)
    d = mujoco.MjData(m)
    psi0, r0 = mj.geometry.commands(TRAJ.q0)
    d.qpos[mj.arm_qpos], d.qpos[mj.boom_qpos], d.qpos[mj.carriage_qpos] = TRAJ.q0, psi0, r0
    mujoco.mj_kinematics(m, d)
    gap = d.site_xpos[mj.carriage_sites] - d.site_xpos[mj.point_sites]
    assert np.max(np.abs(gap[:, :2])) < 1e-12
    p = zerog.kinematics.point_motion(ARM, TRAJ.q0, np.zeros(3), np.zeros(3), link=2, point=ARM.links[2].com)[0]
    assert np.allclose(d.site_xpos[mj.point_sites[1]], p, atol=1e-12)


def test_what_the_mujoco_rig_refuses():
    sus = (Suspension(1, ConstantForce(30.0)),)
    with pytest.raises(CrosscheckError, match="ideal=True"):
        zmr.build_rig(ARM, Rig(sus, ideal=True), g=G, q0=TRAJ.q0)
    with pytest.raises(CrosscheckError, match="beam = 'rope'"):
        zmr.build_rig(ARM, Rig((Suspension(1, BalanceBeam(10.0, 0.5, 0.3)),)), g=G, q0=TRAJ.q0, beam="rope")
    with pytest.raises(CrosscheckError, match="built for another"):
        mj = zmr.build_rig(ARM, Rig(sus), g=G, q0=TRAJ.q0)
        zmr.run_rig(ARM, Rig(sus), TRAJ, T[:2], g=G, mj=mj)


def test_realistic_rig_agrees_sampled_speed_limited_with_friction_on_a_moved_base():
    """What a real rig has, all at once: sampled measurement (50 Hz, 10 ms latency, 1e-4 rad noise), a rotation
    servo whose speed limit engages (0.8 °/s; the boom follows joint 1 at up to 1.5 °/s here), acceleration
    limits, viscous and Coulomb joint friction, and a base moved by (0.5, −0.2, 0.3) m and turned by 90° about the
    vertical. MuJoCo gets the same sample instants and noise draws (zerog.rig.sim.measurement_schedule); its
    speed-limited servo is a motor driven by the servo law from MuJoCo's state at every RK4 stage.

    The remaining modelling difference: the servo drive's finite inertia (the cable load moves a servo by
    load/I, I = 1e6: zerog's servo rejects it entirely) and RK4 at the speed-limit kink. Measured with MuJoCo's
    soft cable (before run_rig held it hard): Δτ/peak ≤ (1.0e-8, 3.0e-7, 1.6e-7), Δ cable angle 6.3e-11 rad,
    boom 1.4e-10 rad, commands 1.4e-12 rad; allowed: 2e-6 of peak and 1e-8 rad."""
    c, s = 0.0, 1.0
    base = np.array([[c, -s, 0, 0.5], [s, c, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    arm = zerog.Arm([ARM.links[0], ARM.links[1], ARM.links[2]], convention=ARM.convention, base=base,
                    name="moved").with_link(1, viscous=0.05, coulomb=0.02).with_link(2, coulomb=0.01)
    meas = Measurement(rate_hz=50.0, latency_s=0.01, noise_rad=1e-4, seed=7)
    rot = Servo(bandwidth_hz=2.0, damping=0.9, v_max=np.radians(0.8), a_max=np.radians(60.0))
    lin = Servo(bandwidth_hz=3.0, damping=0.9, v_max=0.5, a_max=2.0)
    rig = Rig.paper(arm, rotation=rot, linear=lin, measurement=meas)
    t = np.linspace(0.0, 3.0, 31)
    r = simulate_rig(arm, rig, TRAJ, t, g=G)
    o = zmr.run_rig(arm, rig, TRAJ, t, g=G)
    assert np.max(np.abs(r.boom_rate)) >= rot.v_max * (1 - 1e-3)  # the speed limit is reached ...
    assert np.max(np.abs(r.boom_rate)) <= rot.v_max * (1 + 1e-3)  # ... and holds
    assert np.max(np.abs(r.budget.parts["friction"])) > 0.01  # friction is there
    d = _diff(r, o)
    assert np.all(d["tau"] < 2e-6), d
    assert d["angle"] < 1e-8 and d["boom"] < 1e-8, d
    np.testing.assert_array_equal(r.boom_cmd[1:] != r.boom_cmd[:-1], True)  # a new noisy command every sample
    assert np.max(np.abs(r.boom_cmd - o["boom_cmd"])) < 1e-8  # the same samples, the same noise
