"""Figures of the free-floating run (:mod:`zerog.floating_orbit`): the base's attitude and drift over time, and
the end-effector paths of the free-floating and the fixed-base arm overlaid (world frame)."""

from __future__ import annotations

import numpy as np

from .figures import _plt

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
