"""The fast path: many arm + rig scenarios advanced together by one compiled fixed-step integrator.

The model is that of :func:`zerog.rig.simulate_rig` (read its module docstring,
:mod:`zerog.rig.sim`), term for term: the state y = (q, q̇, ψ, ψ̇, r, ṙ); the
servos as saturating second-order loops (speed limit through τ_v = 1 ms); the
carriages on the turning boom; each cable's tension T = T_s + M_r·L̈ (the balance
beam's reflected inertia) solved together with the arm's q̈; the arm under
computed torque + PD with the ideal rig's model; the error budget's five parts.
What differs is only the integrator:

- classical RK4 with a fixed step ``dt`` (default 1 ms) instead of adaptive
  DOP853; each scenario's arithmetic depends on its own inputs only (the same
  result whatever the batch it runs in);
- a sampled measurement (``rig.measurement.rate_hz``) is a zero-order hold on
  the step grid: at each sample instant (a multiple of ``dt``) the commands come
  from q(t − latency), interpolated by cubic Hermite over the step holding that
  instant (the reference reads its DOP853 dense output), plus the same seeded noise
  (``numpy.random.default_rng(seed).normal``, one draw of n per interval), as
  the reference does; so the sample interval must be a whole number of steps.

Compiled per structure. The integration runs in a module generated for the
arm's structure (:mod:`zerog.study._compiled_rig`): the arm's mass matrix and
the suspension points' kinematics come from its generated dynamics
(:func:`zerog.dynamics.compile_dynamics` of the arm with its hooks, written
inline), and the rig around them is unrolled over joints and cables, scalars
only. Scenarios whose parameters fit one compiled structure share it (a
parameter that is zero in one scenario and not in another splits the batch).
The values at the output samples (τ, the budget parts, tensions) come from the
same generated right-hand side at the stored states, the bare arm's orbit
torques from zerog's Newton–Euler.

The physical parameters are arrays over the batch (link masses, centres of
mass, inertias and D-H rows; each suspension's point, static tension, reflected
mass and hook mass; both servos' bandwidth, damping and limits; gravity; the
measurement's rate, latency and noise); scenarios in one call must share the
arm's structure (joint count and types, convention, suspended links) and the
sample times.

Error estimate (what a study runs, :func:`run_checked`): every scenario is
integrated at ``dt`` and at ``dt/2``; the row reports the ``dt/2`` run, and its
estimated error is ``SAFETY`` (2) × the largest difference between the two, over
the samples, the joints, τ and the budget parts, as a fraction of each joint's
peak torque (step doubling: for an error falling as h^p the finer run's error is
1/(2^p − 1) of the difference; near a servo's limit the error is irregular in
the step, hence the factor). A scenario over ``tolerance`` (default
``TOLERANCE`` = 1e-6) is run again at half the steps (pair dt/2, dt/4, and so
on, at most ``MAX_HALVINGS`` = 3 times); one still over it is reported with a
note (a study marks its status). Why the fixed 1 ms step is not enough
everywhere: where a servo reaches its acceleration or speed limit, its
acceleration has a kink inside a step and RK4 loses its order there.

Measured (tests/test_study_batched_accuracy.py) on 20 seeded variants of
paper-rig (1 s motions; saturating carriages and boom, speed limits, sampling at
50 to 200 Hz with latency and noise, continuous measurement, an ideal rig)
against simulate_rig at rtol = atol = 1e-12: at a fixed 1 ms the worst τ error
was 1.6e-6 of peak (three rigs over 1e-6, each with a servo at a limit), at
0.5 ms 3.2e-7, 0.25 ms 2.0e-7, 0.125 ms 3.1e-8 (on a first family with
motions of 1 to 2 s: 5.8e-6 at 1 ms, 9.9e-7 at 0.5 ms). Through
:func:`run_checked` at dt = 1 ms every rig was within 2.0e-7 (τ and the budget
parts), 15 rows from 0.5 ms and 5 re-run to 0.25 ms, each estimate above its
row's true error (1.4× to 13× it where that error is above the reference's own
floor of ~5e-8: the reference's error control is not reliable across a kink
either; its runs at rtol 1e-11 and 1e-12 differed by up to 5.6e-7).

Agreement of :func:`run_batch` alone (one fixed step) with
:func:`zerog.rig.simulate_rig` (tests/test_study_batched.py): the joint torques
at every sample within ``AGREEMENT`` (1e-6) of each joint's peak torque at 1 ms
steps (``AGREEMENT_SATURATED``, 1e-5, where a servo runs into a limit), the
budget closing to 1e-9 N·m. Coulomb friction (smoothed by tanh over
``zerog.arm.COULOMB_SMOOTHING`` = 1e-3 rad/s) is stiff near rest: on a 4-joint
test arm with 0.1 N·m of it RK4 at 1 ms measured 1.7e-5 of peak, at 0.25 ms
3e-8; the step doubling sees it and refines (there, from 1 ms to 0.125 ms: estimate 5.5e-8,
error 7.8e-10).
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass

import numpy as np

from ..errors import StructureMismatchError, StudyError
from .objectives import BUDGET_PARTS, from_rig_arrays

__all__ = ["simulate_batch", "run_batch", "rig_result", "run_checked", "error_estimate", "BatchRun", "AGREEMENT", "AGREEMENT_SATURATED", "TOLERANCE",
           "MAX_HALVINGS", "SAFETY", "budget_of"]

#: the batched integrator's target against simulate_rig, relative to each joint's peak torque
AGREEMENT = 1e-6
#: run_batch alone at a fixed 1 ms where a servo reaches a speed or acceleration limit (a kink inside a step:
#: RK4 loses its order there); a study's rows are checked by step doubling instead (run_checked)
AGREEMENT_SATURATED = 1e-5
#: a study row's default ``engine.tolerance``: its estimated integration error, relative to each joint's peak torque
TOLERANCE = AGREEMENT
#: the step-doubling estimate is this × |coarse − fine|: with a kink inside a step (a servo at a limit) the
#: error is irregular in the step, and the finer run's error exceeded the bare difference by up to 1.42× on
#: the test family (tests/test_study_batched_accuracy.py); for an error falling as h^p it is ≤ 1/(2^p − 1)
SAFETY = 2.0
#: how many times a row over its tolerance is re-run at half the step (the finest step is dt / 2**(1 + this))
MAX_HALVINGS = 3
KP, KD = 400.0, 40.0  # simulate_rig's default gains, which zerog run and the reference engine use


class BatchRun:
    """Arrays of a batch at the output samples: B scenarios, K samples, n joints, m cables."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _setup(sc, dt):
    """Per-scenario arrays (the same quantities zerog.rig.sim's model precomputes)."""
    # lazy: not loaded by zerog listings
    from ..fields import Offload
    from ..kinematics import frames, joint_axes

    arm, rig = sc.arm, sc.rig
    g = sc.field.g  # the rig's own field (Rig.field): the loader checked its g > 0
    rig.check(arm)
    n = arm.n
    sus = rig.suspensions
    links = [s.link for s in sus]
    points = np.array([arm.links[s.link].com if s.point is None else s.point for s in sus], dtype=float)
    Ts = np.array([s.unloader.static_force(g) for s in sus])
    Mr = np.array([s.unloader.reflected_mass for s in sus])
    hooks = [0.0] * n
    pts: list = [None] * n
    for s, p in zip(sus, points):
        hooks[s.link] = s.hook_mass
        pts[s.link] = tuple(p)
    # the plant: the arm with its hooks (comoving added masses at the suspension points)
    hook_field = Offload(added_mass=tuple(hooks), unloading_error=0.0, g=g, suspended=tuple(links), points=tuple(pts))
    zeros = np.zeros(n)
    pivot = joint_axes(arm, zeros)[1][0, :2].copy()
    x1 = frames(arm, zeros)[1, :3, 0]
    psi_off = math.atan2(x1[1], x1[0])
    top = float(np.array(arm.base)[2, 3]) + rig.boom_height
    q0, qd0, _ = sc.trajectory(sc.t[0])
    q0 = np.asarray(q0, dtype=float)
    F = frames(arm, q0)
    P0 = np.array([F[k + 1, :3, :3] @ p + F[k + 1, :3, 3] for k, p in zip(links, points)])
    psi0 = q0[0] + psi_off
    e0 = np.array([math.cos(psi0), math.sin(psi0)])
    f0 = np.array([-math.sin(psi0), math.cos(psi0)])
    r0 = (P0[:, :2] - pivot) @ e0
    lateral = np.array([(P0[i, :2] - pivot) @ f0 if s.lateral_offset is None else float(s.lateral_offset)
                        for i, s in enumerate(sus)])
    y0 = np.concatenate([q0, np.asarray(qd0, dtype=float), [psi0, 0.0], r0, np.zeros(len(sus))])
    meas = rig.measurement
    sampled = meas.rate_hz is not None and not rig.ideal
    span = float(sc.t[-1] - sc.t[0])
    nsteps = int(round(span / dt))
    if abs(nsteps * dt - span) > 1e-9 * max(1.0, span):
        raise StudyError(f"the run of {span:g} s is not a whole number of {dt:g} s steps; expected a duration that is")
    ns = 1
    noise = np.zeros((1, n))
    if sampled:
        ns = int(round(1.0 / meas.rate_hz / dt))
        if ns < 1 or abs(ns * dt - 1.0 / meas.rate_hz) > 1e-9:
            raise StudyError(f"rig.measurement.rate_hz = {meas.rate_hz:g}: its interval {1 / meas.rate_hz:g} s is not "
                             f"a whole number of the batched integrator's {dt:g} s steps; expected a rate that "
                             f"divides {1 / dt:g} Hz (or engine.type = \"reference\")")
        nint = (nsteps + ns - 1) // ns
        rng = np.random.default_rng(meas.seed)
        noise = rng.normal(0.0, meas.noise_rad, (nint, n)) if meas.noise_rad else np.zeros((nint, n))
    rot, lin = rig.rotation, rig.linear
    return dict(
        arm=arm, hook_field=hook_field,
        n=n, rev=tuple(lk.revolute for lk in arm.links), modified=arm.convention == "modified",
        links=np.array(links, dtype=np.int64), y0=y0, nsteps=nsteps, ns=ns, noise=noise,
        latency=meas.latency_s if sampled else 0.0, sampled=sampled,
        geo=np.array([g, top, pivot[0], pivot[1], psi_off, 1.0 if rig.ideal else 0.0]),
        servo=np.array([rot.omega, rot.damping, rot.v_max, rot.a_max, lin.omega, lin.damping, lin.v_max, lin.a_max]),
        sus=np.column_stack([points, Ts, Mr, lateral]),
        gains=np.column_stack([np.full(n, KP), np.full(n, KD), [lk.viscous for lk in arm.links],
                               [lk.coulomb for lk in arm.links]]),
    )


def _traj_key(tr):
    """A hashable identity of a trajectory description (its type and every field's value)."""
    if not is_dataclass(tr):
        return ("object", id(tr))
    return (type(tr).__qualname__,) + tuple(
        (f.name, np.asarray(getattr(tr, f.name)).tobytes() if not isinstance(getattr(tr, f.name), (str, type(None)))
         else getattr(tr, f.name)) for f in fields(tr))


def run_batch(scenarios, *, dt: float = 1e-3) -> BatchRun:
    """Integrate ``scenarios`` (validated :class:`zerog.scenario.Scenario` with a rig, one structure, one
    time grid) together; the arrays at their sample times."""
    S = [_setup(sc, dt) for sc in scenarios]
    s0 = S[0]
    B, n, m = len(S), s0["n"], s0["links"].size
    t = np.asarray(scenarios[0].t, dtype=float)
    for sc, s in zip(scenarios, S):
        if (s["n"] != n or s["links"].tolist() != s0["links"].tolist() or s["rev"] != s0["rev"]
                or s["modified"] != s0["modified"] or sc.t.shape != t.shape or not np.array_equal(sc.t, t)):
            raise StudyError("scenarios in one batch must share the arm's structure, the suspended links and the "
                             "sample times")
    nsteps = s0["nsteps"]
    out_steps = np.rint((t - t[0]) / dt).astype(np.int64)
    if np.any(np.abs(out_steps * dt - (t - t[0])) > 1e-9 * max(1.0, t[-1] - t[0])):
        raise StudyError(f"the sample times are not on the {dt:g} s step grid; expected samples whose spacing is a "
                         "whole number of steps")
    # the reference trajectories, on the half-step grid and at the samples, once per distinct trajectory
    keys: dict = {}
    traj_of = np.empty(B, dtype=np.int64)
    for b, sc in enumerate(scenarios):
        traj_of[b] = keys.setdefault(_traj_key(sc.trajectory), len(keys))
    first = {v: scenarios[int(np.flatnonzero(traj_of == v)[0])] for v in keys.values()}
    half = t[0] + np.arange(2 * nsteps + 1) * (dt / 2)
    ref_h = [first[v].trajectory(half) for v in range(len(keys))]
    ref_o = [first[v].trajectory(t) for v in range(len(keys))]
    qr, qdr, qddr = (np.ascontiguousarray(np.stack([r[i] for r in ref_h]), dtype=float) for i in range(3))
    qr_o, qdr_o, qddr_o = (np.ascontiguousarray(np.stack([r[i] for r in ref_o]), dtype=float) for i in range(3))
    stack = lambda key: np.ascontiguousarray(np.stack([s[key] for s in S]), dtype=float)  # noqa: E731
    geo, servo, sus, gains = (stack(k) for k in ("geo", "servo", "sus", "gains"))
    y0 = stack("y0")
    nint = max(s["noise"].shape[0] for s in S)
    noise = np.zeros((B, nint, n))
    for b, s in enumerate(S):
        noise[b, : s["noise"].shape[0]] = s["noise"]
    sampled = np.array([s["sampled"] for s in S], dtype=np.bool_)
    nsub = np.array([s["ns"] for s in S], dtype=np.int64)
    latency = np.array([s["latency"] for s in S], dtype=float)
    Kn = t.size
    ny = y0.shape[1]
    Y = np.full((B, Kn, ny), np.nan)
    CMD = np.zeros((B, Kn, 1 + m))
    QDD, TAU, TAUF, G, MH = (np.full((B, Kn, n), np.nan) for _ in range(5))
    TEN, UZ = np.full((B, Kn, m), np.nan), np.full((B, Kn, m), np.nan)
    JU, JZ = np.full((B, Kn, m, n), np.nan), np.full((B, Kn, m, n), np.nan)
    ACC = np.full((B, Kn, 1 + m), np.nan)
    outs = (Y, CMD, QDD, TAU, TAUF, G, MH, TEN, UZ, JU, JZ, ACC)
    for idx, KP, mod in _compiled_groups(S):
        sel = lambda a: np.ascontiguousarray(a[idx])  # noqa: E731
        Yg, Cg, *rec = (sel(a) for a in outs)
        tr, smp, par = sel(traj_of), sel(sampled), (KP, sel(geo), sel(servo), sel(sus), sel(gains))
        mod.integrate(sel(y0), dt, nsteps, qr, qdr, qddr, tr, out_steps, sel(nsub), sel(latency), sel(noise), smp,
                      *par, Yg, Cg)
        mod.record(Yg, Cg, smp, qr_o, qdr_o, qddr_o, tr, *par, *rec)
        for a, o in zip(outs, (Yg, Cg, *rec)):
            a[idx] = o
    TORB, BARE, GT = _orbit_torques(scenarios, traj_of, qr_o, qdr_o, qddr_o, Y[:, :, :n], Y[:, :, n:2 * n], QDD)
    # the budget (zerog.rig.sim): residual gravity G − Σ T_s J_z; added inertia [M q̈ + C q̇]_plant − bare
    # − Σ (T − T_s) J_u; cable angle −Σ T_s (J_u − J_z); friction τ_f; remainder bare − τ_orbit. Against a
    # [target] (zerog.rig.sim.against_target): τ_orbit is the target's, the residual less the target's weight
    # G_t(q), the remainder plus it
    Ts = sus[:, None, :, 3, None]
    PARTS = np.stack([G - np.sum(Ts * JZ, axis=2) - GT, MH - BARE - np.sum((TEN[..., None] - Ts) * JU, axis=2),
                      -np.sum(Ts * (JU - JZ), axis=2), TAUF, BARE + GT - TORB], axis=2)
    return BatchRun(t=t, Y=Y, CMD=CMD, q=Y[:, :, :n], qd=Y[:, :, n:2 * n], qdd=QDD, tau=TAU, tau_f=TAUF,
                    tau_orbit=TORB, parts=PARTS, tension=TEN, uz=UZ, acc=ACC, q_ref=qr_o[traj_of],
                    n=n, m=m, rigs=[sc.rig for sc in scenarios])


def _orbit_torques(scenarios, traj_of, qr_o, qdr_o, qddr_o, q, qd, qdd):
    """(τ_orbit at the reference, the bare arm in orbit at the actual motion, the target's gravity torque G_t
    at the actual motion), (B, K, n) each, by RNEA. With a ``[target]`` (g_t > 0) the first is the reference
    motion in the target environment (:func:`zerog.fields.target_field`); in orbit the third is 0."""
    # lazy: not loaded by zerog listings
    from ..dynamics import inverse_dynamics
    from ..fields import Ground, Orbit, target_field

    torb, bare, gt = np.full(q.shape, np.nan), np.full(q.shape, np.nan), np.zeros(q.shape)
    ref: dict = {}
    for b, sc in enumerate(scenarios):
        g_t = getattr(sc, "target_g", 0.0)  # a hand-made scenario (no [target]) is against orbit, as before
        key = (sc.arm, int(traj_of[b]), g_t)
        if key not in ref:
            tr = key[1]
            ref[key] = inverse_dynamics(sc.arm, target_field(g_t), qr_o[tr], qdr_o[tr], qddr_o[tr], method="rnea")
        torb[b] = ref[key]
        ok = np.all(np.isfinite(q[b]), axis=1) & np.all(np.isfinite(qdd[b]), axis=1)
        if ok.any():
            bare[b, ok] = inverse_dynamics(sc.arm, Orbit(), q[b, ok], qd[b, ok], qdd[b, ok], method="rnea")
            if g_t > 0:
                z = np.zeros_like(q[b, ok])
                gt[b, ok] = inverse_dynamics(sc.arm, Ground(g_t), q[b, ok], z, z, method="rnea")
        if g_t > 0:
            gt[b, ~ok] = np.nan
    return torb, bare, gt


def _compiled_groups(S):
    """[(indices, kernel parameters (b, nK), generated module)]: the batch split by compiled structure
    (scenarios whose parameters fit one compiled structure share its module). The structure is the arm with
    its hooks as comoving added masses at the suspension points, the parameters with δ = −1 (no lift)."""
    from ..dynamics import compile_dynamics  # lazy: not loaded by zerog listings
    from ._compiled_rig import rig_module  # lazy: not loaded by zerog listings

    groups: list = []  # [dyn, [indices], [params]]
    for b, s in enumerate(S):
        for g in groups:
            try:
                p = g[0].params(s["arm"], s["hook_field"])
            except StructureMismatchError:
                continue
            g[1].append(b)
            g[2].append(p)
            break
        else:
            dyn = compile_dynamics(s["arm"], s["hook_field"])
            groups.append([dyn, [b], [dyn.p0]])
    out = []
    for dyn, ix, ps in groups:
        P = np.array(ps)
        P[:, dyn.param_index("delta")] = -1.0  # no lift: the plant's gravity is the arm's and the hooks' weight
        out.append((np.array(ix, dtype=np.int64), dyn.kernel_params(P), rig_module(dyn, S[0]["links"])))
    return out


def budget_of(br: BatchRun, b: int):
    """(parts dict, total, closure error) of scenario b."""
    parts = {p: br.parts[b, :, i, :] for i, p in enumerate(BUDGET_PARTS)}
    total = br.tau[b] - br.tau_orbit[b]
    closure = float(np.max(np.abs(sum(parts.values()) - total)))
    return parts, total, closure


def error_estimate(coarse: BatchRun, fine: BatchRun) -> np.ndarray:
    """(B,) each scenario's step-doubling estimate of the finer run's integration error, as a fraction of
    each joint's peak torque: ``SAFETY`` × the max over the samples, the joints and the quantities (τ and
    each budget part) of |coarse − fine| / max_t |τ_fine,j|. A run that is not finite (a step too long for
    a stiff scenario) gives inf."""
    peak = np.max(np.abs(fine.tau), axis=1)  # (B, n)
    d = np.max(np.abs(coarse.tau - fine.tau), axis=1)
    d = np.maximum(d, np.max(np.abs(coarse.parts - fine.parts), axis=(1, 2)))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(peak > 0, d / np.where(peak > 0, peak, 1.0), np.where(d > 0, np.inf, 0.0))
    rel = np.where(np.isfinite(peak) & np.isfinite(d), rel, np.inf)
    return SAFETY * np.max(rel, axis=1)


def run_checked(scenarios, *, dt: float = 1e-3, tolerance: float = TOLERANCE, max_halvings: int = MAX_HALVINGS):
    """Integrate at ``dt`` and ``dt/2``; the scenarios whose estimated error is over ``tolerance`` again at
    half the steps, at most ``max_halvings`` times. Returns (runs, est, steps): per scenario its finest
    run (a BatchRun and the row in it), the estimate of that run's error (:func:`error_estimate`, fraction of
    each joint's peak torque) and its step (s)."""
    B = len(scenarios)
    runs: list = [None] * B
    est, steps = np.full(B, np.inf), np.full(B, np.nan)
    todo = np.arange(B)
    h = dt
    coarse = run_batch(scenarios, dt=h)
    for _ in range(1 + max_halvings):
        fine = run_batch([scenarios[i] for i in todo], dt=h / 2)
        e = error_estimate(coarse, fine)
        for r, i in enumerate(todo):
            runs[i], est[i], steps[i] = (fine, r), e[r], h / 2
        over = np.flatnonzero(~(e <= tolerance))
        if not over.size:
            break
        todo, h = todo[over], h / 2
        coarse = _rows(fine, over)
    return runs, est, steps


def _rows(br: BatchRun, idx) -> BatchRun:
    """The scenarios ``idx`` of a batch run (the arrays' first axis)."""
    kw = {k: (v[idx] if isinstance(v, np.ndarray) and v.ndim >= 2 and k != "t" else v) for k, v in br.__dict__.items()}
    kw["rigs"] = [br.rigs[i] for i in idx]
    return BatchRun(**kw)


def simulate_batch(scenarios, *, dt: float = 1e-3, tolerance: float = TOLERANCE,
                   max_halvings: int = MAX_HALVINGS) -> list:
    """Each scenario's objectives (:mod:`zerog.study.objectives`) with ``integration_error_est`` (the
    estimate of its integration error, fraction of each joint's peak torque), ``engine_dt_s`` (the step of
    the run they come from) and ``integration_note`` (None, or why the estimate is over ``tolerance`` at the
    finest step tried); or its failure message (a str). See :func:`run_checked`."""
    try:
        runs, est, steps = run_checked(scenarios, dt=dt, tolerance=tolerance, max_halvings=max_halvings)
    except Exception as e:  # noqa: BLE001 - a batch that cannot be set up: one scenario at a time says which
        if len(scenarios) == 1:
            return [str(e)]
        return [r for sc in scenarios for r in simulate_batch([sc], dt=dt, tolerance=tolerance,
                                                              max_halvings=max_halvings)]
    out = []
    for (br, b), e, h in zip(runs, est, steps):
        n, m = br.n, br.m
        y = br.Y[b]
        bad = ~np.all(np.isfinite(y), axis=1) | ~np.all(np.isfinite(br.tau[b]), axis=1)
        if bad.any():
            out.append(f"the coupled rig simulation diverged at t = {br.t[np.argmax(bad)]:.6g} s (batched RK4, "
                       f"{h:g} s steps)")
            continue
        parts, _, closure = budget_of(br, b)
        obj = from_rig_arrays(t=br.t, q=br.q[b], q_ref=br.q_ref[b], tau=br.tau[b], tau_orbit=br.tau_orbit[b],
                              parts=parts, closure=closure,
                              cable_angle=np.arccos(np.clip(br.uz[b], -1.0, 1.0)),
                              boom_rate=y[:, 2 * n + 1], boom_acc=br.acc[b, :, 0],
                              carriage_rate=y[:, 2 * n + 2 + m:], carriage_acc=br.acc[b, :, 1:],
                              rig=br.rigs[b])
        obj["integration_error_est"] = float(e)
        obj["engine_dt_s"] = float(h)
        obj["integration_note"] = None if e <= tolerance else (
            f"integration error estimate {e:.3g} of peak torque is over engine.tolerance = {tolerance:g} at the "
            f"finest step tried, {h:g} s; expected a smaller engine.dt (or engine.type = \"reference\")")
        out.append(obj)
    return out


def rig_result(br: BatchRun, b: int, sc):
    """Scenario ``b`` of a batch run as a :class:`zerog.rig.RigResult`, every series the reports use.

    The states, q̈, τ, τ_f, the tensions, the servo commands and accelerations and the budget parts are the
    compiled run's (:func:`run_batch`); from its states, by the geometry of :mod:`zerog.rig.geometry`
    (as :func:`zerog.rig.simulate_rig` does): the suspension points and carriages, hence each cable's
    direction, length, angle from vertical (arccos u_z), horizontal offset and horizontal force T·|u_xy|;
    the reference motion, its orbit torques and the paper's model of this rig (:meth:`Rig.field` along
    the reference, by Newton–Euler) exactly as simulate_rig computes them. ``sc``: the scenario of row b.
    """
    # lazy: not loaded by zerog listings; loads numba
    from ..dynamics.rnea import pack, rnea
    from ..fields import Ground, loads
    from ..kinematics import frames
    from ..rig.geometry import RigGeometry
    from ..rig.sim import BUDGET_PARTS as PARTS_ORDER, Budget, RigResult

    arm, rig, g = sc.arm, sc.rig, sc.field.g
    n, m = br.n, br.m
    t = br.t
    y = br.Y[b]
    q, qd = y[:, :n], y[:, n:2 * n]
    q_ref, qd_ref, qdd_ref = sc.trajectory(t)
    geo = RigGeometry(arm, rig, q[0])
    F = frames(arm, q)[:, geo.links + 1]  # (K, m, 4, 4): the suspended links' frames
    P = np.einsum("kmij,mj->kmi", F[:, :, :3, :3], geo.points) + F[:, :, :3, 3]
    psi, r = y[:, 2 * n], y[:, 2 * n + 2:2 * n + 2 + m]
    if rig.ideal:
        c = np.concatenate([P[:, :, :2], np.full((t.size, m, 1), geo.top)], axis=2)
    else:
        e = np.stack([np.cos(psi), np.sin(psi)], axis=1)[:, None, :]
        f = np.stack([-np.sin(psi), np.cos(psi)], axis=1)[:, None, :]
        xy = r[:, :, None] * e + geo.lateral[None, :, None] * f + geo.pivot
        c = np.concatenate([xy, np.full((t.size, m, 1), geo.top)], axis=2)
    d = c - P
    L = np.linalg.norm(d, axis=2)
    u = d / L[:, :, None]
    T = br.tension[b]
    parts = {p: br.parts[b, :, i, :] for i, p in enumerate(PARTS_ORDER)}
    # the batch's reference is orbit's, or the [target]'s (its parts are against it: _orbit_torques), as
    # zerog.rig.sim.against_target takes simulate_rig's
    g_t = getattr(sc, "target_g", 0.0)
    tau, tau_ref = br.tau[b], br.tau_orbit[b]
    total = tau - tau_ref
    field_model = pack(arm, loads(arm, rig.field(arm, g)))
    tau_model = rnea(arm, field_model, q_ref, qd_ref, qdd_ref)
    zeros = np.zeros_like(q)
    g_model = rnea(arm, field_model, q_ref, zeros, zeros)
    g_t_ref = rnea(arm, pack(arm, loads(arm, Ground(g_t))), q_ref, zeros, zeros) if g_t > 0 else zeros
    tau_orbit = tau_ref - g_t_ref
    model_parts = dict(residual_gravity=g_model - g_t_ref, added_inertia=tau_model - g_model - tau_orbit,
                       cable_angle=zeros, friction=zeros.copy(), remainder=zeros.copy())
    model_total = tau_model - tau_ref
    budget = Budget(total=total, parts=parts, closure_error=float(np.max(np.abs(sum(parts.values()) - total))),
                    model_total=model_total, model_parts=model_parts,
                    model_closure_error=float(np.max(np.abs(sum(model_parts.values()) - model_total))))
    return RigResult(
        t=t, q=q, qd=qd, qdd=br.qdd[b], q_ref=q_ref, tau=tau, tau_orbit=tau_orbit, tau_model=tau_model,
        boom=psi, boom_cmd=br.CMD[b, :, 0], boom_rate=y[:, 2 * n + 1], boom_acc=br.acc[b, :, 0],
        carriage=r, carriage_cmd=br.CMD[b, :, 1:], carriage_rate=y[:, 2 * n + 2 + m:], carriage_acc=br.acc[b, :, 1:],
        tension=T, cable_angle=np.arccos(np.clip(u[:, :, 2], -1.0, 1.0)),
        offset=np.linalg.norm(d[:, :, :2], axis=2), cable_length=L,
        horizontal_force=T * np.linalg.norm(u[:, :, :2], axis=2),
        budget=budget, arm=arm, rig=rig, g=g, target_g=g_t, tau_target=tau_ref if g_t > 0 else None,
    )
