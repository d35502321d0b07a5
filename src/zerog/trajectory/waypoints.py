"""Profiles through waypoints: :class:`Cubic` (clamped cubic spline), :class:`Quintic`, :class:`Table` (a
tabulated motion; its not-a-knot spline from scipy, imported when one is built)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import TrajectoryError
from .base import (Trajectory, _ACC, _VEL, _derivative_coeffs, _frozen, _numbers, _per_joint, _piecewise,
                   _times_and_waypoints)


class ThroughWaypoints(Trajectory):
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
class Cubic(ThroughWaypoints):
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
class Quintic(ThroughWaypoints):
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
class Table(ThroughWaypoints):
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
