"""What every motion profile shares (:mod:`zerog.trajectory` states the conventions): argument checks, the
:class:`Trajectory` interface (evaluation, limits), and the piecewise polynomials of the spline profiles."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import ArrayLike

from ..arm import Arm
from ..errors import JointLimitError, TrajectoryError
from ..validate import bounded, is_number, number, numbers, show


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
    >>> from zerog.trajectory import UniformAcceleration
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
