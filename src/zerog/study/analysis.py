"""From the table to the answer: requirements, percentiles, Sobol indices, figures.

``summary.json`` holds:

- ``scenarios``: how many ran, how many are ``ok``, how many failed (with the
  first messages);
- ``objectives``: per objective column, min, max and (for random,
  latin-hypercube and sobol plans) the 50/95/99 % percentiles over the ok rows;
- ``admissible``: how many scenarios meet every requirement;
- ``requirement`` (with requirements and a grid or a list-valued plan over one
  or two parameters): for each varied parameter, the threshold where the
  requirements stop holding, found by linear interpolation of the worst
  requirement margin between the two grid points that bracket it, along each
  grid line of the other parameter; the most permissive of these lines is the
  headline (``threshold``, ``at``). With one varied parameter, the bracket is
  then narrowed by bisection with extra runs to ``analysis.tolerance``
  (default 1e-4 of the range), ``bisection``;
- ``sobol`` (Saltelli plans): first-order and total indices with their 95 %
  confidence intervals (SALib ``sobol.analyze``) per objective column;
- ``integration`` (batched engine): ``tolerance`` (``engine.tolerance``), the
  worst row's ``worst_error_est`` and its ``worst_id`` over every row that has
  an estimate (column ``integration_error_est``: the step-doubling estimate of
  :func:`zerog.study.batched.run_checked`, a fraction of each joint's peak
  torque), ``over_tolerance`` (rows still over it at the finest step tried:
  their status says so), and ``steps`` (how many rows come from each step,
  ``engine_dt_s``).

The margin of requirement ``x <= L`` is (L − x)/|L| (relative, so requirements
on different objectives compare); the worst margin is the minimum over the
requirements and their columns; ≥ 0 where every requirement holds.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .figures import figure_outputs
from .margins import _col, _ok, worst_margin
from ..report.outdir import write_run

__all__ = ["worst_margin", "crossings", "bisection_runs", "analyse", "summarise"]


def crossings(x: np.ndarray, m: np.ndarray) -> list[tuple[float, float, float, float]]:
    """Brackets (x_a, x_b, m_a, m_b) along sorted x where the margin changes sign, and the interpolated zero."""
    order = np.argsort(x)
    x, m = x[order], m[order]
    out = []
    for i in range(len(x) - 1):
        a, b = m[i], m[i + 1]
        if np.isfinite(a) and np.isfinite(b) and (a >= 0) != (b >= 0):
            out.append((float(x[i]), float(x[i + 1]), float(a), float(b)))
    return out


def _zero(xa, xb, ma, mb) -> float:
    return xa + (xb - xa) * ma / (ma - mb) if ma != mb else 0.5 * (xa + xb)


def _one_param_ok(st) -> bool:
    return (len(st.parameters) == 1 and st.requirements and st.bisect and st.parameters[0].values is not None)


def bisection_runs(st, table, run_points, say=None):
    """With one varied parameter and requirements: narrow each bracket by bisection with extra runs.

    ``run_points(points (k, 1), round) -> table`` runs scenarios. Returns a list of
    {"bracket": [a, b], "threshold": x, "rounds": r, "tolerance": tol} (or None).
    """
    if not _one_param_ok(st) or table is None:
        return None
    p = st.parameters[0]
    x = _col(table, p.name)
    m = worst_margin(st, table)
    lo, hi = float(np.min(p.values)), float(np.max(p.values))
    tol = st.tolerance if st.tolerance is not None else 1e-4 * max(hi - lo, abs(hi), 1e-300)
    results = []
    rnd = 0
    for xa, xb, ma, mb in crossings(x, m)[:4]:
        a, b = (xa, ma), (xb, mb)
        r0 = rnd
        while abs(b[0] - a[0]) > tol and rnd - r0 < 60:
            mid = 0.5 * (a[0] + b[0])
            t = run_points(np.array([[mid]]), rnd)
            rnd += 1
            mm = worst_margin(st, t)[0]
            if not np.isfinite(mm):
                break
            if (mm >= 0) == (a[1] >= 0):
                a = (mid, mm)
            else:
                b = (mid, mm)
            if say:
                say(f"bisection: {p.name} in [{min(a[0], b[0]):.6g}, {max(a[0], b[0]):.6g}]")
        results.append({"bracket": [min(a[0], b[0]), max(a[0], b[0])], "threshold": _zero(a[0], b[0], a[1], b[1]),
                        "rounds": rnd - r0, "tolerance": tol,
                        "admissible_side": "above" if (b[1] >= 0) == (b[0] > a[0]) else "below"})
    return results


def _requirement_grid(st, table) -> dict | None:
    """Thresholds of each parameter along the grid lines of the others (one or two parameters)."""
    if not st.requirements or len(st.parameters) > 2 or any(p.values is None for p in st.parameters):
        return None
    m = worst_margin(st, table)
    X = {p.name: _col(table, p.name) for p in st.parameters}
    out = {"requirements": [r.text for r in st.requirements], "method": "linear interpolation of the worst relative "
           "requirement margin between the bracketing grid points", "parameters": {}}
    for p in st.parameters:
        others = [q for q in st.parameters if q is not p]
        lines = []
        keys = [()] if not others else [(v,) for v in others[0].values]
        for key in keys:
            sel = np.ones(table.num_rows, dtype=bool)
            if others:
                sel &= np.isclose(X[others[0].name], key[0], rtol=0, atol=1e-12 * max(1.0, abs(key[0])))
            for xa, xb, ma, mb in crossings(X[p.name][sel], m[sel]):
                side = "below" if ma >= 0 else "above"  # xa < xb: admissible on xa's side when ma >= 0
                lines.append({"at": {others[0].name: key[0]} if others else {}, "threshold": _zero(xa, xb, ma, mb),
                              "bracket": [xa, xb], "admissible_side": side})
        entry = {"boundary": lines}
        if lines:
            below = [ln for ln in lines if ln["admissible_side"] == "below"]
            above = [ln for ln in lines if ln["admissible_side"] == "above"]
            if below and len(below) >= len(above):
                best = max(below, key=lambda ln: ln["threshold"])
                entry.update(threshold=best["threshold"], at=best["at"], admissible="at or below the threshold")
            else:
                best = min(above, key=lambda ln: ln["threshold"])
                entry.update(threshold=best["threshold"], at=best["at"], admissible="at or above the threshold")
        else:
            held = np.nanmin(m) >= 0 if np.any(np.isfinite(m)) else False
            entry["note"] = ("every scenario meets the requirements" if held else
                             "no grid line crosses the boundary: no scenario meets them" if np.all(~(m >= 0))
                             else "no bracket along this parameter")
        out["parameters"][p.name] = entry
    return out


def _sobol(st, table, cols) -> dict | None:
    if st.plan != "saltelli":
        return None

    from SALib.analyze import sobol as sa

    d = len(st.parameters)
    problem = {"num_vars": d, "names": [p.name for p in st.parameters], "bounds": [[0.0, 1.0]] * d}
    ok = _ok(table)
    res = {"confidence": 0.95, "method": "SALib sobol.analyze (Saltelli 2010 / Jansen estimators), first and total "
           "order", "indices": {}}
    if not ok.all():
        res["note"] = f"{int((~ok).sum())} scenario(s) failed; indices need every row and are not computed"
        return res
    for c in cols:
        y = _col(table, c)
        if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            si = sa.analyze(problem, y, calc_second_order=False, conf_level=0.95, print_to_console=False, seed=st.seed)
        res["indices"][c] = {p.name: {"S1": float(si["S1"][i]), "S1_conf": float(si["S1_conf"][i]),
                                      "ST": float(si["ST"][i]), "ST_conf": float(si["ST_conf"][i])}
                             for i, p in enumerate(st.parameters)}
    return res


def _integration(st, table) -> dict | None:
    """The batched integrator's error estimates over the table (None without that column or estimates)."""
    if "integration_error_est" not in table.column_names:
        return None
    est = _col(table, "integration_error_est")
    step = _col(table, "engine_dt_s")
    has = ~np.isnan(est)
    if not has.any():
        return None
    ids = np.asarray(table.column("id").to_pylist())
    w = int(np.argmax(np.where(has, est, -np.inf)))
    steps, counts = np.unique(step[has], return_counts=True)
    return {"tolerance": st.engine_tolerance, "worst_error_est": float(est[w]), "worst_id": int(ids[w]),
            "over_tolerance": int(np.sum(has & ~(est <= st.engine_tolerance))),
            "unit": "fraction of each joint's peak torque",
            "method": "step doubling: 2 x max |result at step h - result at h/2| over the samples, joints, "
                      "torque and budget parts; the row reports the h/2 run; a row over the tolerance is run "
                      "again at half the steps",
            "steps": {f"{h:.6g}": int(c) for h, c in zip(steps, counts)}}


def analyse(st, table, bisection, out, cols) -> dict:
    """summary.json's content, the figures written in ``out`` (added to zerog's manifest there)."""
    summ, figs = summarise(st, table, bisection, cols)
    if figs:
        write_run(out, figs, whole=False)
    return summ


def summarise(st, table, bisection, cols) -> tuple[dict, list[tuple[str, bytes]]]:
    """summary.json's content and the figures as (name, PNG bytes)."""
    ok = _ok(table)
    status = table.column("status").to_pylist()
    fails = [f"id {i}: {s}" for i, s in zip(table.column("id").to_pylist(), status) if s != "ok"]
    summ: dict = {"study": st.name, "plan": st.plan, "seed": st.seed, "parameters": [p.name for p in st.parameters],
                  "scenarios": {"total": table.num_rows, "ok": int(ok.sum()), "failed": int((~ok).sum()),
                                "first_failures": fails[:5]}}
    objs = {}
    mc = st.plan in ("random", "latin-hypercube", "sobol")
    for c in cols:
        y = _col(table, c)[ok]
        y = y[np.isfinite(y)]
        if not y.size:
            continue
        e = {"min": float(y.min()), "max": float(y.max())}
        if mc:
            e.update({f"p{q}": float(np.percentile(y, q)) for q in (50, 95, 99)})
        objs[c] = e
    summ["objectives"] = objs
    if st.requirements:
        m = worst_margin(st, table)
        summ["admissible"] = {"requirements": [r.text for r in st.requirements], "scenarios": int(np.sum(m >= 0)),
                              "of": int(ok.sum())}
    req = _requirement_grid(st, table)
    if req is not None:
        if bisection:
            req["bisection"] = bisection
            p = st.parameters[0].name
            best = bisection[0]
            req["parameters"][p].update(threshold_bisection=best["threshold"], bisection_tolerance=best["tolerance"])
        summ["requirement"] = req
    integ = _integration(st, table)
    if integ is not None:
        summ["integration"] = integ
    sob = _sobol(st, table, cols)
    if sob is not None:
        summ["sobol"] = sob
    figs: list[tuple[str, bytes]] = []
    try:
        figs = figure_outputs(st, table, cols, summ)
        summ["figures"] = [name for name, _ in figs]
    except Exception as e:  # noqa: BLE001 - a figure that cannot be drawn must not lose the table
        summ["figures_error"] = f"{type(e).__name__}: {e}"
    return summ, figs


def fmt(x) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4g}"
