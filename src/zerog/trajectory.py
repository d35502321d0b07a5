"""Joint-space motion profiles: q(t), q̇(t), q̈(t) for every joint of an arm.

Every profile is a frozen dataclass, checked when it is built, and shares the
interface of :class:`Trajectory`:

- ``n`` — number of joints; ``t0``, ``t_end`` — the profile's natural span, s.
- ``traj(t) -> (q, qd, qdd)`` — each of shape ``np.shape(t) + (n,)`` (a scalar
  ``t`` gives ``(n,)``), evaluated for any array of times at once: the work
  loops over joints, segments or polynomial coefficients, never over samples.
- ``traj.check_limits(arm, t)`` — raises :class:`~zerog.errors.JointLimitError`
  at the first time a joint leaves ``arm.qlim``.

Profiles:

- :class:`UniformAcceleration` — q = q0 + q̇0·τ + ½·q̈·τ² (the seed paper's
  motion, q̈ = (0.5, −0.5, 1) °/s²).
- :class:`Trapezoidal` — rest to rest, per-joint trapezoidal (or triangular)
  velocity, all joints synchronised to finish together.
- :class:`Cubic` — clamped cubic spline through waypoints (C²).
- :class:`Quintic` — piecewise quintic through waypoints with given or
  heuristic velocities and accelerations (C²).
- :class:`MinimumJerk` — q0 + (q1 − q0)(10s³ − 15s⁴ + 6s⁵) (Flash & Hogan 1985).
- :class:`Table` — a tabulated motion (rows of t, q and optionally q̇, q̈):
  a not-a-knot cubic spline through q, or the piecewise quintic meeting q, q̇
  and q̈ at every row.

Conventions (SI units throughout):

- Joint values are rad (revolute) or m (prismatic), velocities rad/s or m/s,
  accelerations rad/s² or m/s², times s. Joint vectors are ``(n,)`` arrays;
  waypoints are ``(K, n)`` arrays with one row per time.
- Outside ``[t0, t_end]`` a profile holds still: before ``t0`` it rests at its
  start position, after ``t_end`` at its end position, with q̇ = q̈ = 0.
  (For :class:`Cubic` and :class:`Quintic` given non-zero end velocities or
  accelerations, this makes q̇ or q̈ jump at the ends of the span.)
  :class:`UniformAcceleration` has no natural end: it follows its formula for
  every t ≥ t0, and its ``t_end`` is only the ``duration`` it was given.
- At a breakpoint where q̈ jumps (a trapezoid's blend ends, a spline's knots in
  q⃛), the value returned is that of the segment that starts there; at
  ``t_end`` itself, that of the last segment.

Only numpy is imported at module level: the clamped spline is solved here
(tridiagonal system, Thomas algorithm); :class:`Table` builds its not-a-knot
spline with scipy, imported when one is built.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import KW_ONLY, dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .arm import Arm
from .errors import JointLimitError, TrajectoryError
from .validate import bounded, is_number, number, numbers, show

__all__ = ["Trajectory", "UniformAcceleration", "Trapezoidal", "Cubic", "Quintic", "MinimumJerk", "Table"]

_POS = "rad or m"
_VEL = "rad/s or m/s"
_ACC = "rad/s² or m/s²"

#: Width (s) to which :meth:`Trajectory.check_limits` narrows a limit crossing.
CROSSING_TOL = 1e-9


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------


def _numbers(value, cls: str, fname: str, unit: str) -> np.ndarray:
    """``value`` as a new float array of finite real numbers (any shape), or a TrajectoryError."""
    return numbers(value, f"{cls} {fname}", error=TrajectoryError, unit=unit)


def _scalar(value, cls: str, fname: str, unit: str, *, positive: bool = False) -> float:
    if not (isinstance(value, bool) or is_number(value)):
        arr = _numbers(value, cls, fname, unit)
        if arr.ndim != 0:
            raise TrajectoryError(f"{cls} {fname} has shape {arr.shape}; expected a single number in {unit}")
        value = float(arr)
    return number(value, f"{cls} {fname}", error=TrajectoryError, unit=unit, lo=0 if positive else None, lo_open=True)


def _joint_vector(value, cls: str, fname: str, unit: str, n: int | None = None, *, like: str = "") -> np.ndarray:
    """An (n,) vector (n ≥ 1; n fixed when given)."""
    arr = _numbers(value, cls, fname, unit)
    if arr.ndim != 1 or arr.size == 0 or (n is not None and arr.shape != (n,)):
        want = f"({n},), the shape of {like}" if n is not None else "(n,) with n ≥ 1"
        raise TrajectoryError(f"{cls} {fname} has shape {arr.shape}; expected {want} (one value per joint, in {unit})")
    return arr


def _per_joint(value, cls: str, fname: str, unit: str, n: int, *, positive: bool = False) -> np.ndarray:
    """A scalar or (n,) vector, broadcast to (n,)."""
    arr = _numbers(value, cls, fname, unit)
    if arr.shape not in ((), (n,)):
        raise TrajectoryError(
            f"{cls} {fname} has shape {arr.shape}; expected a single number or ({n},) (one per joint, in {unit})"
        )
    if positive:
        bounded(arr, f"{cls} {fname}", error=TrajectoryError, unit=unit, lo=0, lo_open=True)
    return np.broadcast_to(arr, (n,)).copy()


def _times_and_waypoints(times, waypoints, cls: str) -> tuple[np.ndarray, np.ndarray]:
    t = _numbers(times, cls, "times", "s")
    if t.ndim != 1 or t.size < 2:
        raise TrajectoryError(f"{cls} times has shape {t.shape}; expected (K,) with K ≥ 2 times in s")
    if not np.all(np.diff(t) > 0):
        raise TrajectoryError(f"{cls} times = {show(t)} s are not increasing; expected strictly increasing times")
    w = _numbers(waypoints, cls, "waypoints", _POS)
    K = t.size
    if w.ndim != 2 or w.shape[0] != K or w.shape[1] == 0:
        raise TrajectoryError(
            f"{cls} waypoints has shape {w.shape}; expected ({K}, n): one row of n ≥ 1 joint values ({_POS}) "
            f"for each of the {K} times"
        )
    return t, w


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=float)
    arr.setflags(write=False)
    return arr


def _as_times(t, cls: str) -> np.ndarray:
    """Evaluation times as a float array of any shape (finite), or a TrajectoryError."""
    return _numbers(t, cls, "t", "s")


# ---------------------------------------------------------------------------
# the common interface
# ---------------------------------------------------------------------------


class Trajectory(ABC):
    """The interface every motion profile shares.

    Attributes (provided by each profile)
    -------------------------------------
    n : int
        Number of joints.
    t0, t_end : float
        The profile's natural span, s.

    Calling a profile, ``q, qd, qdd = traj(t)``, evaluates it at times ``t``
    (s; a number or an array of any shape) and returns three arrays of shape
    ``np.shape(t) + (n,)``: joint values (rad or m), velocities (rad/s or m/s)
    and accelerations (rad/s² or m/s²). Outside ``[t0, t_end]`` a profile that
    ends at rest holds its start (before ``t0``) or end (after ``t_end``)
    position with zero velocity and acceleration.

    >>> import numpy as np, zerog
    >>> paper = UniformAcceleration(np.zeros(3), np.radians([0.5, -0.5, 1.0]), duration=20.0)
    >>> q, qd, qdd = paper(np.linspace(0.0, 20.0, 201))
    >>> q.shape
    (201, 3)
    >>> paper.check_limits(zerog.paper_arm(), np.linspace(0.0, 20.0, 201))
    Traceback (most recent call last):
    ...
    zerog.errors.JointLimitError: joint 3 ('arm 2') leaves its limits at t = 18.9737 s: q = 180.5° > upper limit 180° at the next sample, t = 19 s
    """

    n: int
    t0: float
    t_end: float

    # -- evaluation ---------------------------------------------------------
    def __call__(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tt = _as_times(t, type(self).__name__)
        q, qd, qdd = self._evaluate(tt.reshape(-1))
        shape = tt.shape + (self.n,)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(m,) times → three (m, n) arrays. Default: the span formula, held outside the span."""
        tc = np.clip(t, self.t0, self.t_end)
        q, qd, qdd = self._span(tc)
        outside = (t < self.t0) | (t > self.t_end)
        qd[outside] = 0.0
        qdd[outside] = 0.0
        return q, qd, qdd

    @abstractmethod
    def _span(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(m,) times inside [t0, t_end] → three new (m, n) arrays."""

    # -- joint limits --------------------------------------------------------
    def check_limits(self, arm: Arm, t: ArrayLike | None = None) -> None:
        """Raise :class:`~zerog.errors.JointLimitError` at the first time a joint leaves ``arm.qlim``.

        The motion is sampled at the times ``t`` (s, any shape; sorted here;
        default: 1001 times evenly over ``[t0, t_end]``). A joint is outside
        when q < lower or q > upper limit (sitting exactly on a limit is
        allowed). The first sample with a joint outside is found; the crossing
        between it and the sample before (where every joint is inside) is then
        narrowed by bisection to ``CROSSING_TOL`` = 1e-9 s, and the earliest
        crossing among the joints outside at that sample is reported. An
        excursion that leaves and re-enters between two samples is not seen:
        sample finely enough for the motion.

        Parameters
        ----------
        arm : Arm
            Must have ``arm.n == self.n`` joints (TrajectoryError otherwise).
        t : array, s, optional

        Raises
        ------
        JointLimitError
            ``.joint`` (0-based), ``.time`` (the crossing time, s) and
            ``.value`` (q there, rad or m). The message names the joint by its
            1-based number and link name, gives the time, the value at the
            first sample outside (degrees for revolute joints, m for
            prismatic) and the limit.
        """
        cls = type(self).__name__
        if not isinstance(arm, Arm):
            raise TrajectoryError(f"{cls}.check_limits arm = {arm!r}; expected a zerog.Arm")
        if arm.n != self.n:
            who = f"arm {arm.name!r}" if arm.name else "the arm"
            raise TrajectoryError(
                f"{cls} has n = {self.n} joints but {who} has {arm.n}; expected a trajectory with one value per joint of the arm"
            )
        if t is None:
            ts = np.linspace(self.t0, self.t_end, 1001) if self.t_end > self.t0 else np.array([self.t0])
        else:
            ts = np.unique(_as_times(t, f"{cls}.check_limits"))  # sorted, flat
            if ts.size == 0:
                raise TrajectoryError(f"{cls}.check_limits t is empty; expected at least one time in s")
        lim = arm.qlim
        lo, hi = lim[:, 0], lim[:, 1]
        q = self._evaluate(ts)[0]
        out = (q < lo) | (q > hi)
        rows = np.flatnonzero(out.any(axis=1))
        if rows.size == 0:
            return
        i = int(rows[0])
        joints = np.flatnonzero(out[i])
        if i == 0:
            j = int(joints[0])
            t_hit, v_hit = float(ts[0]), float(q[0, j])
            raise JointLimitError(
                _limit_message(arm, j, t_hit, None, q[0, j], lim[j], first=True), joint=j, time=t_hit, value=v_hit
            )
        # bisection on every joint outside at sample i, all at once
        a = np.full(joints.size, ts[i - 1])
        b = np.full(joints.size, ts[i])
        for _ in range(200):
            if np.all(b - a <= CROSSING_TOL):
                break
            m = 0.5 * (a + b)
            if np.all((m <= a) | (m >= b)):  # float resolution reached
                break
            qm = self._evaluate(m)[0][np.arange(joints.size), joints]
            o = (qm < lo[joints]) | (qm > hi[joints])
            b = np.where(o, m, b)
            a = np.where(o, a, m)
        k = int(np.argmin(b))
        j = int(joints[k])
        t_hit = float(b[k])
        v_hit = float(self._evaluate(np.array([t_hit]))[0][0, j])
        raise JointLimitError(
            _limit_message(arm, j, t_hit, float(ts[i]), q[i, j], lim[j], first=False), joint=j, time=t_hit, value=v_hit
        )


def _limit_message(arm: Arm, j: int, t_hit: float, t_sample: float | None, q_sample: float, lim, *, first: bool) -> str:
    link = arm.links[j]
    if link.revolute:
        show = lambda x: f"{math.degrees(x):.6g}°"  # noqa: E731
    else:
        show = lambda x: f"{x:.6g} m"  # noqa: E731
    if q_sample > lim[1]:
        rel = f"q = {show(q_sample)} > upper limit {show(lim[1])}"
    else:
        rel = f"q = {show(q_sample)} < lower limit {show(lim[0])}"
    who = f"joint {j + 1} ({link.name!r})"
    if first:
        return f"{who} is outside its limits at the first sample, t = {t_hit:.6g} s: {rel}"
    return f"{who} leaves its limits at t = {t_hit:.6g} s: {rel} at the next sample, t = {t_sample:.6g} s"


# ---------------------------------------------------------------------------
# piecewise polynomials (shared by Cubic and Quintic)
# ---------------------------------------------------------------------------


def _derivative_coeffs(c: np.ndarray) -> np.ndarray:
    """Coefficients (lowest order first, axis 1) of the τ-derivative of each segment polynomial."""
    k = np.arange(1, c.shape[1], dtype=float)
    return c[:, 1:, :] * k[None, :, None]


def _horner(c: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Σ_k c[:, k, :]·τ^k for (m, d+1, n) coefficients and (m, 1) τ."""
    out = c[:, -1, :].copy()
    for k in range(c.shape[1] - 2, -1, -1):
        out *= tau
        out += c[:, k, :]
    return out


def _piecewise(times: np.ndarray, c: np.ndarray, c1: np.ndarray, c2: np.ndarray, t: np.ndarray):
    """Evaluate the piecewise polynomial with segment coefficients c (K-1, d+1, n) at t in [times[0], times[-1]]."""
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    tau = (t - times[seg])[:, None]
    return _horner(c[seg], tau), _horner(c1[seg], tau), _horner(c2[seg], tau)


# ---------------------------------------------------------------------------
# profiles
# ---------------------------------------------------------------------------


class _FromStart(Trajectory):
    """Shared by the profiles set by a start posture ``q0`` (n,), a start time ``t0`` and a ``duration``."""

    @property
    def n(self) -> int:
        return self.q0.size

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration


@dataclass(frozen=True, eq=False)
class UniformAcceleration(_FromStart):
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
class Trapezoidal(_FromStart):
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


class _ThroughWaypoints(Trajectory):
    """Shared by the piecewise polynomials: ``times`` (K,), ``waypoints`` (K, n), ``_coeffs``."""

    @property
    def n(self) -> int:
        return self.waypoints.shape[1]

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def t_end(self) -> float:
        return float(self.times[-1])

    def _span(self, t):
        return _piecewise(self.times, *self._coeffs, t)


@dataclass(frozen=True, eq=False)
class Cubic(_ThroughWaypoints):
    """Clamped cubic spline through waypoints, one per joint.

    On segment k, t_k ≤ t ≤ t_(k+1), with h_k = t_(k+1) − t_k, τ = t − t_k,
    δ_k = (q_(k+1) − q_k)/h_k and knot velocities m_k, the cubic Hermite
    polynomial::

        q(t) = q_k + m_k·τ + (3δ_k − 2m_k − m_(k+1))/h_k·τ² + (m_k + m_(k+1) − 2δ_k)/h_k²·τ³

    The interior velocities make q̈ continuous at every interior knot
    (k = 1..K−2)::

        h_k·m_(k−1) + 2(h_(k−1) + h_k)·m_k + h_(k−1)·m_(k+1) = 3(h_k·δ_(k−1) + h_(k−1)·δ_k)

    with m_0 = ``qd_start`` and m_(K−1) = ``qd_end`` (the "clamped" spline;
    the same curve as ``scipy.interpolate.CubicSpline(times, waypoints,
    bc_type=((1, qd_start), (1, qd_end)))``). q, q̇ and q̈ are continuous
    inside [t0, t_end]; q⃛ jumps at the knots. The end accelerations are
    whatever the spline gives (generally ≠ 0), so q̈ jumps to 0 where the
    profile starts and stops holding; use :class:`Quintic` to set them.

    Parameters
    ----------
    times : (K,) array, s, K ≥ 2, strictly increasing
    waypoints : (K, n) array, rad or m
    qd_start, qd_end : number or (n,) array, rad/s or m/s (default 0)

    ``t0 = times[0]``, ``t_end = times[-1]``; ``knot_velocities`` (K, n)
    holds the velocities m_k at the waypoints, rad/s or m/s.

    >>> c = Cubic(times=[0.0, 1.0, 3.0], waypoints=[[0.0, 1.0], [1.0, 0.0], [0.5, 2.0]])
    >>> q, qd, qdd = c([0.0, 1.0, 3.0])
    >>> q.tolist(), qd[[0, 2]].tolist()
    ([[0.0, 1.0], [1.0, 0.0], [0.5, 2.0]], [[0.0, 0.0], [0.0, 0.0]])
    """

    times: np.ndarray
    waypoints: np.ndarray
    qd_start: np.ndarray = 0.0
    qd_end: np.ndarray = 0.0
    knot_velocities: np.ndarray = field(init=False, repr=False)
    _coeffs: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cls = "Cubic"
        t, w = _times_and_waypoints(self.times, self.waypoints, cls)
        n = w.shape[1]
        v0 = _per_joint(self.qd_start, cls, "qd_start", _VEL, n)
        v1 = _per_joint(self.qd_end, cls, "qd_end", _VEL, n)

        h = np.diff(t)[:, None]  # (K-1, 1)
        delta = np.diff(w, axis=0) / h  # (K-1, n)
        m = _clamped_slopes(h[:, 0], delta, v0, v1)
        m0, m1 = m[:-1], m[1:]
        c = np.stack([w[:-1], m0, (3 * delta - 2 * m0 - m1) / h, (m0 + m1 - 2 * delta) / h**2], axis=1)
        c1 = _derivative_coeffs(c)
        c2 = _derivative_coeffs(c1)

        set_ = lambda k, x: object.__setattr__(self, k, x)  # noqa: E731
        set_("times", _frozen(t))
        set_("waypoints", _frozen(w))
        set_("qd_start", _frozen(v0))
        set_("qd_end", _frozen(v1))
        set_("knot_velocities", _frozen(m))
        set_("_coeffs", (_frozen(c), _frozen(c1), _frozen(c2)))



def _clamped_slopes(h: np.ndarray, delta: np.ndarray, v0: np.ndarray, v1: np.ndarray) -> np.ndarray:
    """Knot velocities (K, n) of the clamped cubic spline: Thomas algorithm on the tridiagonal system.

    The system is strictly diagonally dominant (2(h_(k−1) + h_k) > h_k + h_(k−1)),
    so elimination without pivoting is stable.
    """
    K = h.size + 1
    n = delta.shape[1]
    m = np.empty((K, n))
    m[0], m[-1] = v0, v1
    if K == 2:
        return m
    sub = h[1:]  # coefficient of m_(k-1), k = 1..K-2
    diag = 2.0 * (h[:-1] + h[1:])
    sup = h[:-1]  # coefficient of m_(k+1)
    rhs = 3.0 * (h[1:, None] * delta[:-1] + h[:-1, None] * delta[1:])
    rhs[0] -= sub[0] * v0
    rhs[-1] -= sup[-1] * v1
    N = K - 2
    cp = np.empty(N)
    dp = np.empty((N, n))
    cp[0] = sup[0] / diag[0]
    dp[0] = rhs[0] / diag[0]
    for r in range(1, N):  # over knots, at construction; never over samples
        den = diag[r] - sub[r] * cp[r - 1]
        cp[r] = sup[r] / den
        dp[r] = (rhs[r] - sub[r] * dp[r - 1]) / den
    x = np.empty((N, n))
    x[-1] = dp[-1]
    for r in range(N - 2, -1, -1):
        x[r] = dp[r] - cp[r] * x[r + 1]
    m[1:-1] = x
    return m


@dataclass(frozen=True, eq=False)
class Quintic(_ThroughWaypoints):
    """Piecewise quintic through waypoints with a velocity and acceleration at each.

    On segment k, with h = t_(k+1) − t_k, τ = t − t_k and the boundary values
    (p0, v0, a0) at t_k and (p1, v1, a1) at t_(k+1)::

        q(t) = p0 + v0·τ + ½a0·τ² + c3·τ³ + c4·τ⁴ + c5·τ⁵
        Δ  = p1 − p0 − v0·h − ½a0·h²,   Δv = v1 − v0 − a0·h,   Δa = a1 − a0
        c3 = (10Δ − 4Δv·h + ½Δa·h²)/h³
        c4 = (−15Δ + 7Δv·h − Δa·h²)/h⁴
        c5 = (6Δ − 3Δv·h + ½Δa·h²)/h⁵

    Each segment meets the given q, q̇, q̈ at both of its ends, so q, q̇ and q̈
    are continuous inside [t0, t_end] (q⃛ jumps at the waypoints).

    Default rule when ``qd`` / ``qdd`` are not given: zero velocity and
    acceleration at the first and last waypoint; at an interior waypoint k,
    with the segment slopes s_(k−1) = (q_k − q_(k−1))/h_(k−1) and
    s_k = (q_(k+1) − q_k)/h_k (the finite-difference heuristic, as in
    Siciliano et al., *Robotics*, 2009, §4.2.1)::

        q̇_k = ½(s_(k−1) + s_k)  if s_(k−1) and s_k have the same sign, else 0
        q̈_k = 2(s_k − s_(k−1)) / (h_(k−1) + h_k)

    (a joint stops at a waypoint where it turns back; the acceleration is the
    central second difference, exact for a parabola).

    Parameters
    ----------
    times : (K,) array, s, K ≥ 2, strictly increasing
    waypoints : (K, n) array, rad or m
    qd : (K, n) array, rad/s or m/s, optional
    qdd : (K, n) array, rad/s² or m/s², optional

    ``t0 = times[0]``, ``t_end = times[-1]``; the fields ``qd`` and ``qdd``
    hold the velocities and accelerations used (given or by the rule).

    >>> qt = Quintic(times=[0.0, 1.0, 2.0], waypoints=[[0.0], [1.0], [3.0]])
    >>> qt.qd.tolist(), qt.qdd.tolist()
    ([[0.0], [1.5], [0.0]], [[0.0], [1.0], [0.0]])
    >>> [a.tolist() for a in qt(1.0)]
    [[1.0], [1.5], [1.0]]
    """

    times: np.ndarray
    waypoints: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    _coeffs: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cls = "Quintic"
        t, w = _times_and_waypoints(self.times, self.waypoints, cls)
        K, n = w.shape
        h = np.diff(t)[:, None]
        s = np.diff(w, axis=0) / h  # (K-1, n) segment slopes
        v = np.zeros((K, n))
        acc = np.zeros((K, n))
        if K > 2:
            same = s[:-1] * s[1:] > 0
            v[1:-1] = np.where(same, 0.5 * (s[:-1] + s[1:]), 0.0)
            acc[1:-1] = 2.0 * (s[1:] - s[:-1]) / (h[:-1] + h[1:])
        for fname, default in (("qd", v), ("qdd", acc)):
            value = getattr(self, fname)
            if value is None:
                arr = default
            else:
                arr = _numbers(value, cls, fname, _VEL if fname == "qd" else _ACC)
                if arr.shape != (K, n):
                    unit = _VEL if fname == "qd" else _ACC
                    raise TrajectoryError(
                        f"{cls} {fname} has shape {arr.shape}; expected ({K}, n = {n}), the shape of waypoints "
                        f"(one row per waypoint, in {unit})"
                    )
            object.__setattr__(self, fname, _frozen(arr))
        v, acc = self.qd, self.qdd

        p0, p1, v0, v1, a0, a1 = w[:-1], w[1:], v[:-1], v[1:], acc[:-1], acc[1:]
        D = p1 - p0 - v0 * h - 0.5 * a0 * h**2
        Dv = v1 - v0 - a0 * h
        Da = a1 - a0
        c3 = (10 * D - 4 * Dv * h + 0.5 * Da * h**2) / h**3
        c4 = (-15 * D + 7 * Dv * h - Da * h**2) / h**4
        c5 = (6 * D - 3 * Dv * h + 0.5 * Da * h**2) / h**5
        c = np.stack([p0, v0, 0.5 * a0, c3, c4, c5], axis=1)
        c1 = _derivative_coeffs(c)
        c2 = _derivative_coeffs(c1)
        object.__setattr__(self, "times", _frozen(t))
        object.__setattr__(self, "waypoints", _frozen(w))
        object.__setattr__(self, "_coeffs", (_frozen(c), _frozen(c1), _frozen(c2)))



@dataclass(frozen=True, eq=False)
class Table(_ThroughWaypoints):
    """A tabulated motion: one row of joint values (and optionally velocities and accelerations) per time.

    The interpolation, stated:

    - ``qd`` and ``qdd`` not given: the not-a-knot cubic spline through the rows
      (``scipy.interpolate.CubicSpline(times, waypoints, bc_type="not-a-knot")``:
      q⃛ continuous across the second and the last-but-one knots, which fixes
      the ends). q, q̇ and q̈ are continuous inside [t0, t_end]; q matches the
      rows, q̇ and q̈ are the spline's. Between rows h apart, for a smooth motion
      its error is O(h⁴) in q (≤ 5/384·h⁴·max|q⁗| away from the ends), O(h³)
      in q̇ and O(h²) in q̈.
    - ``qd`` and ``qdd`` given (both): the piecewise quintic of :class:`Quintic`
      meeting q, q̇ and q̈ at every row (quintic Hermite interpolation; error
      ≤ h⁶/23040·max|q⁽⁶⁾| in q between rows: the Hermite remainder
      f⁽⁶⁾(ξ)/6!·τ³(h−τ)³, largest at τ = h/2).

    Given one of them alone: a TrajectoryError. Outside [t0, t_end] the motion
    holds its end rows with q̇ = q̈ = 0 (as every profile does): a table that
    does not start and end at rest makes them jump there.

    Parameters
    ----------
    times : (K,) array, s, K ≥ 2, strictly increasing
    waypoints : (K, n) array, rad or m
    qd, qdd : (K, n) arrays, rad/s, rad/s² (m/s, m/s²), optional (both or neither)

    ``spline``: "not-a-knot cubic" or "quintic Hermite".

    >>> tb = Table(times=[0.0, 1.0, 2.0, 3.0], waypoints=[[0.0], [1.0], [8.0], [27.0]])  # q = t³: exact
    >>> [round(float(x), 9) for x in tb(1.5)[0].tolist() + tb(1.5)[1].tolist() + tb(1.5)[2].tolist()]
    [3.375, 6.75, 9.0]
    """

    times: np.ndarray
    waypoints: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    spline: str = field(init=False)
    _coeffs: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cls = "Table"
        t, w = _times_and_waypoints(self.times, self.waypoints, cls)
        if (self.qd is None) != (self.qdd is None):
            given = "qd" if self.qd is not None else "qdd"
            raise TrajectoryError(f"{cls} has {given} but not {'qdd' if given == 'qd' else 'qd'}; expected both "
                                  "(the quintic through q, q̇, q̈) or neither (the cubic spline through q)")
        if self.qd is not None:
            qt = Quintic(t, w, qd=self.qd, qdd=self.qdd)
            coeffs, kind = qt._coeffs, "quintic Hermite"
            object.__setattr__(self, "qd", qt.qd)
            object.__setattr__(self, "qdd", qt.qdd)
        else:
            from scipy.interpolate import CubicSpline

            cs = CubicSpline(t, w, bc_type="not-a-knot", axis=0)
            c = np.ascontiguousarray(np.moveaxis(cs.c[::-1], 0, 1))  # (K-1, 4, n), lowest power first
            c1 = _derivative_coeffs(c)
            coeffs, kind = (_frozen(c), _frozen(c1), _frozen(_derivative_coeffs(c1))), "not-a-knot cubic"
        object.__setattr__(self, "times", _frozen(t))
        object.__setattr__(self, "waypoints", _frozen(w))
        object.__setattr__(self, "spline", kind)
        object.__setattr__(self, "_coeffs", coeffs)


@dataclass(frozen=True, eq=False)
class MinimumJerk(_FromStart):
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
