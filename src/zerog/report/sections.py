"""The reading of a study's and of an analysis's folder for their report: the answer first, in words and tables.

:func:`study_sections` and :func:`analysis_sections` turn the folder's files (summary.json, study.json,
results.csv, parameters.csv) into sections of the page, each ``{"id", "title", "paras", "tables", "images"}``:
``paras`` are sentences (plain text, escaped by the template), ``tables`` are ``{"id", "caption", "header",
"rows"}`` with every cell a string, ``images`` names PNG files of the folder shown in that section.

Study: the question (what the study varies, against which requirements), the admissible region, the derived
requirement and how it was derived (interpolation between grid points, or bisection with its tolerance), the
percentiles of every objective, the Sobol indices with their 95 % intervals, every failed row with its message, and
the integrator's error estimates. A derived unloading-error bound finer than :data:`REALISTIC_DELTA` is said, in
words, to be beyond what a real rig meets, with the orbit torque it was taken against.

Analysis: the question, every identified parameter with its 95 % interval beside its design value, what could not
be identified and why, the orbit prediction with its band beside zerog's model, the residuals.

Nothing here executes or trusts the folder's text: every string goes to the template, which escapes it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import tomllib

import numpy as np

from ..errors import ZerogError
from ..scenario.schema import spec
from ..study.objectives import OBJECTIVES

__all__ = ["study_sections", "analysis_sections", "REALISTIC_DELTA"]

#: The finest unloading error |δ| the report takes as reachable by a real suspension rig: a fifth of the seed
#: paper's δ = −0.5 % (its ADAMS set-up of the rig, "Considering unloading system error"). A derived bound finer
#: than this is reported as one no real rig could meet; the number is the report's yardstick, stated on the page.
REALISTIC_DELTA = 1e-3


def _g(x, digits: int = 4) -> str:
    if x is None:
        return "—"
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def _csv(data: bytes | None) -> tuple[list, list]:
    if not data:
        return [], []
    try:
        rows = list(csv.reader(io.StringIO(data.decode("utf-8"))))
    except (UnicodeDecodeError, csv.Error):
        return [], []
    return (rows[0], rows[1:]) if rows else ([], [])


def _json(data: bytes | None) -> dict:
    try:
        v = json.loads(data.decode("utf-8")) if data else {}
    except (UnicodeDecodeError, ValueError):
        return {}
    return v if isinstance(v, dict) else {}


_PER = re.compile(r"^(?P<name>.+?)_(?P<kind>j|link)(?P<k>\d+)$")


def _objective_unit(column: str) -> str:
    """The unit of an objective column (``peak_error_Nm_j2`` -> N·m), from zerog.study.objectives."""
    m = _PER.match(column)
    name = m.group("name") if m else column
    for suffix in ("_rotation",):
        name = name.removesuffix(suffix)
    if name in OBJECTIVES:
        u = OBJECTIVES[name][1]
        return "1 (fraction)" if u == "1" else u
    for part in ("_peak_Nm", "_peak_fraction"):
        if name.endswith(part):
            return "N·m" if part == "_peak_Nm" else "1 (fraction)"
    return ""


def _parameter_units(study_text: str) -> dict[str, dict]:
    """name -> {"unit", "keys", "is_delta", "spec"} of each varied parameter, from the study file's text."""
    try:
        data = tomllib.loads(study_text)
    except (tomllib.TOMLDecodeError, RecursionError):
        return {}
    out = {}
    for p in data.get("parameter", []) if isinstance(data.get("parameter"), list) else []:
        if not isinstance(p, dict):
            continue
        keys = p.get("keys") or ([p["key"]] if "key" in p else [])
        keys = [str(k) for k in keys] if isinstance(keys, list) else []
        name = str(p.get("name") or (keys[0] if keys else "?"))
        unit = ""
        if p.get("scale"):
            unit = "× the base scenario's value"
        elif keys:
            try:
                unit = spec(re.sub(r"\[\d+\]", "[]", keys[0])).unit
            except ZerogError:  # a key the schema does not know: no unit shown
                unit = ""
        is_delta = any(k.endswith("unloading_error") for k in keys)
        if is_delta and not unit:
            unit = "1 (fraction of the load)"
        how = p.get("range") or p.get("distribution") or ({"values": p["values"]} if "values" in p else {})
        out[name] = {"unit": unit, "keys": keys, "is_delta": is_delta,
                     "spec": json.dumps(how, ensure_ascii=False, sort_keys=True)}
    return out


def _percent(x) -> str:
    return "—" if x is None else f"{100.0 * float(x):.3g} %"


def study_sections(files: dict[str, bytes], summary: dict) -> list[dict]:
    """The sections of a study's report (see the module's docstring)."""
    record = _json(files.get("study.json"))
    text = record.get("text", "") if isinstance(record.get("text"), str) else ""
    try:
        spec_data = tomllib.loads(text) if text else {}
    except (tomllib.TOMLDecodeError, RecursionError):
        spec_data = {}
    params = _parameter_units(text)
    header, rows = _csv(files.get("results.csv"))
    col = {h: i for i, h in enumerate(header)}
    sc = summary.get("scenarios", {}) if isinstance(summary.get("scenarios"), dict) else {}
    reqs = summary.get("admissible", {}).get("requirements") or spec_data.get("requirements") or []
    out = []

    # -- the question -----------------------------------------------------------------------------------------
    paras = []
    desc = spec_data.get("description")
    if desc:
        paras.append(f"Question: {desc}.".replace("..", "."))
    paras.append(f"Base scenario {record.get('base', spec_data.get('base', '?'))}; plan {summary.get('plan', '?')} "
                 f"(seed {summary.get('seed', '?')}); {sc.get('total', '?')} scenarios, {sc.get('ok', '?')} ran, "
                 f"{sc.get('failed', '?')} failed.")
    if reqs:
        paras.append("Requirement(s) every scenario is judged against, on every column of the objective (every joint): "
                     + "; ".join(str(r) for r in reqs) + ".")
    else:
        paras.append("The study states no requirement: it measures, it does not judge.")
    ptab = [[name, p["unit"] or "—", ", ".join(p["keys"]), p["spec"]] for name, p in params.items()]
    out.append({"id": "question", "title": "The question", "paras": paras,
                "tables": [{"id": "study-parameters", "caption": "What the study varies (study units)",
                            "header": ["parameter", "unit", "scenario keys", "values"], "rows": ptab}] if ptab else [],
                "images": []})

    # -- the admissible region --------------------------------------------------------------------------------
    adm = summary.get("admissible")
    if isinstance(adm, dict):
        share = (adm.get("scenarios", 0) / adm["of"]) if adm.get("of") else None
        paras = [f"{adm.get('scenarios')} of {adm.get('of')} scenarios that ran ({_percent(share)}) meet "
                 + " and ".join(adm.get("requirements", [])) + "."]
        images = [n for n in ("admissible_map.png",) if n in files]
        if images:
            paras.append("admissible_map.png: the worst relative requirement margin (L − x)/|L| over the grid, "
                         "≥ 0 (green) where every requirement holds; the black line is the boundary (margin 0).")
        out.append({"id": "admissible", "title": "The admissible region", "paras": paras, "tables": [],
                    "images": images})

    # -- the derived requirement ------------------------------------------------------------------------------
    req = summary.get("requirement")
    if isinstance(req, dict):
        paras = [f"How: {req.get('method', 'not stated')}; along each grid line of the other parameter, the most "
                 "permissive line is the headline."]
        table = []
        for name, e in (req.get("parameters") or {}).items():
            unit = params.get(name, {}).get("unit", "")
            if "threshold" in e:
                at = ", ".join(f"{k} = {_g(v)}" for k, v in (e.get("at") or {}).items()) or "—"
                bis = (f"{_g(e['threshold_bisection'], 6)} ± {_g(e.get('bisection_tolerance'), 2)}"
                       if "threshold_bisection" in e else
                       "not run (bisection needs one varied parameter)" if len(req.get("parameters") or {}) > 1
                       else "not run")
                table.append([name, unit or "—", _g(e["threshold"], 6), e.get("admissible", ""), at, bis,
                              str(len(e.get("boundary", [])))])
                sentence = (f"{name}: admissible {e.get('admissible', '')} {_g(e['threshold'], 4)}"
                            + (f" {unit}" if unit and not unit.startswith("1") else "")
                            + (f" (at {at})" if at != "—" else "")
                            + (f"; by bisection {bis}" if "threshold_bisection" in e else "") + ".")
                paras.append(sentence)
                if params.get(name, {}).get("is_delta"):
                    paras.extend(_delta_words(name, e, header, rows, col, reqs))
            else:
                table.append([name, unit or "—", "—", "—", "—", "—", "0"])
                paras.append(f"{name}: {e.get('note', 'no threshold')}.")
        bis = req.get("bisection")
        if isinstance(bis, list) and bis:
            for b in bis:
                if isinstance(b, dict):
                    paras.append("Bisection: " + ", ".join(f"{k} {_g(v, 6) if isinstance(v, float) else v}"
                                                           for k, v in sorted(b.items())
                                                           if not isinstance(v, (list, dict))) + ".")
        out.append({"id": "requirement", "title": "The derived requirement", "paras": paras,
                    "tables": [{"id": "requirement-table", "caption": "Threshold of each varied parameter",
                                "header": ["parameter", "unit", "threshold (interpolated)", "admissible", "at",
                                           "threshold (bisection ± tolerance)", "boundary crossings"],
                                "rows": table}], "images": []})

    # -- percentiles ------------------------------------------------------------------------------------------
    objs = summary.get("objectives") or {}
    ok_rows = [r for r in rows if len(r) == len(header) and r[col.get("status", 0)] == "ok"] if "status" in col else rows
    table = []
    for c, e in objs.items():
        ps = {q: e.get(f"p{q}") for q in (50, 95, 99)}
        derived = False
        if ps[50] is None and c in col:
            vals = []
            for r in ok_rows:
                try:
                    vals.append(float(r[col[c]]))
                except ValueError:
                    pass
            v = np.array(vals, dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                ps = {q: float(np.percentile(v, q)) for q in (50, 95, 99)}
                derived = True
        table.append([c, _objective_unit(c), _g(e.get("min")), _g(ps[50]), _g(ps[95]), _g(ps[99]), _g(e.get("max")),
                      "this page, from results.csv" if derived else "summary.json"])
    if table:
        mc = summary.get("plan") in ("random", "latin-hypercube", "sobol")
        out.append({"id": "percentiles", "title": "Percentiles of every objective",
                    "paras": ["Over the scenarios that ran (status ok). "
                              + ("The plan samples the parameters' distributions, so these are percentiles of the "
                                 "objective's distribution." if mc else
                                 f"The plan ({summary.get('plan', '?')}) is not a random sample: the percentiles are "
                                 "over its points, not a probability.")],
                    "tables": [{"id": "percentile-table", "caption": "min, 50/95/99 % percentiles, max",
                                "header": ["objective column", "unit", "min", "p50", "p95", "p99", "max", "from"],
                                "rows": table}], "images": []})

    # -- Sobol ------------------------------------------------------------------------------------------------
    sob = summary.get("sobol")
    if isinstance(sob, dict):
        table = []
        for c, per in (sob.get("indices") or {}).items():
            for p, v in per.items():
                table.append([c, p, _g(v.get("S1"), 3), f"± {_g(v.get('S1_conf'), 2)}", _g(v.get("ST"), 3),
                              f"± {_g(v.get('ST_conf'), 2)}",
                              "interval wider than ±0.2: more samples needed"
                              if max(v.get("S1_conf", 0) or 0, v.get("ST_conf", 0) or 0) > 0.2 else ""])
        paras = [f"{sob.get('method', 'Sobol indices')}; intervals at {_g(100 * float(sob.get('confidence', 0.95)), 3)} %. "
                 "S1: the share of the objective's variance each parameter causes alone; ST: with its interactions."]
        if sob.get("note"):
            paras.append(str(sob["note"]) + ".")
        out.append({"id": "sobol", "title": "Sobol indices", "paras": paras,
                    "tables": [{"id": "sobol-table", "caption": "First-order and total indices with their intervals",
                                "header": ["objective column", "parameter", "S1", "95 %", "ST", "95 %", "note"],
                                "rows": table}],
                    "images": sorted(n for n in files if n.startswith("sobol_") and n.endswith(".png"))})

    # -- failed rows ------------------------------------------------------------------------------------------
    if "status" in col:
        keep = ["id"] + [p for p in params if p in col] + ["status"]
        failed = [[r[col[k]] for k in keep] for r in rows if len(r) == len(header) and r[col["status"]] != "ok"]
        paras = ([f"{len(failed)} scenario(s) failed; each with its message (results.csv, column status)."] if failed
                 else ["No scenario failed."])
        out.append({"id": "failed", "title": "Failed rows", "paras": paras,
                    "tables": [{"id": "failed-table", "caption": "Every failed row", "header": keep,
                                "rows": failed}] if failed else [], "images": []})
    elif sc.get("first_failures"):
        out.append({"id": "failed", "title": "Failed rows", "paras": [str(f) for f in sc["first_failures"]],
                    "tables": [], "images": []})

    # -- integration ------------------------------------------------------------------------------------------
    integ = summary.get("integration")
    if isinstance(integ, dict):
        out.append({"id": "integration", "title": "Integration error", "paras": [
            f"Worst step-doubling estimate {_g(integ.get('worst_error_est'), 3)} ({integ.get('unit', '')}) at row "
            f"{integ.get('worst_id')}, tolerance {_g(integ.get('tolerance'), 3)}; {integ.get('over_tolerance')} row(s) "
            f"over it. Method: {integ.get('method', '')}."], "tables": [], "images": []})
    objective_figs = sorted(n for n in files if n.startswith("objective_") and n.endswith(".png"))
    if objective_figs:
        out.append({"id": "objectives", "title": "Every objective against every parameter",
                    "paras": ["Each requirement's limit is drawn as a dashed line on the figure of its objective."],
                    "tables": [], "images": objective_figs})
    return out


def _delta_words(name: str, e: dict, header: list, rows: list, col: dict, reqs: list) -> list[str]:
    """A derived unloading-error bound in words: beyond a real rig when finer than REALISTIC_DELTA, with the orbit
    torque the requirement was taken against (orbit peak = peak_error_Nm / peak_error_fraction of a row)."""
    thr = abs(float(e["threshold"]))
    out = []
    ref = []
    for j in range(1, 20):
        a, b = f"peak_error_Nm_j{j}", f"peak_error_fraction_j{j}"
        if a not in col or b not in col:
            if f"orbit_peak_Nm_j{j}" in col and rows:
                try:
                    ref.append((j, float(rows[0][col[f"orbit_peak_Nm_j{j}"]])))
                except ValueError:
                    pass
            continue
        for r in rows:
            try:
                x, f = float(r[col[a]]), float(r[col[b]])
            except (ValueError, IndexError):
                continue
            if f > 0 and math.isfinite(x / f):
                ref.append((j, x / f))
                break
    against = ("; ".join(f"joint {j}: {_g(v, 3)} N·m" for j, v in ref) if ref else
               "the orbit torques of the base scenario's motion")
    what = " and ".join(str(r) for r in reqs) or "the requirement"
    if thr < REALISTIC_DELTA:
        out.append(f"No real rig could meet this: |{name}| ≤ {_g(thr, 3)} ({_g(100 * thr, 3)} % of the load) is finer "
                   f"than {_g(100 * REALISTIC_DELTA, 3)} %, a fifth of the −0.5 % unloading error the seed paper "
                   f"takes for its rig. It is this small because {what} is relative to the orbit peak torques of this "
                   f"motion, which are tiny beside the weights an unloading error scales: the reference it was taken "
                   f"against is the orbit peak |τ| per joint ({against}). A requirement in N·m (peak_error_Nm), or one "
                   "taken against a motion with larger orbit torques, states what a rig can be asked for.")
    else:
        out.append(f"|{name}| ≤ {_g(thr, 3)} ({_g(100 * thr, 3)} % of the load), taken against the orbit peak |τ| per "
                   f"joint ({against}).")
    return out


def analysis_sections(files: dict[str, bytes], summary: dict) -> list[dict]:
    """The sections of an analysis's report (see the module's docstring)."""
    out = []
    log = summary.get("log", {}) if isinstance(summary.get("log"), dict) else {}
    idf = summary.get("identification", {}) if isinstance(summary.get("identification"), dict) else {}
    span = log.get("span_s") or [None, None]
    out.append({"id": "question", "title": "The question", "paras": [
        "Question: how did the rig actually perform in this ground test (its unloading errors, masses, servo lags, "
        "the joints' friction), and what torques will the arm need in orbit for the same motion?",
        f"Log {log.get('file', '?')} ({log.get('format', '?')}): {log.get('samples', '?')} samples at "
        f"{_g(log.get('rate_hz'))} Hz from {_g(span[0])} s to {_g(span[-1])} s; channels "
        + ", ".join(str(c) for c in log.get("channels", [])) + f". The rig as designed: scenario "
        f"{summary.get('scenario', '?')}.",
        f"Method: {idf.get('method', 'not stated')}."] + [f"Note: {n}" for n in log.get("notes", [])],
        "tables": [], "images": []})

    # -- identified parameters --------------------------------------------------------------------------------
    sus_rows = []
    for s in idf.get("suspensions", []) or []:
        d = s.get("unloading_error", {})
        ci = d.get("ci95") or [None, None]
        sus_rows.append([str(s.get("suspension")), str(s.get("link")), _percent(s.get("unloading_error_design")),
                         _percent(d.get("value")) if d.get("identified") else "not identified",
                         f"[{_percent(ci[0])}, {_percent(ci[1])}]" if d.get("identified") else d.get("reason", ""),
                         _pv(s.get("hook_mass_kg"), s.get("hook_mass_design_kg")),
                         _pv(s.get("reflected_mass_kg"), s.get("reflected_mass_design_kg"))])
    prow = []
    for p in idf.get("parameters_all", []) or []:
        ident = bool(p.get("identified"))
        ci = p.get("ci95") or [None, None]
        flags = [x for x in (f"bound active: {p['bound_active']}" if p.get("bound_active") else "",
                             f"far from design: {p['far_from_design']}" if p.get("far_from_design") else "",
                             f"stands for {p['stands_for']}" if p.get("stands_for") else "") if x]
        prow.append([str(p.get("name")), str(p.get("unit", "")), _g(p.get("design")),
                     _g(p.get("value")) if ident else "—", _g(p.get("std"), 3) if ident else "—",
                     f"[{_g(ci[0])}, {_g(ci[1])}]" if ident else "—",
                     "identified" + ("; " + "; ".join(flags) if flags else "") if ident else
                     "not identified: " + str(p.get("reason", ""))])
    n_id = sum(1 for p in idf.get("parameters_all", []) or [] if p.get("identified"))
    paras = [f"{n_id} of {len(prow)} parameters identified from {idf.get('samples_used', '?')} samples; condition "
             f"number {_g(idf.get('condition_number'), 3)} ({'well' if idf.get('well_conditioned') else 'ill'} "
             f"conditioned: {idf.get('well_conditioned_criterion', '')}). Identified means: "
             f"{idf.get('identified_criterion', 'not stated')}."]
    if idf.get("rig_model"):
        paras.append(f"Rig model: {idf['rig_model']}.")
    tables = []
    if sus_rows:
        tables.append({"id": "suspension-table", "caption": "Each suspension: the unloading error δ identified beside "
                       "its design (95 % interval), the masses identified [95 % interval] (design)",
                       "header": ["suspension", "link", "δ designed", "δ identified", "95 % interval",
                                  "hook mass kg", "reflected mass kg"], "rows": sus_rows})
    tables.append({"id": "parameter-table", "caption": "Every parameter: design, estimate, std, 95 % interval",
                   "header": ["parameter", "unit", "design", "identified", "std", "95 % interval", "status"],
                   "rows": prow})
    out.append({"id": "identified", "title": "Identified parameters beside their design values", "paras": paras,
                "tables": tables, "images": []})

    # -- not identified ---------------------------------------------------------------------------------------
    ni = idf.get("not_identifiable", []) or []
    paras = [f"{len(ni)} parameter(s) could not be identified from this log and are held at design in the fit."
             if ni else "Every parameter was identified."]
    if idf.get("not_separated_combinations"):
        paras.append(f"With every parameter free the regressor's condition number is "
                     f"{_g(idf.get('condition_number_all_free'), 3)}: this motion does not separate "
                     f"{idf['not_separated_combinations']}. A richer motion (zerog excite) separates them.")
    held = idf.get("rig_model_held_at_design")
    if held:
        paras.append("Held at design by the rig model: " + ", ".join(str(h) for h in held) + ".")
    out.append({"id": "not-identified", "title": "What could not be identified, and why", "paras": paras,
                "tables": [{"id": "not-identified-table", "caption": "Not identified",
                            "header": ["parameter", "unit", "held at", "why"],
                            "rows": [[str(p.get("name")), str(p.get("unit", "")), _g(p.get("held_at_design")),
                                      str(p.get("reason", ""))] for p in ni]}] if ni else [], "images": []})

    # -- orbit prediction -------------------------------------------------------------------------------------
    orb = summary.get("orbit", {}) if isinstance(summary.get("orbit"), dict) else {}
    rows = [[str(j.get("joint")), _g(j.get("rms_orbit_Nm")), _g(j.get("mean_band95_Nm")),
             _g(j.get("rms_model_minus_test_Nm")), _percent(j.get("model_inside_band_fraction"))]
            for j in orb.get("joints", []) or []]
    paras = [f"Definition: {orb.get('definition', 'not stated')}."]
    if orb.get("refused"):
        paras.append(f"The orbit prediction is refused: {orb['refused']}.")
    else:
        paras.append(("zerog's model of the arm in orbit agrees with the prediction from the test"
                      if orb.get("model_agrees") else "zerog's model of the arm in orbit does NOT agree with the "
                      "prediction from the test") + f" ({orb.get('model_agrees_criterion', '')}), over "
                     f"{orb.get('valid_samples', '?')} valid samples (away from velocity reversals).")
    out.append({"id": "orbit", "title": "The orbit prediction with its band, beside the model", "paras": paras,
                "tables": [{"id": "orbit-table", "caption": "Per joint, N·m",
                            "header": ["joint", "RMS orbit torque (from the test)", "mean 95 % band half-width",
                                       "RMS model − test", "model inside the band"], "rows": rows}] if rows else [],
                "images": [n for n in ("orbit_torques.png",) if n in files]})

    # -- residuals --------------------------------------------------------------------------------------------
    gt = summary.get("ground_torques", {}) if isinstance(summary.get("ground_torques"), dict) else {}
    rows = [[str(j.get("joint")), _g(j.get("rms_designed_Nm")), _percent(j.get("nrms_designed")),
             _g(j.get("max_abs_designed_Nm")), _g(j.get("rms_identified_Nm")), _percent(j.get("nrms_identified")),
             _g(j.get("max_abs_identified_Nm"))] for j in gt.get("joints", []) or []]
    paras = [f"Residual: {gt.get('residual', 'measured − model')}; {gt.get('valid_samples', '?')} samples."]
    diag = idf.get("residual_diagnostics")
    if isinstance(diag, dict):
        paras.append("Residual diagnostics: " + "; ".join(
            f"{k} {', '.join(_g(x, 3) for x in v) if isinstance(v, list) else _g(v, 3) if isinstance(v, float) else v}"
            for k, v in sorted(diag.items()) if not isinstance(v, dict)) + ".")
    out.append({"id": "residuals", "title": "The residuals", "paras": paras,
                "tables": [{"id": "residual-table", "caption": "Measured − model, per joint (N·m)",
                            "header": ["joint", "RMS, rig as designed", "NRMS", "max |·|", "RMS, rig as identified",
                                       "NRMS", "max |·|"], "rows": rows}] if rows else [],
                "images": [n for n in ("ground_torques.png",) if n in files]})
    return out


def _pv(est, design) -> str:
    if not isinstance(est, dict):
        return "—"
    if not est.get("identified"):
        return f"not identified ({_g(design)})"
    ci = est.get("ci95") or [None, None]
    return f"{_g(est.get('value'))} [{_g(ci[0])}, {_g(ci[1])}] ({_g(design)})"
