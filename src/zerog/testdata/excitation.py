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
condition number of the regressor (:mod:`zerog.testdata.identification`,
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
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from ..trajectory import Trajectory

__all__ = ["FourierTrajectory", "Excitation", "design_excitation", "write_excitation", "regressor_condition",
           "motion_limits"]


@dataclass(frozen=True, eq=False)
class FourierTrajectory(Trajectory):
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
        from ..errors import TrajectoryError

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
    def n(self) -> int:
        return self.q0.size

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration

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
# design
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Excitation:
    """A designed excitation: the trajectory, its regressor condition number, and every limit with its value.

    ``limits``: name → (largest value along the motion, limit, unit); ``within_limits``: all of them hold.
    ``condition``: the condition number of the regressor (columns scaled to unit norm) at the
    4·samples evenly spaced instants of one period where the limits are checked again;
    ``reference_condition``: the condition number of the scenario's own motion at its samples, same parameters.
    """

    trajectory: FourierTrajectory
    condition: float
    reference_condition: float
    limits: dict
    within_limits: bool
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    scenario_name: str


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
        from ..kinematics import frames, joint_axes

        self.arm, self.rig, self.design = arm, rig, design
        zeros = np.zeros(arm.n)
        _, o = joint_axes(arm, zeros)
        self.pivot = o[0, :2].copy()
        x1 = frames(arm, zeros)[1, :3, 0]
        self.psi0 = math.atan2(x1[1], x1[0])
        self.top = float(np.array(arm.base)[2, 3]) + (rig.boom_height if rig is not None else 3.0)

    def points(self, q):
        """(M, m, 3) world positions of the suspension points."""
        from ..kinematics import frames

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


def motion_limits(arm, rig, design, t, q, qd, qdd, period, *, q_center, span, max_joint_speed, max_joint_acc,
                  max_cable_angle, margin=0.0):
    """Every limit along a periodic motion sampled over one period: name → (value, limit, unit); value ≤ limit holds.

    Cable angle: the estimate of the module docstring (servo lag × speed + a/ω²), 0 for an ideal rig.
    """
    from .identification import servo_lag

    out = {}
    lim = arm.qlim
    for j in range(arm.n):
        lo, hi = lim[j]
        if math.isfinite(lo):
            out[f"joint {j + 1} below its upper limit"] = (float(np.max(q[:, j]) - hi + margin), 0.0, "rad")
            out[f"joint {j + 1} above its lower limit"] = (float(lo - np.min(q[:, j]) + margin), 0.0, "rad")
        out[f"joint {j + 1} excursion from the start posture"] = (float(np.max(np.abs(q[:, j] - q_center[j]))), span, "rad")
        out[f"joint {j + 1} speed"] = (float(np.max(np.abs(qd[:, j]))), max_joint_speed, "rad/s")
        out[f"joint {j + 1} acceleration"] = (float(np.max(np.abs(qdd[:, j]))), max_joint_acc, "rad/s²")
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
        out["rotation servo speed"] = (float(np.max(np.abs(qd[:, 0]))), rot.v_max, "rad/s")
    if math.isfinite(rot.a_max):
        out["rotation servo acceleration"] = (float(np.max(np.abs(qdd[:, 0]))), rot.a_max, "rad/s²")
    for k in range(r.shape[1]):
        if math.isfinite(lin.v_max):
            out[f"carriage {k + 1} speed"] = (float(np.max(np.abs(rd[:, k]))), lin.v_max, "m/s")
        if math.isfinite(lin.a_max):
            out[f"carriage {k + 1} acceleration"] = (float(np.max(np.abs(rdd[:, k]))), lin.a_max, "m/s²")
        if rig.ideal:
            ang = np.zeros(r.shape[0])
        else:
            lag_r, lag_l = servo_lag(rot, rig.measurement), servo_lag(lin, rig.measurement)
            radial = lag_l * np.abs(rd[:, k]) + np.abs(rdd[:, k]) / lin.omega**2
            tang = np.abs(r[:, k]) * (lag_r * np.abs(qd[:, 0]) + np.abs(qdd[:, 0]) / rot.omega**2)
            ang = np.arctan(np.hypot(radial, tang) / np.maximum(geo.top - P[:, k, 2], 1e-3))
        out[f"cable {k + 1} angle (servo-lag estimate)"] = (float(np.max(ang)), max_cable_angle, "rad")
    return out


def design_excitation(scenario, *, harmonics: int = 3, period: float = 10.0, rate_hz: float = 100.0,
                      max_cable_angle_deg: float = 1.0, span_deg: float = 45.0, max_joint_speed: float = 1.0,
                      max_joint_acc: float = 2.0, seed: int = 0, starts: int = 2, maxiter: int = 30,
                      samples: int = 96) -> Excitation:
    """Design a Fourier-series excitation for a scenario's arm and rig (module docstring).

    The joints stay within ``span_deg`` of the scenario's start posture (q0 of its trajectory) and the
    arm's limits; joint speed/acceleration at most ``max_joint_speed`` rad/s and ``max_joint_acc`` rad/s²
    and the rig's servo limits; the estimated cable angle at most ``max_cable_angle_deg``.
    """
    from scipy.optimize import minimize

    from ..errors import IdentificationError
    from .identification import RigDesign, regressor

    if isinstance(scenario, str) or hasattr(scenario, "__fspath__"):
        from ..scenario import load

        scenario = load(scenario)
    if not (isinstance(harmonics, int) and harmonics >= 1):
        raise IdentificationError(f"harmonics = {harmonics!r}; expected an integer ≥ 1")
    if not (period > 0 and rate_hz > 0 and max_cable_angle_deg > 0 and span_deg > 0):
        raise IdentificationError("period, rate, cable angle and span must be > 0")
    arm = scenario.arm
    design = RigDesign.from_scenario(scenario)
    rig = scenario.rig
    n, L = arm.n, harmonics
    f0 = 1.0 / period
    q_center = np.asarray(scenario.trajectory(scenario.t[0])[0], float)
    span = math.radians(span_deg)
    cable = math.radians(max_cable_angle_deg)
    ts = np.arange(samples) * period / samples

    def unpack(x):
        return q_center, x[:n * L].reshape(n, L), x[n * L:].reshape(n, L)

    def motion(x, t):
        q0, a, b = unpack(x)
        return FourierTrajectory(q0, a, b, f0=f0, duration=period)._span(t)

    def limits_of(x):
        q, qd, qdd = motion(x, ts)
        return motion_limits(arm, rig, design, ts, q, qd, qdd, period, q_center=q_center, span=span,
                             max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc, max_cable_angle=cable,
                             margin=math.radians(1.0))

    lim_q = arm.qlim
    margin_q = math.radians(1.0)

    def feasible(x, verify: bool = True):
        """x with its amplitudes scaled so that every limit holds with 2 % to spare. The series is linear in a, b:
        joint excursions, speeds and accelerations scale exactly with the amplitude, the carriages' motion and the
        lag estimate nearly so; ``verify`` re-checks the scaled motion and shrinks it until everything holds."""
        q, qd, qdd = motion(x, ts)
        lims = motion_limits(arm, rig, design, ts, q, qd, qdd, period, q_center=q_center, span=span,
                             max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc, max_cable_angle=cable)
        ratios = [0.98 * lim / v for v, lim, _ in lims.values() if lim > 0 and v > 0]
        dev = q - q_center
        for j in range(n):  # the joint limits themselves, about the start posture
            lo, hi = lim_q[j]
            if math.isfinite(hi) and dev[:, j].max() > 0:
                ratios.append((hi - margin_q - q_center[j]) / dev[:, j].max())
            if math.isfinite(lo) and dev[:, j].min() < 0:
                ratios.append((q_center[j] - lo - margin_q) / -dev[:, j].min())
        alpha = min(ratios + [1.0])
        if not verify:
            return alpha * x
        for _ in range(30):
            xs = alpha * x
            if all(v <= (0.98 * lim if lim > 0 else lim) for v, lim, _ in limits_of(xs).values()):
                return xs
            alpha *= 0.9
        return 1e-6 * x

    cache: dict = {}

    def objective(x):
        """log condition number of the regressor along the motion scaled into the limits."""
        key = x.tobytes()
        if key not in cache:
            if len(cache) > 4096:
                cache.clear()
            q, qd, qdd = motion(feasible(x, verify=False), ts)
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
    q0, a, b = unpack(best[1])
    traj = FourierTrajectory(q0, a, b, f0=f0, duration=period)
    t = np.arange(0.0, period, 1.0 / rate_hz)
    q, qd, qdd = traj(t)
    # limits checked again on the written samples, without the optimiser's margin
    tt = np.arange(4 * samples) * period / (4 * samples)
    qf, qdf, qddf = traj._span(tt)
    lims = motion_limits(arm, rig, design, tt, qf, qdf, qddf, period, q_center=q_center, span=span,
                         max_joint_speed=max_joint_speed, max_joint_acc=max_joint_acc, max_cable_angle=cable)
    ok = all(v <= lim + 1e-9 for v, lim, _ in lims.values())
    c = regressor_condition(regressor(arm, design, qf, qdf, qddf, with_arm=False)[0])
    qr_, qdr, qddr = scenario.trajectory(scenario.t)
    c_ref = regressor_condition(regressor(arm, design, qr_, qdr, qddr, with_arm=False)[0])
    return Excitation(traj, c, c_ref, lims, ok, t, q, qd, qdd, scenario.name)


def write_excitation(ex: Excitation, out) -> list:
    """trajectory.csv (t_s, q<k>_rad, qd<k>_rad_s, qdd<k>_rad_s2), summary.json (coefficients, condition, limits)."""
    from pathlib import Path

    from .. import __version__
    from ..report.files import write_csv, write_json

    out = Path(out)
    n = ex.q.shape[1]
    hdr = (["t_s"] + [f"q{k}_rad" for k in range(1, n + 1)] + [f"qd{k}_rad_s" for k in range(1, n + 1)]
           + [f"qdd{k}_rad_s2" for k in range(1, n + 1)])
    files = [write_csv(out / "trajectory.csv", hdr, np.column_stack([ex.t, ex.q, ex.qd, ex.qdd]))]
    tr = ex.trajectory
    summ = {
        "zerog": __version__, "kind": "excitation design", "scenario": ex.scenario_name,
        "trajectory": {"type": "finite Fourier series (Swevers et al. 1997)", "f0_hz": tr.f0, "period_s": tr.duration,
                       "harmonics": tr.harmonics, "q0_rad": tr.q0.tolist(), "a_rad_s": tr.a.tolist(),
                       "b_rad_s": tr.b.tolist(),
                       "formula": "q_j = q0_j + Σ_l a_jl/(ω l)·sin(ω l t) − b_jl/(ω l)·cos(ω l t), ω = 2π f0"},
        "condition_number": ex.condition, "reference_condition_number": ex.reference_condition,
        "reference": "the scenario's own trajectory, same regressor (columns scaled to unit norm)",
        "limits": {k: {"value": v, "limit": lim, "unit": u, "holds": bool(v <= lim + 1e-9)}
                   for k, (v, lim, u) in ex.limits.items()},
        "within_limits": ex.within_limits,
        "files": ["trajectory.csv", "summary.json"],
    }
    files.append(write_json(out / "summary.json", summ))
    return files
