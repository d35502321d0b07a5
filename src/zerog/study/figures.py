"""A study's figures (PNG, matplotlib's Agg backend), as bytes the study writes into its folder.

- ``objective_NAME.png``: each objective against each varied parameter (one panel per
  parameter, one series per joint/cable/servo);
- ``admissible_map.png``: for a two-parameter grid with requirements, the worst
  requirement margin over the grid, the boundary (margin 0) drawn;
- ``sobol_NAME.png``: for a Saltelli plan, first-order and total Sobol indices with
  their confidence intervals, one bar pair per parameter.
"""

from __future__ import annotations

import io

import numpy as np

from .engine import objective_of
from .margins import _col, _ok, worst_margin
from ..report.figures import use_headless_backend

__all__ = ["figure_outputs"]


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def figure_outputs(st, table, cols, summary) -> list[tuple[str, bytes]]:
    """Every figure of the study as (file name, PNG bytes)."""
    # matplotlib is heavy (~0.5 s): loaded only when a study draws its figures
    import matplotlib

    use_headless_backend()  # in Jupyter the notebook's inline backend stays
    import matplotlib.pyplot as plt

    ok = _ok(table)
    written = []
    by_obj: dict[str, list[str]] = {}
    for c in cols:
        by_obj.setdefault(objective_of(c), []).append(c)
    d = len(st.parameters)
    for obj, cs in by_obj.items():
        fig, axes = plt.subplots(1, d, figsize=(4.2 * d, 3.3), squeeze=False)
        for ax, p in zip(axes[0], st.parameters):
            x = _col(table, p.name)[ok]
            for c in cs:
                y = _col(table, c)[ok]
                ax.plot(x, y, ".", ms=4, label=c.removeprefix(obj).lstrip("_") or obj)
            ax.set_xlabel(p.name + (" (× base)" if p.scale else ""))
            ax.set_ylabel(obj)
            if p.spacing == "log":
                ax.set_xscale("log")
            ax.grid(alpha=0.3)
        axes[0][-1].legend(fontsize=7, loc="best")
        fig.suptitle(f"{st.name}: {obj}")
        written.append((f"objective_{obj}.png", _png(fig)))
    if st.requirements and d == 2 and all(p.values is not None for p in st.parameters) and st.plan == "grid":
        pa, pb = st.parameters
        m = worst_margin(st, table).reshape(len(pa.values), len(pb.values))
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        B, A = np.meshgrid(pb.values, pa.values)
        lim = np.nanmax(np.abs(m[np.isfinite(m)])) if np.any(np.isfinite(m)) else 1.0
        pc = ax.pcolormesh(B, A, np.clip(m, -lim, lim), cmap="RdYlGn", vmin=-lim, vmax=lim, shading="nearest")
        fig.colorbar(pc, ax=ax, label="worst relative requirement margin (≥ 0: admissible)")
        if np.nanmin(m) < 0 < np.nanmax(m):
            ax.contour(B, A, m, levels=[0.0], colors="k", linewidths=1.5)
        ax.set_xlabel(pb.name)
        ax.set_ylabel(pa.name)
        if pb.spacing == "log":
            ax.set_xscale("log")
        if pa.spacing == "log":
            ax.set_yscale("log")
        ax.set_title("admissible region: " + "; ".join(r.text for r in st.requirements), fontsize=8)
        written.append(("admissible_map.png", _png(fig)))
    sob = summary.get("sobol", {}).get("indices", {})
    for c, per in sob.items():
        names = list(per)
        x = np.arange(len(names))
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(names) + 2), 3.3))
        s1 = [per[k]["S1"] for k in names]
        st_ = [per[k]["ST"] for k in names]
        ax.bar(x - 0.18, s1, 0.36, yerr=[per[k]["S1_conf"] for k in names], capsize=3, label="first order S1")
        ax.bar(x + 0.18, st_, 0.36, yerr=[per[k]["ST_conf"] for k in names], capsize=3, label="total ST")
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=7)
        ax.set_ylabel("Sobol index")
        ax.set_title(f"what drives {c} (95 % CI)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(axis="y", alpha=0.3)
        written.append((f"sobol_{c}.png", _png(fig)))
    return written
