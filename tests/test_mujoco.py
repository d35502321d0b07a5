"""MuJoCo, built from the same Arm and field with MjSpec, as the independent engine."""

import dataclasses

import numpy as np
import pytest

import zerog
from zerog import Ground, Offload, Orbit
from zerog.crosscheck import mujoco as zm

ARMS = {
    "paper": zerog.paper_arm(),
    "puma560-consistent": zerog.puma560(as_published=False),
    "puma560-mdh-consistent": zerog.puma560("modified", as_published=False),
    "ur5": zerog.ur5(),
}


def fields(arm):
    return {
        "orbit": Orbit(),
        "ground": Ground(),
        "paper": Offload.paper(arm),
        "offset-points": Offload(added_mass=(1.0,) * arm.n, unloading_error=0.01, points=[(0.1, 0.02, -0.03)] * arm.n),
    }


@pytest.mark.parametrize("name", sorted(ARMS))
def test_rnea_agrees_with_mj_inverse(name, rng):
    """MuJoCo represents point masses with 1e-12 kg·m² inertia, so agreement is ~1e-12, not 1e-16."""
    arm = ARMS[name]
    for fname, field in fields(arm).items():
        q, qd, qdd = rng.uniform(-1.5, 1.5, (3, 100, arm.n))
        ours = zerog.inverse_dynamics(arm, field, q, qd, qdd)
        theirs = zm.inverse(zm.build(arm, field), q, qd, qdd)
        assert np.max(np.abs(ours - theirs)) < 1e-10 * np.max(np.abs(theirs)), fname


def test_published_puma_is_refused_with_a_pointer():
    with pytest.raises(zm.CrosscheckError, match=r"link 1 \('link 1'\): inertia .* is singular but not zero.*puma560\(as_published=False\)"):
        zm.build(zerog.puma560(), Ground())
    link3_only = zerog.puma560().with_link(0, mass=1.0, inertia=(0.2, 0.35, 0.2), waive=frozenset())
    with pytest.raises(zm.CrosscheckError, match=r"link 3 \('link 3'\): its inertia breaks the triangle inequality.*puma560\(as_published=False\)"):
        zm.build(link3_only, Ground())
    # the same numbers in a user's own arm: 1-based link numbers, and no hint about the catalogue's PUMA 560
    own = zerog.Arm(zerog.puma560().links, name="my arm")
    with pytest.raises(zm.CrosscheckError, match=r"link 1 \('link 1'\): inertia .* is singular but not zero") as err:
        zm.build(own, Ground())
    assert "PUMA" not in str(err.value) and "puma560" not in str(err.value)


def test_vertical_model_is_refused():
    arm = zerog.paper_arm()
    with pytest.raises(zm.CrosscheckError, match="supports added masses that move with their link"):
        zm.build(arm, Offload(added_mass=(0, 3, 2), added_mass_model="vertical"))


def test_mj_forward_qacc_equals_our_forward_dynamics(rng):
    """MuJoCo's own forward dynamics (mj_forward's qacc under the same torques and unloading forces)
    equals zerog's q̈ to 1e-10 of its size (measured: 1.2e-11; MuJoCo's 1e-12 point inertias set the floor)."""
    import mujoco

    arm = zerog.paper_arm()
    field = Offload.paper(arm)
    mj = zm.build(arm, field)
    d = mujoco.MjData(mj.model)
    for _ in range(20):
        q0, qd0, tau = rng.uniform(-1, 1, (3, 3))
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q0, qd0, tau
        d.xfrc_applied[:] = 0.0
        for b, F in zip(mj.lift_bodies, mj.lift_forces):
            d.xfrc_applied[b, 2] = F
        mujoco.mj_forward(mj.model, d)
        qdd = zerog.forward_dynamics(arm, field, q0, qd0, tau)
        assert np.max(np.abs(d.qacc - qdd)) <= 1e-10 * np.max(np.abs(qdd))


def test_mj_step_follows_our_forward_dynamics(rng):
    """One RK4 step of MuJoCo (dt = 1e-5 s) from a random state lands where zerog's dynamics predict.

    Taylor: q̇(dt) = q̇0 + dt·q̈0 + dt²/2·q⃛0 + O(dt³), with q⃛0 = ∂q̈/∂q·q̇0 + ∂q̈/∂q̇·q̈0 (by central
    differences of zerog.forward_dynamics, h = 1e-6). So (q̇(dt) − q̇0)/dt − q̈0 − dt/2·q⃛0 is
    O(dt²) ≈ 1e-10·|q⁗| plus rounding ε·|q̇|/dt ≈ 2e-11: measured 1.2e-9 here; tolerance 1e-8.
    The first-order term alone, dt/2·q⃛0, is ~6e-6: a q̈ off by 1e-7 fails."""
    arm = zerog.paper_arm()
    field = Offload.paper(arm)
    dt = 1e-5
    mj = zm.build(arm, field, timestep=dt)
    q0, qd0, tau = rng.uniform(-1, 1, (3, 3))
    t, q, qd = zm.forward(mj, q0, qd0, lambda _t: tau, dt)
    assert t[-1] == pytest.approx(dt, rel=1e-12)

    def f(qq, vv):
        return zerog.forward_dynamics(arm, field, qq, vv, tau)

    qdd = f(q0, qd0)
    h = 1e-6
    jerk = (f(q0 + h * qd0, qd0 + h * qdd) - f(q0 - h * qd0, qd0 - h * qdd)) / (2 * h)
    assert np.max(np.abs(dt / 2 * jerk)) > 1e-6  # the correction is resolved by the check
    assert np.max(np.abs((qd[-1] - qd0) / dt - qdd - dt / 2 * jerk)) < 1e-8
    assert np.max(np.abs(q[-1] - (q0 + qd0 * dt + qdd * dt**2 / 2 + jerk * dt**3 / 6))) < 1e-15


def test_unloading_forces_are_the_papers_by_hand():
    """The paper's field on the paper arm (m = 5, 3, 2 kg; M2 = m2, M3 = m3; δ = −0.5 %; g = 9.81):
    F2 = 0.995·(3 + 3)·9.81 = 58.56570 N, F3 = 0.995·(2 + 2)·9.81 = 39.04380 N, at the links' centres of
    mass, (−l2/2, 0, 0) = (−0.5, 0, 0) and (−l3/2, 0, 0) = (−0.4, 0, 0); the upright is not suspended."""
    arm = zerog.paper_arm()
    got = zm.unloading_forces(arm, Offload.paper(arm))
    assert [k for k, *_ in got] == [1, 2]
    assert [p for _, p, _, _ in got] == [(-0.5, 0.0, 0.0), (-0.4, 0.0, 0.0)]
    assert [M for _, _, M, _ in got] == [3.0, 2.0]
    assert [F for *_, F in got] == pytest.approx([58.5657, 39.0438], rel=1e-12)
    # a given point is used as given; δ and g as given
    field = Offload(added_mass=(0.0, 1.0, 0.5), unloading_error=0.02, g=3.7, suspended=(2,),
                    points=(None, None, (0.1, -0.2, 0.3)))
    with pytest.raises(zerog.FieldError):  # added mass on a link that is not suspended
        zm.build(arm, field)
    field = Offload(added_mass=(0.0, 0.0, 0.5), unloading_error=0.02, g=3.7, suspended=(2,),
                    points=(None, None, (0.1, -0.2, 0.3)))
    assert zm.unloading_forces(arm, field) == [(2, (0.1, -0.2, 0.3), 0.5, pytest.approx(1.02 * 2.5 * 3.7, rel=1e-15))]
    assert zm.unloading_forces(arm, Ground()) == [] and zm.unloading_forces(arm, Orbit()) == []


def test_one_delta_per_link_and_what_has_no_rigid_body_twin(rng):
    """A field with one δ per link (as a rig's beams give): F2 = 0.98·(3 + 2)·9.81 = 48.069 N,
    F3 = 1.03·(2 + 1)·9.81 = 30.3129 N by hand, and MuJoCo with them agrees with the model to 1e-10 of the
    peak. A balance beam's reflected mass (inertia along the cable only) has no rigid-body twin: refused."""
    arm = zerog.paper_arm()
    field = Offload(added_mass=(0.0, 2.0, 1.0), unloading_error=(0.0, -0.02, 0.03), suspended=(1, 2))
    assert [F for *_, F in zm.unloading_forces(arm, field)] == pytest.approx([48.069, 30.3129], rel=1e-12)
    q, qd, qdd = rng.uniform(-1.5, 1.5, (3, 100, 3))
    ref = zm.inverse(zm.build(arm, field), q, qd, qdd)
    assert np.max(np.abs(zerog.inverse_dynamics(arm, field, q, qd, qdd) - ref)) < 1e-10 * np.max(np.abs(ref))
    beams = Offload(added_mass=(0.0, 0.1, 0.1), unloading_error=-0.005, suspended=(1, 2), reflected_mass=(0.0, 3.0, 2.0))
    with pytest.raises(zm.CrosscheckError, match="no rigid-body"):
        zm.build(arm, beams)


def _wrong_loads(monkeypatch, fault):
    """Replace zerog.fields.loads wherever the package holds it by one with a deliberate error in the lift."""
    import sys

    import zerog.fields

    real = zerog.fields.loads

    def wrong(arm, field):
        ld = real(arm, field)
        if fault == "lift without the added mass" and isinstance(field, Offload):
            M = np.asarray(field.added_mass)
            return dataclasses.replace(ld, lift=np.where(ld.lift > 0, ld.lift * (ld.mass - M) / ld.mass, 0.0))
        if fault == "delta with the wrong sign" and isinstance(field, Offload):
            d = field.unloading_error
            return dataclasses.replace(ld, lift=ld.lift * (1 - d) / (1 + d))
        if fault == "lift at the link's own centre of mass":
            return dataclasses.replace(ld, lpoint=np.array([lk.com for lk in arm.links], dtype=float))
        return ld

    for name, mod in list(sys.modules.items()):
        if name.startswith("zerog") and getattr(mod, "loads", None) is real:
            monkeypatch.setattr(mod, "loads", wrong)
    _clear_dynamics_caches()


def _clear_dynamics_caches():
    """The resolved loads are cached per (arm, field) in zerog.dynamics: clear every such cache."""
    from zerog import dynamics

    for v in vars(dynamics).values():
        if hasattr(v, "cache_clear"):
            v.cache_clear()


@pytest.fixture
def fresh_dynamics_caches():
    _clear_dynamics_caches()
    yield
    _clear_dynamics_caches()


@pytest.mark.parametrize("fault", ["lift without the added mass", "delta with the wrong sign",
                                   "lift at the link's own centre of mass"])
def test_a_wrong_loads_is_caught_by_the_crosscheck(fault, monkeypatch, fresh_dynamics_caches):
    """The cross-check is independent of zerog.fields.loads: with a fault injected there (everywhere the
    package uses it), the model's torques move and MuJoCo's do not, so the job's cross-check error exceeds
    its 1e-9 tolerance; without the fault it is within it."""
    from zerog import job
    from zerog.scenario import load

    sc = load("paper")
    if fault == "lift at the link's own centre of mass":  # needs suspension points away from the centres of mass
        sc = dataclasses.replace(sc, field=dataclasses.replace(sc.field, points=(None, (-0.3, 0.05, 0.0), (-0.6, 0.0, 0.02))))
    good = job.summary(job.compute(sc, forward_check=False))["crosscheck"]["max_rel_error"]
    assert max(good) <= 1e-9
    _wrong_loads(monkeypatch, fault)
    mj_before = zm.inverse(zm.build(sc.arm, sc.field), *sc.trajectory(sc.t[:50]))
    bad = job.summary(job.compute(sc, forward_check=False))["crosscheck"]["max_rel_error"]
    assert max(bad) > 1e-4, (fault, bad)
    # MuJoCo's side did not move: the fault shows in the model alone
    mj_after = zm.inverse(zm.build(sc.arm, sc.field), *sc.trajectory(sc.t[:50]))
    assert np.array_equal(mj_before, mj_after)


def test_forward_with_the_torques_tabled_in_advance_equals_evaluating_them_at_every_stage():
    """The MuJoCo forward check gets its torques in one batched call, at the k·h/2 times RK4's stages
    ask for (issue 22 item 1). Reference: the same RK4 run with the model evaluated inside MuJoCo's
    control callback at each stage's own ``data.time`` (the way it was done before), written here.
    They differ only in the stage times' rounding (d.time accumulates h: ~1e-16·t), so q agrees to
    far below 1e-12 rad over 400 steps."""
    import mujoco

    from zerog.simulate import Feedforward

    arm = zerog.paper_arm()
    field = Offload.paper(arm)
    traj = zerog.UniformAcceleration(q0=np.radians([-50, 40, -100]), qdd=np.radians([5, -5, 10]), duration=2.0)
    ff = Feedforward(arm, field, traj)
    mj = zm.build(arm, field, timestep=5e-3)
    q0, qd0, _ = traj(0.0)
    t, q, _ = zm.forward(mj, q0, qd0, lambda tt: ff(tt, None, None), 2.0)

    m = mj.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q0, qd0
    zm._apply_lifts(mj, d)
    mujoco.set_mjcb_control(lambda model, data: data.qfrc_applied.__setitem__(slice(None), ff(data.time, None, None)))
    try:
        ref = []
        for _ in range(400):
            mujoco.mj_step(m, d)
            ref.append(d.qpos.copy())
    finally:
        mujoco.set_mjcb_control(None)
    assert t.shape == (401,) and np.max(np.abs(q[1:] - np.array(ref))) <= 1e-12
    assert np.max(np.abs(q[-1] - traj(2.0)[0])) < 1e-3  # and the run follows the motion it replays
