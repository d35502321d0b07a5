"""The free-floating spacecraft + arm (zerog.spacecraft) against MuJoCo (free joint) and Pinocchio (free flyer).

Both references are built from the same description by their own code (zerog.crosscheck.mujoco_floating with
MjSpec; tests/floating_refs.py with Pinocchio's model API). Zero gravity throughout.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import floating_refs as FR
import zerog
from helpers import random_arm, random_rotation
from zerog import spacecraft as S
from zerog.crosscheck.mujoco_floating import build_floating, floating_forward, floating_inverse, floating_mass_matrix
from zerog.errors import SpacecraftError

#: The paper's motion (its Results section): uniformly accelerated joints from (-50, 40, -100) deg.
PAPER_MOTION = zerog.UniformAcceleration(np.radians([-50.0, 40.0, -100.0]), np.radians([0.5, -0.5, 1.0]),
                                         duration=20.0)
DT = 1e-3
STEPS = 20_000


def _mount(rng=None):
    T = np.eye(4)
    if rng is not None:
        T[:3, :3] = random_rotation(rng)
    T[:3, 3] = (0.1, -0.05, 0.5)
    return T


def _spacecraft(mount) -> S.Spacecraft:
    """A 100 kg spacecraft with a full (off-diagonal) inertia and an offset centre of mass."""
    return S.Spacecraft(mass=100.0, inertia=(16.7, 15.0, 18.0, 0.4, -0.3, 0.2), com=(0.02, -0.01, 0.03),
                        mount=mount)


def _systems():
    rng = np.random.default_rng(2412)
    return [
        ("paper", zerog.paper_arm(), _spacecraft(_mount())),
        ("random-standard", random_arm(rng, 4, "standard"), _spacecraft(_mount(rng))),
        ("random-modified", random_arm(rng, 5, "modified", prismatic={1}), _spacecraft(_mount(rng))),
    ]


SYSTEMS = _systems()


def _random_states(rng, n, B=40):
    quat = rng.normal(size=(B, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    pose = np.concatenate([rng.normal(size=(B, 3)), quat], 1)
    return (pose, rng.normal(size=(B, 6)), rng.uniform(-1, 1, (B, n)), rng.normal(size=(B, n)),
            rng.normal(size=(B, 6)), rng.normal(size=(B, n)))


@pytest.fixture(scope="module", params=SYSTEMS, ids=[s[0] for s in SYSTEMS])
def system(request):
    return request.param


def test_inverse_dynamics_matches_mujoco_and_pinocchio_on_random_states(system):
    """(F world, N_o body, τ) on random states against mj_inverse and Pinocchio's rnea, to 1e-12 of the peak.

    MuJoCo's free joint uses zerog's coordinates as they are; Pinocchio's local ones are converted
    (floating_refs.to_pin). MuJoCo gives point-mass links a stand-in inertia of 1e-12 kg·m², whose torque
    (1e-12 × |α| ≲ 1e-11 N·m) sits far below 1e-12 × the peak (≈ 1e2 N·m here).
    """
    _, arm, sc = system
    rng = np.random.default_rng(7)
    pose, tw, q, qd, acc, qdd = _random_states(rng, arm.n)
    wrench, tau = S.inverse_dynamics(arm, sc, pose, tw, q, qd, acc, qdd)
    mine = np.concatenate([wrench, tau], -1)
    ref_mj = floating_inverse(build_floating(arm, sc), np.concatenate([pose, q], 1), np.concatenate([tw, qd], 1),
                              np.concatenate([acc, qdd], 1))
    model, _ = FR.build(arm, sc)
    data = model.createData()
    ref_pin = np.array([FR.force_to_zerog(pose[i], pin.rnea(model, data, *FR.to_pin(pose[i], tw[i], q[i], qd[i],
                                                                                       acc[i], qdd[i])))
                        for i in range(pose.shape[0])])
    peak = np.abs(ref_pin).max()
    assert np.abs(mine - ref_pin).max() <= 1e-12 * peak
    assert np.abs(mine - ref_mj).max() <= 1e-12 * peak


def test_mass_matrix_equals_mujoco_and_pinocchio(system):
    """H for ν = (v_o world, ω body, q̇) equals mj_fullM directly and Pinocchio's crba as Tᵀ·M·T,
    T = diag(Rᵀ, 𝟙, 𝟙) (Pinocchio's base velocity is in body axes), to 1e-12 of max |H|."""
    _, arm, sc = system
    rng = np.random.default_rng(8)
    pose, _, q, _, _, _ = _random_states(rng, arm.n, B=10)
    H = S.mass_matrix(arm, sc, pose, q)
    Hmj = floating_mass_matrix(build_floating(arm, sc), np.concatenate([pose, q], 1))
    model, _ = FR.build(arm, sc)
    data = model.createData()
    scale = np.abs(Hmj).max()
    for i in range(pose.shape[0]):
        M = pin.crba(model, data, FR.to_pin(pose[i], None, q[i])[0])
        M = np.triu(M) + np.triu(M, 1).T
        T = np.eye(6 + arm.n)
        T[:3, :3] = FR.rotation(pose[i]).T
        assert np.abs(H[i] - T.T @ M @ T).max() <= 1e-12 * scale
    assert np.abs(H - Hmj).max() <= 1e-12 * scale
    # the base block's linear part is the total mass (independent of the configuration)
    assert np.allclose(H[:, :3, :3], (sc.mass + arm.masses.sum()) * np.eye(3), rtol=0, atol=1e-12 * scale)


def test_forward_dynamics_matches_pinocchio_aba(system):
    """Base and joint accelerations under random torques and base wrenches equal Pinocchio's ABA, to 1e-12
    relative to the largest acceleration (H is well conditioned: its pivot ratio is reported by the kernel)."""
    _, arm, sc = system
    rng = np.random.default_rng(9)
    pose, tw, q, qd, _, _ = _random_states(rng, arm.n, B=10)
    tau, wrench = rng.normal(size=(10, arm.n)), rng.normal(size=(10, 6))
    acc, qdd = S.forward_dynamics(arm, sc, pose, tw, q, qd, tau, wrench)
    model, _ = FR.build(arm, sc)
    data = model.createData()
    for i in range(10):
        qp, vp, _ = FR.to_pin(pose[i], tw[i], q[i], qd[i])
        R = FR.rotation(pose[i])
        a = pin.aba(model, data, qp, vp, np.concatenate([R.T @ wrench[i, :3], wrench[i, 3:], tau[i]]))
        acc_ref, qdd_ref = FR.from_pin_acc(pose[i], tw[i], a)
        ref = np.concatenate([acc_ref, qdd_ref])
        assert np.abs(np.concatenate([acc[i], qdd[i]]) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


def test_momentum_matches_pinocchio_centroidal_momentum(system):
    """P and L about the system's centre of mass (world axes) equal Pinocchio's centroidal momentum."""
    _, arm, sc = system
    rng = np.random.default_rng(10)
    pose, tw, q, qd, _, _ = _random_states(rng, arm.n, B=10)
    P, L = S.momentum(arm, sc, pose, tw, q, qd)
    c = S.system_com(arm, sc, pose, q)
    model, _ = FR.build(arm, sc)
    data = model.createData()
    for i in range(10):
        qp, vp, _ = FR.to_pin(pose[i], tw[i], q[i], qd[i])
        h = pin.computeCentroidalMomentum(model, data, qp, vp)
        scale = max(np.abs(h.linear).max(), np.abs(h.angular).max())
        assert np.abs(P[i] - h.linear).max() <= 1e-12 * scale
        assert np.abs(L[i] - h.angular).max() <= 1e-12 * scale
        assert np.abs(c[i] - data.com[0]).max() <= 1e-12 * max(1.0, np.abs(data.com[0]).max())


def test_fixed_mode_equals_the_fixed_base_arm(system):
    """base="fixed": the joint torques are the fixed-base arm's on orbit (zerog's fixed-base RNEA with frame 0 at
    the mount), forward dynamics inverts them (to 1e-10: the arm block's condition number, ≲ 1e2 here, times
    round-off), and the wrench is what Pinocchio's rnea needs at zero base velocity and acceleration."""
    _, arm, sc = system
    rng = np.random.default_rng(11)
    pose, tw, q, qd, acc, qdd = _random_states(rng, arm.n, B=10)
    wrench, tau = S.inverse_dynamics(arm, sc, pose, tw, q, qd, acc, qdd, base="fixed")
    ref = zerog.inverse_dynamics(S.mounted_arm(arm, sc), zerog.Orbit(), q, qd, qdd)
    assert np.abs(tau - ref).max() <= 1e-12 * np.abs(ref).max()
    acc_b, qdd_f = S.forward_dynamics(arm, sc, pose, tw, q, qd, ref, base="fixed")
    assert np.all(acc_b == 0.0)
    assert np.abs(qdd_f - qdd).max() <= 1e-10 * np.abs(qdd).max()
    model, _ = FR.build(arm, sc)
    data = model.createData()
    for i in range(10):
        qp, vp, ap = FR.to_pin(pose[i], np.zeros(6), q[i], qd[i], np.zeros(6), qdd[i])
        r = FR.force_to_zerog(pose[i], pin.rnea(model, data, qp, vp, ap))
        assert np.abs(wrench[i] - r[:6]).max() <= 1e-12 * np.abs(r).max()


def test_reaction_wrench_is_the_bases_own_newton_euler():
    """With no external wrench, the arm's reaction on the spacecraft is what accelerates it (hand derivation):
    F = m_b·a_c, N_c = I_b·ω̇ + ω × I_b·ω about the spacecraft's centre of mass, body axes, with
    a_c = Rᵀ·a_o + ω̇ × c + ω × (ω × c)."""
    _, arm, sc = SYSTEMS[1]
    rng = np.random.default_rng(12)
    pose, tw, q, qd, _, qdd = _random_states(rng, arm.n, B=5)
    acc, _ = S.free_floating_response(arm, sc, pose, tw, q, qd, qdd)
    F, N = S.reaction_wrench(arm, sc, pose, tw, q, qd, acc, qdd)
    Ib, c = np.array(sc.inertia), np.array(sc.com)
    for i in range(5):
        R = FR.rotation(pose[i])
        w, al = tw[i, 3:], acc[i, 3:]
        a_c = R.T @ acc[i, :3] + np.cross(al, c) + np.cross(w, np.cross(w, c))
        F_ref, N_ref = sc.mass * a_c, Ib @ al + np.cross(w, Ib @ w)
        scale = max(np.abs(F_ref).max(), np.abs(N_ref).max())
        assert np.abs(F[i] - F_ref).max() <= 1e-11 * scale
        assert np.abs(N[i] - N_ref).max() <= 1e-11 * scale


# ---------------------------------------------------------------------------
# the paper's 20 s motion, same joint torques in every engine
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_runs():
    """The paper arm on the spacecraft, from rest, under the fixed-base orbit torques of the paper's motion
    (held over each 1 ms step): zerog's RK4 and MuJoCo's RK4 over 20 s; and, at 20 ms steps (Pinocchio's ABA
    runs in a Python loop), zerog's RK4 and the same RK4 over Pinocchio's ABA."""
    _, arm, sc = SYSTEMS[0]
    ma = S.mounted_arm(arm, sc)
    t = np.arange(STEPS) * DT
    q, qd, qdd = PAPER_MOTION(t)
    tau = zerog.inverse_dynamics(ma, zerog.Orbit(), q, qd, qdd)
    q0 = PAPER_MOTION.q0
    mine = S.forward_run(arm, sc, tau, DT, q0=q0)
    model = build_floating(arm, sc, timestep=DT)
    qpos0 = np.concatenate([mine.pose[0], q0])
    mj_q, mj_v = floating_forward(model, qpos0, np.zeros(6 + arm.n),
                                  np.concatenate([np.zeros((STEPS, 6)), tau], 1))
    coarse = 20e-3
    tc = np.arange(1000) * coarse
    qc, qdc, qddc = PAPER_MOTION(tc)
    tau_c = zerog.inverse_dynamics(ma, zerog.Orbit(), qc, qdc, qddc)
    mine_c = S.forward_run(arm, sc, tau_c, coarse, q0=q0)
    pmodel, fid = FR.build(arm, sc)
    x0 = np.concatenate([mine.pose[0], q0, np.zeros(6 + arm.n)])
    pin_c = FR.rk4(pmodel, x0, np.concatenate([np.zeros((1000, 6)), tau_c], 1), coarse, arm.n)
    return dict(arm=arm, sc=sc, mine=mine, mj_q=mj_q, mj_v=mj_v, mine_c=mine_c, pin_c=pin_c, pmodel=pmodel,
                fid=fid)


def _angle(qa, qb):
    """Rotation angle (rad) between unit quaternions (..., 4) (w first): 2·atan2(|v|, |w|) of conj(qa) ⊗ qb."""
    w = np.sum(qa * qb, axis=-1)
    v = qa[..., :1] * qb[..., 1:] - qb[..., :1] * qa[..., 1:] - np.cross(qa[..., 1:], qb[..., 1:])
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def test_paper_run_base_really_moves(paper_runs):
    """The comparison is not trivial: the base turns by degrees and moves by centimetres over 20 s."""
    r = paper_runs["mine"]
    assert np.degrees(_angle(r.pose[-1, 3:], r.pose[0, 3:])) > 1.0
    assert np.linalg.norm(r.pose[-1, :3] - r.pose[0, :3]) > 0.01


def test_paper_run_matches_pinocchio_at_matched_steps(paper_runs):
    """Same RK4 steps over Pinocchio's ABA: base position, attitude and joint angles within 1e-12 m / rad over
    20 s (1000 steps of 20 ms). Both integrate the same ODE with the same steps, so only the round-off of the
    two dynamics codes (≈ 1e-15 relative per step) separates them."""
    n = paper_runs["arm"].n
    m, p = paper_runs["mine_c"], paper_runs["pin_c"]
    assert np.abs(m.pose[:, :3] - p[:, :3]).max() <= 1e-12
    assert _angle(m.pose[:, 3:], p[:, 3:7]).max() <= 1e-12
    assert np.abs(m.q - p[:, 7:7 + n]).max() <= 1e-12


def test_paper_run_matches_mujoco_at_matched_steps(paper_runs):
    """MuJoCo's RK4 at the same 1 ms steps over 20 s: base pose and joint angles within 1e-9 m / rad.

    MuJoCo's RK4 combines the stage velocities before it integrates the quaternion (mj_integratePos, an
    exponential map) where zerog integrates the quaternion's components and renormalises: the two one-step
    maps differ by O(h⁵) terms, far below 1e-9 over 20 000 steps of this slow motion.
    """
    n = paper_runs["arm"].n
    m = paper_runs["mine"]
    mq = paper_runs["mj_q"]
    assert np.abs(m.pose[:, :3] - mq[:, :3]).max() <= 1e-9
    assert _angle(m.pose[:, 3:], mq[:, 3:7]).max() <= 1e-9
    assert np.abs(m.q - mq[:, 7:7 + n]).max() <= 1e-9


def _pin_states(paper_runs, every=250):
    r, n = paper_runs["mine"], paper_runs["arm"].n
    for k in range(0, r.t.size, every):
        yield k, FR.to_pin(r.pose[k], r.twist[k], r.q[k], r.qd[k])


def test_paper_run_conserves_momentum(paper_runs):
    """No external wrench: P and L (about the system's centre of mass), measured by Pinocchio's centroidal
    momentum on zerog's run, stay at their initial zero to 1e-10 of the momentum the spacecraft itself carries
    (its peak |m_b·v_c| and |I_b·ω| + |m_b·(c_b − c)×v_c|: the part the arm's momentum cancels)."""
    r, sc = paper_runs["mine"], paper_runs["sc"]
    model = paper_runs["pmodel"]
    data = model.createData()
    worst_P = worst_L = scale_P = scale_L = 0.0
    for k, (qp, vp, _) in _pin_states(paper_runs):
        h = pin.computeCentroidalMomentum(model, data, qp, vp)
        c = data.com[0].copy()
        R = FR.rotation(r.pose[k])
        w = r.twist[k, 3:]
        cb = r.pose[k, :3] + R @ np.array(sc.com)
        vcb = r.twist[k, :3] + R @ np.cross(w, np.array(sc.com))
        scale_P = max(scale_P, sc.mass * np.linalg.norm(vcb))
        scale_L = max(scale_L, np.linalg.norm(R @ np.array(sc.inertia) @ w)
                      + sc.mass * np.linalg.norm(np.cross(cb - c, vcb)))
        worst_P, worst_L = max(worst_P, np.linalg.norm(h.linear)), max(worst_L, np.linalg.norm(h.angular))
    assert scale_P > 0 and scale_L > 0
    assert worst_P <= 1e-10 * scale_P
    assert worst_L <= 1e-10 * scale_L


def test_generalized_jacobian_predicts_end_effector_velocity(paper_runs):
    """J*(pose, q)·q̇ equals the tool frame's velocity Pinocchio computes from the full state (base motion
    included, world axes) along the free-floating run (zero momentum), to 1e-10 of the peak end-effector speed;
    the fixed-base Jacobian misses it by far more (the base's reaction is not negligible)."""
    r, arm, sc = paper_runs["mine"], paper_runs["arm"], paper_runs["sc"]
    model, fid = paper_runs["pmodel"], paper_runs["fid"]
    data = model.createData()
    ks, ref = [], []
    for k, (qp, vp, _) in _pin_states(paper_runs):
        pin.forwardKinematics(model, data, qp, vp)
        v = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        ks.append(k)
        ref.append(np.concatenate([v.linear, v.angular]))
    ks, ref = np.array(ks), np.array(ref)
    J = S.generalized_jacobian(arm, sc, r.pose[ks], r.q[ks])
    pred = np.einsum("kij,kj->ki", J, r.qd[ks])
    peak = np.abs(ref).max()
    assert np.abs(pred - ref).max() <= 1e-10 * peak
    Jf = S.generalized_jacobian(arm, sc, r.pose[ks], r.q[ks], base="fixed")
    assert np.abs(np.einsum("kij,kj->ki", Jf, r.qd[ks]) - ref).max() > 1e-3 * peak


def test_prescribed_run_keeps_zero_momentum():
    """The base motion from momentum conservation (joints prescribed): Pinocchio's centroidal momentum of the
    resulting states is zero to 1e-12 of the arm's own momentum scale."""
    _, arm, sc = SYSTEMS[0]
    run = S.prescribed_run(arm, sc, PAPER_MOTION, 20.0, 0.1)
    model, _ = FR.build(arm, sc)
    data = model.createData()
    worst, scale = 0.0, 0.0
    for k in range(0, run.t.size, 10):
        qp, vp, _ = FR.to_pin(run.pose[k], run.twist[k], run.q[k], run.qd[k])
        h = pin.computeCentroidalMomentum(model, data, qp, vp)
        worst = max(worst, np.abs(h.linear).max(), np.abs(h.angular).max())
        scale = max(scale, sc.mass * np.abs(run.twist[k, :3]).max(), np.abs(np.array(sc.inertia) @ run.twist[k, 3:]).max())
    assert scale > 0 and worst <= 1e-12 * scale


def test_free_floating_torques_converge_to_fixed_base_as_one_over_mass():
    """As the spacecraft's mass and inertia grow by ×s, the free-floating joint torques tend to the fixed-base
    ones with an error that falls as 1/s.

    Derivation: with no external wrench, H_bb·ν̇_b = −H_bm·q̈ − C_b and τ_ff = H_mb·ν̇_b + H_mm·q̈ + C_m. Scaling
    the base by s makes H_bb = s·H₀ + A (A the arm's share, bounded), while H_bm, H_mm do not change. From rest
    with zero momentum the base twist is ν_b = −H_bb⁻¹·H_bm·q̇ = O(1/s), so C (quadratic in ν) differs from the
    fixed-base C_m(q̇) by O(1/s) and ν̇_b = O(1/s). Hence τ_ff − τ_fixed = H_mb·ν̇_b + O(1/s) = O(1/s), with the
    leading term −H_mb·(s·H₀)⁻¹·(H_bm·q̈ + C_b(q̇)) + (the O(1/s) velocity cross terms): the error times s tends
    to a constant, so successive errors at ×10 steps have a ratio → 10 (the next term is O(1/s²): the ratio
    is 10·(1 + O(1/s))).
    """
    _, arm, sc0 = SYSTEMS[0]
    t = np.linspace(0.0, 20.0, 201)
    q, qd, qdd = PAPER_MOTION(t)
    tau_fixed = zerog.inverse_dynamics(S.mounted_arm(arm, sc0), zerog.Orbit(), q, qd, qdd)
    errs = []
    for s in (1e1, 1e2, 1e3, 1e4):
        sc = sc0.scaled(s)
        run = S.prescribed_run(arm, sc, PAPER_MOTION, 20.0, 0.1)
        _, tau_ff = S.free_floating_response(arm, sc, run.pose, run.twist, run.q, run.qd, qdd)
        errs.append(np.abs(tau_ff - tau_fixed).max())
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert errs[-1] < 1e-3 * np.abs(tau_fixed).max()
    # 10·(1 + O(1/s)) with s the smaller scale of each pair (10, 100, 1000): |ratio − 10| ≤ 10/s
    # (measured 0.48, 0.050, 0.0050: a first-order constant of ≈ 0.5), and falling ×10 a step
    dev = np.abs(ratios - 10.0)
    assert np.all(dev <= 10.0 / np.array([1e1, 1e2, 1e3]))
    assert np.all(dev[1:] < 0.2 * dev[:-1])


def test_spacecraft_refuses_bad_descriptions():
    """A massless or flat spacecraft, a broken mount or an unknown base mode raise SpacecraftError naming it."""
    with pytest.raises(SpacecraftError, match="mass"):
        S.Spacecraft(mass=0.0, inertia=(1.0, 1.0, 1.0))
    with pytest.raises(SpacecraftError, match="principal moments"):
        S.Spacecraft(mass=1.0, inertia=(1.0, 1.0, 0.0))
    with pytest.raises(SpacecraftError, match="triangle"):
        S.Spacecraft(mass=1.0, inertia=(1.0, 1.0, 3.0))
    with pytest.raises(SpacecraftError, match="mount"):
        S.Spacecraft(mass=1.0, inertia=(1.0, 1.0, 1.0), mount=2 * np.eye(4))
    arm, sc = zerog.paper_arm(), S.Spacecraft(mass=1.0, inertia=(1.0, 1.0, 1.0))
    with pytest.raises(SpacecraftError, match="base"):
        S.inverse_dynamics(arm, sc, [0, 0, 0, 1, 0, 0, 0], np.zeros(6), np.zeros(3), np.zeros(3), np.zeros(6),
                           np.zeros(3), base="tumbling")
    with pytest.raises(SpacecraftError, match="unit quaternion"):
        S.mass_matrix(arm, sc, [0, 0, 0, 2, 0, 0, 0], np.zeros(3))


def test_initial_pose_puts_frame_0_where_the_fixed_base_arm_has_it():
    """T_world_body·mount = arm.base, so the end effector starts where the fixed-base arm's is."""
    rng = np.random.default_rng(13)
    arm = random_arm(rng, 3, tilt=True)
    sc = _spacecraft(_mount(rng))
    q = rng.uniform(-1, 1, 3)
    T = S.end_effector(arm, sc, sc.initial_pose(arm), q)
    assert np.abs(T - zerog.fk(arm, q)).max() <= 1e-12
    assert math.isclose(np.linalg.norm(sc.initial_pose(arm)[3:]), 1.0, rel_tol=0, abs_tol=1e-15)


def test_inverse_dynamics_refuses_nan_and_non_unit_quaternions_in_any_block():
    """The blocked kernel counts bad inputs as it reads them; the full checks then name the input, wherever in a
    batch of several blocks (here sample 70 of 100: the third block of 32) the bad value sits."""
    arm, sc = zerog.paper_arm(), S.Spacecraft(mass=10.0, inertia=(1.0, 1.0, 1.0))
    rng = np.random.default_rng(3)
    pose, tw, q, qd, acc, qdd = _random_states(rng, 3, B=100)
    bad_tw = tw.copy()
    bad_tw[70, 4] = np.nan
    with pytest.raises(zerog.errors.ShapeError, match="twist"):
        S.inverse_dynamics(arm, sc, pose, bad_tw, q, qd, acc, qdd)
    bad_pose = pose.copy()
    bad_pose[70, 3:] *= 1.0 + 1e-5
    with pytest.raises(SpacecraftError, match="unit quaternion"):
        S.inverse_dynamics(arm, sc, bad_pose, tw, q, qd, acc, qdd)
    bad_q = q.copy()
    bad_q[99, 0] = np.inf
    with pytest.raises(zerog.errors.ShapeError, match="q "):
        S.bias(arm, sc, pose, tw, bad_q, qd)
