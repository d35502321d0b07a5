"""The arm on the suspension rig: one coupled simulation and its error budget.

Scheme (stated once, used everywhere below)
-------------------------------------------
State y = (q, q̇, ψ, ψ̇, r, ṙ): the arm's joints, the boom angle ψ, and the
radial position r_k of each carriage on the boom. One ODE integrates all of
it with scipy's ``solve_ivp`` (DOP853). When the measurement is sampled
(``Measurement.rate_hz``), the run is split at the sample instants: at each
instant t_i the controller reads q(t_i − latency) (+ noise), computes the
suspension points by forward kinematics and the servo commands, and holds them
until t_(i+1) (zero-order hold); each interval is one ``solve_ivp`` call
started from the previous one's end state. Continuous measurement uses the
true q at every instant. Either way the run is also split at every
breakpoint of the reference motion (:func:`motion_breakpoints`: where q̈_ref
jumps, a trapezoid's blend ends), and each piece evaluates its reference from
inside itself (:func:`piece_reference`), so no step straddles a jump.

- Servos (:class:`~zerog.rig.parts.Servo`) are position loops stiff enough to
  reject the cable loads: the boom turns about joint 1's (vertical) axis and
  follows ψ_cmd = q1 + ψ0 (the world azimuth of frame 1's x axis, ψ0 its
  value at q1 = 0), each carriage the radial coordinate of its point along the
  commanded boom; saturation as in :func:`servo_acceleration`.
- Carriage k sits at c_k = o + r_k·e(ψ) + y_k·f(ψ) + H·ẑ (o: joint 1's axis at
  the base's height; e, f: along and across the boom; y_k its track's lateral
  offset; H the boom height above frame 0).
- Reeving: only a change of the distance |c_k − p_k| pays cable out of (or
  into) the unloader; carriage travel along the boom does not reel cable.
- Cable k runs from the suspension point p_k to c_k: length L_k = |c_k − p_k|,
  direction u_k = (c_k − p_k)/L_k. Its tension is the unloader's
  T_k = T_s,k + M_r,k·L̈_k (static force plus reflected inertia, see
  :class:`~zerog.rig.parts.BalanceBeam`); L̈ = u·(c̈ − p̈) + |L̇_⊥|²/L is linear
  in q̈, so the arm's equation is solved for q̈ exactly:

      (M(q) − Σ M_r·Jᵀu·uᵀ(C − J))·q̈ = τ − τ_f − h(q, q̇) + Σ Jᵀu·T0

  with M, h the arm plus its hooks (gravity included), J the point's
  Jacobian, C = ∂c̈/∂q̈ (zero for real servos; [Jx; Jy; 0] for an ideal rig,
  whose carriages move with the points), T0 the tension at q̈ = 0 and τ_f the
  joint friction. A cable pulls sideways by T·e/L for an offset e.
- The arm follows the trajectory under computed torque plus PD, with the
  model of the ideal rig (hooks, reflected masses, static tensions, vertical
  cables): τ = M_c(q)·(q̈_ref + Kd·ė + Kp·e) + h_c(q, q̇).

Error budget
------------
Δτ = τ(t) − τ_orbit(t), the joint torques of the ground test less those the
same reference motion needs in orbit, splits into parts that add up to Δτ:

- residual gravity: gravity of arm and hooks less the static cable tensions
  taken vertical, G(q) − Σ Jᵀ·T_s·ẑ  (−δ × the 1 g holding torque);
- added inertia: the hooks' inertia and the unloaders' dynamic tension,
  [M q̈ + h]_hooks − Σ Jᵀu·(T − T_s);
- cable angle: the static tension's tilt from vertical, −Σ Jᵀ·T_s·(u − ẑ);
- friction: τ_f;
- remainder: the orbit torque of the motion actually run less that of the
  reference (tracking error).

Their sum differs from Δτ only by how well the equation of motion holds at
the reported samples: the closure error, reported, ~1e-12 N·m.

The paper's model of this rig and this rig in the loop
------------------------------------------------------
The paper's model of this rig is its ideal limit, :meth:`Rig.field`, along the
reference motion: τ_model = ID(arm, rig.field(arm, g), q_ref, q̇_ref, q̈_ref).
The same parts split τ_model − τ_orbit (``Budget.model_parts``): residual
gravity G_field(q_ref) (= G(q_ref) − Σ J_zᵀ·T_s) and added inertia
τ_model − G_field(q_ref) − τ_orbit (hooks plus −Σ J_zᵀ·M_r·z̈_p); cable angle,
friction and tracking are 0 there. So part by part, rig − model is what the
rig in the loop adds to the paper's model (servo lag, carriage dynamics in
the unloader tension, friction, tracking), and those differences add up to
τ_rig − τ_model exactly (to the closure errors of the two sums).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..arm import Arm, friction_torque
from ..dynamics.rnea import pack, rnea, rnea_mass_matrix
from ..fields import Ground, Offload, Orbit, loads, target_gravity
from ..kinematics import as_joint_array
from ..trajectory import MinimumJerk, Trapezoidal, UniformAcceleration, ThroughWaypoints
from ..tables import dataset, frame, html_rig_summary
from ..report.rig import summary
from .geometry import RigGeometry
from .parts import Rig, RigError, Servo

__all__ = ["RigResult", "Budget", "simulate_rig", "against_target", "servo_acceleration", "BUDGET_PARTS", "SPEED_LIMIT_TAU",
           "measurement_schedule", "motion_breakpoints", "piece_reference", "PIECE_MARGIN"]

from .columns import BUDGET_PARTS, csv_columns  # noqa: E402 - the budget's parts and the run's columns, one layout
#: s, how sharply a servo's speed limit engages: near ±v_max the acceleration relaxes ẋ to the limit with this time constant.
SPEED_LIMIT_TAU = 1e-3
_TAU_V = SPEED_LIMIT_TAU


def servo_acceleration(servo: Servo, x, xd, cmd):
    """ẍ of a servo axis at position x, speed ẋ, command x_cmd (arrays broadcast).

    ẍ = clip(ω²·(x_cmd − x) − 2ζω·ẋ, −a_max, a_max), then clipped to
    [(−v_max − ẋ)/τ_v, (v_max − ẋ)/τ_v] (τ_v = 1 ms) so |ẋ| stays within v_max.
    """
    w, z = servo.omega, servo.damping
    a = w * w * (np.asarray(cmd) - x) - 2.0 * z * w * np.asarray(xd)
    a = np.clip(a, -servo.a_max, servo.a_max)
    if math.isfinite(servo.v_max):
        a = np.clip(a, (-servo.v_max - xd) / _TAU_V, (servo.v_max - xd) / _TAU_V)
    return a


def measurement_schedule(rig: Rig, n: int, t0: float, t_end: float):
    """The sampled measurement's instants and noise over [t0, t_end]: (instants (S,), noise (S, n) rad).

    Samples at t0, t0 + 1/rate, … before t_end (an instant within 1e-12 s of t_end is dropped);
    sample i reads the joint angles at instants[i] − latency (the start posture before t0), adds
    noise[i] and commands the servos until the next sample. The noise is drawn from
    ``numpy.random.default_rng(seed)``, one ``normal(0, noise_rad, n)`` per sample in order (zeros
    when noise_rad = 0): any engine that runs the same experiment uses this schedule.
    """
    meas = rig.measurement
    if meas.rate_hz is None:
        raise RigError("measurement_schedule: the rig measures continuously (Measurement.rate_hz is None)")
    dt = 1.0 / meas.rate_hz
    edges = np.append(np.arange(t0, t_end, dt), t_end)
    keep = np.diff(edges) > 1e-12
    instants = edges[:-1][keep]
    rng = np.random.default_rng(meas.seed)
    noise = np.zeros((instants.size, n))
    if meas.noise_rad:
        for i in range(instants.size):
            noise[i] = rng.normal(0.0, meas.noise_rad, n)
    return instants, noise


def motion_breakpoints(trajectory, t0: float, t_end: float) -> np.ndarray:
    """The instants in (t0, t_end) where the reference motion is not smooth, s, sorted.

    A trapezoid's blend ends (q̈ jumps), a piecewise polynomial's knots (q̈ or q⃛ jumps), a profile's start
    and end (where it starts or stops holding still). An integrator that steps across such an instant
    loses its order there (a jump in q̈ enters the computed torque M·q̈_ref and so q̇); both rig engines
    therefore end a step on each of them and evaluate the reference of a step from inside the step
    (see :func:`simulate_rig`). A profile of another kind gives none.
    """
    pts: list = []
    if isinstance(trajectory, Trapezoidal):
        T, tb = trajectory.duration, trajectory.blend_time
        pts = [trajectory.t0, trajectory.t0 + T, *(trajectory.t0 + tb), *(trajectory.t0 + T - tb)]
    elif isinstance(trajectory, ThroughWaypoints):
        pts = list(trajectory.times)
    elif isinstance(trajectory, MinimumJerk):
        pts = [trajectory.t0, trajectory.t0 + trajectory.duration]
    elif isinstance(trajectory, UniformAcceleration):
        pts = [trajectory.t0]
    x = np.unique(np.asarray(pts, dtype=float))
    x = x[(x > t0 + 1e-12) & (x < t_end - 1e-12)]
    if x.size > 1:  # merge instants closer than 1e-9 s (a blend that ends where another joint's starts)
        x = x[np.append(True, np.diff(x) > 1e-9)]
    return x


#: s, how far inside a piece between breakpoints its reference is evaluated (see :func:`piece_reference`);
#: twice the 1e-9 s within which :func:`motion_breakpoints` merges instants.
PIECE_MARGIN = 2e-9


def piece_reference(trajectory, tt, ta: float, tb: float):
    """The reference motion at times ``tt`` in a piece [ta, tb] that holds no breakpoint: (q, q̇, q̈), each
    ``np.shape(tt) + (n,)``.

    The profile is evaluated at tt clamped :data:`PIECE_MARGIN` inside the piece and carried to tt by its
    Taylor series to second order (exact for a trapezoid; a quintic's error is its jerk × 1e-27 s³), so that
    the ends of a piece take the piece's own segment: a profile returns, at a breakpoint, the value of the
    segment that starts there (at its end time, that of its last segment), and two joints' breakpoints merged
    into one instant may sit 1e-9 s apart. Both rig engines evaluate their steps' references with it.
    """
    tt = np.asarray(tt, dtype=float)
    eps = min(PIECE_MARGIN, 0.25 * (tb - ta))
    tc = np.clip(tt, ta + eps, tb - eps)
    q, qd, qdd = trajectory(tc)
    dt = (tt - tc)[..., None]
    return q + dt * (qd + 0.5 * dt * qdd), qd + dt * qdd, qdd


def _inside(trajectory, ta: float, tb: float):
    """The reference of a piece [ta, tb] as a function of one time (see :func:`piece_reference`)."""
    def ref(tt):
        return piece_reference(trajectory, tt, ta, tb)
    return ref


@dataclass(frozen=True, eq=False)
class Budget:
    """Δτ = τ_test − τ_orbit split by cause; each array (K, n), N·m.

    ``total``, ``parts``: this rig in the loop; ``model_total``, ``model_parts``:
    the paper's model of this rig (its :meth:`Rig.field` along the reference
    motion), same keys (see the module docstring).
    """

    total: np.ndarray
    parts: dict
    closure_error: float  # max |Σ parts − total|, N·m
    model_total: np.ndarray | None = None
    model_parts: dict | None = None
    model_closure_error: float = 0.0  # max |Σ model_parts − model_total|, N·m

    @property
    def difference(self) -> dict:
        """Part by part, rig in the loop − paper's model (K, n): they add up to total − model_total."""
        return {k: self.parts[k] - self.model_parts[k] for k in self.parts}


@dataclass(frozen=True, eq=False)
class RigResult:
    """A coupled run: the arm, the rig and the budget, sample by sample (K samples, n joints, m cables)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray  # applied joint torques, (K, n)
    tau_orbit: np.ndarray  # the reference motion in orbit, (K, n)
    tau_model: np.ndarray  # the paper's model of this rig (Rig.field) along the reference motion, (K, n)
    boom: np.ndarray  # (K,) rad
    boom_cmd: np.ndarray
    boom_rate: np.ndarray
    boom_acc: np.ndarray
    carriage: np.ndarray  # (K, m) m
    carriage_cmd: np.ndarray
    carriage_rate: np.ndarray
    carriage_acc: np.ndarray
    tension: np.ndarray  # (K, m) N
    cable_angle: np.ndarray  # (K, m) rad from vertical
    offset: np.ndarray  # (K, m) horizontal offset carriage − point, m
    cable_length: np.ndarray  # (K, m) m
    horizontal_force: np.ndarray  # (K, m) N on the link
    budget: Budget
    arm: Arm
    rig: Rig
    g: float
    target_g: float = 0.0  # m/s², what the budget is against (0: orbit; see against_target)
    tau_target: np.ndarray | None = None  # the reference motion in the target environment, (K, n); None: orbit

    @property
    def tau_reference(self) -> np.ndarray:
        """What the ground test is compared with, (K, n): the reference motion in orbit, or in the target
        environment when the run is :func:`against_target`."""
        return self.tau_orbit if self.tau_target is None else self.tau_target

    def _columns(self):
        h, c = csv_columns(self)
        return ["t_s", *h], np.hstack([np.asarray(self.t, float)[:, None], c])

    def to_dataframe(self, form: str = "wide"):
        """Every series of the run, budget included, as a pandas DataFrame indexed by ``t_s``: the rig's columns of
        timeseries.csv (:func:`zerog.rig.columns.csv_columns`: ``tau1_rig_Nm``, ``budget1_cable_angle_Nm``,
        ``cable2_angle_deg``, ``carriage2_pos_m``…, numbers 1-based); ``form="long"``: one row per sample and series."""
        return frame(*self._columns(), form=form)

    def to_xarray(self):
        """The run as an xarray Dataset over ``time``, ``joint``, ``cable`` (the link number it holds) and ``part``
        (the budget's parts: ``budget_parts``, with ``budget_total`` beside it); units as attributes."""
        return dataset(*self._columns(), attrs={"arm": self.arm.name, "g_m_s2": float(self.g)})

    def _repr_html_(self) -> str:
        return html_rig_summary(summary(self))

def against_target(rr: "RigResult", target_g: float) -> "RigResult":
    """The same run with its budget taken against a target environment of gravity ``target_g`` m/s²
    (the arm on a fixed base there, along the same reference motion) instead of orbit.

    With G_t(q) the arm's gravity torque at g_t (its links only: hooks and unloaders do not exist there),
    τ_target = τ_orbit + G_t(q_ref), and the parts still add up to τ − τ_target:

    - residual gravity: G(q) − Σ Jᵀ·T_s·ẑ − G_t(q), the weight the rig leaves less the target's;
    - remainder: dyn(q) − τ_orbit + G_t(q) − G_t(q_ref), the target torque of the motion actually run less
      that of the reference (tracking);
    - the paper's model: residual gravity G_field(q_ref) − G_t(q_ref), added inertia unchanged.

    The other parts do not depend on the target. ``target_g`` = 0 returns ``rr`` unchanged.
    """
    g_t = target_gravity(target_g)
    if g_t == 0.0:
        return rr
    if not g_t < rr.g:
        raise RigError(f"against_target: target gravity {g_t:g} m/s² is not below the rig's g = {rr.g:g} m/s²; "
                       "expected a lighter target")
    arm = rr.arm
    pk = pack(arm, loads(arm, Ground(g_t)))
    zeros = np.zeros_like(rr.q)
    G_q = rnea(arm, pk, rr.q, zeros, zeros)
    G_ref = rnea(arm, pk, rr.q_ref, zeros, zeros)
    b = rr.budget
    parts = dict(b.parts)
    parts["residual_gravity"] = b.parts["residual_gravity"] - G_q
    parts["remainder"] = b.parts["remainder"] + G_q - G_ref
    total = b.total - G_ref
    model_parts = model_total = None
    mclosure = b.model_closure_error
    if b.model_parts is not None:
        model_parts = dict(b.model_parts)
        model_parts["residual_gravity"] = b.model_parts["residual_gravity"] - G_ref
        model_total = b.model_total - G_ref
        mclosure = float(np.max(np.abs(sum(model_parts.values()) - model_total)))
    budget = Budget(total=total, parts=parts, closure_error=float(np.max(np.abs(sum(parts.values()) - total))),
                    model_total=model_total, model_parts=model_parts, model_closure_error=mclosure)
    return replace(rr, budget=budget, target_g=g_t, tau_target=rr.tau_orbit + G_ref)


class _Model:
    """Everything the right-hand side needs, precomputed once per run: the geometry and the dynamics models."""

    def __init__(self, arm: Arm, rig: Rig, g: float, q0, controller_loads=None):
        self.geo = RigGeometry(arm, rig, q0)
        self.arm, self.rig, self.g = arm, rig, g
        n = arm.n
        sus = rig.suspensions
        self.links = [s.link for s in sus]
        self.Ts = np.array([s.unloader.static_force(g) for s in sus])
        self.Mr = np.array([s.unloader.reflected_mass for s in sus])
        hooks = [0.0] * n
        pts: list = [None] * n
        for s, p in zip(sus, self.geo.points):
            hooks[s.link] = s.hook_mass
            pts[s.link] = tuple(p)
        self.hook_field = Offload(added_mass=tuple(hooks), unloading_error=0.0, g=g,
                                  suspended=tuple(self.links), points=tuple(pts))
        self.plant = pack(arm, loads(arm, self.hook_field))  # arm + comoving hooks; its lift is never used
        self.bare = pack(arm, loads(arm, Orbit()))
        if controller_loads is None:  # the ideal rig: the rig's own field (hooks, reflected masses, static tensions)
            controller_loads = loads(arm, rig.field(arm, g))
        self.ctrl = pack(arm, controller_loads)
        self.field_model = pack(arm, loads(arm, rig.field(arm, g)))  # the paper's model of this rig


def _dynamics(model: _Model, ref, kp, kd, t, y, cmd):
    """Everything at one instant: q̈, the rig's accelerations, torques, cable quantities."""
    arm, rig = model.arm, model.rig
    n, m = arm.n, len(model.links)
    q, qd = y[:n], y[n:2 * n]
    psi, psid = y[2 * n], y[2 * n + 1]
    r, rd = y[2 * n + 2:2 * n + 2 + m], y[2 * n + 2 + m:]
    geo = model.geo
    P, V, Abias, J = geo.points_kin(q, qd)
    if cmd is None:  # continuous measurement: the true posture, whose points are at hand
        cmd = geo.commands(q, points=P)
    psi_cmd, r_cmd = cmd
    psidd = float(servo_acceleration(rig.rotation, psi, psid, psi_cmd))
    rdd = servo_acceleration(rig.linear, r, rd, r_cmd)
    if rig.ideal:
        C = np.zeros((m, 3, n))
        C[:, :2, :] = J[:, :2, :]
        c = np.column_stack([P[:, :2], np.full(m, geo.top)])
        cd = np.column_stack([V[:, :2], np.zeros(m)])
        cdd0 = np.column_stack([Abias[:, :2], np.zeros(m)])
    else:
        C = np.zeros((m, 3, n))
        c, cd, cdd0 = geo.carriages(psi, psid, psidd, r, rd, rdd)
    d = c - P
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    dd = cd - V
    Ld = np.einsum("ij,ij->i", u, dd)
    vperp2 = np.einsum("ij,ij->i", dd, dd) - Ld**2
    T0 = model.Ts + model.Mr * (np.einsum("ij,ij->i", u, cdd0 - Abias) + vperp2 / L)
    # J^T u and u^T (C - J) per cable
    Ju = np.einsum("kin,ki->kn", J, u)  # (m, n)
    uCJ = np.einsum("ki,kin->kn", u, C - J)  # (m, n)

    qr, qdr, qddr = ref(t)
    e, ed = qr - q, qdr - qd
    v_cmd = qddr + kd * ed + kp * e
    tau = rnea_mass_matrix(arm, model.ctrl, q) @ v_cmd + rnea(arm, model.ctrl, q, qd, np.zeros(n))
    tau_f = friction_torque(arm, qd)
    Mp = rnea_mass_matrix(arm, model.plant, q)
    hp = rnea(arm, model.plant, q, qd, np.zeros(n), lift=False)
    Meff = Mp - np.einsum("k,kn,kj->nj", model.Mr, Ju, uCJ)
    rhs = tau - tau_f - hp + Ju.T @ T0
    qdd = np.linalg.solve(Meff, rhs)
    T = T0 + model.Mr * (uCJ @ qdd)
    return dict(q=q, qd=qd, qdd=qdd, psidd=psidd, rdd=rdd, psi_cmd=psi_cmd, r_cmd=r_cmd, tau=tau, tau_f=tau_f,
                T=T, u=u, L=L, J=J, c=c, P=P, Ju=Ju)


def simulate_rig(arm: Arm, rig: Rig, trajectory, t, *, g: float, kp=400.0, kd=40.0,
                 controller_loads=None, rtol: float = 1e-10, atol: float = 1e-10) -> RigResult:
    """Run ``arm`` on ``rig`` along ``trajectory`` (computed torque + PD), sampled at times t.

    Parameters
    ----------
    trajectory : a :mod:`zerog.trajectory` profile, the reference motion
    t : (K,) output times, s (the run spans t[0]..t[-1])
    g : gravity, m/s² (no default: pass the scenario field's g, or ``zerog.fields.G_STANDARD``)
    kp, kd : PD gains of the joint controller, 1/s² and 1/s (scalars or (n,))
    controller_loads : the joint controller's model (a :class:`zerog.fields.Loads`);
        default: the ideal rig, ``loads(arm, rig.field(arm, g))`` (see the module docstring).
    rtol, atol : DOP853's tolerances. The default 1e-10 is within 8.9e-9 of each joint's peak torque of
        a run at 1e-12 on the shipped paper-rig and within 7.6e-7 on fast 2 s rigs whose servos reach
        their speed limits (the kink, where DOP853 loses its order); the MuJoCo cross-check's tolerance is
        stated against the run at 1e-12 (:mod:`zerog.crosscheck.mujoco_rig`).

    Returns
    -------
    RigResult, with its error budget.
    """
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise RigError("t: expected at least two strictly increasing output times in s")
    q0, qd0, _ = trajectory(t[0])
    q0 = as_joint_array(arm, q0, "q0")
    model = _Model(arm, rig, g, q0, controller_loads)
    n, m = arm.n, len(model.links)
    kp = np.broadcast_to(np.asarray(kp, dtype=float), (n,))
    kd = np.broadcast_to(np.asarray(kd, dtype=float), (n,))
    psi0, r0 = model.geo.commands(q0)
    y0 = np.concatenate([q0, qd0, [psi0, 0.0], r0, np.zeros(m)])

    def rhs(tt, y, cmd, ref):
        out = _dynamics(model, ref, kp, kd, tt, y, cmd)
        return np.concatenate([y[n:2 * n], out["qdd"], [y[2 * n + 1], out["psidd"]], y[2 * n + 2 + m:], out["rdd"]])

    meas = rig.measurement
    ys = np.empty((t.size, y0.size))
    cmds: list = [None] * t.size
    sampled = meas.rate_hz is not None and not rig.ideal
    if sampled:
        instants, noise = measurement_schedule(rig, n, t[0], t[-1])
    else:
        instants, noise = np.array([t[0]]), np.zeros((1, n))
    # the run in pieces: a new piece at each sample instant (a new held command) and at each breakpoint of the
    # reference motion (motion_breakpoints), so that no step straddles a discontinuity of either
    bps = motion_breakpoints(trajectory, t[0], t[-1])
    if bps.size and sampled:  # a breakpoint within 1e-9 s of a sample instant is that instant
        bps = bps[np.min(np.abs(bps[:, None] - instants[None, :]), axis=1) > 1e-9]
    edges = np.unique(np.concatenate([instants, bps, [t[-1]]]))
    edges = edges[np.append(True, np.diff(edges) > 1e-12)]
    edges[-1] = t[-1]
    starts = np.searchsorted(edges, instants)  # the piece each sample instant opens
    history: list = []  # (ta, tb, dense solution) of the last pieces

    def q_at(tq):
        """q at an earlier instant, from the dense output of the piece that holds it (DOP853's 7th order)."""
        if tq <= t[0]:
            return y0[:n]
        for ta, tb, dense in reversed(history):
            if ta <= tq <= tb:
                return dense(tq)[:n]
        return history[-1][2](history[-1][1])[:n]

    y = y0
    cmd = None
    sample = 0
    npieces = edges.size - 1
    for i in range(npieces):
        ta, tb = edges[i], edges[i + 1]
        if sampled and sample < instants.size and starts[sample] == i:
            q_meas = q_at(ta - meas.latency_s) + noise[sample]
            cmd = model.geo.commands(q_meas)
            sample += 1
        last = i == npieces - 1
        sel = np.flatnonzero((t >= ta) & ((t < tb) | last))
        t_out = np.append(t[sel], tb) if sel.size == 0 or t[sel][-1] < tb else t[sel]
        sol = solve_ivp(rhs, (ta, tb), y, method="DOP853", t_eval=t_out, rtol=rtol, atol=atol,
                        args=(cmd, _inside(trajectory, ta, tb)), first_step=(tb - ta) if sampled else None,
                        dense_output=sampled)
        if not sol.success:
            raise RigError(f"the coupled rig simulation failed at t = {sol.t[-1]:.6g} s: {sol.message}")
        if sel.size:
            ys[sel] = sol.y.T[: sel.size]
            for k in sel:
                cmds[k] = cmd
        y = sol.y[:, -1].copy()
        if sampled:
            history.append((ta, tb, sol.sol))
            if len(history) > 256:
                history.pop(0)

    # everything at the output samples, from the same function the integrator used
    K = t.size
    rec = [_dynamics(model, trajectory, kp, kd, t[k], ys[k], cmds[k]) for k in range(K)]
    q, qd = ys[:, :n], ys[:, n:2 * n]
    qdd = np.array([x["qdd"] for x in rec])
    tau = np.array([x["tau"] for x in rec])
    T = np.array([x["T"] for x in rec])
    u = np.array([x["u"] for x in rec])  # (K, m, 3)
    Ju = np.array([x["Ju"] for x in rec])  # (K, m, n)
    J = np.array([x["J"] for x in rec])  # (K, m, 3, n)
    c = np.array([x["c"] for x in rec])
    P = np.array([x["P"] for x in rec])
    L = np.array([x["L"] for x in rec])
    q_ref, qd_ref, qdd_ref = trajectory(t)
    tau_orbit = rnea(arm, model.bare, q_ref, qd_ref, qdd_ref)

    # budget
    G_plant = rnea(arm, model.plant, q, np.zeros_like(q), np.zeros_like(q), lift=False)
    dyn_plant = rnea(arm, model.plant, q, qd, qdd, gravity=False, lift=False)
    dyn_bare = rnea(arm, model.bare, q, qd, qdd)
    Jz = J[:, :, 2, :]  # (K, m, n)
    residual = G_plant - np.einsum("km,kmn->kn", np.broadcast_to(model.Ts, (K, m)), Jz)
    added = dyn_plant - dyn_bare - np.einsum("km,kmn->kn", T - model.Ts, Ju)
    cable = -np.einsum("m,kmn->kn", model.Ts, Ju - Jz)
    friction = np.array([x["tau_f"] for x in rec])
    remainder = dyn_bare - tau_orbit
    parts = dict(residual_gravity=residual, added_inertia=added, cable_angle=cable, friction=friction,
                 remainder=remainder)
    total = tau - tau_orbit
    closure = float(np.max(np.abs(sum(parts.values()) - total)))
    tau_model = rnea(arm, model.field_model, q_ref, qd_ref, qdd_ref)
    zeros = np.zeros_like(q)
    g_model = rnea(arm, model.field_model, q_ref, zeros, zeros)
    model_parts = dict(residual_gravity=g_model, added_inertia=tau_model - g_model - tau_orbit, cable_angle=zeros,
                       friction=zeros.copy(), remainder=zeros.copy())
    model_total = tau_model - tau_orbit
    budget = Budget(total=total, parts=parts, closure_error=closure, model_total=model_total, model_parts=model_parts,
                    model_closure_error=float(np.max(np.abs(sum(model_parts.values()) - model_total))))

    horiz = np.linalg.norm(c[:, :, :2] - P[:, :, :2], axis=-1)
    angle = np.arccos(np.clip(u[:, :, 2], -1.0, 1.0))
    hforce = T * np.linalg.norm(u[:, :, :2], axis=-1)
    boom = ys[:, 2 * n]
    return RigResult(
        t=t, q=q, qd=qd, qdd=qdd, q_ref=q_ref, tau=tau, tau_orbit=tau_orbit, tau_model=tau_model,
        boom=boom, boom_cmd=np.array([x["psi_cmd"] for x in rec]), boom_rate=ys[:, 2 * n + 1],
        boom_acc=np.array([x["psidd"] for x in rec]),
        carriage=ys[:, 2 * n + 2:2 * n + 2 + m], carriage_cmd=np.array([x["r_cmd"] for x in rec]),
        carriage_rate=ys[:, 2 * n + 2 + m:], carriage_acc=np.array([x["rdd"] for x in rec]),
        tension=T, cable_angle=angle, offset=horiz, cable_length=L, horizontal_force=hforce,
        budget=budget, arm=arm, rig=rig, g=g,
    )
