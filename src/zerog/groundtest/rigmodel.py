"""The model of the rig the log came from: its servos replayed from the measured angles, its cables as they lean.

Why this method
---------------
The least-squares model of :mod:`zerog.groundtest.identification` puts each carriage above its suspension point,
lagging by a servo lag time to first order. The rig in the loop (:func:`zerog.rig.simulate_rig`) is more than that:
its controller samples the joint angles at the measurement rate, late by the latency, holds the servo commands
between samples, and the boom and carriages follow them as second-order loops with acceleration and speed limits;
the cables then lean by the actual carriage offsets and the unloaders pull T = T_s + M_r·L̈ along them. A first-order
lag leaves a model error of a few per cent in the lags (and biases δ and the masses through it).

Here the rig's part of the model is exactly the rig's: the servo loops are *deterministic functions of the measured
angles* (the servos are position loops that the cable loads do not move), so the carriages' motion is replayed from
the log itself — the controller's measurement → command loop at the measurement's rate and latency (the angles at
t_i − latency interpolated from the log by a cubic spline), the same saturated second-order loops as
:func:`zerog.rig.sim.servo_acceleration` integrated by RK4 on sub-steps of at most ``H_MAX`` s between the sample
instants and the log's times. With the carriages known, the joint torques are those of :mod:`zerog.rig.sim`'s
equation of motion,

    τ = τ_arm + Σ_k [ −J_kᵀu_k·(T_s,k − m_h,k·g) + m_h,k·(J_kᵀp̈_k-inertia + g·J_kᵀ(ẑ − u_k))
                      − M_r,k·J_kᵀu_k·L̈_k ] + b·q̇ + τ_c·tanh(q̇/ε) + o,

u_k the cable's direction from point to carriage, L̈_k = u_k·(c̈_k − p̈_k) + |L̇_⊥|²/L_k: linear in the suspension
and joint parameters (the same keys as least squares: net lift, hook and reflected mass, friction, offsets) once
the servos' parameters φ = (rotation bandwidth, rotation damping, linear bandwidth, linear damping) are given, and
non-linear in φ. So the fit is a separable non-linear least squares (variable projection: G. H. Golub &
V. Pereyra, SIAM J. Numer. Anal. 10(2), 1973): for each φ the linear parameters are the weighted,
noise-compensated least-squares solution, and φ is found by scipy.optimize.least_squares (trust-region reflective,
φ > 0), started from the least-squares estimate (the bandwidths that give the lags least squares found, at the
designed damping). This is an equation-error model with the rig's dynamics in it, rather than an output-error fit
against the whole coupled simulation (DIDIM): the same rig model, but one replay costs milliseconds where a
simulate_rig run costs a minute, and the angles' own measurement (the rig's controller saw the same angles) drives
it, so no simulation error of the arm's motion enters.

The equation through the differentiator
---------------------------------------
The equation above holds at every instant, but the log gives q̈ only through the Savitzky–Golay differentiator,
and a rig whose controller samples at 50 Hz gives the arm's q̈ a ripple at the controller's rate (each held command
makes the carriages' acceleration, the unloaders' L̈ and so q̈ jump at every sample instant) that a 100 Hz log
aliases: evaluated pointwise with the differentiator's q̈ the model is ~2e-4 N·m wrong at low frequency, and near
velocity reversals (the friction step, the arm's fast response to it) the smoothed q, q̇, q̈ are off by ~1e-6 rad,
~1e-4 rad/s, ~1e-3 rad/s² — a few per cent of the servo parameters and 10–20 % of the torque offsets' scale. The
fit therefore compares what the differentiator sees:

- Peano's kernel theorem: the differentiator's q̈_k = Σ c_i q(t_k + i·h) vanishes on straight lines, so it is
  exactly ∫K(s)·q̈(s) ds, K piecewise linear with knots at the log's samples (:func:`differentiator_kernel`). The
  arm's equation τ = A(q)·q̈ + b (A = ∂τ/∂q̈, b the rest) integrated against K is ∫K·τ = A(t_k)·q̈_k + ∫K·b
  + [∫K·A·q̈ − A(t_k)·∫K·q̈]: linear in the parameters, with q̈ only where the differentiator gives it.
- ∫K·b: every q̈-free column (the cables' pull along their replayed lean with the unloaders' L̈ from the carriages'
  replayed, held-command accelerations; gravity, velocity terms, friction, offsets) evaluated at the two Gauss
  points of each log interval and summed with K's weights (exact for a cubic between samples; the controller's
  instants fall on log samples, so no jump is inside an interval). This is the sampled controller reproduced:
  the same held commands, latency and saturated second-order loops as the rig (see above), now also between the
  log's samples, so the aliasing the log has is in the model rather than in the residual.
- ∫K·τ: the measured torque between samples by the Lagrange polynomial through the samples of its own controller
  period (:func:`torque_between_samples`; the torque's slope jumps at each instant, where the arm's q̈ does).
- The states at the samples are the smoothed ones less the smoother's own errors, ∫P₀·q̈ and ∫P₁·q̈ (the Peano
  kernels of its q and q̇ errors), and the bracket (the inertia's change along the window), both with q̈ the
  model's own acceleration A⁻¹(τ − b) at the Gauss points at the least-squares start (they are second order in
  its error: computing them again at the refined estimate moved no parameter by more than 5e-5 of its scale).
- Windows through a velocity reversal, or through a joint speed below ``SLOW_FACTOR``·ε where the smoothed
  Coulomb law tanh(q̇/ε) has its steep slope, are left out.

Measured on the noise-free paper-rig log of the tests (100 Hz, the excitation, friction, δ = −1.2 %): the largest
error of a parameter falls from 0.18 of its scale (the [¼, ½, ¼]-filtered pointwise model this replaced) to
7.4e-4; on the same run logged at 200 Hz to 9.3e-5. What remains at 100 Hz is mostly the torque between samples
(with the simulation's own torque there the largest error is 3.9e-4): the log has three samples per controller
period, and what the controller's torque does between them is not in it.

Why not an output-error fit against :func:`zerog.rig.simulate_rig` (DIDIM): the analysis would need the joint
controller (its gains and model), which no log or scenario holds, and one run costs a minute; the kernel form
keeps the same rig equations (the replay is checked against simulate_rig to 1e-6 m) at the cost of one replay at
3× the samples per evaluation.

The intervals: at φ̂ the model is linearised in φ (central differences, relative step ``FD_STEP``) and the whole
vector (linear parameters and φ) goes through :func:`zerog.groundtest.identification.identify` — its noise
compensation, physical bounds, Newey–West covariance, "identified" gate and residual diagnostics — so every
parameter's interval carries φ's uncertainty and φ's carries the others'.

Held at design (stated in every result): the measurement's rate and latency, the sample phase (the controller's
first sample at the log's first time), the servos' limits, the boom's geometry and the carriages' lateral offsets
(from the start posture). The q̈-dependence of the φ columns is left out of the noise compensation (second order).

Units: SI; servo bandwidths in Hz (ω = 2π·bandwidth), dampings dimensionless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from ..arm import COULOMB_SMOOTHING, Arm
from ..errors import IdentificationError, NameLookupError
from ..linalg import guarded
from ..rig.geometry import RigGeometry
from .identification import _gram, identify, regressor

__all__ = ["SERVO_PARAMS", "RigReplay", "Refinement", "prepare_replay", "replay_servos", "rig_columns", "refine", "H_MAX",
           "FD_STEP"]

#: the servo parameters φ, keys ("r", 0, name)
SERVO_PARAMS = ("rotation_bandwidth_hz", "rotation_damping", "linear_bandwidth_hz", "linear_damping")
#: s, the largest RK4 sub-step of the servo replay (h·ω ≤ 0.06 for loops up to 20 Hz; the speed limit's 1 ms
#: relaxation at 2 steps)
H_MAX = 5e-4
#: relative step of the central differences in φ
FD_STEP = 1e-5
_TAU_V = 1e-3  # zerog.rig.sim.SPEED_LIMIT_TAU
#: samples whose differentiator window holds a joint speed below SLOW_FACTOR·ε (ε: zerog.arm.COULOMB_SMOOTHING) are
#: left out of the refinement: there tanh(q̇/ε) is more than 0.5 % from ±1, the Coulomb law's slope τ_c·sech²(q̇/ε)/ε
#: reaches τ_c/ε (50 N·m per rad/s for τ_c = 0.05 N·m), and a q̇ error of 1e-5 rad/s is 5e-4 N·m
SLOW_FACTOR = 3.0


@njit(cache=True)
def _acc(w, z, vmax, amax, x, xd, cmd):
    a = w * w * (cmd - x) - 2.0 * z * w * xd
    a = min(max(a, -amax), amax)
    if vmax < np.inf:
        a = min(max(a, (-vmax - xd) / _TAU_V), (vmax - xd) / _TAU_V)
    return a


@njit(cache=True)
def _replay_kernel(instants, cmds, t_out, w, z, vmax, amax, x0, hmax, X, XD, XDD, XI):
    """RK4 replay of independent saturated second-order axes driven by held commands.

    instants (S,), cmds (S, A): the command from each instant on; t_out (K,) increasing, with t_out[0] ≥
    instants[0] (the axes rest at x0 before the first instant); w, z, vmax, amax, x0 (A,); X, XD, XDD, XI (K, A)
    out: x, ẋ, ẍ and ∫x dt from instants[0]. At a time that is both an instant and an output, the new command is
    taken first (as zerog.rig.simulate_rig records it).
    """
    S, A = cmds.shape
    K = t_out.shape[0]
    x = x0.copy()
    xd = np.zeros(A)
    xi = np.zeros(A)
    cmd = cmds[0].copy()
    tc = instants[0]
    i_s = 1
    i_o = 0
    while i_o < K:
        tn = t_out[i_o]
        if i_s < S and instants[i_s] < tn - 1e-12:
            tn = instants[i_s]
        if tn > tc + 1e-12:
            nsub = int(math.ceil((tn - tc) / hmax - 1e-9))
            h = (tn - tc) / nsub
            for _ in range(nsub):
                for a in range(A):
                    x1, v1 = x[a], xd[a]
                    k1x, k1v = v1, _acc(w[a], z[a], vmax[a], amax[a], x1, v1, cmd[a])
                    x2 = x1 + 0.5 * h * k1x
                    k2x = v1 + 0.5 * h * k1v
                    k2v = _acc(w[a], z[a], vmax[a], amax[a], x2, k2x, cmd[a])
                    x3 = x1 + 0.5 * h * k2x
                    k3x = v1 + 0.5 * h * k2v
                    k3v = _acc(w[a], z[a], vmax[a], amax[a], x3, k3x, cmd[a])
                    x4 = x1 + h * k3x
                    k4x = v1 + h * k3v
                    k4v = _acc(w[a], z[a], vmax[a], amax[a], x4, k4x, cmd[a])
                    xi[a] += h / 6.0 * (x1 + 2 * x2 + 2 * x3 + x4)
                    x[a] = x1 + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
                    xd[a] = v1 + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            tc = tn
        while i_s < S and abs(instants[i_s] - tc) <= 1e-12:
            cmd[:] = cmds[i_s]
            i_s += 1
        while i_o < K and abs(t_out[i_o] - tc) <= 1e-12:
            for a in range(A):
                X[i_o, a] = x[a]
                XD[i_o, a] = xd[a]
                XDD[i_o, a] = _acc(w[a], z[a], vmax[a], amax[a], x[a], xd[a], cmd[a])
                XI[i_o, a] = xi[a]
            i_o += 1


@dataclass(frozen=True, eq=False)
class RigReplay:
    """What the replay needs, fixed for one log: the rig, its geometry, the held commands, the points' kinematics.

    Attributes
    ----------
    instants : (S,) the controller's sample instants, s;  commands : (S, 1 + m) ψ_cmd (rad) and r_cmd (m) from each
    t_out : (K,) the times the model is evaluated at, s
    P, V, Ab : (K, m, 3) the suspension points' positions, velocities, J̇q̇ (m, m/s, m/s²);  J : (K, m, 3, n)
    """

    rig: object
    geo: object
    instants: np.ndarray
    commands: np.ndarray
    t_out: np.ndarray
    x0: np.ndarray
    t_end: float
    window: float
    P: np.ndarray
    V: np.ndarray
    Ab: np.ndarray
    J: np.ndarray


def prepare_replay(arm: Arm, rig, t_log, q_log, t_out, q, qd) -> RigReplay:
    """The commands the rig's controller gave (from the log's angles ``q_log`` (L, n) at ``t_log`` (L,)), and the
    suspension points' kinematics at the model's samples ``t_out`` (K,) with their (q, q̇) (K, n) each."""
    from scipy.interpolate import CubicSpline

    t_log, q_log = np.asarray(t_log, float), np.asarray(q_log, float)
    t_out = np.asarray(t_out, float)
    geo = RigGeometry(arm, rig, q_log[0])
    meas = rig.measurement
    if meas.rate_hz is None:
        # continuous measurement: commands held over H_MAX steps, each from the angles at its step's middle (the
        # hold's half-step delay cancelled to second order)
        instants = np.arange(t_log[0], t_log[-1] - 1e-12, H_MAX)
        lat = -0.5 * H_MAX
        window = 0.0
    else:
        dt = 1.0 / meas.rate_hz
        instants = np.arange(t_log[0], t_log[-1] - 1e-12, dt)
        lat = meas.latency_s
        window = dt
    spline = CubicSpline(t_log, q_log, axis=0)
    tq = instants - lat
    qm = np.where((tq <= t_log[0])[:, None], q_log[0], spline(np.clip(tq, t_log[0], t_log[-1])))
    m = len(rig.suspensions)
    cmds = np.empty((instants.size, 1 + m))
    # geo.commands for every instant at once: ψ_cmd = q1 + ψ0, r_cmd,k = (p_k,xy − o)·e(ψ_cmd)
    from ..kinematics import frames

    F = frames(arm, qm)
    psi = qm[:, 0] + geo.psi_offset
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    cmds[:, 0] = psi
    for k, (lk, pt) in enumerate(zip(geo.links, geo.points)):
        Pk = np.einsum("sij,j->si", F[:, lk + 1, :3, :3], pt) + F[:, lk + 1, :3, 3]
        cmds[:, 1 + k] = np.einsum("si,si->s", Pk[:, :2] - geo.pivot, e)
    psi0, r0 = geo.commands(q_log[0])
    x0 = np.concatenate([[psi0], r0])
    K, n = np.asarray(q).shape
    P, V, Ab = (np.empty((K, m, 3)) for _ in range(3))
    J = np.empty((K, m, 3, n))
    for k in range(K):
        P[k], V[k], Ab[k], J[k] = geo.points_kin(q[k], qd[k])
    if t_out[0] < instants[0] - 1e-12 or np.any(np.diff(t_out) <= 0):
        raise IdentificationError("rig replay: the model's times must increase and start at or after the log's first")
    return RigReplay(rig, geo, instants, cmds, t_out, x0, float(t_log[-1]), window, P, V, Ab, J)


def replay_servos(rp: RigReplay, phi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Carriage positions, velocities, accelerations (K, m, 3) at ``rp.t_out`` for servo parameters
    φ = (rotation bandwidth Hz, rotation damping, linear bandwidth Hz, linear damping)."""
    rig = rp.rig
    m = rp.commands.shape[1] - 1
    fr, zr, fl, zl = (float(x) for x in phi)
    w = np.array([2 * math.pi * fr] + [2 * math.pi * fl] * m)
    z = np.array([zr] + [zl] * m)
    vmax = np.array([rig.rotation.v_max] + [rig.linear.v_max] * m)
    amax = np.array([rig.rotation.a_max] + [rig.linear.a_max] * m)
    t0, t1 = rp.instants[0], rp.t_end
    Tw = rp.window
    if Tw > 0:  # the boxcar over one controller period around each time: ends t ± T/2 (clipped to the run)
        lo = np.clip(rp.t_out - Tw / 2, t0, t1)
        hi = np.clip(rp.t_out + Tw / 2, t0, t1)
        tq, inv = np.unique(np.concatenate([lo, hi]), return_inverse=True)
    else:
        tq = np.clip(rp.t_out, t0, t1)
        tq, inv = np.unique(tq, return_inverse=True)
    K = tq.size
    X, XD, XDD, XI = (np.empty((K, 1 + m)) for _ in range(4))
    _replay_kernel(rp.instants, rp.commands, tq, w, z, vmax, amax, rp.x0, H_MAX, X, XD, XDD, XI)
    if Tw > 0:
        il, ih = inv[:rp.t_out.size], inv[rp.t_out.size:]
        span = (tq[ih] - tq[il])[:, None]
        X, XD, XDD = (XI[ih] - XI[il]) / span, (X[ih] - X[il]) / span, (XD[ih] - XD[il]) / span
    else:
        X, XD, XDD = X[inv], XD[inv], XDD[inv]
    psi, psid, psidd = X[:, 0], XD[:, 0], XDD[:, 0]
    r, rd, rdd = X[:, 1:], XD[:, 1:], XDD[:, 1:]
    geo = rp.geo
    c, s = np.cos(psi), np.sin(psi)
    e = np.stack([c, s, np.zeros_like(c)], axis=-1)[:, None, :]
    f = np.stack([-s, c, np.zeros_like(c)], axis=-1)[:, None, :]
    y = geo.lateral[None, :, None]
    r_, rd_, rdd_ = r[..., None], rd[..., None], rdd[..., None]
    pd_, pdd_ = psid[:, None, None], psidd[:, None, None]
    pos = r_ * e + y * f + np.array([geo.pivot[0], geo.pivot[1], geo.top])
    vel = rd_ * e + r_ * pd_ * f - y * pd_ * e
    acc = rdd_ * e + (2 * rd_ * pd_ + r_ * pdd_) * f - r_ * pd_**2 * e - y * pdd_ * e - y * pd_**2 * f
    return pos, vel, acc


def rig_columns(rp: RigReplay, qdd, phi, g: float):
    """The φ-dependent columns, per suspension k: (net_lift (K, n), hook's cable part (K, n), reflected (K, n)).

    net lift: −Jᵀu; hook mass: g·Jᵀ(ẑ − u) (its weight held by the joints less its share of T_s along the cable;
    the hook's inertia is the φ-free column of the least-squares regressor); reflected mass: −Jᵀu·L̈.
    """
    c, cd, cdd = replay_servos(rp, phi)
    d = c - rp.P
    L = np.linalg.norm(d, axis=-1)
    u = d / L[..., None]
    Ju = np.einsum("kmin,kmi->kmn", rp.J, u)
    pdd = rp.Ab + np.einsum("kmin,kn->kmi", rp.J, qdd)
    dd = cd - rp.V
    Ld = np.einsum("kmi,kmi->km", u, dd)
    vperp2 = np.einsum("kmi,kmi->km", dd, dd) - Ld**2
    Ldd = np.einsum("kmi,kmi->km", u, cdd - pdd) + vperp2 / L
    Jz = rp.J[:, :, 2, :]
    return -Ju, g * (Jz - Ju), -Ju * Ldd[..., None]


class _Columns:
    """The model at one set of samples: the φ-free columns computed once (the least-squares regressor without its
    lag columns, the hooks' inertia, τ_arm), the φ-dependent ones per call of :meth:`Y`."""

    def __init__(self, arm, design, rp, q, qd, qdd, friction, offset):
        self.rp, self.qdd, self.g, self.m = rp, np.asarray(qdd, float), design.g, design.m
        self.base, keys, self.tau_arm = regressor(arm, design, q, qd, qdd, friction=friction, offset=offset,
                                                  lag=False)
        self.keys = list(keys)
        self.i_lift = [self.keys.index(("s", k, "net_lift")) for k in range(self.m)]
        self.i_hook = [self.keys.index(("s", k, "hook_mass")) for k in range(self.m)]
        self.i_refl = [self.keys.index(("s", k, "reflected_mass")) for k in range(self.m)]

    def Y(self, phi) -> np.ndarray:
        """(K, n, p) at servo parameters φ."""
        Y = self.base.copy()
        lift, hookc, refl = rig_columns(self.rp, self.qdd, phi, self.g)
        for k in range(self.m):
            Y[..., self.i_lift[k]] = lift[:, k]
            Y[..., self.i_hook[k]] += hookc[:, k]
            Y[..., self.i_refl[k]] = refl[:, k]
        return Y


class _KColumns:
    """The model seen through the differentiator: at the log's samples (pointwise, for ``model_at``) and filtered by
    the q̈ differentiator's Peano kernel (the fit's equation), the φ-free columns computed once, the φ columns from
    one servo replay at the samples and the Gauss points of every log interval (module docstring)."""

    def __init__(self, arm, design, rp, i_pt, i_a, i_b, d, w, friction, offset, q_fine):
        self.rp, self.g, self.m, self.w = rp, design.g, design.m, w
        self.i_pt, self.i_a, self.i_b = i_pt, i_a, i_b  # rp.t_out: the samples, then the points A, then B (sorted)
        self.qdd = np.asarray(d.qdd, float)
        self.mw = w.shape[1] // 2
        self.base, keys, self.tau_arm = regressor(arm, design, d.q, d.qd, d.qdd, friction=friction, offset=offset,
                                                  lag=False)
        self.keys = list(keys)
        # the φ-free columns seen through the kernel: their q̈ part at the samples (× the differentiator's q̈, which
        # is ∫K·q̈), their q̈-free part (gravity, velocity terms, friction, offsets) filtered at the Gauss points
        inner = slice(self.mw, self.qdd.shape[0] - self.mw)
        z = np.zeros_like(d.q)
        b0, _, t0 = regressor(arm, design, d.q, d.qd, z, friction=friction, offset=offset, lag=False)
        qg, qdg = q_fine
        bg, _, tg = regressor(arm, design, qg, qdg, np.zeros_like(qg), friction=friction, offset=offset, lag=False)
        F = qg.shape[0] // 2
        self.base_f = (self.base - b0)[inner] + _kfilter(bg[:F], bg[F:], w)
        self.tau_arm_f = (self.tau_arm - t0)[inner] + _kfilter(tg[:F], tg[F:], w)
        self.i_lift = [self.keys.index(("s", k, "net_lift")) for k in range(self.m)]
        self.i_hook = [self.keys.index(("s", k, "hook_mass")) for k in range(self.m)]
        self.i_refl = [self.keys.index(("s", k, "reflected_mass")) for k in range(self.m)]
        self.zeros = np.zeros((rp.t_out.size, d.q.shape[1]))

    def both(self, phi):
        """(Y at every sample (K, n, p), Y filtered at samples m … K − m − 1 (K − 2m, n, p)) at servo parameters φ."""
        lift, hookc, refl = rig_columns(self.rp, self.zeros, phi, self.g)  # the q̈-free parts, (N, m, n)
        pt, a, b = self.i_pt, self.i_a, self.i_b
        lp = lift[pt]
        acc = lp * np.einsum("kmn,kn->km", lp, self.qdd)[..., None]  # −Jᵀu·(−uᵀJ·q̈): the reflected mass's q̈ part
        inner = slice(self.mw, self.qdd.shape[0] - self.mw)
        Yp = self.base.copy()
        Yf = self.base_f.copy()
        kf = [_kfilter(x[a], x[b], self.w) for x in (lift, hookc, refl)]
        for k in range(self.m):
            Yp[..., self.i_lift[k]] = lp[:, k]
            Yp[..., self.i_hook[k]] += hookc[pt][:, k]
            Yp[..., self.i_refl[k]] = refl[pt][:, k] + acc[:, k]
            Yf[..., self.i_lift[k]] = kf[0][:, k]
            Yf[..., self.i_hook[k]] += kf[1][:, k]
            Yf[..., self.i_refl[k]] = kf[2][:, k] + acc[inner][:, k]
        return Yp, Yf


def _noise_gram(arm, design, rp, q, phi, p_all, sigma_qd, sigma_qdd, friction, offset):
    """E[ΔZᵀΔZ] per joint of the angle noise through q̈ (and q̇ in the viscous column), as
    :func:`zerog.groundtest.identification.regressor_noise_gram`, for the linear columns of this model (the φ
    columns' own q̈-dependence left out)."""
    K, n = q.shape
    zeros = np.zeros_like(q)
    c0 = _Columns(arm, design, rp, q, zeros, zeros, friction, offset)
    Y0, t0, keys_lin = c0.Y(phi), c0.tau_arm, c0.keys
    pl = len(keys_lin)
    C = np.zeros((n, p_all + 1, p_all + 1))
    idx = list(range(pl)) + [p_all]
    for j in range(n):
        if sigma_qdd[j] == 0.0:
            continue
        e = zeros.copy()
        e[:, j] = 1.0
        cj = _Columns(arm, design, rp, q, zeros, e, friction, offset)
        Dt = np.concatenate([cj.Y(phi) - Y0, -(cj.tau_arm - t0)[..., None]], axis=-1)
        C[np.ix_(range(n), idx, idx)] += sigma_qdd[j] ** 2 * _gram(Dt)
    for i in range(n):
        if ("j", i, "viscous") in keys_lin:
            a = keys_lin.index(("j", i, "viscous"))
            C[i, a, a] += K * sigma_qd[i] ** 2
    return C


@dataclass(frozen=True, eq=False)
class Refinement:
    """The rig-in-the-loop fit's record: φ̂, its start, the optimiser's report, and what was held at design."""

    phi: np.ndarray
    phi_start: np.ndarray
    nfev: int
    status: str
    held: tuple[str, ...]
    method: str


#: the two Gauss–Legendre points of each log interval, as fractions of it (the kernel quadrature, exact for a cubic)
_GAUSS = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


def differentiator_kernel(window: int, polyorder: int, h: float, deriv: int = 2) -> np.ndarray:
    """(2, 2m) quadrature weights of the Peano kernel of the Savitzky–Golay filter's error in derivative ``deriv``.

    The filter's output y_k = Σ_i c_i q(t_k + i·h) is exact on straight lines, so (Peano's kernel theorem) its error
    y_k − q⁽ᵈ⁾(t_k) = ∫ P(s) q̈(s) ds with P(s) = Σ_i c_i (t_k + i·h − s)₊ − ∂ᵈ/∂tᵈ (t − s)₊ at t_k. For d = 2 the
    second part is the point value itself, left out here: ∫K·q̈ is then the differentiator's q̈ exactly (K piecewise
    linear with knots at the log's samples, zero outside the window, unit area). For d = 0, 1 P has a kink or a step
    at t_k, a knot. ``w[g, l]·f(s_gl)`` summed over the two Gauss points g of each of the window's 2m intervals l
    (s_gl = t_k + (l − m + _GAUSS[g])·h) is ∫P·f, exact where f is a cubic on each interval.
    """
    from scipy.signal import savgol_coeffs

    m = window // 2
    c = savgol_coeffs(window, polyorder, deriv=deriv, delta=h, use="dot")
    ti = np.arange(-m, m + 1) * h
    w = np.empty((2, 2 * m))
    for g, a in enumerate(_GAUSS):
        s = (np.arange(-m, m) + a) * h
        P = np.sum(c[None, :] * np.maximum(ti[None, :] - s[:, None], 0.0), axis=1)
        if deriv == 0:
            P -= np.maximum(-s, 0.0)
        elif deriv == 1:
            P -= (s < 0).astype(float)
        w[g] = P * h / 2
    return w


def _kfilter(fA: np.ndarray, fB: np.ndarray, w: np.ndarray) -> np.ndarray:
    """∫K·f at samples m … K − m − 1 from f at the first (fA) and second (fB) Gauss points of the K − 1 intervals."""
    M = w.shape[1]
    N = fA.shape[0] - M + 1
    out = w[0, 0] * fA[:N] + w[1, 0] * fB[:N]
    for l in range(1, M):
        out += w[0, l] * fA[l:l + N]
        out += w[1, l] * fB[l:l + N]
    return out


def torque_between_samples(t, tau, tf, rig, t0: float) -> np.ndarray:
    """(F, n) the measured torques ``tau`` (K, n) at times ``t`` (K,) interpolated to ``tf`` (F,); ``t0``: the
    controller's first sample instant (s).

    The rig's controller holds its commands between its sample instants, so the arm's q̈ (and the torque that
    reacts to it) jumps in slope at each instant and is smooth between them. When the controller's period is a whole
    number r ≥ 2 of log intervals and its instants fall on log samples (the sample phase held at design: the first
    instant at the log's first time), each point is interpolated by the Lagrange polynomial through the (up to 4)
    nearest samples of its own controller period, never across an instant; otherwise by a cubic spline.
    """
    from scipy.interpolate import CubicSpline

    t, tau, tf = (np.asarray(x, float) for x in (t, tau, tf))
    h = float(t[1] - t[0])
    meas = rig.measurement
    r = 0
    if meas.rate_hz is not None:
        ratio = 1.0 / (meas.rate_hz * h)
        phase = (t[0] - t0) / h
        if abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 2 and abs(phase - round(phase)) < 1e-6:
            r = int(round(ratio))
    if r == 0:
        return CubicSpline(t, tau, axis=0)(tf)
    off = int(round((t[0] - t0) / h))
    j = np.clip(np.floor((tf - t[0]) / h + 1e-9).astype(int), 0, t.size - 2)
    p0 = ((j + off) // r) * r - off
    npt = min(r + 1, 4)
    start = np.clip(np.clip(j - (npt - 2) // 2, p0, p0 + r - (npt - 1)), 0, t.size - npt)
    out = np.zeros((tf.size,) + tau.shape[1:])
    for a in range(npt):
        la = np.ones(tf.size)
        for b in range(npt):
            if b != a:
                la *= (tf - t[start + b]) / (t[start + a] - t[start + b])
        out += la[:, None] * tau[start + a]
    return out


def _points(arm, rig, t_log, q_log, t, q, qd, tg):
    """The servo replay at the samples t (K,) and the Gauss points tg (two (K − 1,) arrays), states (q, q̇) at the
    samples and by cubic splines through them at the points: (replay, rows of the samples, of the first and the
    second Gauss points in the replay's sorted times, q and q̇ there (N, n))."""
    from scipy.interpolate import CubicSpline

    K = t.size
    t_all = np.concatenate([t] + list(tg))
    q_all = np.concatenate([q] + [CubicSpline(t, q, axis=0)(x) for x in tg])
    qd_all = np.concatenate([qd] + [CubicSpline(t, qd, axis=0)(x) for x in tg])
    order = np.argsort(t_all, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    rp = replace(prepare_replay(arm, rig, t_log, q_log, t_all[order], q_all[order], qd_all[order]), window=0.0)
    return rp, rank[:K], rank[K:2 * K - 1], rank[2 * K - 1:], q_all[order], qd_all[order]


def _state_errors(arm, design, pts, c0, th0, phi0, tau_all, d, h, friction, offset):
    """The smoother's errors in q and q̇ at samples m … K − m − 1, ((K − 2m, n) each): ∫P₀·q̈ and ∫P₁·q̈
    (:func:`differentiator_kernel`) with q̈ the model's own acceleration at the Gauss points, A⁻¹·(τ − b) at the start
    (θ₀, φ₀) (A = ∂τ/∂q̈, b the torques at q̈ = 0, τ interpolated as the fit does). Near a velocity reversal the
    arm's response to the friction step is faster than the smoother's pass band, and a bias of ~1e-6 rad there
    is ~1e-4 N·m through the cables' lateral stiffness."""
    rp, i_pt, i_a, i_b, q_s, qd_s = pts
    n = q_s.shape[1]
    b = c0.tau_arm + c0.Y(phi0) @ th0
    A = np.empty(q_s.shape + (n,))
    for j in range(n):
        e = np.zeros_like(q_s)
        e[:, j] = 1.0
        cj = _Columns(arm, design, rp, q_s, qd_s, e, friction, offset)
        A[..., j] = cj.tau_arm + cj.Y(phi0) @ th0 - b
    K = i_pt.size
    tau_s = np.empty_like(b)
    tau_s[np.concatenate([i_pt, i_a, i_b])] = tau_all
    qdd = np.linalg.solve(A, (tau_s - b)[..., None])[..., 0]
    e0, e1 = (_kfilter(qdd[i_a], qdd[i_b], differentiator_kernel(d.window, d.polyorder, h, deriv))
              for deriv in (0, 1))
    wk = differentiator_kernel(d.window, d.polyorder, h)
    Aq = np.einsum("kij,kj->ki", A, qdd)
    m = wk.shape[1] // 2
    Ak = A[i_pt][m:K - m]
    drift = _kfilter(Aq[i_a], Aq[i_b], wk) - np.einsum("kij,kj->ki", Ak, _kfilter(qdd[i_a], qdd[i_b], wk))
    return e0, e1, drift


def _kernel_noise_gain(d, rig, wk, t0c) -> float:
    """The std of ∫K·τ (interpolated between samples as the fit does) per unit white noise std of the samples."""
    mw = wk.shape[1] // 2
    N = 4 * mw + 8 * int(round(d.rate_hz / (rig.measurement.rate_hz or d.rate_hz))) + 9
    h = 1.0 / d.rate_hz
    t = d.t[0] + h * np.arange(N)
    tg = [t[:-1] + a * h for a in _GAUSS]
    W = _kfilter(*(torque_between_samples(t, np.eye(N), x, rig, t0c) for x in tg), wk)  # rows: weights per sample
    return float(np.sqrt(np.mean(np.sum(W[mw:-mw] ** 2, axis=1))))


@guarded("the rig-model refinement (zerog.groundtest.rigmodel.refine)")
def refine(arm: Arm, design, t_log, q_log, d, tau_d, *, ls=None, friction: bool = True, offset: bool = True,
           regressor_noise=None, torque_noise=None, **identify_kw):
    """Refine a least-squares identification with the model of the rig the log came from (module docstring).

    t_log (L,), q_log (L, n): the log's times and angles (they drive the servo replay); ``d``: the
    :class:`~zerog.groundtest.differentiation.Derivatives` of the log, ``tau_d`` (K, n) the measured torques at its
    samples; ``ls``: the least-squares :class:`~zerog.groundtest.identification.Identification` (its lags start φ,
    its residual std weights the joints, its estimates are kept for comparison as each parameter's ``value_ls``).

    The fit's equation is the model seen through the differentiator (module docstring, "The equation through the
    differentiator"): at samples m … K − m − 1 that are valid and whose window holds no velocity reversal nor a
    joint speed below ``SLOW_FACTOR``·ε.

    Returns an Identification whose keys are the linear ones and φ's (``SERVO_PARAMS``), with ``model_at`` giving
    its linearised (Y, keys, τ_arm) at every sample of ``d`` (pointwise, not through the kernel), ``refinement``
    its :class:`Refinement` and ``least_squares`` the ``ls`` it started from.
    """
    from scipy.optimize import least_squares

    rig = design.rig
    if rig is None or rig.ideal:
        raise IdentificationError("refine: the design has no rig with servos (an ideal rig or a field); expected a "
                                  "scenario [rig] that is not ideal")
    tau_d = np.asarray(tau_d, float)
    K, n = d.q.shape
    h = 1.0 / d.rate_hz
    mw = d.window // 2
    if K < 2 * mw + 3:
        raise IdentificationError(f"refine: {K} samples; expected more than two differentiator windows "
                                  f"({2 * mw + 3})")
    inner = np.arange(mw, K - mw)  # the samples whose differentiator window lies inside d
    keep = np.asarray(d.valid, bool)[inner]
    if friction:  # nor any window through the smoothed Coulomb law's transition (|q̇| < SLOW_FACTOR·ε)
        slow = np.any(np.abs(d.qd) < SLOW_FACTOR * COULOMB_SMOOTHING, axis=1).astype(float)
        near = np.convolve(slow, np.ones(2 * mw + 1), mode="same")[inner] > 0
        if (keep & ~near).sum() >= 0.2 * inner.size:
            keep &= ~near
    if keep.sum() < 0.2 * inner.size:
        keep = np.ones(inner.size, bool)
    kidx = inner[keep]
    phi_d = np.array([rig.rotation.bandwidth_hz, rig.rotation.damping, rig.linear.bandwidth_hz, rig.linear.damping])
    phi0 = phi_d.copy()
    meas = rig.measurement
    extra = 0.0 if meas.rate_hz is None else 0.5 / meas.rate_hz + meas.latency_s
    if ls is not None:  # the bandwidths whose lag 2ζ/ω (+ hold and latency) is the least-squares lag, at design ζ
        for a, name in ((0, "rotation_lag"), (2, "linear_lag")):
            try:
                p = ls[("r", 0, name)]
            except NameLookupError:
                continue
            if p.value is not None and p.value - extra > 1e-3:
                phi0[a] = phi_d[a + 1] / (math.pi * (p.value - extra))
    wk = differentiator_kernel(d.window, d.polyorder, h)
    tg = [d.t[:-1] + a * h for a in _GAUSS]
    t0c = float(t_log[0])  # the controller's first instant (prepare_replay)
    tau_g = [torque_between_samples(d.t, tau_d, x, rig, t0c) for x in tg]
    tau_f = _kfilter(*tau_g, wk)  # (K − 2m, n): ∫K·τ
    # the states at the samples: d's, less the smoother's own error there (from the model's accelerations at the
    # start, see _state_errors), then at the Gauss points by cubic splines through them
    prior = design.theta(arm)
    lsv = {} if ls is None else {p.key: p.value for p in ls.parameters}
    pts = _points(arm, rig, t_log, q_log, d.t, d.q, d.qd, tg)
    c0 = _Columns(arm, design, pts[0], pts[4], pts[5], np.zeros_like(pts[4]), friction, offset)
    th0 = np.array([lsv[k] if lsv.get(k) is not None else prior[k] for k in c0.keys])
    e0, e1, drift = _state_errors(arm, design, pts, c0, th0, phi0, np.concatenate([tau_d] + tau_g), d, h,
                                   friction, offset)
    qc, qdc = d.q.copy(), d.qd.copy()
    qc[mw:K - mw] -= e0
    qdc[mw:K - mw] -= e1
    dc = replace(d, q=qc, qd=qdc)
    rp, i_pt, i_a, i_b, q_s, qd_s = pts = _points(arm, rig, t_log, q_log, d.t, qc, qdc, tg)
    gab = np.concatenate([i_a, i_b])
    cols = _KColumns(arm, design, rp, i_pt, i_a, i_b, dc, wk, friction, offset, (q_s[gab], qd_s[gab]))
    keys_lin = cols.keys
    pl = len(keys_lin)
    ta_f = cols.tau_arm_f + drift
    yf = (tau_f - ta_f)[keep]
    w = np.ones(n)
    if ls is not None:
        w = 1.0 / np.maximum(ls.sigma_tau, 1e-12 * max(float(ls.sigma_tau.max()), 1e-300))
    Cn = None
    if regressor_noise is not None:
        sq_d, sq_dd = (np.asarray(x, float) for x in regressor_noise)
        rpk = replace(prepare_replay(arm, rig, t_log, q_log, d.t[kidx], dc.q[kidx], dc.qd[kidx]), window=0.0)
        Cn = _noise_gram(arm, design, rpk, dc.q[kidx], phi0, pl + 4, sq_d, sq_dd, friction, offset)
    Cl = None if Cn is None else Cn[np.ix_(range(n), list(range(pl)) + [pl + 4], list(range(pl)) + [pl + 4])]

    def Yf(phi):
        return cols.both(phi)[1][keep]

    def theta_of(Y):
        Z = np.concatenate([Y, yf[..., None]], axis=-1)
        G = np.einsum("i,kia,kib->ab", w**2, Z, Z)
        if Cl is not None:
            G = G - np.einsum("i,iab->ab", w**2, Cl)
        A, b = G[:pl, :pl], G[:pl, pl]
        sc = np.sqrt(np.abs(np.diag(A)))
        sc = np.where(sc > 0, sc, 1.0)
        return np.linalg.lstsq(A / np.outer(sc, sc), b / sc, rcond=None)[0] / sc

    def resid(phi):
        Y = Yf(phi)
        return ((yf - Y @ theta_of(Y)) * w).ravel()

    sol = least_squares(resid, phi0, bounds=(np.full(4, 1e-3), np.full(4, np.inf)), x_scale=np.abs(phi0),
                        method="trf", diff_step=FD_STEP, xtol=1e-12, ftol=1e-14, gtol=1e-14, max_nfev=200)
    phi = sol.x
    Yp0, Yf0 = cols.both(phi)
    th_hat = theta_of(Yf0[keep])
    # the model linearised in φ at φ̂: pointwise at every sample (model_at) and filtered (the fit)
    Dp = np.empty(cols.tau_arm.shape + (4,))
    Df = np.empty(ta_f.shape + (4,))
    for a in range(4):
        hstep = FD_STEP * max(abs(phi[a]), 1e-3)
        pp, pm = phi.copy(), phi.copy()
        pp[a] += hstep
        pm[a] -= hstep
        (Ypp, Yfp), (Ypm, Yfm) = cols.both(pp), cols.both(pm)
        Dp[..., a] = ((Ypp - Ypm) @ th_hat) / (2 * hstep)
        Df[..., a] = ((Yfp - Yfm) @ th_hat) / (2 * hstep)
    keys = keys_lin + [("r", 0, nm) for nm in SERVO_PARAMS]
    Ya, ta = np.concatenate([Yp0, Dp], axis=-1), cols.tau_arm - Dp @ phi
    sig_f = None
    if torque_noise is not None:  # white torque noise through the interpolation and the kernel
        sig_f = np.asarray(torque_noise, float) * _kernel_noise_gain(d, rig, wk, t0c)
    idf = identify(arm, design, dc.q[kidx], dc.qd[kidx], d.qdd[kidx], tau_f[keep],
                   model=(np.concatenate([Yf0, Df], axis=-1)[keep], keys, (ta_f - Df @ phi)[keep]),
                   friction=friction, offset=offset, noise_gram=Cn, window=d.window, torque_noise=sig_f,
                   **identify_kw)

    # the motion must determine the servos: a servo parameter not identified, on its bound, or whose optimiser ended
    # on its floor means the refinement has nothing to add to least squares (the caller keeps that)
    bad = [p for p in idf.parameters if p.key[0] == "r" and (not p.identified or p.bound)]
    if bad or np.any(phi <= 1.01e-3):
        raise IdentificationError("the rig-in-the-loop refinement: this motion does not determine the servos' "
                                  + ", ".join(p.name for p in bad) + " (" + "; ".join(p.reason or p.bound
                                                                                       for p in bad)
                                  + "); a motion that does: `zerog excite`")

    def model_at(_d=None):
        return Ya, keys, ta

    held = ("the measurement's rate and latency", "the sample phase (first sample at the log's first time)",
            "the servos' speed and acceleration limits", "the boom's geometry and the carriages' lateral offsets")
    ref = Refinement(phi, phi0, int(sol.nfev), str(sol.message), held,
                     "separable non-linear least squares (variable projection) over the servos' bandwidths and "
                     "dampings, the servos replayed from the log's angles (sampled, late, held, saturated "
                     "second-order loops), the cables' actual lean and the unloaders' T = T_s + M_r·L̈; the equation "
                     "seen through the differentiator (its Peano kernel applied to the torques, interpolated within "
                     "each controller period, and to every q̈-free column at two Gauss points per log interval; the "
                     "smoother's own errors taken out of q and q̇); scipy.optimize.least_squares "
                     "(trf), started from the least-squares lags")
    params = idf.parameters
    if ls is not None:
        lsv = {p.key: p.value_ls for p in ls.parameters}
        params = tuple(replace(p, value_ls=lsv.get(p.key)) for p in params)
    return replace(idf, parameters=params, model_at=model_at, refinement=ref, least_squares=ls)
