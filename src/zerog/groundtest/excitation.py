"""Excitation design: a periodic joint motion that lets the next ground test identify what matters.

Trajectory: a finite Fourier series per joint (J. Swevers, C. Ganseman,
D. B. Tükel, J. De Schutter, H. Van Brussel, "Optimal robot excitation and
identification", IEEE Transactions on Robotics and Automation 13(5), 1997,
pp. 730–740), with fundamental frequency ω_f = 2π·f_f and L harmonics:

    q_j(t)  = q0_j + Σ_l [ a_jl/(ω_f·l)·sin(ω_f·l·t) − b_jl/(ω_f·l)·cos(ω_f·l·t) ]
    q̇_j(t)  = Σ_l [ a_jl·cos(ω_f·l·t) + b_jl·sin(ω_f·l·t) ]
    q̈_j(t)  = Σ_l ω_f·l·[ −a_jl·sin(ω_f·l·t) + b_jl·cos(ω_f·l·t) ]

It is periodic (period 1/f_f), so a test can repeat it and average periods,
and its spectrum is known: the harmonics l·f_f only, well below the
differentiator's cut-off.

Design (:func:`design_excitation`): the coefficients (a, b, q0) minimise the
condition number of the regressor (:mod:`zerog.groundtest.identification`,
columns scaled to unit norm) along the motion, q0 held at the scenario's start
posture, subject to, at every sample:
the joint limits; the joint speed and acceleration limits; the rotation
servo's speed and acceleration limits (the boom follows joint 1: |q̇_1|,
|q̈_1|); the linear servos' (each carriage follows its point's radial
coordinate on the boom); and the cable angle (the lag of a second-order servo
loop at speed v is about 2ζ·v/ω, plus half a sample period and the latency
of a sampled measurement, and a/ω² at acceleration a, so the cable leans by
atan(lag / cable length)). The limits are kept by construction: every candidate's amplitudes
are scaled down to the largest multiple that keeps all of them with 2 % to
spare (speeds, accelerations and the lag estimate grow with the amplitude),
so the search over the coefficients is unconstrained: scipy.optimize.minimize
(L-BFGS-B, finite-difference gradients) from a few seeded starts. Every limit
is checked again on a four times finer time grid afterwards.

Ramps (:class:`RampedExcitation`): a rig starts and ends at rest, so the
periodic motion F(t) is blended in from the start posture q0 and back out:

    q(t) = q0 + w(t)·(F(t) − q0),   w = B(t/T_r) on the ramp-in, 1 between, B((t_end − t)/T_r) on the ramp-out,
    B(s) = 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷  (the septic smoothstep: B' = 140s³(1−s)³, B'' = 420s²(1−s)²(1−2s))

B and its first three derivatives are 0 at s = 0 and B − 1 and they are 0 at
s = 1, so the motion is C³ everywhere (a C³ blend) and starts and ends at q0
with q̇ = q̈ = q⃛ = 0. Every limit is kept along the whole motion, ramps
included (q̇ = ẇ·(F − q0) + w·Ḟ and q̈ = ẅ·(F − q0) + 2ẇ·Ḟ + w·F̈ there), and
the condition number is that of the periodic part (what a test averages).
The limits come from the scenario (joint limits ``arm.links[k].limits``;
speed and acceleration ``arm.links[k].velocity_limit`` /
``acceleration_limit``, or ``arm.velocity_limit`` / ``acceleration_limit``
for a catalogue arm; the rig's servo limits) or, where the scenario has none,
from the options (``--max-joint-speed``, ``--max-joint-acc``,
``--max-excursion-deg``, ``--max-cable-angle-deg``); each is reported with
its name, unit and where it came from (:class:`Limit`).
"""

from __future__ import annotations

import json
import math
from dataclasses import KW_ONLY, dataclass
from pathlib import Path

import numpy as np

from ..errors import IdentificationError, TrajectoryError
from ..trajectory import FromStart, Trajectory
from ..kinematics import frames, joint_axes
from ..linalg import guarded
from .identification import RigDesign, regressor, servo_lag
from ..scenario import load
from ..report.figures import excitation_figure as draw, png_bytes
from .. import __version__
from ..report.files import csv_bytes
from ..report.outdir import write_run

__all__ = ["FourierTrajectory", "RampedExcitation", "Excitation", "Limit", "design_excitation", "write_excitation",
           "check_excitation_options", "EXCITE_LIMITS",
           "excitation_figure", "regressor_condition", "motion_limits", "blend"]


@dataclass(frozen=True, eq=False)
class FourierTrajectory(FromStart):
    """Swevers' finite Fourier series (module docstring). Periodic; held at its t_end state outside the span.

    Parameters
    ----------
    q0 : (n,) rad (m)
    a, b : (n, L) rad/s (m/s): the velocity amplitudes of the sine-derived and cosine-derived terms
    f0 : fundamental frequency f_f, Hz
    duration : s (default: one period);  t0 : start, s

    >>> import numpy as np
    >>> tr = FourierTrajectory(np.zeros(1), np.array([[0.2]]), np.array([[0.0]]), f0=0.1)
    >>> [round(float(x), 9) for x in (tr(2.5)[0][0], tr(2.5)[1][0])]  # a/(ω)·sin(ω·2.5), a·cos(ω·2.5), ω = 0.2π
    [0.318309886, 0.0]
    """

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    _: KW_ONLY
    f0: float
    duration: float | None = None
    t0: float = 0.0

    def __post_init__(self) -> None:
        q0 = np.array(self.q0, dtype=float).reshape(-1)
        a = np.array(self.a, dtype=float)
        b = np.array(self.b, dtype=float)
        if a.ndim == 1:
            a = a[:, None]
        if b.ndim == 1:
            b = b[:, None]
        if a.shape != b.shape or a.shape[0] != q0.size:
            raise TrajectoryError(f"FourierTrajectory a {a.shape}, b {b.shape}, q0 {q0.shape}; expected (n, L), (n, L), (n,)")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(q0))):
            raise TrajectoryError("FourierTrajectory coefficients hold NaN or inf; expected finite numbers")
        if not (isinstance(self.f0, (int, float)) and math.isfinite(self.f0) and self.f0 > 0):
            raise TrajectoryError(f"FourierTrajectory f0 = {self.f0!r}; expected a frequency > 0 Hz")
        dur = 1.0 / self.f0 if self.duration is None else float(self.duration)
        if not dur > 0:
            raise TrajectoryError(f"FourierTrajectory duration = {self.duration!r}; expected > 0 s")
        for k, v in (("q0", q0), ("a", a), ("b", b)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)
        object.__setattr__(self, "f0", float(self.f0))
        object.__setattr__(self, "duration", dur)
        object.__setattr__(self, "t0", float(self.t0))

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def _span(self, t):
        w = 2 * math.pi * self.f0 * np.arange(1, self.harmonics + 1)  # (L,)
        ph = (t - self.t0)[:, None] * w  # (m, L)
        s, c = np.sin(ph), np.cos(ph)
        q = self.q0 + s @ (self.a / w).T - c @ (self.b / w).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = -s @ (self.a * w).T + c @ (self.b * w).T
        return q, qd, qdd


# ---------------------------------------------------------------------------
# the ramps in and out
# ---------------------------------------------------------------------------


def blend(s):
    """The septic smoothstep B(s) = 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷ and its first two derivatives, s clipped to [0, 1].

    >>> [round(float(x), 12) for x in blend(0.5)]
    [0.5, 2.1875, 0.0]
    """
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    b = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)
    b1 = 140 * s**3 * (1 - s) ** 3
    b2 = 420 * s**2 * (1 - s) ** 2 * (1 - 2 * s)
    return b, b1, b2


@dataclass(frozen=True, eq=False)
class RampedExcitation(Trajectory):
    """A periodic motion blended in from its centre posture at rest and back out (module docstring: C³ blend).

    Parameters
    ----------
    periodic : FourierTrajectory, its ``q0`` the start (and end) posture, rad (m)
    ramp : T_r, the length of each ramp, s, > 0
    cycles : whole periods of the periodic motion between the ramps, ≥ 0

    ``t0`` = 0, ``t_end`` = 2·T_r + cycles·period (``duration``); the periodic motion runs with the clock
    from t = 0, the ramps weighting it. Outside [0, t_end] the motion rests at q0.

    >>> import numpy as np
    >>> f = FourierTrajectory(np.zeros(1), np.array([[0.2]]), np.array([[0.1]]), f0=0.1)
    >>> r = RampedExcitation(f, ramp=5.0, cycles=1)
    >>> [float(abs(x).max()) for x in r(np.array([0.0, r.t_end]))]
    [0.0, 0.0, 0.0]
    """

    periodic: FourierTrajectory
    ramp: float
    cycles: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.periodic, FourierTrajectory):
            raise TrajectoryError(f"RampedExcitation periodic = {self.periodic!r}; expected a FourierTrajectory")
        if not (isinstance(self.ramp, (int, float)) and math.isfinite(self.ramp) and self.ramp > 0):
            raise TrajectoryError(f"RampedExcitation ramp = {self.ramp!r}; expected a time > 0 s")
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 0:
            raise TrajectoryError(f"RampedExcitation cycles = {self.cycles!r}; expected a whole number ≥ 0")
        object.__setattr__(self, "ramp", float(self.ramp))

    @property
    def n(self) -> int:
        return self.periodic.n

    @property
    def t0(self) -> float:
        return 0.0

    @property
    def period(self) -> float:
        return self.periodic.duration

    @property
    def t_end(self) -> float:
        return 2 * self.ramp + self.cycles * self.period

    @property
    def duration(self) -> float:
        return self.t_end

    @property
    def q_start(self) -> np.ndarray:
        """(n,) the posture it starts and ends at, at rest."""
        return self.periodic.q0

    def _span(self, t):
        F, Fd, Fdd = self.periodic._span(t)
        D = F - self.periodic.q0
        Tr, te = self.ramp, self.t_end
        w, w1, w2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        a = t < Tr
        b, b1, b2 = blend(t[a] / Tr)
        w[a], w1[a], w2[a] = b, b1 / Tr, b2 / Tr**2
        z = t > te - Tr
        b, b1, b2 = blend((te - t[z]) / Tr)
        w[z], w1[z], w2[z] = b, -b1 / Tr, b2 / Tr**2
        w, w1, w2 = w[:, None], w1[:, None], w2[:, None]
        return self.periodic.q0 + w * D, w1 * D + w * Fd, w2 * D + 2 * w1 * Fd + w * Fdd


# ---------------------------------------------------------------------------
# design
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Limit:
    """One limit an excitation keeps, as printed: what, the extreme along the motion, the limit, where it came from.

    ``value``: the largest value along the motion (the smallest for a lower limit); ``lower``: the motion must
    stay at or above ``limit``; ``position``: a joint limit (held apart from the amplitude scaling); ``unit``: of
    both; ``source``: the scenario key or the option that set it.
    """

    name: str
    value: float
    limit: float
    unit: str
    source: str
    lower: bool = False
    position: bool = False
    joint: int = -1  # 0-based joint of a joint limit, -1 for the rig's

    def holds(self, tol: float = 0.0) -> bool:
        """value ≤ limit + tol (≥ limit − tol for a lower limit)."""
        return self.value >= self.limit - tol if self.lower else self.value <= self.limit + tol

    def text(self) -> str:
        """``joint 1 angle, lowest: -0.52 rad ≥ lower limit -1.571 rad (arm.links[1].limits): kept``."""
        rel = "≥" if self.lower else "≤"
        kind = "lower limit" if self.lower else ("upper limit" if self.position else "limit")
        ok = self.holds(1e-9)
        rel = rel if ok else ("<" if self.lower else ">")
        state = "kept" if ok else f"BROKEN by {abs(self.value - self.limit):.4g} {self.unit}"
        return f"{self.name}: {self.value:.4g} {self.unit} {rel} {kind} {self.limit:.4g} {self.unit} ({self.source}): {state}"

    def as_dict(self) -> dict:
        return {"value": self.value, "limit": self.limit, "unit": self.unit, "source": self.source,
                "bound": "lower" if self.lower else "upper", "holds": self.holds(1e-9)}


@dataclass(frozen=True, eq=False)
class Excitation:
    """A designed excitation: the motion, its regressor condition number, and every limit it keeps.

    ``trajectory``: the :class:`RampedExcitation` a rig runs (at rest at the start posture at both ends);
    ``periodic``: its periodic part; ``limits``: name → :class:`Limit` along the whole motion; ``within_limits``:
    all of them hold; ``condition``: the condition number of the regressor (columns scaled to unit norm) at
    4·samples evenly spaced instants of one period of the periodic part; ``reference_condition``: that of the
    scenario's own motion at its samples, same parameters;
    ``t, q, qd, qdd``: the written samples (t from 0 to t_end, (K,) s and (K, n)); ``figure_limits``: what
    :func:`excitation_figure` draws.
    """

    trajectory: RampedExcitation
    condition: float
    reference_condition: float
    limits: dict
    within_limits: bool
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    scenario_name: str
    periodic: FourierTrajectory = None
    revolute: tuple = ()
    names: tuple = ()
    figure_limits: dict = None


def regressor_condition(Y: np.ndarray) -> float:
    """Condition number of the stacked regressor (K, n, p) with its columns scaled to unit norm (inf if a column is zero)."""
    A = Y.reshape(-1, Y.shape[-1])
    nrm = np.linalg.norm(A, axis=0)
    if np.any(nrm <= 1e-12 * max(nrm.max(), 1e-300)):
        return math.inf
    As = A / nrm
    ev = np.linalg.eigvalsh(As.T @ As)
    return float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf


class _Rig:
    """What the limits need of the scenario's rig: servo limits and bandwidths, cable geometry."""

    def __init__(self, arm, rig, design):
        self.arm, self.rig, self.design = arm, rig, design
        zeros = np.zeros(arm.n)
        _, o = joint_axes(arm, zeros)
        self.pivot = o[0, :2].copy()
        x1 = frames(arm, zeros)[1, :3, 0]
        self.psi0 = math.atan2(x1[1], x1[0])
        self.top = float(np.array(arm.base)[2, 3]) + (rig.boom_height if rig is not None else 3.0)

    def points(self, q):
        """(M, m, 3) world positions of the suspension points."""
        F = frames(self.arm, q)
        return np.stack([np.einsum("mij,j->mi", F[:, i + 1, :3, :3], p) + F[:, i + 1, :3, 3]
                         for i, p in zip(self.design.links, self.design.points)], axis=1)


def _spectral_derivatives(x: np.ndarray, period: float):
    """First and second time derivatives of samples of a periodic signal over one period (axis 0), by FFT."""
    M = x.shape[0]
    k = np.fft.fftfreq(M, d=period / M) * 2 * math.pi
    X = np.fft.fft(x, axis=0)
    shape = (M,) + (1,) * (x.ndim - 1)
    d1 = np.real(np.fft.ifft(1j * k.reshape(shape) * X, axis=0))
    d2 = np.real(np.fft.ifft(-(k**2).reshape(shape) * X, axis=0))
    return d1, d2


@dataclass(frozen=True)
class JointBounds:
    """The limits an excitation keeps per joint, with where each came from (n joints; SI: rad or m per joint).

    speed, acc : (n,) |q̇|, |q̈| limits;  span : (n,) largest |q − q0|;  cable : rad, largest cable angle;
    sources : {("speed" | "acc" | "span" | "q", j): text}, ("cable", -1) for the cable;  units : (n,) "rad" or "m"
    """

    speed: np.ndarray
    acc: np.ndarray
    span: np.ndarray
    cable: float
    sources: dict
    units: tuple


def joint_bounds(scenario, *, max_joint_speed: float | None, max_joint_acc: float | None, span_deg: float,
                 max_cable_angle_deg: float) -> JointBounds:
    """Each joint's speed and acceleration limit from the scenario (``velocity_limit``, ``acceleration_limit``), else
    from the option; the excursion and the cable angle from the options. IdentificationError when neither gives one."""
    arm = scenario.arm
    lines = scenario.lines if isinstance(scenario.lines, dict) else {}
    sources = {}
    speed, acc = arm.qd_max.copy(), arm.qdd_max.copy()
    units = tuple("rad" if r else "m" for r in arm.revolute)
    for arr, key, opt, what, value in ((speed, "velocity_limit", "--max-joint-speed", "speed", max_joint_speed),
                                       (acc, "acceleration_limit", "--max-joint-acc", "acc", max_joint_acc)):
        for j in range(arm.n):
            if math.isfinite(arr[j]):
                sources[(what, j)] = (f"arm.links[{j + 1}].{key}" if f"arm.links[{j + 1}].{key}" in lines else
                                      f"arm.{key}[{j + 1}]" if f"arm.{key}" in lines else
                                      f"the scenario's {key} of joint {j + 1}")
                continue
            if value is None or not (math.isfinite(value) and value > 0):
                raise IdentificationError(f"joint {j + 1} has no {what.replace('acc', 'acceleration')} limit: give "
                                          f"arm.links[{j + 1}].{key} in the scenario (arm.{key} for a catalogue arm) "
                                          f"or {opt} > 0")
            arr[j] = value
            sources[(what, j)] = f"{opt} = {value:g}"
    if not (span_deg > 0 and max_cable_angle_deg > 0):
        raise IdentificationError(f"--max-excursion-deg = {span_deg!r} and --max-cable-angle-deg = "
                                  f"{max_cable_angle_deg!r}; expected angles > 0 degrees")
    span = np.where(arm.revolute, math.radians(span_deg), math.inf)
    for j in range(arm.n):
        sources[("span", j)] = f"--max-excursion-deg = {span_deg:g}"
        lo_hi = arm.qlim[j]
        if np.all(np.isfinite(lo_hi)):
            key = next((k for k in (f"arm.links[{j + 1}].limits", f"arm.links[{j + 1}].limits_deg") if k in lines),
                       None)
            sources[("q", j)] = key or f"the {arm.name} arm's joint {j + 1} limits"
    sources[("cable", -1)] = f"--max-cable-angle-deg = {max_cable_angle_deg:g}"
    return JointBounds(speed, acc, span, math.radians(max_cable_angle_deg), sources, units)


def motion_limits(arm, rig, design, t, q, qd, qdd, period, *, q_center, bounds: JointBounds) -> dict:
    """Every limit along a motion sampled evenly over one period of it (a rest-to-rest motion is one period):
    name → :class:`Limit`.

    Cable angle: the estimate of the module docstring (servo lag × speed + a/ω²), 0 for an ideal rig.
    """
    out = {}
    lim = arm.qlim
    src = bounds.sources
    for j in range(arm.n):
        u = bounds.units[j]
        lo, hi = lim[j]
        if math.isfinite(hi):
            nm = f"joint {j + 1} position, highest"
            out[nm] = Limit(nm, float(np.max(q[:, j])), float(hi), u, src.get(("q", j), "the arm"), position=True,
                            joint=j)
        if math.isfinite(lo):
            nm = f"joint {j + 1} position, lowest"
            out[nm] = Limit(nm, float(np.min(q[:, j])), float(lo), u, src.get(("q", j), "the arm"), lower=True,
                            position=True, joint=j)
        if math.isfinite(bounds.span[j]):
            nm = f"joint {j + 1} excursion from the start posture"
            out[nm] = Limit(nm, float(np.max(np.abs(q[:, j] - q_center[j]))), float(bounds.span[j]), u,
                            src[("span", j)])
        nm = f"joint {j + 1} speed |q̇{j + 1}|"
        out[nm] = Limit(nm, float(np.max(np.abs(qd[:, j]))), float(bounds.speed[j]), f"{u}/s", src[("speed", j)])
        nm = f"joint {j + 1} acceleration |q̈{j + 1}|"
        out[nm] = Limit(nm, float(np.max(np.abs(qdd[:, j]))), float(bounds.acc[j]), f"{u}/s²", src[("acc", j)])
    if rig is None:
        return out
    geo = _Rig(arm, rig, design)
    psi = q[:, 0] + geo.psi0
    P = geo.points(q)  # (M, m, 3)
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    r = np.einsum("mki,mi->mk", P[:, :, :2] - geo.pivot, e)
    rd, rdd = _spectral_derivatives(r, period)
    rot, lin = rig.rotation, rig.linear
    if math.isfinite(rot.v_max):
        nm = "rotation servo speed |ψ̇| = |q̇1|"
        out[nm] = Limit(nm, float(np.max(np.abs(qd[:, 0]))), rot.v_max, "rad/s", "rig.rotation.v_max")
    if math.isfinite(rot.a_max):
        nm = "rotation servo acceleration |ψ̈| = |q̈1|"
        out[nm] = Limit(nm, float(np.max(np.abs(qdd[:, 0]))), rot.a_max, "rad/s²", "rig.rotation.a_max")
    for k in range(r.shape[1]):
        if math.isfinite(lin.v_max):
            nm = f"carriage {k + 1} speed"
            out[nm] = Limit(nm, float(np.max(np.abs(rd[:, k]))), lin.v_max, "m/s", "rig.linear.v_max")
        if math.isfinite(lin.a_max):
            nm = f"carriage {k + 1} acceleration"
            out[nm] = Limit(nm, float(np.max(np.abs(rdd[:, k]))), lin.a_max, "m/s²", "rig.linear.a_max")
        if rig.ideal:
            ang = np.zeros(r.shape[0])
        else:
            lag_r, lag_l = servo_lag(rot, rig.measurement), servo_lag(lin, rig.measurement)
            radial = lag_l * np.abs(rd[:, k]) + np.abs(rdd[:, k]) / lin.omega**2
            tang = np.abs(r[:, k]) * (lag_r * np.abs(qd[:, 0]) + np.abs(qdd[:, 0]) / rot.omega**2)
            ang = np.arctan(np.hypot(radial, tang) / np.maximum(geo.top - P[:, k, 2], 1e-3))
        nm = f"cable {k + 1} angle from vertical (servo-lag estimate)"
        out[nm] = Limit(nm, float(np.max(ang)), bounds.cable, "rad", bounds.sources[("cable", -1)])
    return out


#: The documented bounds of an excitation design (README "Limits"): what the optimiser and the written file can take
EXCITE_LIMITS = {
    "harmonics": 20,  # per joint: 2·n·L coefficients, each a finite-difference gradient column (Swevers et al.: 5)
    "rate_hz": 1e4,  # the written trajectory's sample rate, Hz (a rig's measure → command loop: 1 kHz on paper-rig)
    "samples": 200_001,  # samples of trajectory.csv: what a [trajectory] type = "table" scenario may hold
    "periods": 1000,  # the whole motion (ramps and cycles) in periods: the limit checks sample each period
    "starts": 100,  # optimiser starts
}


def _whole(name: str, v, lo: int, hi: int, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise IdentificationError(f"{name} = {v!r}; expected a whole number of {what} from {lo} to {hi}")
    return int(v)


def _positive(name: str, v, hi: float, unit: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
            math.isfinite(v) and 0 < v <= hi):
        raise IdentificationError(f"{name} = {v!r}{' ' + unit if unit else ''}; expected a finite number > 0 and at "
                                  f"most {hi:g}{' ' + unit if unit else ''}")
    return float(v)


def check_excitation_options(*, harmonics, period, rate_hz, ramp=None, cycles=1, starts=2, seed=0, maxiter=30,
                             samples=96) -> float:
    """Refuse options :func:`design_excitation` cannot honour within :data:`EXCITE_LIMITS`, before any work; the ramp
    (s; default one period). IdentificationError naming the option, its value and the bound."""
    L = EXCITE_LIMITS
    _whole("harmonics", harmonics, 1, L["harmonics"], "harmonics")
    _whole("cycles", cycles, 0, L["periods"], "periods between the ramps")
    _whole("starts", starts, 1, L["starts"], "optimiser starts")
    _whole("maxiter", maxiter, 1, 10_000, "optimiser iterations")
    _whole("samples", samples, 8, 10_000, "limit-check samples per period")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise IdentificationError(f"seed = {seed!r}; expected a whole number ≥ 0")
    period = _positive("period", period, 1e6, "s")
    rate_hz = _positive("rate_hz", rate_hz, L["rate_hz"], "Hz")
    ramp = period if ramp is None else _positive("ramp", ramp, 1e6, "s")
    total = 2 * ramp + cycles * period
    if total / period > L["periods"]:
        raise IdentificationError(f"ramps of {ramp:g} s and {cycles} cycle(s) of {period:g} s make {total / period:.4g} "
                                  f"periods; expected at most {L['periods']} (shorter ramps or fewer cycles)")
    k = int(round(total * rate_hz)) + 1
    if k > L["samples"]:
        raise IdentificationError(f"{total:g} s of motion at {rate_hz:g} Hz makes {k} samples; expected at most "
                                  f"{L['samples']} in trajectory.csv (a lower rate_hz or a shorter motion)")
    if rate_hz * period < 2 * harmonics:
        raise IdentificationError(f"rate_hz = {rate_hz:g} Hz samples the highest harmonic ({harmonics / period:g} Hz) "
                                  f"fewer than twice a period; expected at least {2 * harmonics / period:g} Hz")
    return ramp


@guarded("the excitation design (zerog.groundtest.design_excitation)")
def design_excitation(scenario, *, harmonics: int = 3, period: float = 10.0, rate_hz: float = 100.0,
                      max_cable_angle_deg: float = 1.0, span_deg: float = 45.0, max_joint_speed: float | None = 1.0,
                      max_joint_acc: float | None = 2.0, ramp: float | None = None, cycles: int = 1, seed: int = 0,
                      starts: int = 2, maxiter: int = 30, samples: int = 96) -> Excitation:
    """Design a Fourier-series excitation for a scenario's arm and rig, ramped in and out (module docstring).

    The motion starts at the scenario's start posture (q0 of its trajectory) at rest, ramps in over ``ramp`` s
    (default: one period), runs ``cycles`` periods, ramps out back to rest there. Along all of it: the arm's joint
    limits; each joint within ``span_deg`` of the start posture; each joint's speed and acceleration within the
    scenario's ``velocity_limit`` / ``acceleration_limit``, or ``max_joint_speed`` rad/s (m/s) and
    ``max_joint_acc`` rad/s² (m/s²) where it gives none (None: the scenario must give them); the rig's servo limits;
    the estimated cable angle within ``max_cable_angle_deg``. ``samples``: time samples per period the optimiser
    checks the limits at.
    """
    from scipy.optimize import minimize

    ramp = check_excitation_options(harmonics=harmonics, period=period, rate_hz=rate_hz, ramp=ramp, cycles=cycles,
                                    starts=starts, seed=seed, maxiter=maxiter, samples=samples)
    if isinstance(scenario, str) or hasattr(scenario, "__fspath__"):
        scenario = load(scenario)
    arm = scenario.arm
    bounds = joint_bounds(scenario, max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc, span_deg=span_deg,
                          max_cable_angle_deg=max_cable_angle_deg)
    design = RigDesign.from_scenario(scenario)
    rig = scenario.rig
    n, L = arm.n, harmonics
    f0 = 1.0 / period
    q_center = np.asarray(scenario.trajectory(scenario.t[0])[0], float)
    total = 2 * ramp + cycles * period
    ts = np.arange(samples) * period / samples  # the periodic part, for the condition number
    m_all = max(samples, int(math.ceil(samples * total / period)))
    ta = np.arange(m_all) * total / m_all  # the whole motion, one period of its periodic extension

    def unpack(x):
        return q_center, x[:n * L].reshape(n, L), x[n * L:].reshape(n, L)

    def ramped(x):
        q0, a, b = unpack(x)
        return RampedExcitation(FourierTrajectory(q0, a, b, f0=f0, duration=period), ramp=ramp, cycles=cycles)

    def limits_of(x, t=ta):
        q, qd, qdd = ramped(x)._span(t)
        return motion_limits(arm, rig, design, t, q, qd, qdd, total, q_center=q_center, bounds=bounds)

    lim_q = arm.qlim
    margin_q = np.where(arm.revolute, math.radians(1.0), 1e-3)  # kept from the joint limits while optimising

    def keeps(lims) -> bool:
        for v in lims.values():
            if v.position:
                if not (v.value >= v.limit + margin_q[v.joint] if v.lower else v.value <= v.limit - margin_q[v.joint]):
                    return False
            elif not v.value <= 0.98 * v.limit:
                return False
        return True

    def feasible(x, verify: bool = True):
        """x with its amplitudes scaled so that every limit holds with 2 % to spare. The motion's deviation from q0
        is linear in a, b (ramps included): joint excursions, speeds and accelerations scale exactly with the
        amplitude, the carriages' motion and the lag estimate nearly so; ``verify`` re-checks the scaled motion and
        shrinks it until everything holds."""
        q, qd, qdd = ramped(x)._span(ta)
        lims = motion_limits(arm, rig, design, ta, q, qd, qdd, total, q_center=q_center, bounds=bounds)
        ratios = [0.98 * v.limit / v.value for v in lims.values() if not v.position and v.limit > 0 and v.value > 0]
        dev = q - q_center
        for j in range(n):  # the joint limits themselves, about the start posture
            lo, hi = lim_q[j]
            if math.isfinite(hi) and dev[:, j].max() > 0:
                ratios.append((hi - margin_q[j] - q_center[j]) / dev[:, j].max())
            if math.isfinite(lo) and dev[:, j].min() < 0:
                ratios.append((q_center[j] - lo - margin_q[j]) / -dev[:, j].min())
        alpha = max(min(ratios + [1.0]), 0.0)
        if not verify:
            return alpha * x
        for _ in range(30):
            xs = alpha * x
            if keeps(limits_of(xs)):
                return xs
            alpha *= 0.9
        return 1e-6 * x

    cache: dict = {}

    def objective(x):
        """log condition number of the regressor along the periodic part, scaled into the limits."""
        key = x.tobytes()
        if key not in cache:
            if len(cache) > 4096:
                cache.clear()
            q0, a, b = unpack(feasible(x, verify=False))
            q, qd, qdd = FourierTrajectory(q0, a, b, f0=f0, duration=period)._span(ts)
            c = regressor_condition(regressor(arm, design, q, qd, qdd, with_arm=False)[0])
            cache[key] = math.log(c) if math.isfinite(c) else 50.0
        return cache[key]

    rng = np.random.default_rng(seed)
    best = None
    for s in range(starts):
        x = np.concatenate([(rng.normal(0, 1, (n, L)) / np.arange(1, L + 1)).ravel(),
                            (rng.normal(0, 1, (n, L)) / np.arange(1, L + 1)).ravel()])
        r = minimize(objective, x, method="L-BFGS-B", options={"maxiter": maxiter, "eps": 1e-4})
        for cand in (r.x, x):
            val = objective(cand)
            if best is None or val < best[0]:
                best = (val, feasible(cand))
    traj = ramped(best[1])
    periodic = traj.periodic
    t = np.linspace(0.0, total, int(round(total * rate_hz)) + 1)  # both ends: at rest at the start posture
    q, qd, qdd = traj(t)
    # limits checked again, without the optimiser's margins, on a four times finer grid and on the written samples
    tt = np.arange(4 * m_all) * total / (4 * m_all)
    lims = motion_limits(arm, rig, design, tt, *traj._span(tt), total, q_center=q_center, bounds=bounds)
    written = motion_limits(arm, None, design, t, q, qd, qdd, total, q_center=q_center, bounds=bounds)
    for k, v in written.items():  # the joint limits on the written samples too: the larger excursion of the two
        w = lims[k]
        lims[k] = v if (v.value < w.value if v.lower else v.value > w.value) else w
    ok = all(v.holds(1e-9 * max(1.0, abs(v.limit))) for v in lims.values())
    qf, qdf, qddf = periodic._span(np.arange(4 * samples) * period / (4 * samples))
    c = regressor_condition(regressor(arm, design, qf, qdf, qddf, with_arm=False)[0])
    qr_, qdr, qddr = scenario.trajectory(scenario.t)
    c_ref = regressor_condition(regressor(arm, design, qr_, qdr, qddr, with_arm=False)[0])
    fig = {}
    for j in range(n):
        u = bounds.units[j]
        lo, hi = arm.qlim[j]
        fig[(j, "q")] = [(float(v), f"joint limit ({bounds.sources.get(('q', j), 'arm')})" if i == 0 else None)
                         for i, v in enumerate(x for x in (lo, hi) if math.isfinite(x))]
        if math.isfinite(bounds.span[j]):
            fig[(j, "q")] += [(float(q_center[j] + sg * bounds.span[j]), f"excursion ({bounds.sources[('span', j)]})"
                               if sg > 0 else None) for sg in (1, -1)]
        fig[(j, "qd")] = [(float(bounds.speed[j]), f"{bounds.speed[j]:.3g} {u}/s ({bounds.sources[('speed', j)]})")]
        fig[(j, "qdd")] = [(float(bounds.acc[j]), f"{bounds.acc[j]:.3g} {u}/s² ({bounds.sources[('acc', j)]})")]
        if j == 0 and rig is not None:
            if math.isfinite(rig.rotation.v_max):
                fig[(0, "qd")].append((rig.rotation.v_max, f"{rig.rotation.v_max:.3g} rad/s (rig.rotation.v_max)"))
            if math.isfinite(rig.rotation.a_max):
                fig[(0, "qdd")].append((rig.rotation.a_max, f"{rig.rotation.a_max:.3g} rad/s² (rig.rotation.a_max)"))
    return Excitation(traj, c, c_ref, lims, ok, t, q, qd, qdd, scenario.name, periodic, tuple(bool(r) for r in arm.revolute),
                      tuple(lk.name or f"link {j + 1}" for j, lk in enumerate(arm.links)), fig)


def excitation_figure(ex: Excitation):
    """The motion of every joint (q, q̇, q̈) with the limits it keeps (:func:`zerog.report.figures.excitation_figure`)."""
    tr = ex.trajectory
    # one legend entry per limit: the lower excursion line unlabelled
    lim = {k: [(v, lab or "_nolegend_") for v, lab in vals] for k, vals in (ex.figure_limits or {}).items()}
    return draw(ex.t, ex.q, ex.qd, ex.qdd, names=list(ex.names), revolute=list(ex.revolute), limits=lim,
                ramp=(tr.ramp, tr.t_end - tr.ramp),
                title=f"excitation for {ex.scenario_name}: ramp in {tr.ramp:g} s, {tr.cycles} period"
                      f"{'s' if tr.cycles != 1 else ''} of {tr.period:g} s, ramp out {tr.ramp:g} s (shaded: the ramps)")


#: Name patterns of the files ``zerog excite`` writes (a file zerog did not write matching one is refused before
#: anything is computed: :func:`zerog.report.outdir.claim`).
OUTPUT_PATTERNS = ("trajectory.csv", "*.png", "summary.json")


def write_excitation(ex: Excitation, out) -> list:
    """trajectory.csv (t_s, q<k>_rad, qd<k>_rad_s, qdd<k>_rad_s2; _m, _m_s, _m_s2 for a prismatic joint: what a
    ``[trajectory] type = "table"`` reads), motion.png (the motion and its limits), summary.json (coefficients,
    ramps, condition, limits)."""
    out = Path(out)
    n = ex.q.shape[1]
    rev = ex.revolute or (True,) * n
    pu = ["rad" if r else "m" for r in rev]
    hdr = (["t_s"] + [f"q{k + 1}_{pu[k]}" for k in range(n)] + [f"qd{k + 1}_{pu[k]}_s" for k in range(n)]
           + [f"qdd{k + 1}_{pu[k]}_s2" for k in range(n)])
    files = [("trajectory.csv", csv_bytes(hdr, np.column_stack([ex.t, ex.q, ex.qd, ex.qdd])))]
    files.append(("motion.png", png_bytes(excitation_figure(ex))))
    rt = ex.trajectory
    tr = ex.periodic if ex.periodic is not None else rt.periodic
    summ = {
        "zerog": __version__, "kind": "excitation design", "scenario": ex.scenario_name,
        "trajectory": {"type": "finite Fourier series (Swevers et al. 1997), ramped in and out",
                       "f0_hz": tr.f0, "period_s": tr.duration, "harmonics": tr.harmonics, "q0_rad": tr.q0.tolist(),
                       "a_rad_s": tr.a.tolist(), "b_rad_s": tr.b.tolist(),
                       "formula": "q_j = q0_j + Σ_l a_jl/(ω l)·sin(ω l t) − b_jl/(ω l)·cos(ω l t), ω = 2π f0",
                       "ramp_s": rt.ramp, "cycles": rt.cycles, "duration_s": rt.t_end,
                       "blend": "q = q0 + w(t)·(F(t) − q0), w = B(t/ramp) in, B((t_end − t)/ramp) out, "
                                "B(s) = 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷ (C³: at rest, q̈ = q⃛ = 0 at both ends)"},
        "condition_number": ex.condition, "reference_condition_number": ex.reference_condition,
        "reference": "the scenario's own trajectory, same regressor (columns scaled to unit norm)",
        "limits": {k: v.as_dict() for k, v in ex.limits.items()},
        "within_limits": ex.within_limits,
        "files": ["trajectory.csv", "motion.png", "summary.json"],
    }
    files.append(("summary.json", (json.dumps(summ, indent=2) + "\n").encode("utf-8")))
    return write_run(out, files)  # one whole run (zerog.report.outdir)
