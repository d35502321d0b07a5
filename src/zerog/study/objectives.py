"""What a study measures on each scenario: the fixed list of objectives, and requirements on them.

Every objective is computed at the scenario's sample times (``trajectory.samples``)
from the ground test's joint torques τ(t) and those the same reference motion
needs in orbit, τ_orbit(t) (:mod:`zerog.rig.sim` for a scenario with a rig;
inverse dynamics in the scenario's field along the trajectory without one).
Δτ = τ − τ_orbit.

Per joint j (columns ``NAME_jJ``, joints 1-based):

===============================  =====  ===================================================================
name                             unit   meaning
===============================  =====  ===================================================================
``peak_error_Nm``                N·m    max_t |Δτ_j|
``rms_error_Nm``                 N·m    RMS over the samples of Δτ_j
``peak_error_fraction``          1      peak_error_Nm / max_t |τ_orbit,j|
``rms_error_fraction``           1      rms_error_Nm / max_t |τ_orbit,j|
``orbit_peak_Nm``                N·m    max_t |τ_orbit,j|
``PART_peak_Nm``                 N·m    max_t of |budget part| (rig only); PART one of residual_gravity,
                                        added_inertia, cable_angle, friction, remainder
``PART_peak_fraction``           1      PART_peak_Nm / max_t |τ_orbit,j| (rig only)
``max_tracking_error_deg``       deg    max_t |q_j − q_ref,j| (rig only)
===============================  =====  ===================================================================

Per cable (columns ``NAME_linkK``, K the suspended link, 1-based): ``max_cable_angle_deg``
(deg from vertical). Per servo (``NAME_rotation``, ``NAME_linkK``): ``servo_limit_time_s``,
the time (s, sum of sample intervals) during which the servo is at a limit:
|ẍ| ≥ (1 − 1e-6)·a_max or |ẋ| ≥ (1 − 1e-3)·v_max. Per scenario: ``budget_closure_Nm``
(max |Σ parts − Δτ|, rig only).

A scenario whose arm sits on a free-floating spacecraft (``[orbit] base = "free-floating"``;
:mod:`zerog.floating_orbit`, zero momentum, RK4 at ``orbit.step``) also has, per scenario:
``attitude_drift_deg`` (deg, the largest rotation of the base from its start), ``base_translation_mm``
(mm, the largest distance its body origin moves), ``ee_deviation_mm`` (mm, the largest distance of the end
effector from the fixed-base arm's path), ``reaction_force_peak_N`` and ``reaction_torque_peak_Nm`` (the
arm's peak force on the spacecraft and its moment about the spacecraft's centre of mass); per joint:
``free_floating_peak_Nm`` (max_t |τ_free-floating,j|) and ``free_floating_vs_fixed_Nm``
(max_t |τ_free-floating,j − τ_fixed-base orbit,j|) (:data:`FREE_FLOATING`: free-floating base only).

A requirement is a text ``OBJECTIVE OP LIMIT`` (OP one of ``<=``, ``<``, ``>=``, ``>``),
e.g. ``"peak_error_fraction <= 0.01"``: it must hold on every column of that
objective (every joint); ``"peak_error_fraction_j2 <= 0.01"`` names one column.
It is read with a pattern, never evaluated.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
import difflib

import numpy as np

from ..errors import StudyError

__all__ = ["OBJECTIVES", "FREE_FLOATING", "from_floating", "BUDGET_PARTS", "Requirement", "parse_requirement", "columns", "from_rig_arrays",
           "from_inverse", "from_rig_result", "LIMIT_REL_A", "LIMIT_REL_V"]

BUDGET_PARTS = ("residual_gravity", "added_inertia", "cable_angle", "friction", "remainder")
LIMIT_REL_A = 1e-6
LIMIT_REL_V = 1e-3

#: name -> (per, unit, rig only)
OBJECTIVES: dict[str, tuple[str, str, bool]] = {
    "peak_error_Nm": ("joint", "N·m", False),
    "rms_error_Nm": ("joint", "N·m", False),
    "peak_error_fraction": ("joint", "1", False),
    "rms_error_fraction": ("joint", "1", False),
    "orbit_peak_Nm": ("joint", "N·m", False),
    **{f"{p}_peak_Nm": ("joint", "N·m", True) for p in BUDGET_PARTS},
    **{f"{p}_peak_fraction": ("joint", "1", True) for p in BUDGET_PARTS},
    "max_tracking_error_deg": ("joint", "deg", True),
    "max_cable_angle_deg": ("cable", "deg", True),
    "servo_limit_time_s": ("servo", "s", True),
    "budget_closure_Nm": ("scenario", "N·m", True),
    "attitude_drift_deg": ("scenario", "deg", False),
    "base_translation_mm": ("scenario", "mm", False),
    "ee_deviation_mm": ("scenario", "mm", False),
    "reaction_force_peak_N": ("scenario", "N", False),
    "reaction_torque_peak_Nm": ("scenario", "N·m", False),
    "free_floating_peak_Nm": ("joint", "N·m", False),
    "free_floating_vs_fixed_Nm": ("joint", "N·m", False),
}

#: The objectives of a free-floating base only (``[orbit] base = "free-floating"``).
FREE_FLOATING = ("attitude_drift_deg", "base_translation_mm", "ee_deviation_mm", "reaction_force_peak_N",
                 "reaction_torque_peak_Nm", "free_floating_peak_Nm", "free_floating_vs_fixed_Nm")


def columns(name: str, n: int, cables: tuple[int, ...]) -> list[str]:
    """Column names of objective ``name`` for an arm of n joints and cables to ``cables`` (0-based links)."""
    per = OBJECTIVES[name][0]
    if per == "joint":
        return [f"{name}_j{j + 1}" for j in range(n)]
    if per == "cable":
        return [f"{name}_link{k + 1}" for k in cables]
    if per == "servo":
        return [f"{name}_rotation"] + [f"{name}_link{k + 1}" for k in cables]
    return [name]


@dataclass(frozen=True)
class Requirement:
    """``objective op limit``; ``column`` set when the requirement names one column (``peak_error_fraction_j2``)."""

    text: str
    objective: str
    column: str | None
    op: str
    limit: float

    def holds(self, x):
        """Element-wise: does value ``x`` meet it (NaN never does)."""
        x = np.asarray(x, dtype=float)
        with np.errstate(invalid="ignore"):
            return {"<=": x <= self.limit, "<": x < self.limit, ">=": x >= self.limit, ">": x > self.limit}[self.op]

    def margin(self, x):
        """How far inside the limit (> 0 inside, < 0 outside), in the objective's unit."""
        x = np.asarray(x, dtype=float)
        return self.limit - x if self.op in ("<=", "<") else x - self.limit

    def cols(self, all_columns: list[str]) -> list[str]:
        if self.column is not None:
            return [self.column]
        return [c for c in all_columns if re.fullmatch(re.escape(self.objective) + r"(_j\d+|_link\d+|_rotation)?", c)]


_REQ = re.compile(r"\s*([A-Za-z][A-Za-z0-9_]*)\s*(<=|>=|<|>)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*")


def parse_requirement(text: str) -> Requirement:
    """Read ``"peak_error_fraction <= 0.01"``; StudyError (a ValueError) with what was expected otherwise."""
    m = _REQ.fullmatch(text) if isinstance(text, str) else None
    if not m:
        raise StudyError("expected OBJECTIVE OP NUMBER, e.g. \"peak_error_fraction <= 0.01\" (OP one of <=, <, >=, >)")
    name, op, lim = m.group(1), m.group(2), float(m.group(3))
    if not math.isfinite(lim):
        raise StudyError("expected a finite limit")
    if name in OBJECTIVES:
        return Requirement(text.strip(), name, None, op, lim)
    base = re.fullmatch(r"(.+?)_(j\d+|link\d+|rotation)", name)
    if base and base.group(1) in OBJECTIVES:
        return Requirement(text.strip(), base.group(1), name, op, lim)

    close = difflib.get_close_matches(name, list(OBJECTIVES), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise StudyError(f"unknown objective {name!r}{hint}; expected one of: {', '.join(OBJECTIVES)}")


def _peak(x):
    return np.max(np.abs(x), axis=0)


def _limit_time(t, xd, xdd, v_max, a_max):
    at = np.zeros(np.shape(xd), dtype=bool)
    if math.isfinite(a_max):
        at |= np.abs(xdd) >= (1 - LIMIT_REL_A) * a_max
    if math.isfinite(v_max):
        at |= np.abs(xd) >= (1 - LIMIT_REL_V) * v_max
    dt = np.diff(t)
    w = np.concatenate([[dt[0] / 2], (dt[1:] + dt[:-1]) / 2, [dt[-1] / 2]])  # each sample's share of the span
    return float(np.sum(w[at]))


def from_inverse(tau, tau_orbit) -> dict[str, np.ndarray]:
    """The objectives of a field-only scenario: τ (K, n) of the test and τ_orbit (K, n)."""
    d = tau - tau_orbit
    op = _peak(tau_orbit)
    den = np.where(op > 0, op, np.nan)
    return {"peak_error_Nm": _peak(d), "rms_error_Nm": np.sqrt(np.mean(d * d, axis=0)),
            "peak_error_fraction": _peak(d) / den, "rms_error_fraction": np.sqrt(np.mean(d * d, axis=0)) / den,
            "orbit_peak_Nm": op}


def from_floating(fo, tau_fixed) -> dict[str, np.ndarray]:
    """The free-floating objectives of a :class:`zerog.floating_orbit.FloatingOrbit` run ``fo`` beside the
    fixed-base orbit torques ``tau_fixed`` (K, n) of the same motion."""
    ee = np.linalg.norm(fo.ee_free - fo.ee_fixed, axis=1)
    return {"attitude_drift_deg": float(np.max(fo.attitude_deg)),
            "base_translation_mm": float(1e3 * np.max(fo.translation_m)),
            "ee_deviation_mm": float(1e3 * np.max(ee)),
            "reaction_force_peak_N": float(np.max(np.linalg.norm(fo.reaction_force, axis=1))),
            "reaction_torque_peak_Nm": float(np.max(np.linalg.norm(fo.reaction_torque, axis=1))),
            "free_floating_peak_Nm": _peak(fo.tau), "free_floating_vs_fixed_Nm": _peak(fo.tau - tau_fixed)}


def from_rig_arrays(*, t, q, q_ref, tau, tau_orbit, parts: dict, closure: float, cable_angle, boom_rate, boom_acc,
                    carriage_rate, carriage_acc, rig) -> dict[str, np.ndarray]:
    """The objectives of a coupled arm + rig run from its sampled arrays (shapes as in RigResult)."""
    out = from_inverse(tau, tau_orbit)
    op = out["orbit_peak_Nm"]
    den = np.where(op > 0, op, np.nan)
    for p in BUDGET_PARTS:
        pk = _peak(parts[p])
        out[f"{p}_peak_Nm"] = pk
        out[f"{p}_peak_fraction"] = pk / den
    out["max_tracking_error_deg"] = np.degrees(_peak(q - q_ref))
    out["max_cable_angle_deg"] = np.degrees(np.max(cable_angle, axis=0))
    rot = rig.rotation
    lin = rig.linear
    times = [_limit_time(t, boom_rate, boom_acc, rot.v_max, rot.a_max)]
    for i in range(carriage_rate.shape[1]):
        times.append(_limit_time(t, carriage_rate[:, i], carriage_acc[:, i], lin.v_max, lin.a_max))
    out["servo_limit_time_s"] = np.array(times)
    out["budget_closure_Nm"] = np.array([closure])
    return out


def from_rig_result(rr) -> dict[str, np.ndarray]:
    """The objectives of a :class:`zerog.rig.RigResult`."""
    return from_rig_arrays(t=rr.t, q=rr.q, q_ref=rr.q_ref, tau=rr.tau, tau_orbit=rr.tau_reference, parts=rr.budget.parts,
                           closure=rr.budget.closure_error, cable_angle=rr.cable_angle,
                           boom_rate=rr.boom_rate, boom_acc=rr.boom_acc, carriage_rate=rr.carriage_rate,
                           carriage_acc=rr.carriage_acc, rig=rr.rig)
