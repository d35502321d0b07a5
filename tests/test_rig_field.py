"""Rig.field: the compound field a rig realises in its ideal limit, and the dynamics that honour it."""

from dataclasses import replace

import numpy as np
import pytest

import zerog
from zerog.rig import BalanceBeam, ConstantForce, Rig, RigError, Suspension, simulate_rig

G = 9.81
ARM = zerog.paper_arm()
TRAJ = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]), duration=20.0)


def _ideal_rig_torque(arm, rig, q, qd, qdd, g):
    """The ideal rig's joint torques, by hand (no zerog field, no loads()).

    Ideal rig: infinitely fast servos, so each cable hangs vertically right above its suspension point p at
    every instant. Link k (mass m) carries at p a hook of mass h and the cable of an unloader with static
    force T_s and reflected mass M_r:

    - the hook moves with the link: it needs the force h·(a_p + g·ẑ) (inertia and weight);
    - the cable pays out by s = −(z_p − z_p0) (the carriage stays at the boom height H, L = H − z_p), so
      the unloader pulls up with T = T_s + M_r·L̈ = T_s − M_r·z̈_p; M_r has inertia along the vertical only
      and no weight on the link (the beam's pivot carries the counterweight).

    So τ = τ_arm(q, q̇, q̈; 1 g) + Σ_k J_kᵀ·[h·(a_p + g·ẑ) − (T_s − M_r·a_p,z)·ẑ], J_k the point's Jacobian.
    With T_s = (1 + δ)(m + h)·g and p the centre of mass, the static part is
    Σ J_k,zᵀ·[m·g + h·g − (1 + δ)(m + h)·g] = −Σ δ·(m + h)·g·J_k,zᵀ: the net residual force on the link is
    δ·(m + h)·g upward (downward for δ < 0), whatever the hook, and the reflected mass adds only −M_r·z̈_p.
    """
    tau = zerog.inverse_dynamics(arm, zerog.Ground(g), q, qd, qdd)
    z = np.array([0.0, 0.0, 1.0])
    for s in rig.suspensions:
        pt = arm.links[s.link].com if s.point is None else s.point
        _, _, a = zerog.kinematics.point_motion(arm, q, qd, qdd, link=s.link, point=pt)
        J = zerog.jacobian(arm, q, link=s.link, point=pt)[..., :3, :]  # (K, 3, n)
        Ts, Mr = s.unloader.static_force(g), s.unloader.reflected_mass
        f = s.hook_mass * (a + g * z) - (Ts - Mr * a[..., 2:3]) * z
        tau = tau + np.einsum("kin,ki->kn", J, f)
    return tau


def test_rig_field_of_the_paper_rig_by_hand():
    """The shipped paper-rig's rig: hooks 0.1 kg, beams reflecting 3 and 2 kg, δ = −0.5 % on (m + hook)."""
    from zerog.scenario import load

    rig = load("paper-rig").rig
    f = rig.field(ARM, G)
    assert f.suspended == (1, 2) and f.added_mass == pytest.approx((0.0, 0.1, 0.1), abs=1e-15)
    assert f.added_mass_model == "comoving" and f.reflected_mass == pytest.approx((0.0, 3.0, 2.0), rel=1e-12)
    assert f.unloading_error == pytest.approx(-0.005, abs=1e-12)
    for s in rig.suspensions:  # (1 + δ)(m + h)·g is the beam's static force
        m = ARM.links[s.link].mass
        assert (1 + f.unloading_error) * (m + s.hook_mass) * G == pytest.approx(s.unloader.static_force(G), rel=1e-12)


def test_dynamics_honour_the_rig_field_by_hand():
    """inverse_dynamics (Newton–Euler over loads()) under Rig.field equals the hand-written ideal rig."""
    rig = Rig((Suspension(1, BalanceBeam.matching(3.3, 2.5, unloading_error=-0.02), hook_mass=0.3),
               Suspension(2, BalanceBeam(counterweight=4.0, cable_arm=0.5, weight_arm=0.26, beam_inertia=0.05),
                          hook_mass=0.2, point=(-0.3, 0.01, 0.02))))
    f = rig.field(ARM, G)
    assert isinstance(f.unloading_error, tuple)  # the two beams differ: one δ per link
    t = np.linspace(0, 20, 41)
    q, qd, qdd = TRAJ(t)
    qd, qdd = qd + 0.3 * np.sin(t)[:, None], qdd + 0.5 * np.cos(3 * t)[:, None]  # any motion, not just the profile
    ref = _ideal_rig_torque(ARM, rig, q, qd, qdd, G)
    tau = zerog.inverse_dynamics(ARM, f, q, qd, qdd)
    assert np.max(np.abs(tau - ref)) <= 1e-12 * np.max(np.abs(ref))
    # forward dynamics under the same field inverts it
    assert np.allclose(zerog.forward_dynamics(ARM, f, q, qd, tau), qdd, rtol=0, atol=1e-9)
    # the reflected mass weighs nothing: at rest only the hooks' and links' net residual δ·(m + h)·g remains
    hold = zerog.gravity_torque(ARM, f, q)
    ref_hold = _ideal_rig_torque(ARM, rig, q, 0 * q, 0 * q, G)
    assert np.allclose(hold, ref_hold, rtol=0, atol=1e-12 * np.max(np.abs(ref_hold)))


def test_ideal_paper_rig_equals_its_field():
    """The shipped paper-rig's rig with infinitely fast servos and continuous measurement (Rig.ideal) run in the
    loop equals inverse dynamics under Rig.field to 1e-9 of each joint's peak torque; its budget closes."""
    from zerog.scenario import load

    sc = load("paper-rig")
    rig = replace(sc.rig, ideal=True)
    t = np.linspace(0.0, 5.0, 26)
    r = simulate_rig(sc.arm, rig, sc.trajectory, t, g=G, rtol=1e-11, atol=1e-11)  # measured: ≤ 1.1e-10 of peak
    ref = _ideal_rig_torque(sc.arm, rig, *sc.trajectory(t), G)
    model = zerog.inverse_dynamics(sc.arm, rig.field(sc.arm, G), *sc.trajectory(t))
    peak = np.max(np.abs(ref), axis=0)
    assert np.all(np.max(np.abs(r.tau - model), axis=0) <= 1e-9 * peak)
    assert np.all(np.max(np.abs(r.tau - ref), axis=0) <= 1e-9 * peak)
    assert r.budget.closure_error <= 1e-9
    assert np.max(np.abs(r.budget.parts["cable_angle"])) <= 1e-12  # vertical cables


def test_what_the_rig_field_refuses():
    with pytest.raises(RigError, match=r"Rig.field g = 0.0; expected a finite number > 0"):
        Rig.paper(ARM).field(ARM, 0.0)
    with pytest.raises(RigError, match=r"the unloader of link 2 carries 100 N, .* δ = 2.39.*expected δ in \(−1, 1\)"):
        Rig((Suspension(1, ConstantForce(100.0)),)).field(ARM, G)
    massless = ARM.with_link(2, mass=0.0)
    with pytest.raises(RigError, match="link 3 is suspended but it and its hook weigh nothing"):
        Rig((Suspension(2, ConstantForce(1.0)),)).field(massless, G)


def test_a_rig_field_goes_to_engines_that_honour_it_or_is_refused():
    """The compiled Lagrange path and the MuJoCo arm model refuse a reflected (weightless) mass, by name."""
    f = Rig.paper(ARM).field(ARM, G)
    with pytest.raises(zerog.FieldError, match="compiled Lagrange dynamics take the paper's compound field only"):
        zerog.inverse_dynamics(ARM, f, np.zeros(3), np.zeros(3), np.zeros(3), method="lagrange")
    from zerog.crosscheck import mujoco as zm

    with pytest.raises(zm.CrosscheckError, match="reflected mass"):
        zm.build(ARM, f)
