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

The profiles are in :mod:`~zerog.trajectory.profiles` (from a start state) and
:mod:`~zerog.trajectory.waypoints` (through waypoints), the interface and shared helpers in
:mod:`~zerog.trajectory.base`; every name is importable from here. Only numpy is imported at module level:
the clamped spline is solved here (tridiagonal system, Thomas algorithm); :class:`Table` builds its
not-a-knot spline with scipy, imported when one is built.
"""

from __future__ import annotations

from .base import (_POS, _VEL, _ACC, CROSSING_TOL, _numbers, _scalar, _joint_vector, _per_joint, _times_and_waypoints,
                   _frozen, _as_times, Trajectory, _limit_message, _derivative_coeffs, _horner, _piecewise)
from .profiles import FromStart, UniformAcceleration, Trapezoidal, MinimumJerk
from .waypoints import ThroughWaypoints, Cubic, _clamped_slopes, Quintic, Table

__all__ = ["Trajectory", "UniformAcceleration", "Trapezoidal", "Cubic", "Quintic", "MinimumJerk", "Table"]
