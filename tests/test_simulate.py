"""simulate.inverse / simulate.forward: one Result, controllers, events."""

import math

import numpy as np
import pytest

import zerog
from zerog.simulate import PD, ComputedTorque, Feedforward, OpenLoop, forward, inverse

ARM = zerog.paper_arm()
FIELD = zerog.Offload.paper(ARM)
TRAJ = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]), duration=20.0)


def test_inverse_result():
    """The Result holds the trajectory's samples and torques that MuJoCo (mj_inverse, an independent
    engine) confirms to 1e-10 of each joint's peak; its four parts add up to MuJoCo's torques too; the
    Lagrange engine (derived separately, by sympy) gives the same Result."""
    from zerog.crosscheck import mujoco as zm

    t = np.linspace(0, 20, 201)
    r = inverse(ARM, FIELD, TRAJ, t)
    assert r.kind == "inverse" and r.completed and r.tau.shape == (201, 3)
    q, qd, qdd = TRAJ(t)
    assert np.array_equal(r.t, t) and np.array_equal(r.q, q) and np.array_equal(r.qd, qd) and np.array_equal(r.qdd, qdd)
    ref = zm.inverse(zm.build(ARM, FIELD), q, qd, qdd)
    peak = np.max(np.abs(ref), axis=0)
    assert np.all(np.max(np.abs(r.tau - ref), axis=0) <= 1e-10 * peak)
    parts = r.parts.inertial + r.parts.coriolis + r.parts.gravity + r.parts.external
    assert np.all(np.max(np.abs(parts - ref), axis=0) <= 1e-10 * peak)
    lag = inverse(ARM, FIELD, TRAJ, t, method="lagrange")
    assert np.max(np.abs(lag.tau - r.tau)) < 1e-12 * np.max(np.abs(r.tau))


def test_forward_of_inverse_torques_reproduces_the_trajectory():
    """Open-loop replay of the model torques in the same model: the 20 s motion comes back to 1e-8 rad."""
    t = np.linspace(0, 20, 101)
    q0, qd0, _ = TRAJ(0.0)
    r = forward(ARM, FIELD, q0, qd0, (0, 20), Feedforward(ARM, FIELD, TRAJ), t_eval=t, rtol=1e-12, atol=1e-12)
    assert r.completed and r.kind == "forward"
    assert np.max(np.abs(r.q - TRAJ(t)[0])) < 1e-8
    assert np.max(np.abs(r.qdd - TRAJ(t)[2])) < 1e-7


def test_computed_torque_removes_an_initial_error():
    """With the model exact, e obeys ë + Kd·ė + Kp·e = 0: Kp = 100, Kd = 20 (critically damped, ω = 10 rad/s)
    leave e(t) = e0·(1 + 10t)·e^(−10t) — below 1e-6 of e0 after 2 s."""
    ground = zerog.Ground()
    e0 = np.radians([2.0, -3.0, 1.5])
    q0, qd0, _ = TRAJ(0.0)
    t = np.linspace(0, 2, 21)
    r = forward(ARM, ground, q0 + e0, qd0, (0, 2), ComputedTorque(ARM, ground, TRAJ, kp=100.0, kd=20.0), t_eval=t,
                rtol=1e-11, atol=1e-12)
    err = TRAJ(t)[0] - r.q
    expected = -e0 * ((1 + 10 * t) * np.exp(-10 * t))[:, None]
    assert np.max(np.abs(err - expected)) < 1e-7


def test_pd_with_gravity_compensation_holds_a_posture():
    ground = zerog.Ground()
    hold = zerog.UniformAcceleration(q0=np.radians([10.0, 20.0, -30.0]), qdd=np.zeros(3), duration=5.0)
    ctrl = PD(hold, kp=50.0, kd=10.0, arm=ARM, field=ground, gravity_compensation=True)
    r = forward(ARM, ground, hold.q0, np.zeros(3), (0, 5), ctrl, t_eval=np.linspace(0, 5, 11))
    assert np.max(np.abs(r.q - hold.q0)) < 1e-9


def test_falling_arm_stops_at_a_joint_limit_and_says_so():
    narrow = ARM.with_link(1, limits=(-math.radians(60), math.radians(60)))
    r = forward(narrow, zerog.Ground(), np.radians([0.0, 30.0, 0.0]), np.zeros(3), (0, 5), OpenLoop(lambda t: np.zeros(3)))
    assert r.status == "joint limit" and not r.completed
    assert r.message.startswith("stopped at t = ") and "joint 2 ('arm 1') reached its lower limit -60°" in r.message
    assert r.q[-1, 1] == pytest.approx(-math.radians(60), abs=1e-9)
