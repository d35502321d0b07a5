"""zerog.simulate.forward on the compiled RK4 loop (integrator="rk4"/"auto") against solve_ivp and physics.

References, none from the code under test:
- an open-loop replay of a motion's own inverse-dynamics torques (Feedforward, same model) has the motion
  itself as its exact solution: the run's true error is its distance from the motion's closed form;
- scipy's solve_ivp (DOP853, rtol = atol = 1e-12), a separate integrator with a Python right-hand side;
- in orbit with no torque the kinetic energy ½ q̇ᵀ M(q) q̇ is conserved (no gravity, no external work).

Bounds. The RK4 run reports q_error = |y_h − y_2h| (the same run with every step doubled); it bounds
the true error where the doubled run's error is at least twice as large, which holds for RK4 (error
∝ h⁴, ratio ≈ 16) once the step resolves the motion; the tests check that it does bound the true
error, plus a rounding floor: about 10³–10⁴ steps, each rounding q (|q| ≲ 3) at 2.2e-16 relative,
random-walk to below 1e-13; 1e-12 leaves a margin. solve_ivp at 1e-12 local tolerance over ≲ 10³
steps is within 1e-10 of the exact run (its global error, checked here against the closed form too).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import zerog
from zerog.errors import CrosscheckFailure, IntegrationError, OptionError
from zerog.scenario import load, loads_text
from zerog.simulate import PD, Feedforward, OpenLoop, forward

from helpers import random_arm

ROUNDING = 1e-12  # rad (or m): the rounding floor stated in the module docstring
IVP_GLOBAL = 1e-10  # rad (or m): solve_ivp's global error at rtol = atol = 1e-12 over these short runs


RK4_TOL = 1e-10  # the RK4 runs' requested bound on their estimate (atol, and rtol on |y|); 1e-12 is rounding


def _both(arm, field, q0, qd0, span, ctrl, t):
    rk = forward(arm, field, q0, qd0, span, ctrl, t_eval=t, rtol=RK4_TOL, atol=RK4_TOL, stop_at_limits=False,
                 integrator="rk4")
    ivp = forward(arm, field, q0, qd0, span, ctrl, t_eval=t, rtol=1e-12, atol=1e-12, stop_at_limits=False,
                  integrator="solve_ivp")
    return rk, ivp


def _paper_field(key, sc):
    return {"own": sc.field, "orbit": zerog.Orbit(), "ground": zerog.Ground(zerog.fields.ground_g(sc.field))}[key]


@pytest.mark.parametrize("key", ["own", "orbit", "ground"])
def test_compiled_forward_equals_solve_ivp_on_the_paper_scenario(key):
    """The paper scenario's arm and motion, first 3 s, under its own compound field and the orbit and 1 g fields
    it is compared with: the RK4 run's true error (its distance from the motion, the exact solution) is within
    its estimate + rounding, the estimate within the requested tolerance, and solve_ivp agrees within both runs'
    bounds. (In 1 g the motion is unstable, a perturbation growing ~15-fold a second: 3 s keep rounding
    below the floor.)"""
    sc = load("paper")
    field = _paper_field(key, sc)
    t = sc.t[sc.t <= sc.t[0] + 3.0]
    q0, qd0, _ = sc.trajectory(t[0])
    ff = Feedforward(sc.arm, field, sc.trajectory)
    rk, ivp = _both(sc.arm, field, q0, qd0, (t[0], t[-1]), ff, t)
    assert rk.integrator == "rk4" and ivp.integrator == "solve_ivp" and rk.completed and np.array_equal(rk.t, t)
    qref, qdref, qddref = sc.trajectory(t)
    assert np.all(rk.q_error <= RK4_TOL * (1 + np.abs(rk.q)))
    assert np.all(rk.qd_error <= RK4_TOL * (1 + np.abs(rk.qd)))
    assert np.all(np.abs(rk.q - qref) <= rk.q_error + ROUNDING)
    assert np.all(np.abs(rk.qd - qdref) <= rk.qd_error + ROUNDING)
    assert np.max(np.abs(rk.qdd - qddref)) <= 1e-6 * np.max(np.abs(qddref))  # q̈ of the run's states
    assert np.max(np.abs(ivp.q - qref)) <= IVP_GLOBAL
    assert np.all(np.abs(rk.q - ivp.q) <= rk.q_error + ROUNDING + IVP_GLOBAL)


def test_the_rig_field_keeps_solve_ivp():
    """paper-rig's compound field (a rig's reflected masses) has no compiled kernels: forward takes solve_ivp."""
    from zerog.simulate import compiled_forward_applies

    sc = load("paper-rig")
    assert not compiled_forward_applies(sc.arm, sc.field)
    t = sc.t[sc.t <= sc.t[0] + 0.5]
    q0, qd0, _ = sc.trajectory(t[0])
    r = forward(sc.arm, sc.field, q0, qd0, (t[0], t[-1]), Feedforward(sc.arm, sc.field, sc.trajectory), t_eval=t,
                rtol=1e-12, atol=1e-12, stop_at_limits=False)
    assert r.integrator == "solve_ivp" and r.q_error is None
    assert np.max(np.abs(r.q - sc.trajectory(t)[0])) <= IVP_GLOBAL


@pytest.mark.parametrize("convention, field", [("standard", zerog.Ground()), ("modified", zerog.Orbit())])
def test_compiled_forward_equals_solve_ivp_on_random_arms_with_a_prismatic_joint(convention, field):
    """Random 3-joint arms, joint 2 prismatic, both DH conventions: (a) the replay of a random smooth motion's
    torques stays within the estimate (+ rounding) of the motion; (b) under random open-loop sinusoids (no
    closed form) the RK4 run and solve_ivp agree within the estimate + both runs' floors."""
    rng = np.random.default_rng(2206 if convention == "standard" else 2207)
    arm = random_arm(rng, 3, convention, prismatic={1}, dense=False)
    traj = zerog.UniformAcceleration(q0=rng.uniform(-0.5, 0.5, 3), qdd=rng.uniform(-0.4, 0.4, 3), duration=2.0)
    t = np.linspace(0.0, 2.0, 41)
    q0, qd0, _ = traj(0.0)
    rk, ivp = _both(arm, field, q0, qd0, (0.0, 2.0), Feedforward(arm, field, traj), t)
    qref = traj(t)[0]
    assert rk.integrator == "rk4" and np.all(np.abs(rk.q - qref) <= rk.q_error + ROUNDING)
    assert np.all(np.abs(rk.q - ivp.q) <= rk.q_error + ROUNDING + IVP_GLOBAL)
    amp, w = rng.uniform(-2.0, 2.0, 3), rng.uniform(1.0, 4.0, 3)
    ctrl = OpenLoop(lambda s: amp * np.sin(w * s))
    rk, ivp = _both(arm, field, q0, rng.uniform(-0.3, 0.3, 3), (0.0, 2.0), ctrl, t)
    assert rk.integrator == "rk4" and np.all(np.abs(rk.q - ivp.q) <= rk.q_error + ROUNDING + IVP_GLOBAL)
    assert np.all(np.abs(rk.qd - ivp.qd) <= rk.qd_error + ROUNDING + IVP_GLOBAL)
    # the step was refined to meet the tolerance: the estimate is in it, and it was not vacuous
    assert np.all(rk.q_error <= RK4_TOL * (1 + np.abs(rk.q))) and np.max(rk.q_error) > 0.0


def test_kinetic_energy_is_conserved_in_orbit_to_the_bound_of_the_estimate():
    """The paper arm in orbit, no torque, set spinning: T = ½ q̇ᵀ M(q) q̇ (M by Newton–Euler) stays at its start
    value. Bound: T's error is, to first order, |∂T/∂q̇|·qd_error + |∂T/∂q|·q_error (∂T/∂q̇ = M q̇; ∂T/∂q by
    central differences of M, step 1e-6), doubled for the second-order remainder, plus T's rounding (1e-13 T0)."""
    arm = zerog.paper_arm()
    orbit = zerog.Orbit()
    qd0 = np.array([0.4, -0.7, 1.1])
    t = np.linspace(0.0, 5.0, 51)
    r = forward(arm, orbit, np.radians([-50.0, 40.0, -100.0]), qd0, (0.0, 5.0), OpenLoop(lambda s: np.zeros(3)),
                t_eval=t, rtol=1e-10, atol=1e-10, stop_at_limits=False)
    assert r.integrator == "rk4"
    M = zerog.mass_matrix(arm, orbit, r.q, method="rnea")
    T = 0.5 * np.einsum("ki,kij,kj->k", r.qd, M, r.qd)
    dT_dqd = np.abs(np.einsum("kij,kj->ki", M, r.qd))
    dT_dq = np.empty_like(r.q)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-6
        Mp, Mm = zerog.mass_matrix(arm, orbit, r.q + e, method="rnea"), zerog.mass_matrix(arm, orbit, r.q - e, method="rnea")
        dT_dq[:, j] = 0.5 * np.einsum("ki,kij,kj->k", r.qd, (Mp - Mm) / 2e-6, r.qd)
    bound = 2.0 * (np.sum(dT_dqd * r.qd_error, axis=1) + np.sum(np.abs(dT_dq) * r.q_error, axis=1)) + 1e-13 * T[0]
    assert np.all(np.abs(T - T[0]) <= bound)
    assert np.max(np.abs(T - T[0])) <= 1e-8 * T[0]  # and the estimate kept it small (tolerance 1e-10)


def test_the_compiled_path_keeps_the_faults_and_refuses_what_it_does_not_do():
    """A NaN torque stops the run with the partial result before it; feedback and joint-limit events are
    solve_ivp's (auto takes it; rk4 refuses with a message)."""
    arm = zerog.paper_arm()
    orbit = zerog.Orbit()
    z = np.zeros(3)
    ctrl = OpenLoop(lambda s: np.array([0.0, 0.1, 0.0]) if s < 0.5 else np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(IntegrationError, match="NaN or inf torques at t = 0.5") as ei:
        forward(arm, orbit, z, z, (0.0, 1.0), ctrl, t_eval=np.linspace(0, 1, 11), stop_at_limits=False, integrator="rk4")
    p = ei.value.partial
    assert p is not None and p.t[-1] < 0.5 and p.status == "failed" and np.all(np.isfinite(p.q))
    traj = zerog.UniformAcceleration(q0=z, qdd=np.full(3, 0.1), duration=1.0)
    with pytest.raises(OptionError, match="OpenLoop or Feedforward"):
        forward(arm, orbit, z, z, (0.0, 1.0), PD(traj, 10.0, 2.0), stop_at_limits=False, integrator="rk4")
    with pytest.raises(OptionError, match="stop_at_limits=False"):
        forward(arm, orbit, z, z, (0.0, 1.0), OpenLoop(lambda s: z), integrator="rk4")
    assert forward(arm, orbit, z, z, (0.0, 1.0), PD(traj, 10.0, 2.0), stop_at_limits=False).integrator == "solve_ivp"
    assert forward(arm, orbit, z, z, (0.0, 1.0), OpenLoop(lambda s: z)).integrator == "solve_ivp"  # limits watched


def test_the_run_forward_check_reports_its_figure_with_the_estimate():
    """`zerog run paper`'s forward check runs on the compiled RK4: its figure is the distance from the motion plus
    the estimated error, both reported, and it passes (the paper motion is stable enough over 20 s)."""
    from zerog import job

    sc = load("paper")
    jr = job.compute(sc, crosscheck=False)
    s = job.summary(jr)
    mf = s["model_forward"]
    assert jr.forward_model.integrator == mf["integrator"] == "rk4"
    dev = np.max(np.abs(jr.forward_model.q - sc.trajectory(sc.t)[0]), axis=0)
    assert np.allclose(mf["max_deviation_rad"], dev, rtol=0, atol=0)
    assert all(f >= d for f, d in zip(mf["max_angle_error_rad"], dev))
    item = next(c for c in s["checks"]["items"] if c["name"] == "forward_model_vs_motion")
    assert item["passed"] and item["value"] == max(mf["max_angle_error_rad"]) <= 1e-3


HANGING_20S = """\
name = "hanging"
[arm]
catalogue = "paper"
[field]
type = "ground"
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 20.0
samples = 101
[run]
compare = []
crosscheck = false
"""


def test_an_unstable_hanging_arm_fails_the_forward_check():
    """The paper arm hanging in 1 g, its torques replayed open loop for 20 s: the motion is unstable (a
    perturbation grows about 15-fold a second, so rounding alone grows past 1e-3 rad), and the forward check
    fails with its figure — never passes."""
    from zerog import checks, job

    sc = loads_text(HANGING_20S)
    s = job.summary(job.compute(sc))
    item = next(c for c in s["checks"]["items"] if c["name"] == "forward_model_vs_motion")
    assert not item["passed"] and math.isfinite(item["value"]) and item["value"] > 10 * item["tolerance"]
    assert s["checks"]["failed"] == ["forward_model_vs_motion"]
    with pytest.raises(CrosscheckFailure, match="forward_model_vs_motion"):
        checks.confirm(s)
