"""Results as pandas data frames and xarray datasets, and their summaries as HTML for Jupyter.

Every result object of zerog has three methods built on this module:

- ``to_dataframe(form="wide")``: one row per sample, indexed by ``t_s``, one column per series,
  named as in the ``timeseries.csv`` a ``zerog run`` writes (the unit is the name's last part:
  ``tau2_offload_model_Nm``, ``qd1_rad_s``, ``cable3_angle_deg``; joint, link and cable numbers
  1-based, as in scenario files). ``form="long"`` gives the same numbers tidy: one row per sample
  and series, columns ``t_s``, ``series``, ``joint``, ``cable``, ``part``, ``unit``, ``column``
  (the wide column's name) and ``value``.
- ``to_xarray()``: an :class:`xarray.Dataset` over named dimensions: ``time`` (s), ``joint``
  (1..n), ``cable`` (the number of the link each cable holds, 1-based), ``part`` (the parts a
  torque or a budget is split into). A variable is a wide column's name with its number and unit
  taken out (``tau2_offload_model_Nm`` → ``tau_offload_model`` over (time, joint)); its
  ``units`` attribute is the unit written out (``N·m``), ``csv_unit`` the name's suffix (``Nm``;
  per joint, comma-separated, when revolute and prismatic joints mix).
- ``_repr_html_()``: the summary a notebook shows: peaks, verdicts, evidence.

pandas and xarray are imported only when one of these is called, so ``import zerog`` and the
``zerog`` command stay as fast as before.

>>> split_unit("tau2_offload_model_Nm"), split_unit("qd1_rad_s"), split_unit("t_s")
(('tau2_offload_model', 'Nm'), ('qd1', 'rad_s'), ('t', 's'))
>>> parse_column("budget3_cable_angle_Nm")
('budget_parts', 'joint', 3, 'cable_angle', 'Nm')
"""

from __future__ import annotations

import html
import re

import numpy as np
from .errors import ArgumentError
from .fields import Ground, Offload, Orbit

__all__ = ["UNITS", "split_unit", "parse_column", "frame", "long_frame", "dataset", "html_table", "html_summary",
           "field_key", "result_columns", "TORQUE_PARTS", "html_run_summary", "html_rig_summary"]

#: the unit suffixes of zerog's column names, and each written out
UNITS = {"rad_s2": "rad/s²", "m_s2": "m/s²", "rad_s": "rad/s", "m_s": "m/s", "Nm": "N·m", "N": "N", "rad": "rad",
         "deg": "deg", "m": "m", "s": "s"}
_UNIT_RE = re.compile(r"^(?P<stem>.+?)_(?P<unit>" + "|".join(sorted(UNITS, key=len, reverse=True)) + r")$")
_STEM_RE = re.compile(r"^(?P<base>[a-z]+?)(?P<idx>\d+)(?:_(?P<rest>.+))?$")

#: the parts of a torque (zerog.dynamics.TorqueParts), in timeseries.csv's order
TORQUE_PARTS = ("inertial", "coriolis", "gravity", "external")
#: bases whose number counts a cable (the link it holds) rather than a joint
_CABLE_BASES = ("cable", "carriage")


def split_unit(name: str) -> tuple[str, str]:
    """(stem, unit suffix) of a column name; unit '' for a name without one (``valid``)."""
    m = _UNIT_RE.match(name)
    return (m["stem"], m["unit"]) if m else (name, "")


def _budget_parts() -> tuple[str, ...]:
    from .rig.columns import BUDGET_PARTS  # the layout alone: no simulation imported

    return BUDGET_PARTS


def parse_column(name: str) -> tuple[str, str | None, int | None, str | None, str]:
    """(variable, dimension, number, part, unit) of a wide column: where it goes in :func:`dataset`.

    dimension is "joint", "cable" or None (a series of time alone, such as ``boom_pos_rad``).
    """
    stem, unit = split_unit(name)
    m = _STEM_RE.match(stem)
    if m is None:
        return stem, None, None, None, unit
    base, idx, rest = m["base"], int(m["idx"]), m["rest"]
    dim = "cable" if base in _CABLE_BASES else "joint"
    part = None
    if rest is not None and base == "tau":
        head, _, tail = rest.rpartition("_")
        if tail in TORQUE_PARTS and head:
            return f"tau_{head}_parts", dim, idx, tail, unit
    if rest is not None and base == "budget" and rest in _budget_parts():
        return "budget_parts", dim, idx, rest, unit
    var = base if rest is None else f"{base}_{rest}"
    return var, dim, idx, part, unit


def frame(header, table, *, index: str = "t_s", form: str = "wide"):
    """A pandas DataFrame of a (K, C) ``table`` whose columns are named by ``header`` (the first, ``index``, the index)."""
    import pandas as pd

    header = list(header)
    table = np.asarray(table, dtype=float)
    if form not in ("wide", "long"):
        raise ArgumentError(f"form = {form!r}; expected 'wide' (one column per series) or 'long' (one row per sample "
                            "and series)")
    k = header.index(index)
    cols = [c for i, c in enumerate(header) if i != k]
    data = np.delete(table, k, axis=1)
    df = pd.DataFrame(data, columns=cols, index=pd.Index(table[:, k], name=index))
    df.attrs["units"] = {c: UNITS.get(split_unit(c)[1], "") for c in header}
    return long_frame(df) if form == "long" else df


def long_frame(df):
    """The tidy form of a wide frame: one row per sample and column (see the module docstring)."""
    import pandas as pd

    index = df.index.name
    parts = []
    for c in df.columns:
        var, dim, idx, part, unit = parse_column(c)
        parts.append(pd.DataFrame({
            index: df.index.to_numpy(), "series": var,
            "joint": pd.array([idx if dim == "joint" else None] * len(df), dtype="Int64"),
            "cable": pd.array([idx if dim == "cable" else None] * len(df), dtype="Int64"),
            "part": part, "unit": unit, "column": c, "value": df[c].to_numpy(dtype=float)}))
    if not parts:
        return pd.DataFrame(columns=[index, "series", "joint", "cable", "part", "unit", "column", "value"])
    return pd.concat(parts, ignore_index=True)


def dataset(header, table, *, attrs: dict | None = None, index: str = "t_s", part_dims: dict | None = None):
    """An xarray Dataset of wide columns, over ``time`` and the named dimensions (see the module docstring).

    ``part_dims``: variable → the name of its part dimension where it is not ``part`` (a run with both a torque
    split and a budget names the budget's ``budget_part``).
    """
    import xarray as xr

    header = list(header)
    table = np.asarray(table, dtype=float)
    k = header.index(index)
    t = table[:, k]
    part_dims = part_dims or {}
    spec: dict[str, dict] = {}
    for i, c in enumerate(header):
        if i == k:
            continue
        var, dim, idx, part, unit = parse_column(c)
        s = spec.setdefault(var, {"dim": dim, "cells": {}, "parts": [], "numbers": [], "units": {}})
        if dim != s["dim"]:
            raise ArgumentError(f"column {c!r}: its series {var!r} is counted over {dim} elsewhere over {s['dim']}")
        if idx is not None and idx not in s["numbers"]:
            s["numbers"].append(idx)
        if part is not None and part not in s["parts"]:
            s["parts"].append(part)
        s["cells"][(idx, part)] = table[:, i]
        s["units"][idx] = unit
    coords: dict = {"time": ("time", t, {"units": "s", "csv_unit": "s", "long_name": "time"})}
    numbers: dict[str, list] = {}
    parts_of: dict[str, list] = {}
    for var, s in spec.items():
        if s["dim"] is not None:
            numbers.setdefault(s["dim"], [])
            for x in s["numbers"]:
                if x not in numbers[s["dim"]]:
                    numbers[s["dim"]].append(x)
        if s["parts"]:
            pd_name = part_dims.get(var, "part")
            parts_of.setdefault(pd_name, [])
            for p in s["parts"]:
                if p not in parts_of[pd_name]:
                    parts_of[pd_name].append(p)
    for dim, xs in numbers.items():
        what = "joint number, 1-based" if dim == "joint" else "number of the link the cable holds, 1-based"
        coords[dim] = (dim, np.array(sorted(xs), dtype=int), {"long_name": what})
    for pd_name, ps in parts_of.items():
        coords[pd_name] = (pd_name, np.array(ps, dtype=object), {"long_name": "part of the split"})
    data_vars = {}
    K = t.size
    for var, s in spec.items():
        dims = ["time"]
        shape = [K]
        nums = sorted(numbers[s["dim"]]) if s["dim"] is not None else [None]
        if s["dim"] is not None:
            dims.append(s["dim"])
            shape.append(len(nums))
        ps = [None]
        if s["parts"]:
            pd_name = part_dims.get(var, "part")
            ps = list(parts_of[pd_name])
            dims.append(pd_name)
            shape.append(len(ps))
        arr = np.full(shape, np.nan)
        for (idx, part), col in s["cells"].items():
            sel: list = [slice(None)]
            if s["dim"] is not None:
                sel.append(nums.index(idx))
            if s["parts"]:
                sel.append(ps.index(part))
            arr[tuple(sel)] = col
        us = [s["units"].get(x, "") for x in nums]
        csv_unit = us[0] if len(set(us)) == 1 else ",".join(us)
        units = UNITS.get(us[0], us[0]) if len(set(us)) == 1 else ",".join(UNITS.get(u, u) for u in us)
        data_vars[var] = (dims, arr, {"units": units, "csv_unit": csv_unit})
    return xr.Dataset(data_vars, coords=coords, attrs=dict(attrs or {}))


def field_key(field) -> str:
    """timeseries.csv's name of a field: ``offload``, ``ground`` or ``orbit``."""
    for cls, key in ((Offload, "offload"), (Ground, "ground"), (Orbit, "orbit")):
        if isinstance(field, cls):
            return key
    return type(field).__name__.lower()


def result_columns(res) -> tuple[list[str], np.ndarray]:
    """The wide columns of a :class:`zerog.simulate.Result`, named as :mod:`zerog.job` names them in timeseries.csv.

    ``t_s``, ``q{j}_{rad|m}``, ``qd{j}_…``, ``qdd{j}_…``, ``tau{j}_{field}_model_{Nm|N}`` (an inverse run's torques;
    a forward run's applied torques are ``tau{j}_{field}_applied_…``), the parts ``tau{j}_{field}_{part}_…``; a forward
    RK4 run adds its error estimates ``q{j}_error_…`` and ``qd{j}_error_…``.
    """
    n = res.arm.n
    rev = res.arm.revolute
    qu = ["rad" if r else "m" for r in rev]
    vu = ["rad_s" if r else "m_s" for r in rev]
    au = ["rad_s2" if r else "m_s2" for r in rev]
    tu = ["Nm" if r else "N" for r in rev]
    key = field_key(res.field)
    header = ["t_s"] + [f"q{j + 1}_{qu[j]}" for j in range(n)] + [f"qd{j + 1}_{vu[j]}" for j in range(n)] + \
             [f"qdd{j + 1}_{au[j]}" for j in range(n)]
    cols = [np.asarray(res.t, float)[:, None], res.q, res.qd, res.qdd]
    what = "model" if res.kind == "inverse" else "applied"
    header += [f"tau{j + 1}_{key}_{what}_{tu[j]}" for j in range(n)]
    cols.append(res.tau)
    for part in TORQUE_PARTS:
        header += [f"tau{j + 1}_{key}_{part}_{tu[j]}" for j in range(n)]
        cols.append(getattr(res.parts, part))
    if res.q_error is not None:
        header += [f"q{j + 1}_error_{qu[j]}" for j in range(n)]
        cols.append(res.q_error)
    if res.qd_error is not None:
        header += [f"qd{j + 1}_error_{vu[j]}" for j in range(n)]
        cols.append(res.qd_error)
    return header, np.hstack([np.asarray(c, float).reshape(len(res.t), -1) for c in cols])


# ---------------------------------------------------------------------------------------------------------------------
# HTML summaries
# ---------------------------------------------------------------------------------------------------------------------

def _fmt(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if x == 0.0:
            return "0"
        if not np.isfinite(x):
            return str(x)
        return f"{x:.4g}"
    return html.escape(str(x))


def html_table(rows: list[list], header: list[str], *, caption: str = "") -> str:
    """A small HTML table (numbers to 4 significant digits, an exact zero as 0)."""
    cap = f"<caption style='text-align:left'><b>{html.escape(caption)}</b></caption>" if caption else ""
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def html_summary(title: str, lines: list[str], tables: list[str]) -> str:
    """A titled block: sentences, then tables."""
    text = "".join(f"<li>{html.escape(x)}</li>" for x in lines)
    return (f"<div class='zerog-summary'><p><b>{html.escape(title)}</b></p>"
            f"{'<ul>' + text + '</ul>' if text else ''}{''.join(tables)}</div>")


def _check_rows(items: list[dict]) -> list[list]:
    rows = []
    for c in items:
        where = next((f"{k} {c[k]}" for k in ("joint", "cable") if k in c), "")
        rows.append([c["name"], c["value"], where, c["tolerance"], c["unit"], "passed" if c["passed"] else "FAILED"])
    return rows


def html_run_summary(s: dict) -> str:
    """The summary of a run (a :func:`zerog.job.summary` dict): its checks' verdicts, peaks, and a rig's budget."""
    sc = s["scenario"]
    fd = sc.get("field_description") or {}
    field = sc["field"] + " field"
    if fd.get("type") == "offload":
        d = fd.get("unloading_error")
        ds = ", ".join(_fmt(x) for x in d) if isinstance(d, list) else _fmt(d)
        field += f" (δ = {ds}, links {', '.join(str(k) for k in fd.get('suspended_links', []))} suspended)"
    lines = [f"{sc['name']}: {sc['arm']} ({sc['joints']} joints), {field}; {sc['samples']} samples over "
             f"{sc['t_start_s']:g} … {sc['t_end_s']:g} s"]
    checks = s.get("checks", {})
    if checks:
        lines.append("every check within its tolerance" if checks["passed"] else
                     f"FAILED: {', '.join(checks['failed'])}")
    tables = []
    if checks.get("items"):
        tables.append(html_table(_check_rows(checks["items"]), ["check", "worst", "where", "tolerance", "unit",
                                                                  "verdict"], caption="cross-checks"))
    fields = [k for k in ("offload", "ground", "orbit", "ground_test", "paper_model") if k in s]
    n = sc["joints"]
    rows = [[j + 1, *(s[k]["peak_torque_Nm"][j] for k in fields)] for j in range(n)]
    tables.append(html_table(rows, ["joint", *(f"peak |τ| {k}" for k in fields)], caption="peak torques (N·m | N)"))
    if "budget" in s:
        tables.append(_budget_table(s["budget"], n))
    if "rig" in s:
        r = s["rig"]
        tables.append(html_table([[c, a] for c, a in zip(r["cables"], r["max_cable_angle_deg"])],
                                 ["cable", "max angle (deg)"], caption="cables"))
    return html_summary("zerog run", lines, tables)


def _budget_table(b: dict, n: int) -> str:
    parts = list(b["parts"])
    rows = [[j + 1, *(b["parts"][p][j] for p in parts), b["total_peak_Nm"][j], b["model_total_peak_Nm"][j]]
            for j in range(n)]
    return html_table(rows, ["joint", *parts, "total", "paper model total"],
                      caption=f"error budget, peak |part| per joint (N·m | N); closure error "
                              f"{_fmt(b['closure_error_Nm'])} N·m")


def html_rig_summary(s: dict) -> str:
    """A rig run's summary (a :func:`zerog.report.rig.summary` dict): budget, cables, servos."""
    n = len(s["ground_test"]["peak_torque_Nm"])
    gt, pm, gvo = s["ground_test"], s["paper_model"], s["ground_vs_orbit"]
    lines = [f"ground test: {gt['is']}; beside it the {pm['is']} ({pm['field']})"]
    rows = [[j + 1, gt["peak_torque_Nm"][j], pm["peak_torque_Nm"][j], gvo["max_abs_diff_Nm"][j],
             gvo["paper_model_max_abs_diff_Nm"][j]] for j in range(n)]
    tables = [html_table(rows, ["joint", "peak |τ| rig", "peak |τ| paper model", "max |rig − orbit|",
                                "max |model − orbit|"], caption="torques (N·m | N)"),
              _budget_table(s["budget"], n)]
    r = s["rig"]
    tables.append(html_table([[c, a, lo, hi] for c, a, lo, hi in zip(r["cables"], r["max_cable_angle_deg"],
                                                                     r["min_tension_N"], r["max_tension_N"])],
                             ["cable", "max angle (deg)", "min tension (N)", "max tension (N)"], caption="cables"))
    tables.append(html_table([[a, b, c, u] for a, b, c, u in zip(r["servos"], r["max_servo_speed"], r["max_servo_accel"],
                                                                 r["servo_units"])],
                             ["servo", "max speed (/s)", "max accel (/s²)", "unit"], caption="servos"))
    return html_summary("zerog RigResult", lines, tables)
