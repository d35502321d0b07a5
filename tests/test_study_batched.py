"""The batched fixed-step integrator against the adaptive reference, zerog.rig.simulate_rig.

Both integrate the same model; the reference is scipy's DOP853 at rtol = atol = 1e-10, split
at the measurement instants. Agreement is asked at every sample, on every joint, within
zerog.study.batched.AGREEMENT (1e-6) of that joint's peak torque, the budget parts within the
same, the batched budget closing to 1e-9 N·m. Where a servo saturates, its acceleration has a
kink inside a step and RK4 loses its order there: the stated tolerance is then
AGREEMENT_SATURATED (1e-5).
"""

import numpy as np
import pytest
from helpers import paper_rig_variant

from zerog.rig import simulate_rig
from zerog.study.batched import AGREEMENT, AGREEMENT_SATURATED, TOLERANCE, budget_of, run_batch, run_checked
from zerog.study.objectives import from_rig_result


def _scenario(duration=1.5, samples=151, **changes):
    return paper_rig_variant(changes, duration=duration, samples=samples, file="test")


def _random_rigs(seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(3):
        ch = {
            "rig__linear__bandwidth_hz": float(rng.uniform(1.5, 6.0)),
            "rig__rotation__bandwidth_hz": float(rng.uniform(1.0, 4.0)),
            "rig__linear__a_max": float(rng.uniform(0.004, 0.02)),  # low enough to saturate the carriages
            "rig__suspension__0__unloading_error": float(rng.uniform(-0.02, 0.02)),
            "rig__suspension__1__reflected_mass": float(rng.uniform(0.5, 4.0)),
            "rig__suspension__1__hook_mass": float(rng.uniform(0.0, 0.4)),
        }
        if i == 1:
            ch["rig__measurement__rate_hz"] = 100.0
            ch["rig__measurement__latency_s"] = 0.012
        if i == 2:
            ch["rig__ideal"] = True
        out.append(_scenario(**ch))
    return out


@pytest.fixture(scope="module")
def cases():
    scs = [_scenario()] + _random_rigs(7)
    refs = [simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g) for sc in scs]
    return scs, refs, run_batch(scs)


def _tol(rr):
    return AGREEMENT_SATURATED if from_rig_result(rr)["servo_limit_time_s"].max() > 0 else AGREEMENT


def test_torques_and_motion_agree_with_simulate_rig(cases):
    scs, refs, br = cases
    assert _tol(refs[0]) == AGREEMENT  # the built-in paper-rig: no servo at a limit, the 1e-6 target
    for b, rr in enumerate(refs):
        peak = np.max(np.abs(rr.tau), axis=0)
        err = np.max(np.abs(br.tau[b] - rr.tau), axis=0) / peak
        print(b, err)
        assert np.all(err < _tol(rr)), (b, err)
        assert np.max(np.abs(br.q[b] - rr.q)) < 1e-7


def test_budget_agrees_and_closes(cases):
    scs, refs, br = cases
    for b, rr in enumerate(refs):
        parts, total, closure = budget_of(br, b)
        assert closure < 1e-9
        peak = np.max(np.abs(rr.tau), axis=0)
        for name, ref in rr.budget.parts.items():
            assert np.all(np.max(np.abs(parts[name] - ref), axis=0) < _tol(rr) * peak), name


def test_saturation_and_sampling_were_exercised(cases):
    """The random rigs do reach the carriages' acceleration limit (in the reference), and the
    sampled runs' commands are held: the carriage command is piecewise constant between samples."""
    scs, refs, br = cases
    sat = [from_rig_result(rr)["servo_limit_time_s"][1:].max() for rr in refs[1:]]
    assert max(sat) > 0.05, sat
    cmd = refs[0].carriage_cmd[:, 0]  # 50 Hz measurement, samples every 10 ms: pairs of equal commands
    assert np.sum(np.diff(cmd) == 0) >= len(cmd) // 3
    assert np.allclose(br.CMD[0, :, 1], cmd, rtol=0, atol=1e-9)


def test_a_general_arm_agrees_with_simulate_rig():
    """The generated right-hand side on another structure than the paper arm's: 4 joints in the
    modified convention, general twists after joint 1 (whose axis the boom needs vertical), a prismatic
    joint, a base moved and turned about the vertical, cables on links 4 and 2 (in that order: not the
    sorted order of the arm's points), one at its own point with a hook and a lateral offset given,
    sampled measurement with latency and noise, viscous friction. Against simulate_rig, the adaptive
    reference, at the stated tolerance. With Coulomb friction too (tanh smoothing over 1e-3 rad/s: stiff
    near rest, RK4 at 1 ms measured 1.7e-5 of peak here) the same tolerance holds at 0.25 ms steps."""
    for coulomb, dt in ((0.0, 1e-3), (0.1, 2.5e-4)):
        _general_arm_case(coulomb, dt)


def _general_arm_case(coulomb, dt):
    from types import SimpleNamespace

    import zerog
    from zerog.rig import BalanceBeam, Measurement, Rig, Servo, Suspension
    from zerog.trajectory import MinimumJerk

    rng = np.random.default_rng(5)
    links = []
    for i, (alpha, joint) in enumerate(((0.0, "revolute"), (1.1, "revolute"), (-0.7, "prismatic"), (2.3, "revolute"))):
        links.append(zerog.Link(a=0.0 if i == 0 else float(rng.uniform(0.2, 0.5)), alpha=alpha,
                                d=float(rng.uniform(0.05, 0.2)), theta=0.3 if joint == "prismatic" else 0.0,
                                joint=joint, mass=float(rng.uniform(1.0, 3.0)),
                                com=tuple(rng.uniform(-0.1, 0.1, 3)), inertia=np.diag(rng.uniform(0.01, 0.05, 3)),
                                viscous=0.05, coulomb=coulomb,
                                limits=(-0.5, 0.5) if joint == "prismatic" else (-3.0, 3.0)))
    base = np.eye(4)
    c, s = np.cos(0.4), np.sin(0.4)
    base[:2, :2] = [[c, -s], [s, c]]
    base[:3, 3] = [0.2, -0.1, 0.3]
    arm = zerog.Arm(links, convention="modified", base=base)
    m = [lk.mass for lk in arm.links]
    rig = Rig((Suspension(link=3, unloader=BalanceBeam.matching(m[3] + 0.05, 1.5, unloading_error=-0.01),
                          hook_mass=0.05, point=(0.05, 0.02, -0.03)),
               Suspension(link=1, unloader=BalanceBeam.matching(m[1], 2.0), lateral_offset=0.1)),
              boom_height=3.0, rotation=Servo(bandwidth_hz=2.0, damping=0.9),
              linear=Servo(bandwidth_hz=4.0, damping=0.8),
              measurement=Measurement(rate_hz=100.0, latency_s=0.004, noise_rad=1e-5, seed=2))
    traj = MinimumJerk(q0=[0.0, 0.2, 0.0, -0.3], q1=[0.5, -0.3, 0.1, 0.4], duration=1.5)
    t = np.linspace(0.0, 1.5, 151)
    sc = SimpleNamespace(arm=arm, rig=rig, trajectory=traj, t=t, field=zerog.Ground(g=9.81))
    rr = simulate_rig(arm, rig, traj, t, g=9.81)
    br = run_batch([sc], dt=dt)
    peak = np.max(np.abs(rr.tau), axis=0)
    err = np.max(np.abs(br.tau[0] - rr.tau), axis=0) / peak
    assert np.all(err < _tol(rr)), (coulomb, dt, err)
    parts, total, closure = budget_of(br, 0)
    assert closure < 1e-9
    for name, ref in rr.budget.parts.items():
        assert np.all(np.max(np.abs(parts[name] - ref), axis=0) < _tol(rr) * peak), name
    if coulomb:
        # what a study runs (run_checked) from the default 1 ms: the step doubling sees the stiffness
        # and halves the step until its estimate is within 1e-6; the result agrees, under its estimate
        (got, b), est, step = (x[0] for x in run_checked([sc], dt=1e-3))
        err = np.max(np.abs(got.tau[b] - rr.tau), axis=0) / peak
        print("Coulomb arm through run_checked: step", step, "estimate", est, "error", err)
        assert step < 1e-3 / 2 and est[()] <= TOLERANCE, (step, est)
        assert np.all(err < AGREEMENT) and np.all(err <= max(est, 5e-8)), (err, est)
