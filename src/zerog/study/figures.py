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
import re

import numpy as np

from ..errors import ZerogError
from ..scenario.schema import spec
from .engine import objective_of
from .objectives import OBJECTIVES
from .margins import _col, _ok, worst_margin
from ..report.figures import sci_axis, use_headless_backend

__all__ = ["figure_outputs"]


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _unit_of_parameter(p) -> str:
    """The unit of a varied parameter, for its axis label (the scenario key's declared unit)."""
    if p.scale:
        return "× base value"
    if any(k.endswith("unloading_error") for k in p.keys):
        return "1, fraction of the load"
    try:
        return spec(re.sub(r"\[\d+\]", "[]", p.keys[0])).unit or "1"
    except ZerogError:
        return ""


def _unit_of_objective(obj: str) -> str:
    if obj in OBJECTIVES:
        u = OBJECTIVES[obj][1]
        return "1, fraction of the orbit peak" if u == "1" else u
    return "1, fraction of the orbit peak" if obj.endswith("_fraction") else "N·m" if obj.endswith("_Nm") else ""


def _series(suffix: str) -> str:
    """A column's suffix in words: j2 -> joint 2, link3 -> link 3, rotation -> rotation servo."""
    m = re.fullmatch(r"(j|link)(\d+)", suffix)
    if m:
        return ("joint " if m.group(1) == "j" else "link ") + m.group(2)
    return "rotation servo" if suffix == "rotation" else suffix


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _ticks(ax, which: str, log: bool) -> None:
    """Tick labels that never run into each other: at most 4 on a linear axis, the power of ten written once beside
    it (small δ); on a log axis 1, 2 and 5 of a decade (100, 200, 500) over at most 1.5 decades, else the decades
    only, at most 6, each written in full; no minor labels. Call it after the data is drawn (it reads the limits)."""
    from matplotlib.ticker import LogLocator, MaxNLocator, NullFormatter, StrMethodFormatter

    axis = ax.xaxis if which == "x" else ax.yaxis
    if log:
        lo, hi = sorted(abs(v) for v in (ax.get_xlim() if which == "x" else ax.get_ylim()))
        decades = np.log10(hi / lo) if lo > 0 else 99.0
        subs = (1.0, 2.0, 5.0) if decades <= 1.5 else (1.0,)  # 1, 2, 5 of one decade; over more, decades only
        axis.set_major_locator(LogLocator(base=10.0, subs=subs, numticks=6))
        axis.set_major_formatter(StrMethodFormatter("{x:g}"))
        axis.set_minor_formatter(NullFormatter())
    else:
        sci_axis(axis)
        axis.set_major_locator(MaxNLocator(nbins=4))


def figure_outputs(st, table, cols, summary) -> list[tuple[str, bytes]]:
    """Every figure of the study as (file name, PNG bytes): each axis with its unit, each requirement's limit a
    dashed line on its objective's panels, the legend beside the panels (off the data)."""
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
        fig, axes = plt.subplots(1, d, figsize=(4.2 * d + 2.3, 3.5), squeeze=False)
        reqs = [r for r in st.requirements if r.objective == obj or (r.column is not None and r.column in cs)]
        for ax, p in zip(axes[0], st.parameters):
            x = _col(table, p.name)[ok]
            for c in cs:
                y = _col(table, c)[ok]
                ax.plot(x, y, ".", ms=4, label=_series(c.removeprefix(obj).lstrip("_")) or obj)
            for r in reqs:
                ax.axhline(r.limit, color="k", ls="--", lw=1.1,
                           label=f"requirement {r.text}" if r.column is None else f"requirement {r.text}")
            ax.set_xlabel(_label(p.name, _unit_of_parameter(p)))
            ax.set_ylabel(_label(obj, _unit_of_objective(obj)), fontsize=8)
            if p.spacing == "log":
                ax.set_xscale("log")
            _ticks(ax, "x", p.spacing == "log")
            _ticks(ax, "y", False)
            ax.grid(alpha=0.3)
        handles, labels = axes[0][-1].get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        fig.suptitle(f"{st.name}: {obj}", fontsize=10)
        fig.tight_layout(rect=(0, 0, 1 - 2.3 / (4.2 * d + 2.3), 1))
        fig.legend(list(uniq.values()), list(uniq.keys()), loc="center right", fontsize=7, frameon=False)
        written.append((f"objective_{obj}.png", _png(fig)))
    if st.requirements and d == 2 and all(p.values is not None for p in st.parameters) and st.plan == "grid":
        pa, pb = st.parameters
        m = worst_margin(st, table).reshape(len(pa.values), len(pb.values))
        ia, ib = np.argsort(pa.values), np.argsort(pb.values)  # list-valued parameters need not be sorted
        m = m[np.ix_(ia, ib)]
        B, A = np.meshgrid(np.asarray(pb.values)[ib], np.asarray(pa.values)[ia])
        fig, ax = plt.subplots(figsize=(6.0, 4.4))
        lim = np.nanmax(np.abs(m[np.isfinite(m)])) if np.any(np.isfinite(m)) else 1.0
        pc = ax.pcolormesh(B, A, np.clip(m, -lim, lim), cmap="RdYlGn", vmin=-lim, vmax=lim, shading="nearest")
        cb = fig.colorbar(pc, ax=ax, label="worst relative requirement margin [1] (≥ 0: admissible)")
        _ticks(cb.ax, "y", False)
        if np.nanmin(m) < 0 < np.nanmax(m):
            ax.contour(B, A, m, levels=[0.0], colors="k", linewidths=1.5)
            ax.plot([], [], color="k", lw=1.5, label="boundary (margin 0)")
            ax.legend(loc="upper left", bbox_to_anchor=(0, -0.18), fontsize=7, frameon=False)
        ax.set_xlabel(_label(pb.name, _unit_of_parameter(pb)))
        ax.set_ylabel(_label(pa.name, _unit_of_parameter(pa)))
        if pb.spacing == "log":
            ax.set_xscale("log")
        if pa.spacing == "log":
            ax.set_yscale("log")
        _ticks(ax, "x", pb.spacing == "log")
        _ticks(ax, "y", pa.spacing == "log")
        fig.suptitle("admissible region: " + "; ".join(r.text for r in st.requirements), fontsize=9)
        written.append(("admissible_map.png", _png(fig)))
    sob = summary.get("sobol", {}).get("indices", {})
    for c, per in sob.items():
        names = list(per)
        x = np.arange(len(names))
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(names) + 2), 3.5))
        s1 = [per[k]["S1"] for k in names]
        st_ = [per[k]["ST"] for k in names]
        ax.bar(x - 0.18, s1, 0.36, yerr=[per[k]["S1_conf"] for k in names], capsize=3, label="first order S1")
        ax.bar(x + 0.18, st_, 0.36, yerr=[per[k]["ST_conf"] for k in names], capsize=3, label="total ST")
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=7)
        ax.set_ylabel("Sobol index [1, share of the variance]", fontsize=8)
        ax.set_title(f"what drives {c} (error bars: 95 % interval)", fontsize=9)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        ax.grid(axis="y", alpha=0.3)
        written.append((f"sobol_{c}.png", _png(fig)))
    return written
