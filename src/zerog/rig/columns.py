"""The columns of a rig run: what ``timeseries.csv`` (and ``RigResult.to_dataframe``) holds of it.

One layout for the run's files and its data frames. It reads a :class:`zerog.rig.RigResult` by its
attributes and imports nothing of the simulation, so the run's own methods and the reports can both use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BUDGET_PARTS", "servo_rows", "csv_columns"]

#: The causes the error budget splits ground test − orbit into (:mod:`zerog.rig.sim`), in their order.
BUDGET_PARTS = ("residual_gravity", "added_inertia", "cable_angle", "friction", "remainder")


def servo_rows(rr):
    """(name, unit, position, command, speed, accel, v_max) per servo of a RigResult (link numbers 1-based)."""
    rows = [("rotation", "rad", rr.boom, rr.boom_cmd, rr.boom_rate, rr.boom_acc, rr.rig.rotation.v_max)]
    for i, s in enumerate(rr.rig.suspensions):
        rows.append((f"linear {s.link + 1}", "m", rr.carriage[:, i], rr.carriage_cmd[:, i], rr.carriage_rate[:, i],
                     rr.carriage_acc[:, i], rr.rig.linear.v_max))
    return rows


def csv_columns(rr, mujoco: dict | None = None) -> tuple[list[str], np.ndarray]:
    """Every rig series, one row per sample, units in the names (link and joint numbers 1-based).

    Per joint j: ``q{j}_rig_{rad|m}`` (the motion the rig run made), ``tau{j}_rig_{unit}`` (the ground test), ``tau{j}_paper_model_{unit}``,
    ``budget{j}_{part}_{unit}`` for each part and ``budget{j}_total_{unit}`` (rig − orbit);
    per cable to link k: ``cable{k}_angle_deg``, ``cable{k}_tension_N``; per servo (``boom``,
    ``carriage{k}``): ``_pos``, ``_cmd``, ``_rate``, ``_acc`` in rad, rad/s, rad/s² (boom) or m, m/s, m/s².
    With ``mujoco`` (the cross-check's run): ``tau{j}_rig_mujoco_{unit}`` and ``cable{k}_angle_mujoco_deg``.
    """
    n = rr.arm.n
    tu = ["Nm" if r else "N" for r in rr.arm.revolute]
    header: list[str] = []
    cols: list[np.ndarray] = []
    qu = ["rad" if r else "m" for r in rr.arm.revolute]
    header += [f"q{j + 1}_rig_{qu[j]}" for j in range(n)]  # the motion the rig run actually made
    cols.append(rr.q)
    header += [f"tau{j + 1}_rig_{tu[j]}" for j in range(n)]
    cols.append(rr.tau)
    header += [f"tau{j + 1}_paper_model_{tu[j]}" for j in range(n)]
    cols.append(rr.tau_model)
    if mujoco is not None:
        header += [f"tau{j + 1}_rig_mujoco_{tu[j]}" for j in range(n)]
        cols.append(mujoco["tau"])
        header += [f"cable{s.link + 1}_angle_mujoco_deg" for s in rr.rig.suspensions]
        cols.append(np.degrees(mujoco["cable_angle"]))
    for p in BUDGET_PARTS:
        header += [f"budget{j + 1}_{p}_{tu[j]}" for j in range(n)]
        cols.append(rr.budget.parts[p])
    header += [f"budget{j + 1}_total_{tu[j]}" for j in range(n)]
    cols.append(rr.budget.total)
    for i, s in enumerate(rr.rig.suspensions):
        header += [f"cable{s.link + 1}_angle_deg", f"cable{s.link + 1}_tension_N"]
        cols += [np.degrees(rr.cable_angle[:, i:i + 1]), rr.tension[:, i:i + 1]]
    for name, unit, pos, cmd, rate, acc, _ in servo_rows(rr):
        tag = "boom" if name == "rotation" else f"carriage{name.split()[1]}"
        header += [f"{tag}_pos_{unit}", f"{tag}_cmd_{unit}", f"{tag}_rate_{unit}_s", f"{tag}_acc_{unit}_s2"]
        cols += [np.asarray(x, dtype=float).reshape(-1, 1) for x in (pos, cmd, rate, acc)]
    return header, np.hstack(cols)
