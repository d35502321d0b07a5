"""Simulation: torques along a motion (inverse) and motion under torques (forward).

Both return one :class:`Result`. ``inverse`` evaluates a trajectory and the
torques that realise it, split into their parts; ``forward`` integrates
M(q)·q̈ = τ(t, q, q̇) − h(q, q̇) with scipy's ``solve_ivp`` under a controller,
stopping at a joint limit (and saying so).

SI units throughout; arrays (K, n) along K time samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dc_field
from typing import Callable, Protocol

import numpy as np

from .arm import Arm
from .dynamics import TorqueParts, decompose, forward_dynamics, inverse_dynamics, mass_matrix, bias_torque, gravity_torque
from .errors import IntegrationError, NonFiniteError, ShapeError, SimulationError
from .fields import Field
from .kinematics import as_joint_array
from .validate import numbers, require_arm

__all__ = [
    "Result",
    "inverse",
    "forward",
    "Controller",
    "OpenLoop",
    "Feedforward",
    "PD",
    "ComputedTorque",
    "IntegrationError",
    "SimulationError",
]


#: The integrators of scipy's ``solve_ivp`` that ``forward(method=...)`` accepts by name.
IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


class _Reference(Protocol):
    n: int

    def __call__(self, t): ...


@dataclass(frozen=True, eq=False)
class Result:
    """What a simulation produced, sample by sample.

    Attributes
    ----------
    t : (K,) s
    q, qd, qdd : (K, n) rad | m, per s, per s²
    tau : (K, n) N·m | N, the joint torques
    parts : TorqueParts, each (K, n): inertial, coriolis, gravity (residual), external
    arm, field : what was simulated
    kind : "inverse" or "forward"
    status : "completed", or why a forward run stopped early ("joint limit")
    message : a sentence for the user ('' when completed)
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    parts: TorqueParts
    arm: Arm
    field: Field
    kind: str
    status: str = "completed"
    message: str = ""

    @property
    def completed(self) -> bool:
        return self.status == "completed"


def _times(t, what: str = "t") -> np.ndarray:
    t = numbers(t, what, error=SimulationError, unit="s", expected="increasing sample times in s")
    if t.ndim != 1 or t.size == 0:
        raise SimulationError(f"{what} has shape {t.shape}; expected a 1-D array of sample times in s")
    if t.size > 1 and not (np.diff(t) > 0).all():
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise SimulationError(f"{what}[{k + 1}] = {float(t[k + 1])!r} s follows {float(t[k])!r} s; expected strictly increasing "
                              "sample times in s")
    return t


def inverse(arm: Arm, field: Field, trajectory: _Reference, t, *, method: str = "rnea",
            check_limits: bool = True) -> Result:
    """Torques that make ``arm`` follow ``trajectory`` in ``field`` at times t.

    Parameters
    ----------
    trajectory : a :mod:`zerog.trajectory` profile (``traj(t) -> (q, qd, qdd)``)
    t : (K,) sample times, s
    method : "rnea" or "lagrange" for the total; the parts are Newton–Euler.
    check_limits : raise :class:`~zerog.errors.JointLimitError` if the motion leaves the limits.
    """
    require_arm(arm)
    t = _times(t)
    if check_limits and hasattr(trajectory, "check_limits"):
        trajectory.check_limits(arm, t)
    q, qd, qdd = trajectory(t)
    parts = decompose(arm, field, q, qd, qdd)
    tau = inverse_dynamics(arm, field, q, qd, qdd, method=method) if method != "rnea" else parts.total
    return Result(t, q, qd, qdd, tau, parts, arm, field, "inverse")


# ---------------------------------------------------------------------------
# controllers: callables (t, q, qd) -> tau (n,)
# ---------------------------------------------------------------------------


class Controller(Protocol):
    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class OpenLoop:
    """A torque given as a function of time only: ``torque(t) -> (n,)``, N·m."""

    torque: Callable[[float], np.ndarray]

    def __call__(self, t, q, qd):
        return np.asarray(self.torque(t), dtype=float)


@dataclass(frozen=True, eq=False)
class Feedforward:
    """Open-loop replay of the model's inverse-dynamics torques along a reference.

    τ(t) = inverse_dynamics(arm, field, q_ref(t), q̇_ref(t), q̈_ref(t)): with the
    same model in the loop the arm follows the reference up to integration
    error (and the growth of that error where the motion is unstable).
    """

    arm: Arm
    field: Field
    reference: _Reference

    def __call__(self, t, q, qd):
        qr, qdr, qddr = self.reference(t)
        return inverse_dynamics(self.arm, self.field, qr, qdr, qddr)


def _gain(k, what: str) -> np.ndarray:
    """A gain checked once, when the controller is built: finite, ≥ 0, a scalar or one value per joint."""
    want = "finite gains ≥ 0 (scalar or one per joint)"
    arr = numbers(k, what, error=SimulationError, expected=want)
    if arr.ndim > 1 or (arr < 0).any():
        raise SimulationError(f"{what} = {k!r}; expected {want}")
    return arr


def _per_joint_gain(arr: np.ndarray, n: int, what: str) -> np.ndarray:
    if arr.ndim and arr.shape[0] != n:
        raise ShapeError(f"{what} has {arr.shape[0]} values; expected a scalar or {n}, one per joint")
    return arr


@dataclass(frozen=True, eq=False)
class PD:
    """τ = Kp·(q_ref − q) + Kd·(q̇_ref − q̇) (+ G(q) with ``gravity_compensation``), per joint."""

    reference: _Reference
    kp: object
    kd: object
    arm: Arm | None = None
    field: Field | None = None
    gravity_compensation: bool = False
    _gains: tuple = dc_field(init=False, repr=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "_gains", (_gain(self.kp, "PD kp"), _gain(self.kd, "PD kd")))
        if self.gravity_compensation:
            require_arm(self.arm, "PD arm (needed for gravity_compensation)")

    def __call__(self, t, q, qd):
        qr, qdr, _ = self.reference(t)
        n = len(q)
        kp, kd = self._gains
        tau = _per_joint_gain(kp, n, "PD kp") * (qr - q) + _per_joint_gain(kd, n, "PD kd") * (qdr - qd)
        if self.gravity_compensation:
            tau = tau + gravity_torque(self.arm, self.field, q)
        return tau


@dataclass(frozen=True, eq=False)
class ComputedTorque:
    """Computed torque plus PD: τ = M(q)·(q̈_ref + Kd·ė + Kp·e) + h(q, q̇), e = q_ref − q.

    With the model exact, the error obeys ë + Kd·ė + Kp·e = 0 (Kp, Kd > 0: it decays).
    """

    arm: Arm
    field: Field
    reference: _Reference
    kp: object = 100.0
    kd: object = 20.0
    _gains: tuple = dc_field(init=False, repr=False, default=())

    def __post_init__(self) -> None:
        require_arm(self.arm, "ComputedTorque arm")
        object.__setattr__(self, "_gains", (_gain(self.kp, "ComputedTorque kp"), _gain(self.kd, "ComputedTorque kd")))

    def __call__(self, t, q, qd):
        qr, qdr, qddr = self.reference(t)
        n = len(q)
        kp, kd = self._gains
        v = (qddr + _per_joint_gain(kd, n, "ComputedTorque kd") * (qdr - qd)
             + _per_joint_gain(kp, n, "ComputedTorque kp") * (qr - q))
        h = bias_torque(self.arm, self.field, q, qd) + gravity_torque(self.arm, self.field, q)
        return mass_matrix(self.arm, self.field, q) @ v + h


def _limit_events(arm: Arm):
    events, what = [], []
    n = arm.n
    for j, lk in enumerate(arm.links):
        lo, hi = lk.limits
        for side, bound in (("lower", lo), ("upper", hi)):
            if not math.isfinite(bound):
                continue
            sign = 1.0 if side == "lower" else -1.0

            def ev(t, y, j=j, bound=bound, sign=sign):
                return sign * (y[j] - bound)

            ev.terminal = True
            ev.direction = -1.0
            events.append(ev)
            what.append((j, side, bound))
    assert len(events) <= 2 * n
    return events, what


def forward(arm: Arm, field: Field, q0, qd0, t_span, control: Controller, *, t_eval=None,
            rtol: float = 1e-10, atol: float = 1e-10, method: str = "DOP853", max_step: float = np.inf,
            stop_at_limits: bool = True, blowup: float = 1e6) -> Result:
    """Integrate the arm under ``control`` from (q0, q̇0) over ``t_span`` = (t0, t1), s.

    Parameters
    ----------
    control : callable (t, q, q̇) -> τ (n,): :class:`OpenLoop`, :class:`Feedforward`,
        :class:`PD`, :class:`ComputedTorque`, or your own.
    t_eval : (K,) times at which to report the state (default: the integrator's steps).
    stop_at_limits : stop at the first joint limit reached (status "joint limit").
    blowup : a joint speed above this (rad/s or m/s) counts as a blow-up.

    Raises
    ------
    IntegrationError
        The integrator failed or the state blew up; ``err.partial`` holds the
        Result up to the last good sample.
    """
    from scipy.integrate import OdeSolver, solve_ivp

    require_arm(arm)
    n = arm.n
    q0 = as_joint_array(arm, q0, "q0")
    qd0 = as_joint_array(arm, qd0, "qd0")
    span = numbers(t_span, "t_span", error=SimulationError, unit="s", expected="(t0, t1) with t1 > t0, in s")
    if span.shape != (2,) or not span[1] > span[0]:
        raise SimulationError(f"t_span = {t_span!r}; expected (t0, t1) with t1 > t0, in s")
    t0, t1 = float(span[0]), float(span[1])
    if not (isinstance(method, str) and method in IVP_METHODS) and not (isinstance(method, type)
                                                                       and issubclass(method, OdeSolver)):
        raise SimulationError(f"method = {method!r}; expected one of scipy's solve_ivp methods "
                              f"({', '.join(repr(m) for m in IVP_METHODS)}) or an OdeSolver subclass")
    if t_eval is not None:
        t_eval = _times(t_eval, "t_eval")
        if t_eval[0] < t0 or t_eval[-1] > t1:
            raise SimulationError(f"t_eval spans {float(t_eval[0])!r} … {float(t_eval[-1])!r} s, outside t_span = ({t0!r}, {t1!r}) s; "
                                  "expected sample times within t_span")

    bad_torque: list = []  # first time the controller returned NaN/inf

    def rhs(t, y):
        q, qd = y[:n], y[n:]
        tau = np.asarray(control(t, q, qd), dtype=float)
        if np.isfinite(tau).all() and np.isfinite(y).all():
            try:
                return np.concatenate([qd, forward_dynamics(arm, field, q, qd, tau)])
            except NonFiniteError:  # finite but huge: overflowed
                pass
        if not bad_torque or t < bad_torque[0]:
            bad_torque[:] = [t]
        return np.zeros(2 * n)  # hold still: the run is cut at that time below

    def blew_up(t, y):
        return blowup - np.max(np.abs(y[n:]))

    blew_up.terminal = True
    events, what = _limit_events(arm) if stop_at_limits else ([], [])
    events = events + [blew_up]
    sol = solve_ivp(rhs, (t0, t1), np.concatenate([q0, qd0]), method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    events=events, max_step=max_step)

    def fail(msg, before=np.inf):
        good = (np.all(np.isfinite(sol.y), axis=0) & (sol.t < before)) if sol.t.size else np.zeros(0, bool)
        for k in np.flatnonzero(good):  # keep only samples whose torques are finite too
            good[k] = np.all(np.isfinite(control(sol.t[k], sol.y[:n, k], sol.y[n:, k])))
        partial = None
        if np.any(good):
            partial = _result_from_states(arm, field, sol.t[good], sol.y.T[good], control, "forward", "failed", msg)
        raise IntegrationError(msg, partial=partial)

    if bad_torque:
        fail(f"the controller returned NaN or inf torques (or the state went non-finite) at t = {bad_torque[0]:.6g} s; "
             "the partial result before that is kept", before=bad_torque[0])
    if sol.status == -1:
        t_last = sol.t[-1] if sol.t.size else t0
        fail(f"the integrator failed at t = {t_last:.6g} s: {sol.message}; the partial result up to there is kept")
    if sol.status == 1 and sol.t_events[-1].size:
        tb = sol.t_events[-1][0]
        fail(f"the state blew up at t = {tb:.6g} s (a joint speed passed {blowup:g} rad/s or m/s): the motion is "
             "unstable or the torques unbounded; the partial result up to there is kept")
    if sol.status == 1:  # a joint limit
        for k, te in enumerate(sol.t_events[:-1]):
            if te.size:
                j, side, bound = what[k]
                lk = arm.links[j]
                val = f"{math.degrees(bound):.6g}°" if lk.revolute else f"{bound:.6g} m"
                message = f"stopped at t = {te[0]:.6g} s: joint {j + 1} ({lk.name!r}) reached its {side} limit {val}"
                ts, ys = sol.t, sol.y.T
                if ts.size == 0 or ts[-1] < te[0]:
                    ts = np.append(ts, te[0])
                    ys = np.vstack([ys, sol.y_events[k][0]])
                return _result_from_states(arm, field, ts, ys, control, "forward", "joint limit", message)
    return _result_from_states(arm, field, sol.t, sol.y.T, control, "forward", "completed", "")


def _result_from_states(arm, field, t, y, control, kind, status, message) -> Result:
    n = arm.n
    q, qd = y[:, :n], y[:, n:]
    if isinstance(control, Feedforward):  # a function of time alone, whose reference takes every sample at once
        tau = np.asarray(control(np.asarray(t, dtype=float), None, None), dtype=float).reshape(len(t), n)
    else:
        tau = np.array([control(ti, qi, qdi) for ti, qi, qdi in zip(t, q, qd)]).reshape(len(t), n)
    qdd = forward_dynamics(arm, field, q, qd, tau)
    parts = decompose(arm, field, q, qd, qdd)
    return Result(np.asarray(t), q, qd, qdd, tau, parts, arm, field, kind, status, message)
