"""Profiles from a start state: :class:`UniformAcceleration` (the seed paper's motion), :class:`Trapezoidal`,
:class:`MinimumJerk`."""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import numpy as np
from .base import Trajectory, _ACC, _POS, _VEL, _frozen, _joint_vector, _per_joint, _scalar


# ---------------------------------------------------------------------------
# profiles
# ---------------------------------------------------------------------------


class FromStart(Trajectory):
    """Shared by the profiles set by a start posture ``q0`` (n,), a start time ``t0`` and a ``duration``."""

    @property
    def n(self) -> int:
        return self.q0.size

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration


@dataclass(frozen=True, eq=False)
class UniformAcceleration(FromStart):
    """Every joint at constant acceleration: the seed paper's motion.

    With τ = t − t0 ≥ 0::

        q(t)   = q0 + q̇0·τ + ½·q̈·τ²
        q̇(t)   = q̇0 + q̈·τ
        q̈(t)   = q̈

    The formula holds for every t ≥ t0 (there is no natural end; ``t_end =
    t0 + duration`` is the span a caller means to use). Before t0 the arm
    rests at q0 with q̇ = q̈ = 0.

    Parameters
    ----------
    q0 : (n,) array, rad or m
    qdd : (n,) array, rad/s² or m/s²
    qd0 : number or (n,) array, rad/s or m/s
        Velocity at t0 (default 0: from rest).
    duration : float, s, > 0 (keyword-only)
    t0 : float, s (keyword-only)

    >>> import numpy as np
    >>> paper = UniformAcceleration(np.zeros(3), np.radians([0.5, -0.5, 1.0]), duration=20.0)
    >>> q, qd, qdd = paper(20.0)
    >>> np.degrees(q).round(9).tolist(), q.shape, paper(np.zeros((4, 5)))[0].shape
    ([100.0, -100.0, 200.0], (3,), (4, 5, 3))
    """

    q0: np.ndarray
    qdd: np.ndarray
    qd0: np.ndarray = 0.0
    _: KW_ONLY
    duration: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        cls = "UniformAcceleration"
        q0 = _joint_vector(self.q0, cls, "q0", _POS)
        n = q0.size
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("q0", _frozen(q0))
        set_("qdd", _frozen(_joint_vector(self.qdd, cls, "qdd", _ACC, n, like="q0")))
        set_("qd0", _frozen(_per_joint(self.qd0, cls, "qd0", _VEL, n)))
        set_("duration", _scalar(self.duration, cls, "duration", "s", positive=True))
        set_("t0", _scalar(self.t0, cls, "t0", "s"))


    def _evaluate(self, t):
        tau = t - self.t0
        before = tau < 0
        tau = np.where(before, 0.0, tau)[:, None]
        q = self.q0 + self.qd0 * tau + 0.5 * self.qdd * tau**2
        qd = self.qd0 + self.qdd * tau
        qdd = np.broadcast_to(self.qdd, q.shape).copy()
        qd[before] = 0.0
        qdd[before] = 0.0
        return q, qd, qdd

    def _span(self, t):  # pragma: no cover - _evaluate covers every t
        return self._evaluate(t)


@dataclass(frozen=True, eq=False)
class Trapezoidal(FromStart):
    """Rest to rest, trapezoidal velocity per joint, all joints finishing together.

    One joint alone, distance D = |q1 − q0|, limits v_max, a_max: it
    accelerates at a_max for t_b, cruises at v, decelerates at a_max for t_b::

        D ≥ v_max²/a_max:  v = v_max,          t_b = v/a_max,  T = D/v + t_b
        D < v_max²/a_max:  v = √(a_max·D),     t_b = v/a_max,  T = 2·t_b   (triangular)

    Synchronisation rule: the slowest joint sets the duration T = max_j T_j.
    Every other joint keeps its full acceleration a_max,j and lowers its
    cruise velocity to the one that covers D_j in exactly T, the smaller root
    of v²/a − v·T + D = 0::

        v_j = 2·D_j / (T + √(T² − 4·D_j/a_max,j))   (≤ v_max,j since T ≥ T_j)

    so every joint respects both of its limits, starts at t0 and arrives at
    t0 + T (its blend time t_b,j = v_j/a_max,j differs from joint to joint;
    the motion is not a straight line in joint space). A joint with D = 0
    stays put. Then, with τ = t − t0 and σ = sign(q1 − q0)::

        τ < t_b:              q = q0 + σ·½·a·τ²,                 q̇ = σ·a·τ,      q̈ = σ·a
        t_b ≤ τ < T − t_b:    q = q0 + σ·(½·a·t_b² + v·(τ − t_b)), q̇ = σ·v,        q̈ = 0
        T − t_b ≤ τ ≤ T:      q = q1 − σ·½·a·(T − τ)²,           q̇ = σ·a·(T − τ), q̈ = −σ·a

    Parameters
    ----------
    q0, q1 : (n,) arrays, rad or m
    v_max : number or (n,) array, rad/s or m/s, > 0
    a_max : number or (n,) array, rad/s² or m/s², > 0
    t0 : float, s

    Attributes (computed)
    ---------------------
    duration : float, s — T (0 if no joint moves)
    cruise_velocity : (n,) — v_j ≥ 0, rad/s or m/s
    acceleration : (n,) — a_j ≥ 0 used in the blends (0 for a joint that stays put)
    blend_time : (n,) — t_b,j, s

    >>> tr = Trapezoidal(q0=[0.0, 0.0], q1=[2.0, -1.0], v_max=1.0, a_max=2.0)
    >>> tr.duration, tr.cruise_velocity.round(6).tolist(), tr.blend_time.round(6).tolist()
    (2.5, [1.0, 0.438447], [0.5, 0.219224])
    >>> tr(tr.t_end)[0].tolist()
    [2.0, -1.0]
    """

    q0: np.ndarray
    q1: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    t0: float = 0.0
    duration: float = field(init=False, repr=False)
    cruise_velocity: np.ndarray = field(init=False, repr=False)
    acceleration: np.ndarray = field(init=False, repr=False)
    blend_time: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cls = "Trapezoidal"
        q0 = _joint_vector(self.q0, cls, "q0", _POS)
        n = q0.size
        q1 = _joint_vector(self.q1, cls, "q1", _POS, n, like="q0")
        vmax = _per_joint(self.v_max, cls, "v_max", _VEL, n, positive=True)
        amax = _per_joint(self.a_max, cls, "a_max", _ACC, n, positive=True)
        t0 = _scalar(self.t0, cls, "t0", "s")

        D = np.abs(q1 - q0)
        moving = D > 0
        # each joint alone
        full = D >= vmax**2 / amax
        tb_alone = np.where(full, vmax / amax, np.sqrt(D / amax))
        T_alone = np.where(full, D / vmax + vmax / amax, 2.0 * tb_alone)
        T = float(np.max(np.where(moving, T_alone, 0.0)))
        # synchronised: keep a_max, lower the cruise velocity (stable form of the smaller root)
        if T > 0:
            disc = np.sqrt(np.maximum(T**2 - 4.0 * D / amax, 0.0))
            v = np.minimum(2.0 * D / (T + disc), vmax)
        else:
            v = np.zeros(n)
        a = np.where(moving, amax, 0.0)
        tb = np.where(moving, np.minimum(v / amax, 0.5 * T), 0.0)

        set_ = lambda k, x: object.__setattr__(self, k, x)  # noqa: E731
        set_("q0", _frozen(q0))
        set_("q1", _frozen(q1))
        set_("v_max", _frozen(vmax))
        set_("a_max", _frozen(amax))
        set_("t0", t0)
        set_("duration", T)
        set_("cruise_velocity", _frozen(v))
        set_("acceleration", _frozen(a))
        set_("blend_time", _frozen(tb))


    def _span(self, t):
        T = self.duration
        tau = (t - self.t0)[:, None]
        a, v, tb = self.acceleration, self.cruise_velocity, self.blend_time
        sgn = np.sign(self.q1 - self.q0)
        acc = tau < tb
        dec = ~acc & (tau >= T - tb)
        rem = T - tau
        q = np.where(acc, self.q0 + sgn * 0.5 * a * tau**2,
                     np.where(dec, self.q1 - sgn * 0.5 * a * rem**2,
                              self.q0 + sgn * (0.5 * a * tb**2 + v * (tau - tb))))
        qd = sgn * np.where(acc, a * tau, np.where(dec, a * rem, v))
        qdd = sgn * np.where(acc, a, np.where(dec, -a, 0.0))
        return q, qd, qdd


@dataclass(frozen=True, eq=False)
class MinimumJerk(FromStart):
    """Minimum-jerk point-to-point motion (Flash & Hogan 1985), rest to rest.

    With T = ``duration``, s = (t − t0)/T ∈ [0, 1] and Δ = q1 − q0::

        q(t) = q0 + Δ·(10s³ − 15s⁴ + 6s⁵)
        q̇(t) = Δ·(30s² − 60s³ + 30s⁴)/T
        q̈(t) = Δ·(60s − 180s² + 120s³)/T²

    q̇ and q̈ vanish at both ends; the peak velocity 1.875·Δ/T is at s = ½.

    Parameters
    ----------
    q0, q1 : (n,) arrays, rad or m
    duration : float, s, > 0
    t0 : float, s

    >>> mj = MinimumJerk(q0=[0.0, 1.0], q1=[1.0, 0.0], duration=2.0)
    >>> q, qd, qdd = mj(1.0)                  # half way: q halfway, peak speed, no acceleration
    >>> q.tolist(), qd.tolist(), float(abs(qdd).max())
    ([0.5, 0.5], [0.9375, -0.9375], 0.0)
    """

    q0: np.ndarray
    q1: np.ndarray
    duration: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        cls = "MinimumJerk"
        q0 = _joint_vector(self.q0, cls, "q0", _POS)
        object.__setattr__(self, "q0", _frozen(q0))
        object.__setattr__(self, "q1", _frozen(_joint_vector(self.q1, cls, "q1", _POS, q0.size, like="q0")))
        object.__setattr__(self, "duration", _scalar(self.duration, cls, "duration", "s", positive=True))
        object.__setattr__(self, "t0", _scalar(self.t0, cls, "t0", "s"))


    def _span(self, t):
        T = self.duration
        s = ((t - self.t0) / T)[:, None]
        d = self.q1 - self.q0
        q = self.q0 + d * (s**3 * (10.0 + s * (-15.0 + 6.0 * s)))
        qd = d * (s**2 * (30.0 + s * (-60.0 + 30.0 * s))) / T
        qdd = d * (s * (60.0 + s * (-180.0 + 120.0 * s))) / T**2
        return q, qd, qdd
