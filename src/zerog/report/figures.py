"""Figures a test engineer reads: matplotlib (Agg), returned as Figure objects, saved as PNG.

- :func:`crosscheck_figure`: one joint, model and the independent engine
  overlaid, their difference on a second axis below (after the paper's Fig. 4–6).
- :func:`ground_vs_orbit_figure`: every joint, the ground-test torque beside
  the orbit torque, and their difference.
- :func:`fields_figure`: every joint under each field (test, orbit, 1 g).
- :func:`excitation_figure`: an excitation motion, q, q̇, q̈ of every joint, with the limits it keeps.
"""

from __future__ import annotations

import sys
import io

import numpy as np
from ..compare import TORQUE_FLOOR

__all__ = ["crosscheck_figure", "ground_vs_orbit_figure", "fields_figure", "excitation_figure", "png_bytes"]


_PLT: list = []  # pyplot, once its backend is set up (Agg, once a process; a notebook's inline backend kept)


def use_headless_backend() -> None:
    """Draw with Agg (no display needed), except in a Jupyter kernel, whose inline backend is kept (zerog closes
    every figure it makes, so none shows up in the notebook): the backend is read without resolving it."""
    import matplotlib

    backend = str(dict.get(matplotlib.rcParams, "backend", ""))
    if "inline" not in backend and "matplotlib_inline" not in sys.modules:
        matplotlib.use("Agg", force=True)


def _plt():
    if not _PLT:
        use_headless_backend()
        import matplotlib.pyplot as plt

        _PLT.append(plt)
    return _PLT[0]


def png_bytes(fig, dpi: int = 120) -> bytes:
    """The PNG of ``fig`` (closed after)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def _unit(revolute: bool) -> str:
    return "N·m" if revolute else "N"


def crosscheck_figure(t, tau_model, tau_ref, *, joint: int, name: str, revolute: bool, field_label: str,
                      ref_label: str = "MuJoCo", scale: float | None = None):
    """Joint ``joint`` (0-based): model and reference torque overlaid (top), their difference (bottom).

    The title gives the largest difference relative to max(``scale``, the torque floor), the run's stated
    scale of this joint (:func:`zerog.job.crosscheck_scale`), or without one to the reference's peak. The
    legend sits below the plots, off the data; the difference's axis writes its power of ten once.
    """
    plt = _plt()
    u = _unit(revolute)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.4), sharex=True, height_ratios=(3, 1.4))
    ax.plot(t, tau_model, color="C0", lw=2.2, label="zerog model")
    ax.plot(t, tau_ref, color="C1", lw=1.2, ls="--", label=ref_label)
    ax.set_ylabel(f"joint {joint + 1} torque [{u}]")
    ax.grid(alpha=0.3)
    diff = np.asarray(tau_model) - np.asarray(tau_ref)
    ax2.plot(t, diff, color="C3", lw=0.6, label=f"zerog − {ref_label} (lower axis)")
    ax2.set_ylabel(f"zerog − {ref_label}\n[{u}]", fontsize=8)
    sci_axis(ax2.yaxis)
    ax2.grid(alpha=0.3)
    ax2.set_xlabel("time [s]")

    if scale is None:
        ref, of = max(float(np.max(np.abs(tau_ref))), TORQUE_FLOOR), "of peak"  # max(peak, the stated floor)
    else:
        ref = max(float(scale), TORQUE_FLOOR)
        of = f"of its scale {ref:.3g} {u}"
    ax.set_title(f"Joint {joint + 1} ({name}) in the {field_label}: max |difference| = "
                 f"{np.max(np.abs(diff)):.2g} {u} ({np.max(np.abs(diff)) / ref:.1e} {of})", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    handles = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    return fig


def sci_axis(axis) -> None:
    """Tick labels of a tiny or huge quantity: plain mantissas, the power of ten written once beside the axis
    (never an offset that shifts every label), at most 5 ticks so they never run into each other."""
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    fmt = ScalarFormatter(useMathText=True)
    fmt.set_useOffset(False)
    fmt.set_powerlimits((-3, 3))
    axis.set_major_formatter(fmt)
    axis.set_major_locator(MaxNLocator(nbins=5))


def ground_vs_orbit_figure(t, tau_test, tau_orbit, *, names, revolute, test_label: str, model_tau=None,
                           model_label: str = "", reference: str = "orbit", reference_label: str = "orbit (0 g)"):
    """Two axes per joint: the ground-test and orbit torques (upper), their difference ground test − orbit on
    its own axis below (so it is never hidden under either curve, however close they are); the legend below
    the plots, off the data.

    ``model_tau`` (K, n): a model of the ground test drawn beside it (in a rig run, the paper's model of
    the rig), labelled ``model_label``, with its own difference from orbit. ``reference`` and
    ``reference_label`` name what ``tau_orbit`` is when the test stands for another target (the Moon, Mars).
    """
    plt = _plt()
    n = tau_test.shape[1]
    fig = plt.figure(figsize=(7.5, 3.3 * n + 0.7))
    outer = fig.add_gridspec(n, 1, hspace=0.2)
    handles: dict = {}
    first = None
    for j in range(n):
        inner = outer[j].subgridspec(2, 1, height_ratios=(2.0, 1.0), hspace=0.08)
        ax = fig.add_subplot(inner[0], sharex=first)
        first = first or ax
        axd = fig.add_subplot(inner[1], sharex=first)
        u = _unit(revolute[j])
        d = tau_test[:, j] - tau_orbit[:, j]
        h = [ax.plot(t, tau_orbit[:, j], color="C2", lw=2.0, label=reference_label)[0],
             ax.plot(t, tau_test[:, j], color="C0", lw=1.4, ls="--", label=test_label)[0],
             axd.plot(t, d, color="C3", lw=1.4, label=f"ground test − {reference} (lower axis)")[0]]
        title = (f"joint {j + 1} ({names[j]}): ground test departs from {reference} by up to "
                 f"{np.max(np.abs(d)):.3g} {u}")
        if model_tau is not None:
            dm = model_tau[:, j] - tau_orbit[:, j]
            h.append(ax.plot(t, model_tau[:, j], color="C1", lw=1.0, ls="-.", label=model_label)[0])
            h.append(axd.plot(t, dm, color="C4", lw=1.0, ls="--", label=f"{model_label} − {reference} (lower axis)")[0])
            title += f"; the model by {np.max(np.abs(dm)):.3g} {u}"
        for hh in h:
            handles.setdefault(hh.get_label(), hh)
        for a in (ax, axd):
            a.axhline(0.0, color="0.6", lw=0.6)
            a.grid(alpha=0.3)
        ax.set_ylabel(f"joint {j + 1} [{u}]")
        axd.set_ylabel(f"test − {reference}\n[{u}]", fontsize=8)
        sci_axis(axd.yaxis)
        ax.tick_params(labelbottom=False)
        if j < n - 1:
            axd.tick_params(labelbottom=False)
        ax.set_title(title, fontsize=8 if model_tau is not None else 9)
    axd.set_xlabel("time [s]")
    fig.subplots_adjust(left=0.13, right=0.97, top=1 - 0.35 / (3.3 * n + 0.7), bottom=1.0 / (3.3 * n + 0.7))
    fig.legend(handles=list(handles.values()), loc="lower center", ncol=2, fontsize=8, frameon=False)
    return fig


def fields_figure(t, taus: dict, *, names, revolute):
    """One row per joint: the torque under each field in ``taus`` (label -> (K, n)).

    A series whose label starts with "plain 1 g" is drawn in its own panel (right column, its own axis), so
    that the ground test and orbit, which the offload brings close together, are neither flattened into one
    line beside the full weight nor drawn over by it; the legend sits below the plots, off the data.
    """
    from matplotlib.ticker import MaxNLocator

    plt = _plt()
    n = next(iter(taus.values())).shape[1]
    one_g = {k: v for k, v in taus.items() if k.startswith("plain 1 g")}
    rest = {k: v for k, v in taus.items() if k not in one_g}
    cols = 2 if one_g else 1
    fig, axes = plt.subplots(n, cols, figsize=(5.2 * cols + 1.0, 2.5 * n + 0.7), sharex=True, squeeze=False,
                             width_ratios=(1.6, 1.0) if cols == 2 else None)
    styles = ["-", "--", ":", "-."]
    handles: dict = {}
    for j in range(n):
        u = _unit(revolute[j])
        for k, (label, tau) in enumerate(taus.items()):
            ax = axes[j, 1] if label in one_g else axes[j, 0]
            (h,) = ax.plot(t, tau[:, j], ls=styles[k % 4], lw=1.5, color=f"C{k}",
                           label=label + (" (right panels)" if label in one_g else ""))
            handles.setdefault(h.get_label(), h)
        axes[j, 0].set_ylabel(f"joint {j + 1} [{u}]")
        axes[j, 0].set_title(f"joint {j + 1} ({names[j]}): " + ", ".join(rest), fontsize=8)
        if cols == 2:
            axes[j, 1].set_title(f"joint {j + 1}: plain 1 g (no offload), own axis", fontsize=8)
            axes[j, 1].set_ylabel(f"[{u}]", fontsize=8)
        for ax in axes[j]:
            ax.grid(alpha=0.3)
            ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.tight_layout(rect=(0, 0.55 / (2.5 * n + 0.7) + 0.02, 1, 1))
    fig.legend(handles=list(handles.values()), loc="lower center", ncol=min(len(handles), 3), fontsize=8, frameon=False)
    return fig


BUDGET_LABELS = {
    "residual_gravity": "residual gravity (δ)",
    "added_inertia": "added inertia (M)",
    "cable_angle": "cable angle (servo lag)",
    "friction": "joint friction",
    "remainder": "remainder (tracking)",
}


def _band(x: np.ndarray, w: int = 5):
    """Running min, max and mean of x over w samples (edges: shorter windows)."""
    K = x.size
    lo, hi, mean = np.empty(K), np.empty(K), np.empty(K)
    h = w // 2
    for k in range(K):
        seg = x[max(0, k - h):k + h + 1]
        lo[k], hi[k], mean[k] = seg.min(), seg.max(), seg.mean()
    return lo, hi, mean


def budget_figure(t, total, parts: dict, *, joint: int, name: str, revolute: bool, model_total=None,
                  noisy: dict | None = None, noise_note: str | None = None):
    """Joint ``joint`` (0-based): the budget over time (left) and, at the instant of peak |total|, the signed
    parts as a waterfall that ends on the total (right): the bars add up to what is shown.

    ``model_total``: the paper's model's total (drawn dashed on the left, marked on the right);
    ``noisy``: part (or "total") -> True to draw that curve as a band (its running range over 5 samples) with its
    running mean, for parts driven by the measurement noise (``noise_note`` says so on the figure).
    """
    plt = _plt()
    u = _unit(revolute)
    noisy = noisy or {}
    fig, (ax, axb) = plt.subplots(1, 2, figsize=(13.0, 5.2), width_ratios=(2.3, 1.7))
    for k, (key, arr) in enumerate(parts.items()):
        x = arr[:, joint]
        label = BUDGET_LABELS.get(key, key)
        if noisy.get(key):
            lo, hi, mean = _band(x)
            ax.fill_between(t, lo, hi, color=f"C{k}", alpha=0.25, lw=0)
            ax.plot(t, mean, lw=1.3, color=f"C{k}", label=f"{label} (band: noise)")
        else:
            ax.plot(t, x, lw=1.3, color=f"C{k}", label=label)
    if noisy.get("total"):
        lo, hi, mean = _band(total[:, joint])
        ax.fill_between(t, lo, hi, color="k", alpha=0.25, lw=0)
        ax.plot(t, mean, lw=2.2, color="k", label="total: ground test − orbit (band: noise)")
    else:
        ax.plot(t, total[:, joint], lw=2.2, color="k", label="total: ground test − orbit")
    if model_total is not None:
        ax.plot(t, model_total[:, joint], lw=1.2, color="0.45", ls="--", label="paper's model of this rig − orbit")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"joint {joint + 1} torque difference [{u}]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=7.5, frameon=False)
    ax.set_title(f"Joint {joint + 1} ({name}): where the ground test departs from orbit", fontsize=10)
    if noise_note:
        ax.text(0.01, 0.01, noise_note, transform=ax.transAxes, fontsize=6.5, va="bottom", color="0.3")
    # waterfall at the instant of peak |total|: each part a bar from the running sum, the total from 0
    k_star = int(np.argmax(np.abs(total[:, joint])))
    level = 0.0
    labels = []
    for k, (key, arr) in enumerate(parts.items()):
        v = float(arr[k_star, joint])
        axb.bar([k], [v], bottom=[level], color=f"C{k}", width=0.7, edgecolor=f"C{k}", linewidth=0.8)
        axb.plot([k + 0.35, k + 0.65], [level + v, level + v], color="0.5", lw=0.6)
        level += v
        labels.append(f"{BUDGET_LABELS.get(key, key).split(' (')[0]}\n{v:+.3g}")
    tot = float(total[k_star, joint])
    m = len(parts)
    axb.bar([m], [tot], color="k", width=0.7)
    labels.append(f"total\n{tot:+.3g}")
    if model_total is not None:
        mv = float(model_total[k_star, joint])
        axb.plot([m - 0.45, m + 0.45], [mv, mv], color="0.45", ls="--", lw=1.2)
        labels[-1] += f"\n(model {mv:+.3g},\ndashed)"
    axb.axhline(0.0, color="0.6", lw=0.6)
    axb.set_xticks(range(m + 1))
    axb.set_xticklabels(labels, rotation=0, fontsize=6.5)
    axb.set_ylabel(f"signed part at t = {t[k_star]:.3g} s [{u}]")
    axb.set_title(f"at peak |total|, t = {t[k_star]:.3g} s:\nthe parts add up to the total {tot:.3g} {u}", fontsize=9)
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
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, fontsize=8, frameon=False)  # off the data
    ax.set_title("Cable angles (carriage lag behind the suspension points)", fontsize=10)
    fig.tight_layout()
    return fig


def servo_figure(t, rows):
    """One row per servo: position and command (left), the lag (middle), speed and its limit (right).

    ``rows``: list of (label, unit, position, command, speed, v_max) with (K,) arrays.
    """
    plt = _plt()
    n = len(rows)
    fig, axes = plt.subplots(n, 3, figsize=(13.0, 2.4 * n + 0.5), sharex=True, squeeze=False)
    for i, (label, unit, pos, cmd, speed, vmax) in enumerate(rows):
        ax, axl, axv = axes[i]
        axl.plot(t, np.asarray(cmd) - np.asarray(pos), color="C3", lw=1.2, label="lag, command − position")
        axl.set_ylabel(f"lag, command − position [{unit}]", fontsize=8)
        sci_axis(axl.yaxis)
        axl.grid(alpha=0.3)
        ax.plot(t, cmd, color="C1", lw=1.0, ls="--", label="command")
        ax.plot(t, pos, color="C0", lw=1.6, label="position")
        ax.set_ylabel(f"{label} [{unit}]", fontsize=8)
        ax.grid(alpha=0.3)
        axv.plot(t, speed, color="C0", lw=1.4, label="speed")
        if np.isfinite(vmax):
            axv.axhline(vmax, color="C3", ls="--", lw=1.0, label="speed limit")
            axv.axhline(-vmax, color="C3", ls="--", lw=1.0)
        axv.set_ylabel(f"speed [{unit}/s]", fontsize=8)
        axv.grid(alpha=0.3)
    for c in range(3):
        axes[-1, c].set_xlabel("time [s]")
    fig.suptitle("Rig servos: position vs command, their lag, speed vs limit", fontsize=10)
    fig.tight_layout(rect=(0, 0.5 / (2.4 * n + 0.5), 1, 1))
    handles = {}
    for a in axes[0]:  # one legend below the plots, off the data
        for h, lab in zip(*a.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=len(handles), fontsize=8,
               frameon=False)
    return fig


def excitation_figure(t, q, qd, qdd, *, names, revolute, limits, ramp: tuple[float, float] | None = None,
                      title: str = ""):
    """One row per joint, columns q, q̇, q̈ against time, each limit a dashed line.

    t : (K,) s;  q, qd, qdd : (K, n) rad, rad/s, rad/s² (m, m/s, m/s² for a prismatic joint)
    limits : {(j, "q" | "qd" | "qdd"): [(value, label), ...]}: the limits of joint j (0-based) on each quantity,
        drawn at ±value for "qd" / "qdd" (a magnitude) and at value for "q" (a bound); label names it in the legend
    ramp : (end of the ramp-in, start of the ramp-out), s, shaded
    """
    plt = _plt()
    n = q.shape[1]
    fig, axes = plt.subplots(n, 3, figsize=(11.0, 2.2 * n + 0.8), sharex=True, squeeze=False)
    for j in range(n):
        pu = "rad" if revolute[j] else "m"
        for c, (key, y, lab) in enumerate((("q", q, f"q{j + 1} [{pu}]"), ("qd", qd, f"q̇{j + 1} [{pu}/s]"),
                                           ("qdd", qdd, f"q̈{j + 1} [{pu}/s²]"))):
            ax = axes[j, c]
            ax.plot(t, y[:, j], color="C0", lw=1.2)
            k = -1
            for v, label in limits.get((j, key), []):  # an unlabelled line ("_nolegend_") shares the one before's colour
                k += 0 if label == "_nolegend_" and k >= 0 else 1
                for vv in ((v,) if key == "q" else (v, -v)):
                    ax.axhline(vv, color=f"C{3 + k}", ls="--", lw=1.0, label=label if vv == v else None)
            if ramp is not None:
                ax.axvspan(t[0], ramp[0], color="0.9", lw=0)
                ax.axvspan(ramp[1], t[-1], color="0.9", lw=0)
            ax.set_ylabel(lab, fontsize=8)
            ax.grid(alpha=0.3)
            if limits.get((j, key)):
                ax.legend(loc="upper right", fontsize=6)
            if c == 0:
                ax.set_title(names[j], fontsize=8, loc="left")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "excitation motion and its limits (shaded: ramps in and out)", fontsize=10)
    fig.tight_layout()
    return fig
