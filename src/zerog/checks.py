"""The cross-checks of a run, each against its stated tolerance: passed or failed, never just printed.

A run computes its torques with zerog's model and checks them three ways
(where the scenario asks for them):

``inverse_vs_mujoco``
    zerog's joint torques against MuJoCo's ``mj_inverse`` on the same motion:
    the largest difference on each joint relative to that joint's torque
    scale (``crosscheck.scale_Nm``, :func:`zerog.job.crosscheck_scale`): the
    peak over the motion of the sum of the magnitudes of the torque's parts
    (inertial, Coriolis, weight, lift, external), at least 1e-7 of the weight
    and lift moments about the joint (:data:`zerog.compare.SCALE_IS`). The
    two engines share no code; they agree to the rounding of those parts,
    which the scale bounds, also where the parts cancel (a hold offloaded
    exactly).
``forward_mujoco_vs_motion``
    MuJoCo's RK4 run under zerog's torques, from the motion's first state:
    the largest joint-angle distance from the motion (rad, or m for a
    prismatic joint). It measures both models and the growth of any error
    along the motion; an unstable motion (an arm hanging in 1 g replayed
    open loop) fails it, rightly: its torques are then not confirmed.
``forward_model_vs_motion``
    the same with zerog's own forward integration: RK4 in one compiled loop
    with step doubling (:func:`zerog.job.model_forward`); the figure is the
    distance plus the run's estimated integration error, so a run that cannot
    be integrated accurately enough fails it (scipy's ``solve_ivp`` where the
    compiled path does not apply).
``free_floating_momentum_linear``, ``free_floating_momentum_angular``, ``free_floating_energy_balance``
    a scenario on a free-floating spacecraft (``[orbit] base = "free-floating"``): the torque-driven
    forward run of the arm on the spacecraft (:mod:`zerog.floating_orbit`) keeps its linear and angular
    momentum (relative to the spacecraft's own) and its energy balance (kinetic energy against the joint
    torques' work, relative to the peak kinetic energy).
``rig_torque_vs_mujoco``, ``rig_cable_angle_vs_mujoco``
    a rig run: zerog's arm-and-rig run against the same rig in MuJoCo, the
    joint torques (relative to each joint's peak) and the cable angles (rad),
    against the tolerances the rig's cross-check states
    (:data:`zerog.crosscheck.mujoco_rig.TOLERANCES`, in ``summary.json``).

``rig_engine_error``
    a rig run on the compiled engine (``rig_engine`` in ``summary.json``, :func:`zerog.job.rig_run`): its
    step-doubling estimate of the integration error, a fraction of each joint's peak torque, against the
    scenario's ``engine.tolerance`` (stated in the section).

A check whose figure exceeds its tolerance (or is NaN) **fails**:
``summary.json`` says so under ``checks``, the table marks it, and
``zerog run`` exits with status 3 after writing every output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import CrosscheckFailure

__all__ = ["TOLERANCES", "Check", "verdicts", "failed", "confirm"]

#: The stated tolerance of each check (its unit in :data:`UNITS`).
TOLERANCES = {
    "inverse_vs_mujoco": 1e-6,
    "forward_mujoco_vs_motion": 1e-3,
    "forward_model_vs_motion": 1e-3,
    "free_floating_momentum_linear": 1e-10,
    "free_floating_momentum_angular": 1e-10,
    "free_floating_energy_balance": 1e-8,
}

UNITS = {
    "inverse_vs_mujoco": "of each joint's torque scale (crosscheck.scale_Nm)",
    "rig_torque_vs_mujoco": "of each joint's torque scale (crosscheck.torque_scale_Nm)",
    "rig_cable_angle_vs_mujoco": "rad",
    "forward_mujoco_vs_motion": "rad (m for prismatic joints)",
    "forward_model_vs_motion": "rad (m for prismatic joints)",
    "rig_engine_error": "of each joint's peak torque (estimated integration error of the rig run)",
    "free_floating_momentum_linear": "of the spacecraft's peak linear momentum",
    "free_floating_momentum_angular": "of the spacecraft's peak angular momentum about the system's centre of mass",
    "free_floating_energy_balance": "of the peak kinetic energy",
}

#: Where each check's per-joint figures are in summary.json: (section, key).
_SOURCES = {
    "inverse_vs_mujoco": ("crosscheck", "max_rel_error"),
    "forward_mujoco_vs_motion": ("crosscheck", "forward_max_angle_error_rad"),
    "forward_model_vs_motion": ("model_forward", "max_angle_error_rad"),
    "rig_torque_vs_mujoco": ("crosscheck", "max_torque_rel_diff"),
    "rig_cable_angle_vs_mujoco": ("crosscheck", "max_cable_angle_diff_rad"),
    "free_floating_momentum_linear": ("free_floating", "momentum_linear_rel_error"),
    "free_floating_momentum_angular": ("free_floating", "momentum_angular_rel_error"),
    "free_floating_energy_balance": ("free_floating", "energy_balance_rel_error"),
}

#: A rig run's checks take their tolerance from its crosscheck section: (check, key in crosscheck.tolerance).
_STATED = {"rig_torque_vs_mujoco": "torque_rel", "rig_cable_angle_vs_mujoco": "cable_angle_rad"}


@dataclass(frozen=True)
class Check:
    """One check of a run: its worst figure over the joints, the joint (1-based), the tolerance, the verdict."""

    name: str
    value: float
    joint: int
    tolerance: float
    unit: str
    what: str = "joint"  # what the number counts: a joint, or a cable (the rig's, in the rig's order)

    @property
    def passed(self) -> bool:
        return self.value <= self.tolerance  # NaN fails

    def as_dict(self) -> dict:
        return {"name": self.name, "value": self.value, self.what: self.joint, "tolerance": self.tolerance,
                "unit": self.unit, "passed": self.passed}

    def sentence(self) -> str:
        state = "within" if self.passed else "BEYOND"
        on = "over every joint" if self.joint == 0 else f"on {self.what} {self.joint}"  # 0: one figure for all
        return f"{self.name}: {self.value:.3g} {on}, {state} its tolerance {self.tolerance:g} {self.unit}"


def verdicts(summary: dict, tolerances: dict | None = None) -> list[Check]:
    """The checks present in a run's ``summary`` dict (see :func:`zerog.job.summary`), judged.

    Examples
    --------
    >>> s = {"crosscheck": {"max_rel_error": [1e-12, 3e-5]}}
    >>> [(c.name, c.joint, c.passed) for c in verdicts(s)]
    [('inverse_vs_mujoco', 2, False)]
    """
    stated = summary.get("crosscheck", {}).get("tolerance", {})
    tol = {**TOLERANCES, **{name: stated[k] for name, k in _STATED.items() if k in stated}, **(tolerances or {})}
    out = []
    for name, (section, key) in _SOURCES.items():
        sec = summary.get(section, {})
        values = sec.get(key, sec.get("evidence", {}).get(key))
        if not values or name not in tol:
            continue
        worst = max(range(len(values)), key=lambda j: math.inf if math.isnan(values[j]) else values[j])
        what = "cable" if name == "rig_cable_angle_vs_mujoco" else "run" if section == "free_floating" else "joint"
        out.append(Check(name, float(values[worst]), worst + 1, float(tol[name]), UNITS[name], what))
    eng = summary.get("rig_engine", {})
    if "integration_error_est" in eng:  # one figure over all joints: the run's estimate, joint 0 = all
        out.append(Check("rig_engine_error", float(eng["integration_error_est"]), 0,
                         float((tolerances or {}).get("rig_engine_error", eng["tolerance"])), UNITS["rig_engine_error"],
                         "joint"))
    return out


def failed(checks: list[Check]) -> list[Check]:
    """The checks that failed."""
    return [c for c in checks if not c.passed]


def confirm(summary: dict) -> None:
    """Raise :class:`~zerog.errors.CrosscheckFailure` if a check in a run's ``summary`` (``summary["checks"]``) failed.

    >>> confirm({"checks": {"items": [{"name": "inverse_vs_mujoco", "value": 2e-6, "joint": 2, "tolerance": 1e-6,
    ...                                "unit": "of each joint's torque scale", "passed": False}]}})
    Traceback (most recent call last):
    ...
    zerog.errors.CrosscheckFailure: inverse_vs_mujoco: 2e-06 on joint 2, BEYOND its tolerance 1e-06 of each joint's torque scale
    """
    bad = [Check(c["name"], c["value"], c.get("joint", c.get("cable", 0)), c["tolerance"], c["unit"],
                 "joint" if "joint" in c else "cable")
           for c in summary.get("checks", {}).get("items", []) if not c["passed"]]
    if bad:
        raise CrosscheckFailure("; ".join(c.sentence() for c in bad), checks=tuple(c.name for c in bad))
