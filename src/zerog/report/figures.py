"""Figures a test engineer reads: matplotlib (Agg), returned as Figure objects, saved as PNG.

- :func:`crosscheck_figure`: one joint, model and the independent engine
  overlaid, their difference on a second axis below (after the paper's Fig. 4–6).
- :func:`ground_vs_orbit_figure`: every joint, the ground-test torque beside
  the orbit torque, and their difference.
- :func:`fields_figure`: every joint under each field (test, orbit, 1 g).
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["crosscheck_figure", "ground_vs_orbit_figure", "fields_figure", "png_bytes"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def png_bytes(fig, dpi: int = 120) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def _unit(revolute: bool) -> str:
    return "N·m" if revolute else "N"


def crosscheck_figure(t, tau_model, tau_ref, *, joint: int, name: str, revolute: bool, field_label: str,
                      ref_label: str = "MuJoCo"):
    """Joint ``joint`` (0-based): model and reference torque overlaid (top), their difference (bottom)."""
    plt = _plt()
    u = _unit(revolute)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.0), sharex=True, height_ratios=(3, 1.4))
    ax.plot(t, tau_model, color="C0", lw=2.2, label="zerog model")
    ax.plot(t, tau_ref, color="C1", lw=1.2, ls="--", label=ref_label)
    ax.set_ylabel(f"joint {joint + 1} torque [{u}]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    diff = np.asarray(tau_model) - np.asarray(tau_ref)
    ax2.plot(t, diff, color="C3", lw=0.6)
    ax2.set_ylabel(f"zerog − {ref_label} [{u}]", fontsize=8)
    ax2.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3), useOffset=False)
    ax2.grid(alpha=0.3)
    ax2.set_xlabel("time [s]")
    peak = max(np.max(np.abs(tau_ref)), 1e-300)
    ax.set_title(f"Joint {joint + 1} ({name}) in the {field_label}: max |difference| = "
                 f"{np.max(np.abs(diff)):.2g} {u} ({np.max(np.abs(diff)) / peak:.1e} of peak)", fontsize=10)
    fig.tight_layout()
    return fig


def ground_vs_orbit_figure(t, tau_test, tau_orbit, *, names, revolute, test_label: str):
    """One row per joint: the ground-test and orbit torques and their difference, on one axis."""
    plt = _plt()
    n = tau_test.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 2.5 * n), sharex=True, squeeze=False)
    for j in range(n):
        ax = axes[j, 0]
        u = _unit(revolute[j])
        d = tau_test[:, j] - tau_orbit[:, j]
        ax.plot(t, tau_orbit[:, j], color="C2", lw=2.0, label="orbit (0 g)")
        ax.plot(t, tau_test[:, j], color="C0", lw=1.4, ls="--", label=test_label)
        ax.plot(t, d, color="C3", lw=1.0, ls=":", label="ground test − orbit")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(f"joint {j + 1} [{u}]")
        ax.grid(alpha=0.3)
        ax.set_title(f"joint {j + 1} ({names[j]}): ground test departs from orbit by up to "
                     f"{np.max(np.abs(d)):.3g} {u}", fontsize=9)
        if j == 0:
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def fields_figure(t, taus: dict, *, names, revolute):
    """One row per joint: the torque under each field in ``taus`` (label -> (K, n))."""
    plt = _plt()
    n = next(iter(taus.values())).shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 2.4 * n), sharex=True, squeeze=False)
    styles = ["-", "--", ":", "-."]
    for j in range(n):
        ax = axes[j, 0]
        for k, (label, tau) in enumerate(taus.items()):
            ax.plot(t, tau[:, j], ls=styles[k % 4], lw=1.5, label=label)
        ax.set_ylabel(f"joint {j + 1} [{_unit(revolute[j])}]")
        ax.set_title(f"joint {j + 1} ({names[j]})", fontsize=9)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


BUDGET_LABELS = {
    "residual_gravity": "residual gravity (δ)",
    "added_inertia": "added inertia (M)",
    "cable_angle": "cable angle (servo lag)",
    "friction": "joint friction",
    "remainder": "remainder (tracking)",
}


def budget_figure(t, total, parts: dict, *, joint: int, name: str, revolute: bool):
    """Joint ``joint``: each budget part and the total over time (left), each part's peak |value| stacked (right)."""
    plt = _plt()
    u = _unit(revolute)
    fig, (ax, axb) = plt.subplots(1, 2, figsize=(10.0, 4.8), width_ratios=(3, 1))
    for k, (key, arr) in enumerate(parts.items()):
        ax.plot(t, arr[:, joint], lw=1.3, color=f"C{k}", label=BUDGET_LABELS.get(key, key))
    ax.plot(t, total[:, joint], lw=2.2, color="k", label="total: ground test − orbit")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"joint {joint + 1} torque difference [{u}]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize=8, frameon=False)
    ax.set_title(f"Joint {joint + 1} ({name}): where the ground test departs from orbit", fontsize=10)
    bottom = 0.0
    for k, (key, arr) in enumerate(parts.items()):
        h = float(np.max(np.abs(arr[:, joint])))
        axb.bar([0], [h], bottom=bottom, color=f"C{k}", width=0.6)
        bottom += h
    axb.set_xticks([])
    axb.set_ylabel(f"peak |part| [{u}], stacked")
    axb.set_title(f"peak |total| {np.max(np.abs(total[:, joint])):.3g} {u}", fontsize=9)
    axb.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def cable_figure(t, angle_deg, *, labels, limit_deg: float | None = None):
    """Each cable's angle from vertical over time, degrees."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for k, lab in enumerate(labels):
        ax.plot(t, angle_deg[:, k], lw=1.4, label=f"{lab}: max {np.max(angle_deg[:, k]):.3g}°")
    if limit_deg is not None:
        ax.axhline(limit_deg, color="C3", ls="--", lw=1.0, label=f"allowed {limit_deg:g}°")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("cable angle from vertical [°]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Cable angles (carriage lag behind the suspension points)", fontsize=10)
    fig.tight_layout()
    return fig


def servo_figure(t, rows):
    """One row per servo: position and command (left), the lag (middle), speed and its limit (right).

    ``rows``: list of (label, unit, position, command, speed, v_max) with (K,) arrays.
    """
    plt = _plt()
    n = len(rows)
    fig, axes = plt.subplots(n, 3, figsize=(13.0, 2.4 * n), sharex=True, squeeze=False)
    for i, (label, unit, pos, cmd, speed, vmax) in enumerate(rows):
        ax, axl, axv = axes[i]
        axl.plot(t, np.asarray(cmd) - np.asarray(pos), color="C3", lw=1.2)
        axl.set_ylabel(f"lag, command − position [{unit}]", fontsize=8)
        axl.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3), useOffset=False)
        axl.grid(alpha=0.3)
        ax.plot(t, cmd, color="C1", lw=1.0, ls="--", label="command")
        ax.plot(t, pos, color="C0", lw=1.6, label="position")
        ax.set_ylabel(f"{label} [{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
        axv.plot(t, speed, color="C0", lw=1.4, label="speed")
        if np.isfinite(vmax):
            axv.axhline(vmax, color="C3", ls="--", lw=1.0, label="limit")
            axv.axhline(-vmax, color="C3", ls="--", lw=1.0)
        axv.set_ylabel(f"speed [{unit}/s]", fontsize=8)
        axv.grid(alpha=0.3)
        if i == 0:
            ax.legend(loc="best", fontsize=8)
            axv.legend(loc="best", fontsize=8)
    for c in range(3):
        axes[-1, c].set_xlabel("time [s]")
    fig.suptitle("Rig servos: position vs command, their lag, speed vs limit", fontsize=10)
    fig.tight_layout()
    return fig
