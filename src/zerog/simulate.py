"""Simulation: torques along a motion (inverse) and motion under torques (forward).

Both return one :class:`Result`. ``inverse`` evaluates a trajectory and the
torques that realise it, split into their parts; ``forward`` integrates
M(q)·q̈ = τ(t, q, q̇) − h(q, q̇) under a controller: for a torque that depends on
time alone (:class:`OpenLoop`, :class:`Feedforward`) by RK4 with step doubling
in one compiled loop over the arm's generated forward dynamics
(:mod:`zerog.dynamics._integrate`), with an error estimate per sample;
otherwise (feedback, joint-limit events) with scipy's ``solve_ivp``, stopping
at a joint limit (and saying so).

SI units throughout; arrays (K, n) along K time samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dc_field, replace as dc_replace
from typing import Callable, Protocol

import numpy as np

from .arm import Arm, require_arm
from .dynamics import TorqueParts, decompose, forward_dynamics, inverse_dynamics, mass_matrix, bias_torque, gravity_torque
from .dynamics import compile_dynamics, lagrange
from .errors import IntegrationError, NonFiniteError, OptionError, ShapeError, SimulationError, ZerogError
from .fields import Field, describe
from .kinematics import as_joint_array
from .validate import numbers
from . import compare, dynamics
from .dynamics._integrate import accelerations, rk4_run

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
#: forward(integrator="solve_ivp"): steps are at most (t1 − t0) / IVP_MIN_STEPS (see the comment at the call).
IVP_MIN_STEPS = 20
#: What ``forward(integrator=...)`` accepts.
INTEGRATORS = ("auto", "rk4", "solve_ivp")
#: forward(integrator="rk4"): the first grid has this many coarse steps over the span (then halved as needed).
RK4_FIRST_STEPS = 16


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
    integrator : "solve_ivp" or "rk4" (forward runs; "" for inverse)
    q_error, qd_error : (K, n) or None
        A forward RK4 run's estimated error of q and q̇ at each sample (rad | m, per s): |y_h − y_2h|,
        the difference from the same run with every step doubled. It bounds the true error
        |y_h − y| whenever the doubled run's error is at least twice as large in the same direction
        (for RK4, whose global error goes as h⁴, it is about 16 times as large once the step
        resolves the motion). None for solve_ivp runs and inverse results.
    step : the largest step of a forward RK4 run, s (NaN otherwise)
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
    integrator: str = ""
    q_error: np.ndarray | None = None
    qd_error: np.ndarray | None = None
    step: float = math.nan

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def to_dataframe(self, form: str = "wide"):
        """The run as a pandas DataFrame, one row per sample indexed by ``t_s``, units in the column names.

        Columns as in timeseries.csv (:func:`zerog.tables.result_columns`): ``q1_rad``…, ``qd1_rad_s``…,
        ``qdd1_rad_s2``…, ``tau1_offload_model_Nm``… (a forward run: ``…_applied_…``), the parts
        ``tau1_offload_inertial_Nm``…; ``form="long"``: one row per sample and series (:mod:`zerog.tables`).
        """
        from .tables import frame, result_columns  # lazy: not loaded by zerog run paper

        return frame(*result_columns(self), form=form)

    def to_xarray(self):
        """The run as an xarray Dataset over ``time`` and ``joint`` (and ``part`` for the torque's parts), units as
        attributes (:mod:`zerog.tables`)."""
        from .tables import dataset, result_columns  # lazy: not loaded by zerog run paper

        return dataset(*result_columns(self), attrs={"kind": self.kind, "status": self.status, "arm": self.arm.name,
                                                     "field": describe(self.field), "integrator": self.integrator})

    def _repr_html_(self) -> str:
        from .tables import TORQUE_PARTS, html_summary, html_table  # lazy: not loaded by zerog run paper

        lines = [f"{self.kind} run of {self.arm.name} ({self.arm.n} joints) in {describe(self.field)}",
                 f"{self.t.size} samples, t = {self.t[0]:g} … {self.t[-1]:g} s; status: {self.status}"
                 + (f" ({self.message})" if self.message else "")]
        if self.q_error is not None:
            lines.append(f"largest estimated integration error of q: {float(np.max(self.q_error)):.3g} (rad | m)")
        pk = compare.peak(self.tau)
        rms = compare.rms(self.tau)
        parts = {p: compare.peak(getattr(self.parts, p)) for p in TORQUE_PARTS}
        unit = ["N·m" if r else "N" for r in self.arm.revolute]
        rows = [[j + 1, unit[j], pk[j], rms[j], *(parts[p][j] for p in TORQUE_PARTS)] for j in range(self.arm.n)]
        return html_summary("zerog Result", lines, [html_table(
            rows, ["joint", "unit", "peak |τ|", "RMS τ", *(f"peak |{p}|" for p in TORQUE_PARTS)],
            caption="torques per joint")])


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
            rtol: float = 1e-10, atol: float = 1e-10, method=None, max_step: float = np.inf,
            stop_at_limits: bool = True, blowup: float = 1e6, integrator: str = "auto",
            max_steps: int = 1_000_000) -> Result:
    """Integrate the arm under ``control`` from (q0, q̇0) over ``t_span`` = (t0, t1), s.

    Two integrators:

    - ``"rk4"``: classical RK4 on a grid, in one compiled loop over the generated forward
      dynamics of this arm structure (:func:`zerog.dynamics.compile_dynamics`). For torques
      that depend on time alone (:class:`OpenLoop`, :class:`Feedforward`), evaluated at every
      stage time beforehand (a Feedforward's in one batched inverse-dynamics call). Error
      control by step doubling: the run is made twice, every coarse step of the second
      one being two steps of the first; their difference at each sample is the result's
      ``q_error``/``qd_error`` (see :class:`Result`). The grid is refined (steps divided
      by a power of 2, as the h⁴ law asks) until the estimate is within
      ``atol + rtol·|y|`` at every sample for q and q̇; a run that cannot get there within
      ``max_steps`` steps raises :class:`~zerog.errors.IntegrationError` (its ``partial``
      the finest run, with its estimate), never returns silently. Every sample of
      ``t_eval`` is a grid node (no interpolation); steps are at most ``max_step``.
    - ``"solve_ivp"``: scipy's ``solve_ivp`` (``method``, default DOP853) with a Python
      right-hand side; any controller (feedback: :class:`PD`, :class:`ComputedTorque`, your
      own callable), joint-limit events.
    - ``"auto"`` (default): ``"rk4"`` where it applies — an OpenLoop or Feedforward
      controller, no joint-limit events to watch (``stop_at_limits=False`` or no finite
      limits), no ``method`` given, and compiled dynamics of this structure ready or
      buildable within the build budget of :mod:`zerog.dynamics`; ``"solve_ivp"`` otherwise.

    Parameters
    ----------
    control : callable (t, q, q̇) -> τ (n,): :class:`OpenLoop`, :class:`Feedforward`,
        :class:`PD`, :class:`ComputedTorque`, or your own.
    t_eval : (K,) times at which to report the state (default: the integrator's steps).
    rtol, atol : solve_ivp's local tolerances; for "rk4", the bound on the estimated global error.
    method : a solve_ivp method (default "DOP853"); giving one selects solve_ivp under "auto".
    stop_at_limits : stop at the first joint limit reached (status "joint limit"; solve_ivp only).
    blowup : a joint speed above this (rad/s or m/s) counts as a blow-up.
    max_steps : "rk4": the most steps of the finer run.

    Raises
    ------
    IntegrationError
        The integrator failed, the state blew up, or (rk4) the error estimate stayed beyond
        the tolerance; ``err.partial`` holds the Result up to the last good sample. (Under
        "auto", an RK4 run that stops at a fault is run again by solve_ivp, whose events
        give the time and state of the fault exactly.)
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
    if integrator not in INTEGRATORS:
        raise OptionError(f"integrator = {integrator!r}; expected one of {', '.join(repr(m) for m in INTEGRATORS)}")
    explicit_method = method is not None
    method = "DOP853" if method is None else method
    if not (isinstance(method, str) and method in IVP_METHODS) and not (isinstance(method, type)
                                                                       and issubclass(method, OdeSolver)):
        raise SimulationError(f"method = {method!r}; expected one of scipy's solve_ivp methods "
                              f"({', '.join(repr(m) for m in IVP_METHODS)}) or an OdeSolver subclass")
    if t_eval is not None:
        t_eval = _times(t_eval, "t_eval")
        if t_eval[0] < t0 or t_eval[-1] > t1:
            raise SimulationError(f"t_eval spans {float(t_eval[0])!r} … {float(t_eval[-1])!r} s, outside t_span = ({t0!r}, {t1!r}) s; "
                                  "expected sample times within t_span")
    time_only = isinstance(control, (OpenLoop, Feedforward))
    limits = stop_at_limits and any(math.isfinite(b) for lk in arm.links for b in lk.limits)
    if integrator == "rk4":
        if explicit_method:
            raise OptionError(f"method = {method!r} is a solve_ivp method; integrator='rk4' takes none")
        if not time_only:
            raise OptionError(f"integrator='rk4' takes an OpenLoop or Feedforward controller (a torque of time alone); "
                              f"got {type(control).__name__}: use integrator='solve_ivp' for feedback")
        if limits:
            raise OptionError("integrator='rk4' watches no joint limits; pass stop_at_limits=False, or use "
                              "integrator='solve_ivp' to stop at a limit")

        return _forward_rk4(compile_dynamics(arm, field), arm, field, q0, qd0, t0, t1, control, t_eval, rtol, atol,
                            max_step, blowup, max_steps)
    if integrator == "auto" and time_only and not explicit_method and not limits:
        dyn = _rk4_dynamics(arm, field)
        if dyn is not None:
            res = _forward_rk4(dyn, arm, field, q0, qd0, t0, t1, control, t_eval, rtol, atol, max_step, blowup,
                               max_steps, faults=False)
            if res is not None:
                return res
            # (None: a blow-up, NaN torques, a singular M; solve_ivp's events locate the moment and state exactly)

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
    # solve_ivp reports t_eval samples from its dense output, whose error it does not control: near an
    # equilibrium (derivatives at rounding level) its steps grow to the whole span and a sample inside one
    # comes out 1e-6 off (a PD hold, 5 s). At least IVP_MIN_STEPS steps keep the interpolant short.
    sol = solve_ivp(rhs, (t0, t1), np.concatenate([q0, qd0]), method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    events=events, max_step=min(float(max_step), (t1 - t0) / IVP_MIN_STEPS))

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


def compiled_forward_applies(arm: Arm, field: Field) -> bool:
    """True if ``forward(..., integrator="auto")`` runs the compiled RK4 for this arm and field (given an OpenLoop
    or Feedforward controller and no joint-limit events): its compiled dynamics are ready or buildable within
    the build budget (this may build them)."""
    return _rk4_dynamics(arm, field) is not None


def _rk4_dynamics(arm: Arm, field: Field):
    """The compiled dynamics integrator="auto" runs RK4 on, or None (solve_ivp): ready in this process or the
    cache folder, or buildable within the build budget of zerog.dynamics (a structure the compiled path does
    not take: None)."""
    try:
        if not lagrange.is_ready(arm, field):
            if arm.n > lagrange.MAX_JOINTS or lagrange.estimated_build_seconds(arm, field) > dynamics._budget():
                return None
        return dynamics.compile_dynamics(arm, field)
    except ZerogError:
        return None


def _stage_torques(control, S: np.ndarray, n: int) -> np.ndarray:
    """τ (len(S), n) of a torque of time alone at the times S: a Feedforward's in one batched call."""
    if isinstance(control, Feedforward):
        tau = control(S, None, None)
    else:
        tau = [np.asarray(control.torque(float(t)), dtype=float) for t in S]
    try:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(tau, dtype=float).reshape(len(S), -1), (len(S), n)))
    except ValueError:
        raise ShapeError(f"the controller's torques have shape {np.shape(tau[0]) if isinstance(tau, list) else np.shape(tau)} "
                         f"per sample; expected ({n},), one per joint") from None


def _rk4_nodes(t0: float, t1: float, h: float, t_eval) -> np.ndarray:
    """The coarse run's nodes: a uniform grid of steps ≤ h over (t0, t1), with every t_eval sample added (a grid
    node closer than 1e-9 of a step to one is dropped)."""
    M = max(1, int(math.ceil((t1 - t0) / h - 1e-9)))
    grid = t0 + (t1 - t0) * (np.arange(M + 1) / M)
    grid[-1] = t1
    if t_eval is None:
        return grid
    H = (t1 - t0) / M
    k = np.clip(np.searchsorted(t_eval, grid), 1, max(1, t_eval.size - 1))
    near = np.minimum(np.abs(grid - t_eval[k - 1]), np.abs(grid - t_eval[np.minimum(k, t_eval.size - 1)]))
    return np.union1d(grid[near > 1e-9 * H], t_eval)


def _forward_rk4(dyn, arm, field, q0, qd0, t0, t1, control, t_eval, rtol, atol, max_step, blowup, max_steps, *,
                 faults: bool = True) -> Result | None:
    """forward(integrator="rk4"): the runs at step h and 2h, refined until the estimate is within tolerance.
    A run that stops at a fault (blow-up, non-finite torque, singular M) raises IntegrationError, or with
    ``faults=False`` returns None."""
    n = arm.n
    span = t1 - t0
    h = min(2.0 * float(max_step), span / RK4_FIRST_STEPS)  # the coarse run's largest step
    if not (isinstance(max_steps, int) and max_steps >= 2):
        raise SimulationError(f"max_steps = {max_steps!r}; expected an integer ≥ 2")
    blew = None  # (time, largest coarse step) of the last run that blew up
    last_ratio = None  # the last run's estimate over its tolerance
    while True:
        C = _rk4_nodes(t0, t1, h, t_eval)  # coarse nodes; the fine run halves each coarse step
        F = np.empty(2 * C.size - 1)
        F[0::2], F[1::2] = C, 0.5 * (C[:-1] + C[1:])
        S = np.empty(2 * F.size - 1)  # the fine run's stage times (the coarse run's are every other one)
        S[0::2], S[1::2] = F, 0.5 * (F[:-1] + F[1:])
        tau = _stage_torques(control, S, n)
        Qf, QDf, mf, code = rk4_run(dyn, q0, qd0, F, tau, blowup=blowup)
        idx = np.arange(C.size) if t_eval is None else np.searchsorted(C, t_eval)
        if code == 2 and np.isfinite(tau[:2 * mf + 1]).all() and F.size - 1 < max_steps:
            # a blow-up may be the step's doing (an unstable motion amplifies a coarse step's error): refine,
            # unless the last refinement blew up as early (within its coarse step): then it is the motion's
            t_bad = float(F[min(mf, F.size - 1)])
            if blew is None or t_bad > blew[0] + blew[1]:
                blew = (t_bad, float(np.max(np.diff(C))))
                h = max(blew[1] / 2.0, span / (max_steps // 2) * (1 + 1e-12))
                continue
        if code:
            if not faults:
                return None
            _rk4_failed(arm, field, control, F, Qf, QDf, mf, code, tau, blowup, dyn)
        Qc, QDc, mc, _ = rk4_run(dyn, q0, qd0, C, tau[0::2], blowup=blowup)  # its failure: a NaN estimate, refined
        q, qd = Qf[2 * idx], QDf[2 * idx]
        eq, eqd = np.abs(q - Qc[idx]), np.abs(qd - QDc[idx])
        ratio = max(float(np.max(eq / (atol + rtol * np.abs(q)), initial=0.0)),
                    float(np.max(eqd / (atol + rtol * np.abs(qd)), initial=0.0)))
        if not math.isfinite(ratio):
            ratio = math.inf
        def result():
            return _result_from_states(arm, field, C[idx], np.hstack([q, qd]), control, "forward", "completed", "",
                                       dyn=dyn, integrator="rk4", q_error=eq, qd_error=eqd,
                                       step=float(np.max(np.diff(F))))

        if ratio <= 1.0:
            return result()
        # the error goes as h⁴: divide the step by the power of 2 that should bring it within tolerance (with margin)
        # (at most 8 times smaller at once); stop where a smaller step no longer helps (rounding errors dominate)
        k = min(3, max(1, math.ceil(math.log2(1.25 * min(ratio, 1e30) ** 0.25))))
        hc = float(np.max(np.diff(C)))
        h = max(hc / 2.0 ** k, span / (max_steps // 2) * (1 + 1e-12))
        stalled = last_ratio is not None and math.isfinite(last_ratio) and ratio > last_ratio / 2.0
        last_ratio = ratio
        if F.size - 1 >= max_steps or h >= hc * (1 - 1e-9) or stalled:
            j = int(np.argmax(np.max(eq, axis=0)))
            lk = arm.links[j]
            unit = "rad" if lk.revolute else "m"
            why = "a smaller step no longer reduces it" if stalled else f"max_steps = {max_steps}"
            msg = (f"the RK4 run's estimated error stays beyond its tolerance (atol {atol:g} + rtol {rtol:g}·|y|) at "
                   f"{F.size - 1} steps of at most {float(np.max(np.diff(F))):.3g} s ({why}): joint {j + 1} "
                   f"({lk.name!r}) q error up to {float(np.max(eq[:, j])):.3g} {unit}; the motion is too unstable or fast "
                   "for this tolerance; the run with its estimate is kept")
            raise IntegrationError(msg, partial=dc_replace(result(), status="failed", message=msg))


def _rk4_failed(arm, field, control, F, Q, QD, m, code, tau, blowup, dyn):
    """Raise the IntegrationError of an RK4 run that stopped after node m − 1 (code 1: singular M; 2: blow-up)."""
    t_bad = float(F[m]) if m < F.size else float(F[-1])
    rows = tau[2 * (m - 1):2 * m + 1]
    if not np.isfinite(rows).all():
        r = 2 * (m - 1) + int(np.argmax(~np.all(np.isfinite(rows), axis=1)))
        t_s = float(0.5 * (F[r // 2] + F[(r + 1) // 2]))
        msg = (f"the controller returned NaN or inf torques at t = {t_s:.6g} s; the partial result before that is kept")
    elif code == 1:
        msg = (f"the mass matrix became singular or not positive definite between t = {float(F[m - 1]):.6g} and "
               f"{t_bad:.6g} s (some joint moves no mass); the partial result up to there is kept")
    else:
        msg = (f"the state blew up at t = {t_bad:.6g} s (non-finite, or a joint speed passed {blowup:g} rad/s or m/s): "
               "the motion is unstable or the torques unbounded; the partial result up to there is kept")
    good = np.all(np.isfinite(tau[0:2 * m:2]), axis=1)
    partial = None
    if np.any(good):
        y = np.hstack([Q[:m], QD[:m]])[good]
        partial = _result_from_states(arm, field, F[:m][good], y, control, "forward", "failed", msg, dyn=dyn,
                                      integrator="rk4")
    raise IntegrationError(msg, partial=partial)


def _result_from_states(arm, field, t, y, control, kind, status, message, *, dyn=None, **extra) -> Result:
    """The Result of states y (K, 2n) at times t; ``dyn``: the compiled dynamics of an RK4 run, whose generated
    forward_one gives q̈ (no other kernel of the structure compiled for it)."""
    n = arm.n
    q, qd = y[:, :n], y[:, n:]
    if isinstance(control, Feedforward):  # a function of time alone, whose reference takes every sample at once
        tau = np.asarray(control(np.asarray(t, dtype=float), None, None), dtype=float).reshape(len(t), n)
    else:
        tau = np.array([control(ti, qi, qdi) for ti, qi, qdi in zip(t, q, qd)]).reshape(len(t), n)
    if dyn is not None and np.isfinite(y).all() and np.isfinite(tau).all():
        qdd = accelerations(dyn, q, qd, tau)
        if not np.isfinite(qdd).all():
            qdd = forward_dynamics(arm, field, q, qd, tau)  # (its message names the joint)
    else:
        qdd = forward_dynamics(arm, field, q, qd, tau)
    parts = decompose(arm, field, q, qd, qdd)
    extra.setdefault("integrator", "solve_ivp" if kind == "forward" else "")
    return Result(np.asarray(t), q, qd, qdd, tau, parts, arm, field, kind, status, message, **extra)
