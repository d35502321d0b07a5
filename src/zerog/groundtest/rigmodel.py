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
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..arm import COULOMB_SMOOTHING, Arm
from ..errors import IdentificationError, NameLookupError
from ..rig.geometry import points_kernel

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


@njit(cache=True)
def _points_batch(Q, QD, dh, trig, rev, modified, base, links, points, R, Pf, Z, O, P, V, A, J):
    """:meth:`zerog.rig.geometry.RigGeometry.points_kin` at each row of Q, QD (K, n) into P, V, A (K, m, 3) and J
    (K, m, 3, n) (zeroed by the caller: zero beyond each point's link)."""
    for k in range(Q.shape[0]):
        points_kernel(Q[k:k + 1], QD[k], dh, trig, rev, modified, base, links, points, R, Pf, Z, O, P[k], V[k], A[k],
                      J[k])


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

    from ..rig.geometry import RigGeometry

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
    J = np.zeros((K, m, 3, n))
    # geo.points_kin at every sample, in one compiled loop (a Python call per sample cost ~0.1 s per 3000 samples)
    _points_batch(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float), geo._dh, geo._trig,
                  geo._rev, geo._modified, geo._base, geo.links, geo.points, geo._R, geo._P, geo._Z, geo._O,
                  P, V, Ab, J)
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
        from .identification import regressor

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


def _noise_gram(arm, design, rp, q, phi, p_all, sigma_qd, sigma_qdd, friction, offset):
    """E[ΔZᵀΔZ] per joint of the angle noise through q̈ (and q̇ in the viscous column), as
    :func:`zerog.groundtest.identification.regressor_noise_gram`, for the linear columns of this model (the φ
    columns' own q̈-dependence left out)."""
    from .identification import _gram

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


def _smooth3(x: np.ndarray) -> np.ndarray:
    """The zero-phase filter [¼, ½, ¼] along axis 0 (ends kept as they are): zero gain at the log's Nyquist rate."""
    out = x.copy()
    out[1:-1] = 0.25 * x[:-2] + 0.5 * x[1:-1] + 0.25 * x[2:]
    return out


def refine(arm: Arm, design, t_log, q_log, d, tau_d, *, ls=None, friction: bool = True, offset: bool = True,
           regressor_noise=None, torque_noise=None, **identify_kw):
    """Refine a least-squares identification with the model of the rig the log came from (module docstring).

    t_log (L,), q_log (L, n): the log's times and angles (they drive the servo replay); ``d``: the
    :class:`~zerog.groundtest.differentiation.Derivatives` of the log, ``tau_d`` (K, n) the measured torques at its
    samples; ``ls``: the least-squares :class:`~zerog.groundtest.identification.Identification` (its lags start φ,
    its residual std weights the joints, its estimates are kept for comparison as each parameter's ``value_ls``).

    Parallel filtering (M. Gautier, "Dynamic identification of robots with power model", ICRA 1997): the torques
    and every column pass the same zero-phase [¼, ½, ¼] filter before the fit; it takes out the log's Nyquist-rate
    component, where a controller sampling at half the log's rate leaves the aliased ripple of its held commands
    (the arm's q̈ ripples with the cables' pull, the differentiator cannot see it at the log's rate, the replayed
    carriages are averaged over one controller period). The samples used are those valid with both neighbours.

    Returns an Identification whose keys are the linear ones and φ's (``SERVO_PARAMS``), with ``model_at`` giving
    its linearised (Y, keys, τ_arm) at every sample of ``d`` (unfiltered), ``refinement`` its :class:`Refinement`
    and ``least_squares`` the ``ls`` it started from.
    """
    from dataclasses import replace

    from scipy.optimize import least_squares

    from .identification import identify

    rig = design.rig
    if rig is None or rig.ideal:
        raise IdentificationError("refine: the design has no rig with servos (an ideal rig or a field); expected a "
                                  "scenario [rig] that is not ideal")
    tau_d = np.asarray(tau_d, float)
    K, n = d.q.shape
    v = np.asarray(d.valid, bool)
    keep = v.copy()
    keep[1:-1] &= v[:-2] & v[2:]
    keep[[0, -1]] = False
    if keep.sum() < 0.2 * K:
        keep = np.zeros(K, bool)
        keep[1:-1] = True
    rp = prepare_replay(arm, rig, t_log, q_log, d.t, d.q, d.qd)
    cols = _Columns(arm, design, rp, d.q, d.qd, d.qdd, friction, offset)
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
    keys_lin = cols.keys
    pl = len(keys_lin)
    yf = _smooth3(tau_d - cols.tau_arm)[keep]
    w = np.ones(n)
    if ls is not None:
        w = 1.0 / np.maximum(ls.sigma_tau, 1e-12 * max(float(ls.sigma_tau.max()), 1e-300))
    Cn = None
    if regressor_noise is not None:
        sq_d, sq_dd = (np.asarray(x, float) for x in regressor_noise)
        rpk = prepare_replay(arm, rig, t_log, q_log, d.t[keep], d.q[keep], d.qd[keep])
        Cn = _noise_gram(arm, design, rpk, d.q[keep], phi0, pl + 4, sq_d, sq_dd, friction, offset)
    Cl = None if Cn is None else Cn[np.ix_(range(n), list(range(pl)) + [pl + 4], list(range(pl)) + [pl + 4])]

    def Yf(phi):
        return _smooth3(cols.Y(phi))[keep]

    def theta_of(Y):
        Z = (np.concatenate([Y, yf[..., None]], axis=-1) * w[None, :, None]).reshape(-1, pl + 1)
        G = Z.T @ Z  # Σ_i w_i²·Z_iᵀZ_i as one BLAS product (an einsum over three axes does not reach BLAS)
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
    th_hat = theta_of(Yf(phi))

    def linearised():
        """(Y_aug, keys, τ_arm − D·φ̂) of the model linearised in φ at φ̂, every sample of d."""
        D = np.empty(cols.tau_arm.shape + (4,))
        for a in range(4):
            hstep = FD_STEP * max(abs(phi[a]), 1e-3)
            pp, pm = phi.copy(), phi.copy()
            pp[a] += hstep
            pm[a] -= hstep
            D[..., a] = ((cols.Y(pp) - cols.Y(pm)) @ th_hat) / (2 * hstep)
        return (np.concatenate([cols.Y(phi), D], axis=-1), keys_lin + [("r", 0, nm) for nm in SERVO_PARAMS],
                cols.tau_arm - D @ phi)

    Ya, keys, ta = linearised()
    idf = identify(arm, design, d.q[keep], d.qd[keep], d.qdd[keep], _smooth3(tau_d)[keep],
                   model=(_smooth3(Ya)[keep], keys, _smooth3(ta)[keep]), friction=friction, offset=offset,
                   noise_gram=Cn, window=d.window, torque_noise=torque_noise, **identify_kw)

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
                     "second-order loops), the cables' actual lean and the unloaders' T = T_s + M_r·L̈; torques and "
                     "columns through the same zero-phase [1/4, 1/2, 1/4] filter; scipy.optimize.least_squares "
                     "(trf), started from the least-squares lags")
    params = idf.parameters
    if ls is not None:
        lsv = {p.key: p.value_ls for p in ls.parameters}
        params = tuple(replace(p, value_ls=lsv.get(p.key)) for p in params)
    return replace(idf, parameters=params, model_at=model_at, refinement=ref, least_squares=ls)
