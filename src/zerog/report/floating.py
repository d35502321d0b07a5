"""Figures of the free-floating run (:mod:`zerog.floating_orbit`): the base's attitude and drift over time, and
the end-effector paths of the free-floating and the fixed-base arm overlaid (world frame)."""

from __future__ import annotations

import numpy as np

from rich.markup import escape

from .figures import _plt
from .terminal import Table

__all__ = ["figures"]


def attitude_figure(fo):
    """The base's rotation from its start (degrees) and the distance its origin moved (mm), over time."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.8), sharex=True)
    a1.plot(fo.t, fo.attitude_deg, lw=1.5)
    a1.set_ylabel("attitude drift [deg]")
    a1.set_title("free-floating spacecraft: rotation of the base from its start", fontsize=9)
    a2.plot(fo.t, 1e3 * fo.translation_m, lw=1.5, color="C1")
    a2.set_ylabel("base translation [mm]")
    a2.set_title("distance of the body origin from its start (world frame)", fontsize=9)
    a2.set_xlabel("time [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def ee_paths_figure(fo):
    """The end-effector paths, fixed base vs free-floating, in the world's x–y and x–z planes."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 4.2))
    for ax, (i, j, lab) in zip(axes, ((0, 1, "x–y"), (0, 2, "x–z"))):
        ax.plot(fo.ee_fixed[:, i], fo.ee_fixed[:, j], "--", lw=1.5, label="fixed base (planned path)")
        ax.plot(fo.ee_free[:, i], fo.ee_free[:, j], "-", lw=1.5, label="free-floating base")
        ax.plot(fo.ee_fixed[:1, i], fo.ee_fixed[:1, j], "ko", ms=4, label="start")
        ax.set_xlabel(f"{'xyz'[i]} [m]")
        ax.set_ylabel(f"{'xyz'[j]} [m]")
        ax.set_title(f"end-effector path, world {lab} plane", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    dev = 1e3 * np.max(np.linalg.norm(fo.ee_free - fo.ee_fixed, axis=1))
    fig.suptitle(f"largest end-effector deviation from the fixed-base path: {dev:.1f} mm", fontsize=10)
    fig.tight_layout()
    return fig


def figures(fo) -> list[tuple[str, object]]:
    """(file name, figure) of the free-floating run."""
    return [("free_floating_attitude.png", attitude_figure(fo)), ("free_floating_ee_paths.png", ee_paths_figure(fo))]


def terminal_tables(summ: dict, joint_names: list[str]) -> list:
    """The free-floating run in the terminal (rich Tables), from summary.json's ``free_floating`` section and its
    checks: what the base and the end effector do and the reaction on the base, with the run's evidence; then the
    joint torques of the fixed-base orbit, the free-floating orbit and the ground test."""
    ff = summ["free_floating"]
    sc = ff["spacecraft"]
    verdict = {c["name"]: c for c in summ.get("checks", {}).get("items", [])}
    t = Table(title=escape(f"free-floating base ({sc['mass_kg']:g} kg spacecraft, no attitude control; RK4 step "
                           f"{ff['rk4_step_s']:g} s)"))
    t.add_column("quantity", justify="left")
    t.add_column("at the end", justify="right")
    t.add_column("largest", justify="right")
    t.add_row(escape("base attitude drift [deg]"), f"{ff['attitude_drift_deg']:.4g}", f"{ff['max_attitude_drift_deg']:.4g}")
    t.add_row(escape("base translation [mm]"), f"{ff['base_translation_mm']:.4g}", f"{ff['max_base_translation_mm']:.4g}")
    t.add_row(escape("end-effector deviation from the fixed-base path [mm]"), f"{ff['ee_deviation_from_fixed_base_mm']:.4g}",
              f"{ff['max_ee_deviation_from_fixed_base_mm']:.4g}")
    t.add_row(escape("reaction force on the base [N]"), "", f"{ff['peak_reaction_force_N']:.4g}")
    t.add_row(escape("reaction torque on the base, about its CoM [N·m]"), "", f"{ff['peak_reaction_torque_Nm']:.4g}")
    ev = ff["evidence"]
    for key, what in (("momentum_linear", "linear momentum, rel. error"),
                      ("momentum_angular", "angular momentum, rel. error"),
                      ("energy_balance", "energy balance, rel. error")):
        c = verdict.get(f"free_floating_{key}")
        mark = "" if c is None else (" ok" if c["passed"] else " [red]FAILED[/red]")
        t.add_row(escape(f"{what} (tolerance {ev['tolerance'][key]:g})"), "",
                  f"{max(ev[key + '_rel_error']):.1e}" + mark)
    peaks = ff["peak_torque_Nm"]
    u = Table(title=escape("joint torques, peak |τ| [N·m]: fixed-base orbit, free-floating orbit, ground test"))
    u.add_column("joint", justify="left")
    u.add_column("fixed-base orbit", justify="right")
    u.add_column("free-floating orbit", justify="right")
    if "ground_test" in peaks:
        u.add_column("ground test", justify="right")
    u.add_column("free − fixed, max", justify="right")
    for j, name in enumerate(joint_names):
        row = [f"{j + 1} {escape(name)}", f"{peaks['fixed_base_orbit'][j]:.4g}",
               f"{peaks['free_floating_orbit'][j]:.4g}"]
        if "ground_test" in peaks:
            row.append(f"{peaks['ground_test'][j]:.4g}")
        row.append(f"{ff['max_abs_diff_free_floating_vs_fixed_Nm'][j]:.4g}")
        u.add_row(*row)
    return [t, u]
