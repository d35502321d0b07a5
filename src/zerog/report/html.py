"""The run report: one self-contained, offline HTML file that a test engineer can read, sign and verify later.

``zerog report RUN_FOLDER`` (and ``zerog run --report``) writes it. What is in it, in order:

1. the question and the answer: the ground test against orbit, per joint, peak and RMS, in words and
   numbers, and the verdict of every check the run makes;
2. the verification evidence: each check's figure beside its stated tolerance, exactly as summary.json
   states them, per joint; and a credibility section after the factors of NASA-STD-7009A;
3. interactive figures (plotly.js, inline): model against MuJoCo, ground test against orbit (the
   difference on its own axis), the fields (1 g on its own axis), the error budget of a rig run (the
   waterfall at each joint's peak and the parts over time), the rig's cable angles and servos;
4. a 3-D view of the arm (and of the rig: boom, carriages, cables, unloaders) drawn from its D-H frames
   (:func:`zerog.kinematics.frames`) along the run's own time series, with a time slider, play/pause and
   an exaggeration factor for the cable angles; it is drawn on a 2-D canvas (projected lines), so it
   needs no WebGL;
5. provenance: the scenario text and its SHA-256, the versions of zerog, Python and the engines, the
   platform and the date, as the run recorded them (summary.json ``provenance``); every file of the
   folder with its size and SHA-256.

**Deterministic.** The page is made from the folder's files only: the same folder gives the same bytes
(fixed element ids, sorted keys, no clock, no random numbers). It embeds the manifest of the files it was
made from (``<script type="application/json" id="zerog-manifest">``); :func:`verify` compares a folder
with it.

**Nothing from the scenario or the log runs.** Every text of the scenario or the log (names,
descriptions, column headers, the scenario text) goes through Jinja2's autoescape or sits in a JSON data
block whose ``<``, ``>`` and ``&`` are written as ``\\u003c``, ``\\u003e``, ``\\u0026`` (so neither ``</script>``
nor ``<!--`` can end or change it); the page's Content-Security-Policy allows only its own scripts, by
their SHA-256, and no connection, so an injected script or event handler would not run either.

**The folder.** A run folder is complete when it holds zerog's manifest (:mod:`zerog.report.outdir`);
the report refuses a folder whose files do not match it. ``report.html`` in the folder is the report
itself and is never an input of one.
"""

from __future__ import annotations

import base64
import hashlib
import html as _html
import io
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
import tomllib
import importlib.util
import csv
from importlib import resources

import numpy as np

from ..errors import ReportError, ZerogError
from .outdir import MANIFEST, add_output, manifest_files
from ..arm import arm_from_rows
from ..kinematics import frames
from .files import write_bytes
from .sections import analysis_sections, study_sections

__all__ = ["REPORT_NAME", "RunData", "read_run", "render_run", "render_folder", "read_folder_files", "folder_kind",
           "build", "write_report", "verify", "Verification",
           "embedded_manifest", "json_for_script", "CHECK_WHAT"]

#: The report's name inside a run folder.
REPORT_NAME = "report.html"

#: At most this many samples per plotted curve (longer series are thinned by an even stride).
MAX_PLOT_POINTS = 2500
#: At most this many frames in the 3-D view.
MAX_SCENE_FRAMES = 401

#: What each check compares, in words (the check names of :mod:`zerog.checks`).
CHECK_WHAT = {
    "inverse_vs_mujoco": "joint torques by zerog's model against MuJoCo's mj_inverse on the same motion "
                         "(largest difference relative to the joint's torque scale)",
    "forward_mujoco_vs_motion": "MuJoCo's RK4 run under the model torques against the commanded motion "
                                "(largest joint-angle distance)",
    "forward_model_vs_motion": "zerog's own forward run under the model torques against the commanded motion "
                               "(largest distance plus the integration error estimate)",
    "rig_torque_vs_mujoco": "the rig run's joint torques against the same rig simulated in MuJoCo "
                            "(relative to the joint's torque scale)",
    "rig_cable_angle_vs_mujoco": "the rig run's cable angles against the same rig simulated in MuJoCo",
}

#: Where each check's per-joint figures stand in summary.json (mirrors zerog.checks).
_CHECK_SOURCE = {
    "inverse_vs_mujoco": ("crosscheck", "max_rel_error"),
    "forward_mujoco_vs_motion": ("crosscheck", "forward_max_angle_error_rad"),
    "forward_model_vs_motion": ("model_forward", "max_angle_error_rad"),
    "rig_torque_vs_mujoco": ("crosscheck", "max_torque_rel_diff"),
    "rig_cable_angle_vs_mujoco": ("crosscheck", "max_cable_angle_diff_rad"),
}

_TEMPLATE = "run.html.j2"


# ---------------------------------------------------------------------------
# reading a run folder
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RunData:
    """A run folder as the report reads it.

    files : name -> bytes of every file of zerog's manifest except the report itself
    summary : summary.json, parsed
    header : timeseries.csv's column names
    table : (K, C) timeseries.csv's values
    """

    files: dict
    summary: dict
    header: list
    table: np.ndarray

    def column(self, name: str) -> np.ndarray | None:
        """(K,) the column ``name`` of timeseries.csv, None if the run wrote none."""
        try:
            return self.table[:, self.header.index(name)]
        except ValueError:
            return None


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_files(folder: str | os.PathLike) -> dict[str, bytes]:
    """The files of zerog's manifest in ``folder`` (name -> bytes), each checked against the manifest.

    The report itself (:data:`REPORT_NAME`) is left out.

    Raises
    ------
    ReportError
        No manifest (not a complete zerog output folder), or a listed file is missing or changed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder; expected the output folder of a zerog run", path=str(folder))
    listed = manifest_files(folder)
    if listed is None:
        raise ReportError(f"{folder}: holds no zerog manifest ({MANIFEST}), so it holds no complete zerog run; "
                          "expected the output folder of a finished `zerog run`", path=str(folder))
    out = {}
    for name in sorted(listed):
        entry = listed[name]
        if name == REPORT_NAME or entry.get("folder"):  # a study's chunks/ folder: its rows are in results.*
            continue
        try:
            data = (folder / name).read_bytes()
        except OSError as e:
            raise ReportError(f"{folder / name}: listed in zerog's manifest but cannot be read ({e.strerror or e}); "
                              "expected the folder as zerog wrote it", path=str(folder / name)) from None
        want = entry.get("sha256")
        want = [want] if isinstance(want, str) else list(want or ())
        if _sha(data) not in want:
            raise ReportError(f"{folder / name}: changed since zerog wrote it (its SHA-256 is not the manifest's); "
                              "a report states only what zerog computed: run again, or restore the file",
                              path=str(folder / name))
        out[name] = data
    return out


def parse_run(files: dict[str, bytes], *, where: str = "run folder") -> RunData:
    """:class:`RunData` from a run's files (name -> bytes)."""
    for need in ("summary.json", "timeseries.csv"):
        if need not in files:
            raise ReportError(f"{where}: has no {need}; expected the output folder of a zerog run", path=where)
    try:
        summary = json.loads(files["summary.json"].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise ReportError(f"{where}: summary.json is not JSON ({e}); expected zerog's summary", path=where) from None
    text = files["timeseries.csv"].decode("utf-8")
    first, _, rest = text.partition("\n")
    header = [h.strip() for h in first.split(",")]
    try:
        table = np.loadtxt(io.StringIO(rest), delimiter=",", ndmin=2) if rest.strip() else np.zeros((0, len(header)))
    except ValueError as e:
        raise ReportError(f"{where}: timeseries.csv holds a value that is not a number ({e}); expected zerog's "
                          "time series", path=where) from None
    if table.shape[1] != len(header):
        raise ReportError(f"{where}: timeseries.csv has {table.shape[1]} values a row under {len(header)} column names; "
                          "expected one value per column", path=where)
    return RunData(dict(files), summary, header, table)


def read_run(folder: str | os.PathLike) -> RunData:
    """Read and check a run folder (:func:`read_files`, then :func:`parse_run`)."""
    return parse_run(read_files(folder), where=str(folder))


# ---------------------------------------------------------------------------
# JSON in a page
# ---------------------------------------------------------------------------

def _finite(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def json_for_script(obj) -> str:
    """JSON text that is safe inside ``<script type="application/json">``: sorted keys; ``<``, ``>``, ``&`` and
    the line separators escaped, so neither ``</script>`` nor ``<!--`` in any string can end or change the block.

    >>> json_for_script({"b": "</script><!--", "a": 1})
    '{"a":1,"b":"\\\\u003c/script\\\\u003e\\\\u003c!--"}'
    """
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False,
                      default=_finite)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def _round(a, digits: int = 7) -> list:
    """A list of floats rounded to ``digits`` significant digits (None for NaN/inf): the page's curves."""
    a = np.asarray(a, dtype=float).ravel()
    finite = np.isfinite(a)
    safe = np.where(finite & (a != 0.0), np.abs(a), 1.0)
    scale = 10.0 ** (digits - 1 - np.floor(np.log10(safe)))
    with np.errstate(over="ignore", invalid="ignore"):
        r = np.round(a * scale) / scale
    r = np.where(np.isfinite(r), r, a)  # a scale that overflows (tiny numbers): keep the value
    out = r.tolist()
    if not finite.all():
        out = [x if f else None for x, f in zip(out, finite.tolist())]
    return out


def _rows(a, digits: int = 7) -> list:
    """(F, ...) array -> F lists (each row flattened), rounded as :func:`_round` does."""
    a = np.asarray(a, dtype=float)
    flat = np.array(_round(a, digits), dtype=float).reshape(a.shape[0], -1)
    return flat.tolist()


def _stride(k: int, most: int) -> np.ndarray:
    if k <= most:
        return np.arange(k)
    idx = np.unique(np.round(np.linspace(0, k - 1, most)).astype(int))
    return idx


# ---------------------------------------------------------------------------
# figures (plotly.js figure descriptions, built as plain dicts)
# ---------------------------------------------------------------------------

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf"]


def _layout(title: str, ytitle: str, *, y2title: str | None = None, xtitle: str = "time t (s)") -> dict:
    lay = {"title": {"text": title, "font": {"size": 15}}, "xaxis": {"title": {"text": xtitle}, "automargin": True},
           "yaxis": {"title": {"text": ytitle}, "automargin": True, "exponentformat": "power"},
           "legend": {"orientation": "h", "y": -0.28, "x": 0, "yanchor": "top"},
           "margin": {"l": 70, "r": 20, "t": 50, "b": 40}, "height": 420,
           "hovermode": "x unified", "template": None, "paper_bgcolor": "#ffffff", "plot_bgcolor": "#fbfbfb"}
    if y2title:  # its own panel below the first (never drawn over the other curves), sharing the time axis
        lay["yaxis"]["domain"] = [0.40, 1.0]
        lay["yaxis2"] = {"title": {"text": y2title, "font": {"size": 12}}, "domain": [0.0, 0.30], "anchor": "x",
                         "automargin": True, "exponentformat": "power", "zeroline": True}
        lay["xaxis"]["anchor"] = "y2"
        lay["height"] = 500
    return lay


def _line(x, y, name: str, color: str, *, dash: str = "solid", axis: str = "y", width: float = 2.0) -> dict:
    return {"type": "scatter", "mode": "lines", "x": x, "y": _round(y), "name": name, "yaxis": axis,
            "line": {"color": color, "dash": dash, "width": width}}


class _Figures:
    """The figures of one report, each with a fixed element id (fig-1, fig-2, ...) and a caption."""

    def __init__(self, t: np.ndarray):
        self.idx = _stride(t.size, MAX_PLOT_POINTS)
        self.x = _round(t[self.idx])
        self.items: list[dict] = []
        self.thinned = self.idx.size < t.size

    def col(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(a)[self.idx]

    def add(self, group: str, caption: str, data: list, layout: dict) -> None:
        fid = f"fig-{len(self.items) + 1}"
        self.items.append({"id": fid, "group": group, "caption": caption, "figure": {"data": data, "layout": layout}})


def _units(header: list, j: int) -> str:
    for h in header:
        if h.startswith(f"tau{j + 1}_"):
            return "N" if h.endswith("_N") else "N·m"
    return "N·m"


def _joint_names(arm, n: int) -> list[str]:
    names = []
    for j in range(n):
        nm = ""
        if arm is not None and j < arm.n:
            nm = arm.links[j].name or ""
        names.append(f"joint {j + 1}" + (f" ({nm})" if nm else ""))
    return names


def _figures(run: RunData, names: list[str], limits: dict) -> _Figures:
    s, h = run.summary, run.header
    n = int(s["scenario"]["joints"])
    t = run.column("t_s")
    F = _Figures(t)
    x = F.x
    rig = "rig" in s
    key = s["scenario"]["field"]
    test_col = (lambda j: f"tau{j + 1}_rig") if rig else (lambda j: f"tau{j + 1}_{key}_model")

    def col(prefix: str) -> np.ndarray | None:
        for name in h:
            if name.startswith(prefix + "_") and name.count("_") == prefix.count("_") + 1:
                return F.col(run.column(name))
        return None

    test_label = "ground test (rig in the loop)" if rig else f"ground test ({key} field)"
    for j in range(n):
        u = _units(h, j)
        mine = col(test_col(j))
        mj = col(f"tau{j + 1}_rig_mujoco" if rig else f"tau{j + 1}_{key}_mujoco")
        if mine is not None and mj is not None:
            F.add("crosscheck", f"{names[j]}: torque by zerog's model and by MuJoCo, and their difference "
                                f"(lower panel).",
                  [_line(x, mine, "zerog model" + (" (rig run)" if rig else ""), _COLORS[0]),
                   _line(x, mj, "MuJoCo" + (" (rig twin)" if rig else " (mj_inverse)"), _COLORS[1], dash="dash"),
                   _line(x, mine - mj, "model − MuJoCo", _COLORS[7], axis="y2", width=1.2)],
                  _layout(f"{names[j]}: model vs MuJoCo", f"torque ({u})", y2title=f"difference ({u})"))
    for j in range(n):
        u = _units(h, j)
        g = col(test_col(j))
        o = col(f"tau{j + 1}_orbit_model")
        if g is None or o is None:
            continue
        data = [_line(x, g, test_label, _COLORS[0]), _line(x, o, "orbit (0 g)", _COLORS[2], dash="dash")]
        if rig:
            pm = col(f"tau{j + 1}_paper_model")
            if pm is not None:
                data.append(_line(x, pm, "paper's model of this rig", _COLORS[4], dash="dot"))
        data.append(_line(x, g - o, "ground test − orbit", _COLORS[1], axis="y2", width=1.5))
        F.add("orbit", f"{names[j]}: the ground test beside orbit; the difference ground test − orbit in its own "
                       "panel below, so it is never hidden under the curves.",
              data, _layout(f"{names[j]}: ground test vs orbit", f"torque ({u})", y2title=f"ground test − orbit ({u})"))
    for j in range(n):
        u = _units(h, j)
        g1 = col(f"tau{j + 1}_ground_model")
        g = col(test_col(j))
        o = col(f"tau{j + 1}_orbit_model")
        if g1 is None or g is None:
            continue
        data = [_line(x, g, test_label, _COLORS[0])]
        if o is not None:
            data.append(_line(x, o, "orbit (0 g)", _COLORS[2], dash="dash"))
        data.append(_line(x, g1, "plain 1 g (no offload; lower panel)", _COLORS[3], axis="y2", dash="dot"))
        F.add("fields", f"{names[j]}: the torque in each field; plain 1 g in its own panel below, so that the "
                        "ground test and orbit do not flatten into one line beside it, nor lie under it.",
              data, _layout(f"{names[j]}: fields", f"torque, ground test and orbit ({u})", y2title=f"torque in 1 g ({u})"))
    if rig:
        parts = sorted({name.split("_", 1)[1].rsplit("_", 1)[0] for name in h
                        if name.startswith("budget") and not name.split("_", 1)[1].startswith("total")})
        at = s.get("budget", {}).get("at_peak", {})
        for j in range(n):
            u = _units(h, j)
            series = {p: col(f"budget{j + 1}_{p}") for p in parts}
            series = {p: v for p, v in series.items() if v is not None}
            total = col(f"budget{j + 1}_total")
            if at.get("parts_Nm"):
                pn = sorted(at["parts_Nm"])
                vals = [at["parts_Nm"][p][j] for p in pn]
                F.add("budget", f"{names[j]}: the error budget at the joint's peak |ground test − orbit| "
                                f"(t = {at['t_s'][j]:.4g} s): each part of the difference and their total "
                                "(summary.json budget.at_peak).",
                      [{"type": "waterfall", "orientation": "v", "x": pn + ["total"], "y": _round(vals + [at["total_Nm"][j]]),
                        "measure": ["relative"] * len(pn) + ["total"], "name": "budget",
                        "connector": {"line": {"color": "#999"}}}],
                      _layout(f"{names[j]}: error budget at the peak", f"torque ({u})", xtitle="part"))
            if series and total is not None:
                data = [_line(x, v, p, _COLORS[(i + 1) % len(_COLORS)], width=1.3) for i, (p, v) in enumerate(series.items())]
                data.append(_line(x, total, "total (ground test − orbit)", "#000000", width=2.2))
                F.add("budget", f"{names[j]}: the parts of ground test − orbit over time; they add up to the total.",
                      data, _layout(f"{names[j]}: error budget over time", f"torque ({u})"))
        cables = [name for name in h if re.fullmatch(r"cable\d+_angle_deg", name)]
        if cables:
            data = []
            for i, c in enumerate(cables):
                k = c[5:].split("_")[0]
                data.append(_line(x, F.col(run.column(c)), f"cable to link {k}", _COLORS[i % len(_COLORS)]))
                m = run.column(f"cable{k}_angle_mujoco_deg")
                if m is not None:
                    data.append(_line(x, F.col(m), f"cable to link {k}, MuJoCo", _COLORS[i % len(_COLORS)], dash="dot"))
            F.add("rig", "The cables' angles from the vertical (zerog's rig run; dotted: the MuJoCo twin).", data,
                  _layout("cable angles", "angle from vertical (°)"))
        servos = [name[:-len("_pos_rad")] if name.endswith("_pos_rad") else name[:-len("_pos_m")]
                  for name in h if re.fullmatch(r"(boom|carriage\d+)_pos_(rad|m)", name)]
        vmax = s["rig"].get("max_servo_speed", [])
        for i, sv in enumerate(servos):
            unit = "rad" if run.column(f"{sv}_pos_rad") is not None else "m"
            pos, cmd = run.column(f"{sv}_pos_{unit}"), run.column(f"{sv}_cmd_{unit}")
            rate = run.column(f"{sv}_rate_{unit}_s")
            data = [_line(x, F.col(pos), "position", _COLORS[0]), _line(x, F.col(cmd), "command", _COLORS[1], dash="dash")]
            lim = limits.get("rotation" if sv == "boom" else "linear")
            if rate is not None:
                data.append(_line(x, F.col(rate), f"speed ({unit}/s, lower panel)", _COLORS[2], axis="y2", width=1.2))
                if lim is not None:
                    data.append(_line([x[0], x[-1]], [lim, lim], "speed limit", "#000000", dash="dot", axis="y2", width=1))
                    data.append(_line([x[0], x[-1]], [-lim, -lim], "−speed limit", "#000000", dash="dot", axis="y2",
                                      width=1))
            label = "boom (rotation servo)" if sv == "boom" else f"carriage of link {sv[8:]} (linear servo)"
            F.add("rig", f"{label}: position against command; speed against its limit (lower panel)."
                  + ("" if i >= len(vmax) else f" Largest speed {vmax[i]:.3g} {unit}/s."),
                  data, _layout(label, f"position ({unit})", y2title=f"speed ({unit}/s)"))
    return F


def _servo_limits(run: RunData) -> dict:
    """{"rotation": v_max rad/s, "linear": v_max m/s} of the rig's servos as the run recorded them (no key: no limit)."""
    rig = run.summary.get("geometry", {}).get("rig") or {}
    out = {}
    for key, rec in (("rotation", "rotation_v_max_rad_s"), ("linear", "linear_v_max_m_s")):
        v = rig.get(rec)
        if isinstance(v, (int, float)) and math.isfinite(float(v)):
            out[key] = float(v)
    return out


# ---------------------------------------------------------------------------
# the 3-D scene
# ---------------------------------------------------------------------------

def _arm(run: RunData):
    """The run's arm rebuilt from its recorded geometry (summary.json ``geometry.arm``); None if none is recorded.

    Only the D-H rows, joint types, centres of mass and the base are recorded: enough for the frames
    (:func:`zerog.kinematics.frames`); the masses are not needed to draw it.
    """
    geo = run.summary.get("geometry", {}).get("arm")
    if not isinstance(geo, dict):
        return None
    try:
        rows = [{"a": lk["a"], "alpha": lk["alpha"], "d": lk["d"], "theta": lk["theta"], "joint": lk["joint"],
                 "com": tuple(lk["com"]), "name": lk.get("name", ""), "mass": 1.0} for lk in geo["links"]]
        return arm_from_rows(rows, convention=geo["convention"], base=np.array(geo["base"], dtype=float))
    except (ZerogError, KeyError, TypeError):
        return None


def _scene(run: RunData, arm) -> dict | None:
    """Frame origins, joint axes, centres of mass and (rig) boom, carriages and suspension points, per frame."""
    if arm is None:
        return None
    n = arm.n
    rgeo = run.summary.get("geometry", {}).get("rig")
    rig = isinstance(rgeo, dict) and "rig" in run.summary
    qnames = [next((c for c in run.header if re.fullmatch(rf"q{j + 1}_rig_(rad|m)", c)), None) if rig else
              next((c for c in run.header if re.fullmatch(rf"q{j + 1}_(rad|m)", c)), None) for j in range(n)]
    if any(c is None for c in qnames):
        return None
    t = run.column("t_s")
    idx = _stride(t.size, MAX_SCENE_FRAMES)
    Q = np.stack([run.column(c)[idx] for c in qnames], axis=-1)  # (F, n)
    Fr = frames(arm, Q)  # (F, n+1, 4, 4)
    origins = Fr[:, :, :3, 3]
    zaxes = Fr[:, :, :3, 2]
    com = np.array([lk.com for lk in arm.links])
    coms = np.einsum("fkij,kj->fki", Fr[:, 1:, :3, :3], com) + Fr[:, 1:, :3, 3]
    out = {"t": _round(t[idx]), "origins": _rows(origins, 6),
           "zaxes": _rows(zaxes, 5), "coms": _rows(coms, 6),
           "joints": n, "convention": arm.convention, "rig": None}
    reach = float(np.max(np.linalg.norm(origins - origins[:, :1], axis=-1))) if n else 1.0
    if rig:
        sus = rgeo["suspensions"]
        links = [int(x["link"]) - 1 for x in sus]
        pts = np.array([x["point"] for x in sus], dtype=float)
        pivot = np.array(rgeo["pivot"], dtype=float)
        lateral = np.array([x["lateral"] for x in sus], dtype=float)
        Fs = Fr[:, [k + 1 for k in links]]  # (F, m, 4, 4) the suspended links' frames
        P = np.einsum("fkij,kj->fki", Fs[..., :3, :3], pts) + Fs[..., :3, 3]
        boom = run.column("boom_pos_rad")
        psi = boom[idx] if boom is not None else Q[:, 0] + float(rgeo["psi_offset"])
        radii = []
        for k in links:
            c = run.column(f"carriage{k + 1}_pos_m")
            radii.append(c[idx] if c is not None else np.full(idx.size, np.nan))
        e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
        f = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
        C = np.stack([pivot + radii[i][:, None] * e + lateral[i] * f for i in range(len(links))], axis=1)  # (F, m, 2)
        if radii:
            reach = max(reach, float(np.nanmax(np.abs(np.array(radii)))))
        out["rig"] = {"pivot": _round(pivot, 6), "top": float(f"{float(rgeo['top']):.6g}"),
                      "links": [k + 1 for k in links], "psi": _round(psi, 6), "carriages": _rows(C, 6),
                      "points": _rows(P, 6)}
    out["reach"] = float(f"{max(reach, 1e-3):.6g}")
    return out


# ---------------------------------------------------------------------------
# the page's text
# ---------------------------------------------------------------------------

def _g(x, digits: int = 4) -> str:
    if x is None:
        return "—"
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def _answer(s: dict, names: list[str], header: list) -> dict:
    n = int(s["scenario"]["joints"])
    rig = "rig" in s
    key = s["scenario"]["field"]
    test = s.get("ground_test") if rig else s.get(key)
    orbit = s.get("orbit")
    diff = s.get("ground_vs_orbit", {}).get("max_abs_diff_Nm")
    rows, words = [], []
    if test is None:
        return {"rows": [], "words": [], "question": ""}
    for j in range(n):
        u = _units(header, j)
        gp, gr = test["peak_torque_Nm"][j], test["rms_torque_Nm"][j]
        op = orbit["peak_torque_Nm"][j] if orbit else None
        orr = orbit["rms_torque_Nm"][j] if orbit else None
        d = diff[j] if diff else None
        share = (100.0 * d / op) if (d is not None and op) else None
        rows.append({"joint": names[j], "unit": u, "ground_peak": _g(gp), "ground_rms": _g(gr), "orbit_peak": _g(op),
                     "orbit_rms": _g(orr), "diff": _g(d), "share": "—" if share is None else f"{share:.3g} %"})
        if orbit and d is not None:
            words.append(f"On {names[j]} the ground test's torque peaks at {_g(gp)} {u} (RMS {_g(gr)} {u}); in orbit "
                         f"the same motion needs {_g(op)} {u} at its peak (RMS {_g(orr)} {u}). The two differ by up to "
                         f"{_g(d)} {u}" + (f", {share:.3g} % of the orbit peak." if share is not None else "."))
    where = "the arm on its suspension rig, in the loop" if rig else f"the arm in the {key} field of the ground test"
    q = (f"How far do the joint torques of {where} sit from what the arm needs in orbit (zero g) for the same motion, "
         "and which part of the ground test causes the difference?")
    return {"rows": rows, "words": words, "question": q}


def _checks(s: dict, names: list[str]) -> list[dict]:
    items = s.get("checks", {}).get("items", [])
    out = []
    for c in items:
        name = c.get("name", "")
        sec, key = _CHECK_SOURCE.get(name, (None, None))
        per = s.get(sec, {}).get(key) if sec else None
        tol = c.get("tolerance")
        what = "cable" if "cable" in name else "joint"
        rows = []
        if isinstance(per, list):
            labels = s.get("crosscheck", {}).get("cables", []) if what == "cable" else names
            for i, v in enumerate(per):
                ok = (v is not None and tol is not None and math.isfinite(float(v)) and float(v) <= float(tol))
                rows.append({"label": labels[i] if i < len(labels) else f"{what} {i + 1}", "value": v,
                             "value_text": _g(v, 3), "passed": ok})
        out.append({"name": name, "what": CHECK_WHAT.get(name, name), "value": c.get("value"),
                    "value_text": _g(c.get("value"), 3), "tolerance": tol, "tolerance_text": _g(tol, 3),
                    "unit": c.get("unit", ""), "passed": bool(c.get("passed")), "rows": rows,
                    "worst": c.get(what), "worst_kind": what})
    return out


def _closure(s: dict) -> list[dict]:
    b = s.get("budget")
    if not b:
        return []
    out = []
    for key, label in (("closure_error_Nm", "budget of the rig in the loop"),
                       ("model_closure_error_Nm", "budget of the paper's model of the rig")):
        if key in b:
            scale = max(b.get("total_peak_Nm", [1.0]) + [1e-300])
            out.append({"label": label, "value": _g(b[key], 3), "relative": _g(b[key] / scale, 3)})
    return out


def _parameters(sc_text: str) -> list[dict]:
    """Every value the scenario states (dotted key, value as written), for the input-pedigree table."""
    try:
        data = tomllib.loads(sc_text)
    except (tomllib.TOMLDecodeError, RecursionError):
        return []
    rows = []

    def walk(prefix: str, v):
        if isinstance(v, dict):
            for k in sorted(v):
                walk(f"{prefix}.{k}" if prefix else k, v[k])
        elif prefix not in ("name", "description"):
            rows.append({"key": prefix, "value": json.dumps(v, ensure_ascii=False, default=str)})

    walk("", data)
    pedigree = data.get("pedigree", {}) if isinstance(data.get("pedigree"), dict) else {}
    for r in rows:
        r["pedigree"] = str(pedigree.get(r["key"], "not stated by the scenario"))
    return [r for r in rows if not r["key"].startswith("pedigree.")]


def _credibility(s: dict, checks: list[dict], params: list[dict], has_rig: bool) -> list[dict]:
    passed = [c for c in checks if c["passed"]]
    failed = [c for c in checks if not c["passed"]]
    verif = (f"{len(passed)} of {len(checks)} checks within their stated tolerance"
             + (f"; beyond it: {', '.join(c['name'] for c in failed)}" if failed else "")
             + ". The model's torques are compared with an independent multibody engine ("
             + s.get("crosscheck", {}).get("engine", "MuJoCo, not run").replace("mujoco", "MuJoCo")
             + ") that shares no code with zerog, and replayed "
             "forward in both engines (see the evidence table).")
    mf = s.get("model_forward", {})
    unc = ("The forward check's figure includes the integration error estimate of zerog's RK4 run "
           f"(largest {_g(max(mf.get('integration_error_estimate_rad', [float('nan')])), 3)} rad); the inverse "
           "dynamics are exact up to rounding, bounded by the torque scale the cross-check judges against."
           if mf else "No forward run was made, so no integration error estimate is stated.")
    if has_rig:
        unc += (" The rig's error budget splits ground test − orbit into parts that add up to the total (closure "
                "error in the evidence table).")
    stated = [p for p in params if p["pedigree"] != "not stated by the scenario"]
    ped = (f"The scenario states {len(params)} values (table below); "
           + (f"{len(stated)} of them carry a pedigree (scenario table [pedigree])." if stated else
              "none carries a stated pedigree (published, measured or assumed; the scenario's [pedigree] table "
              "says which): a reviewer must take each from the scenario's source."))
    return [
        {"factor": "Verification", "text": verif},
        {"factor": "Validation", "text": "This run compares model with model (zerog against MuJoCo), not with measured "
                                          "data: it verifies the computation, it does not validate the arm or rig model "
                                          "against hardware. A ground-test log analysed with `zerog analyse` does that."},
        {"factor": "Input pedigree", "text": ped},
        {"factor": "Results uncertainty", "text": unc},
        {"factor": "Results robustness", "text": "One scenario, one set of parameters: how the answer moves with the "
                                                  "parameters is not assessed here (a `zerog study` does that, with "
                                                  "percentiles and Sobol indices)."},
        {"factor": "Use history", "text": "zerog's model reproduces the seed paper's printed equations (Eq. 7–12) term by "
                                           "term in its test suite; its MuJoCo cross-check runs on every run."},
        {"factor": "M&S management", "text": "The scenario text, its SHA-256, the versions of every engine and each "
                                              "output file's SHA-256 are recorded below; `zerog report --verify` "
                                              "checks a folder against this page."},
    ]


# ---------------------------------------------------------------------------
# the page
# ---------------------------------------------------------------------------

_ENV = None


def _env():
    global _ENV
    if _ENV is not None:
        return _ENV
    import jinja2

    _ENV = jinja2.Environment(loader=jinja2.PackageLoader("zerog.report", "templates"),
                              autoescape=jinja2.select_autoescape(default=True, default_for_string=True),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True)
    return _ENV


def _csp_hash(script: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii") + "'"


_PLOTLY: tuple[str, str] | None = None


def _plotly_js() -> tuple[str, str]:
    """(plotly.js source, its version): the file the plotly package ships, read without importing plotly."""
    global _PLOTLY
    if _PLOTLY is None:
        spec = importlib.util.find_spec("plotly")
        path = None
        if spec is not None and spec.submodule_search_locations:
            path = Path(list(spec.submodule_search_locations)[0]) / "package_data" / "plotly.min.js"
        if path is not None and path.is_file():
            js = path.read_text(encoding="utf-8")
        else:  # pragma: no cover - a plotly laid out otherwise
            from plotly.offline import get_plotlyjs

            js = get_plotlyjs()
        m = re.search(r"plotly\.js v(\d+\.\d+\.\d+)", js[:500])
        _PLOTLY = (js.replace("</script", "<\\/script"), m.group(1) if m else "unknown")
    return _PLOTLY


def _static(name: str) -> str:
    return resources.files("zerog.report").joinpath("templates", name).read_text(encoding="utf-8")


def manifest_of(files: dict[str, bytes]) -> dict:
    """The manifest a report embeds: {"files": {name: {"bytes", "sha256"}}} of the files it was made from."""
    return {"files": {name: {"bytes": len(data), "sha256": _sha(data)} for name, data in sorted(files.items())},
            "format": "zerog-report-manifest 1", "report_name": REPORT_NAME}


def render_run(run: RunData) -> bytes:
    """The report of a run, as bytes (UTF-8 HTML); the same run gives the same bytes."""
    s = run.summary
    n = int(s["scenario"]["joints"])
    arm = _arm(run)
    names = _joint_names(arm, n)
    prov = s.get("provenance", {})
    sc_text = prov.get("scenario", {}).get("text", "")
    checks = _checks(s, names)
    params = _parameters(sc_text) if sc_text else []
    figs = _figures(run, names, _servo_limits(run))
    scene = _scene(run, arm)
    manifest = manifest_of(run.files)
    for f in figs.items:  # the time axis once in the page ("@t"), not once a curve
        for tr in f["figure"]["data"]:
            if tr.get("x") is figs.x:
                tr["x"] = "@t"
    data = {"figures": [{"id": f["id"], "figure": f["figure"]} for f in figs.items], "scene": scene, "t": figs.x,
            "verdicts": {c["name"]: c["passed"] for c in checks}}
    app_js = _static("report.js")
    plotly_js, plotly_version = _plotly_js()
    csp = ("default-src 'none'; script-src " + _csp_hash(plotly_js) + " " + _csp_hash(app_js)
           + "; style-src 'unsafe-inline'; img-src data: blob:; font-src data:; connect-src 'none'; "
           "base-uri 'none'; form-action 'none'; frame-src 'none'; object-src 'none'; worker-src 'none'")
    groups = [("crosscheck", "Torques: zerog's model against MuJoCo"), ("orbit", "The ground test against orbit"),
              ("fields", "Every field"), ("budget", "The error budget"), ("rig", "The rig's states")]
    fig_groups = [{"key": k, "title": t, "figs": [f for f in figs.items if f["group"] == k]} for k, t in groups]
    fig_groups = [gr for gr in fig_groups if gr["figs"]]
    files = [{"name": k, "bytes": v["bytes"], "sha256": v["sha256"]} for k, v in manifest["files"].items()]
    versions = dict(sorted(prov.get("versions", {}).items()))
    ctx = {
        "s": s, "sc_meta": s["scenario"], "answer": _answer(s, names, run.header), "checks": checks,
        "all_passed": bool(s.get("checks", {}).get("passed", False)) and all(c["passed"] for c in checks),
        "closure": _closure(s), "credibility": _credibility(s, checks, params, "rig" in s), "params": params,
        "fig_groups": fig_groups, "has_scene": scene is not None, "has_rig": "rig" in s,
        "prov": prov, "sc_text": sc_text, "versions": versions, "files": files,
        "plotly_version": plotly_version, "thinned": figs.thinned, "samples": int(run.table.shape[0]),
        "data_json": json_for_script(data), "manifest_json": json_for_script(manifest),
        "plotly_js": plotly_js, "app_js": app_js, "csp": csp, "css": _static("report.css"),
        "date": prov.get("date_utc", "not recorded"),
    }
    html = _env().get_template(_TEMPLATE).render(**ctx)
    return html.encode("utf-8")


def build(folder: str | os.PathLike) -> bytes:
    """The report of the zerog folder ``folder`` (bytes): a run's (:func:`render_run`), else a study's or an
    analysis's (:func:`render_folder`); see :func:`read_files` for what it refuses."""
    files = read_folder_files(folder)
    try:
        summary = json.loads(files["summary.json"].decode("utf-8"))
    except (KeyError, UnicodeDecodeError, ValueError):
        summary = {}
    if isinstance(summary, dict) and folder_kind(summary) == "run" and "timeseries.csv" in files:
        return render_run(parse_run(files, where=str(folder)))
    return render_folder(files, where=str(folder))


def write_report(folder: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Write the report of ``folder``; return its path.

    ``out`` None: ``folder/report.html``, added to the folder's manifest (:func:`zerog.report.outdir.add_output`),
    so that the folder stays one whole run and the next run into it replaces or removes the report. Else the
    file ``out`` (written atomically, :func:`zerog.report.files.write_bytes`).
    """
    data = build(folder)
    if out is None:
        if manifest_files(folder) is not None:
            add_output(folder, REPORT_NAME, data)
            return Path(folder) / REPORT_NAME
        out = Path(folder) / REPORT_NAME  # a folder without zerog's manifest (a study's, an analysis's)

    out = Path(out)
    write_bytes(out, data)
    return out


# ---------------------------------------------------------------------------
# study and analysis folders (and any other zerog folder): the generic report
# ---------------------------------------------------------------------------

#: Files larger than this are listed with their SHA-256 but not shown in the page.
MAX_SHOWN_BYTES = 8_000_000


def folder_kind(summary: dict) -> str:
    """"run", "study", "analysis" or "folder", from the keys of a folder's summary.json."""
    if "checks" in summary and "scenario" in summary and "units" in summary:
        return "run"
    if any(k in summary for k in ("study", "plan", "requirement", "requirements", "sobol", "percentiles")):
        return "study"
    if any(k in summary for k in ("identified", "parameters", "identification", "orbit_prediction", "log")):
        return "analysis"
    return "folder"


def read_folder_files(folder: str | os.PathLike) -> dict[str, bytes]:
    """The files of a zerog output folder: those of its manifest (checked, :func:`read_files`) where it has one,
    else every regular, non-hidden file directly in it (a study's or an analysis's folder), the report left out."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder; expected the output folder of zerog run, study or analyse",
                          path=str(folder))
    if manifest_files(folder) is not None:
        return read_files(folder)
    out = {}
    for p in sorted(folder.iterdir()):
        if p.name.startswith(".") or p.name == REPORT_NAME or p.is_symlink() or not p.is_file():
            continue
        out[p.name] = p.read_bytes()
    if "summary.json" not in out:
        raise ReportError(f"{folder}: has no summary.json; expected the output folder of zerog run, study or analyse",
                          path=str(folder))
    return out


def _tree(value, depth: int = 0):
    """summary.json as nested rows for the template: (key, text or None, children)."""
    if isinstance(value, dict):
        return [{"key": str(k), **_node(v, depth + 1)} for k, v in value.items()]
    return []


def _node(v, depth: int) -> dict:
    if isinstance(v, dict) and depth < 8:
        return {"text": None, "children": _tree(v, depth)}
    if isinstance(v, list) and v and all(isinstance(x, dict) for x in v) and depth < 8:
        return {"text": None, "children": [{"key": f"[{i + 1}]", **_node(x, depth + 1)} for i, x in enumerate(v)]}
    if isinstance(v, list):
        return {"text": ", ".join(_g(x, 6) if isinstance(x, float) else json.dumps(x, ensure_ascii=False) if not
                                  isinstance(x, str) else x for x in v), "children": []}
    if isinstance(v, float):
        return {"text": _g(v, 6), "children": []}
    return {"text": v if isinstance(v, str) else json.dumps(v, ensure_ascii=False), "children": []}


def _csv_table(data: bytes) -> dict | None:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return None
    return {"header": rows[0], "rows": rows[1:]}


def render_folder(files: dict[str, bytes], *, where: str = "folder") -> bytes:
    """The report of a study's or an analysis's folder (any zerog folder with a summary.json), as bytes.

    Its summary (every key, escaped), every table (CSV, all rows), every figure (PNG, inline), provenance where
    the folder records it, and every file with its SHA-256; the embedded manifest as for a run.
    """
    try:
        summary = json.loads(files["summary.json"].decode("utf-8"))
    except (KeyError, UnicodeDecodeError, ValueError):
        raise ReportError(f"{where}: summary.json is missing or not JSON; expected zerog's summary", path=where) from None
    if not isinstance(summary, dict):
        raise ReportError(f"{where}: summary.json is not a JSON object; expected zerog's summary", path=where)
    kind = folder_kind(summary)
    tables, images = [], []
    for name, data in sorted(files.items()):
        if len(data) > MAX_SHOWN_BYTES:
            continue
        if name.endswith(".csv"):
            t = _csv_table(data)
            if t is not None:
                tables.append({"name": name, **t, "id": f"table-{len(tables) + 1}"})
        elif name.endswith(".png") and data.startswith(b"\x89PNG"):
            images.append({"name": name, "src": "data:image/png;base64," + base64.b64encode(data).decode("ascii"),
                           "id": f"image-{len(images) + 1}"})
    sections = (study_sections(files, summary) if kind == "study" else
                analysis_sections(files, summary) if kind == "analysis" else [])
    shown = {name for sec in sections for name in sec["images"]}
    for sec in sections:
        sec["images"] = [im for name in sec["images"] for im in images if im["name"] == name]
    images = [im for im in images if im["name"] not in shown]
    manifest = manifest_of(files)
    app_js = _static("folder.js")
    csp = ("default-src 'none'; script-src " + _csp_hash(app_js) + "; style-src 'unsafe-inline'; img-src data:; "
           "connect-src 'none'; base-uri 'none'; form-action 'none'; frame-src 'none'; object-src 'none'")
    titles = {"study": "zerog study report", "analysis": "zerog ground-test analysis report",
              "run": "zerog run report", "folder": "zerog report"}
    study = summary.get("study") if isinstance(summary.get("study"), dict) else {}
    name = summary.get("name") or study.get("name") or (summary["study"] if isinstance(summary.get("study"), str)
                                                       else None)
    if not name and kind == "analysis" and isinstance(summary.get("log"), dict):
        name = f"{summary['log'].get('file', '')} against {summary.get('scenario', '')}"
    name = name or Path(where).name
    ctx = {"kind": kind, "title": titles[kind], "name": str(name), "tree_rows": _tree(summary), "tables": tables,
           "sections": sections,
           "images": images, "files": [{"name": k, "bytes": v["bytes"], "sha256": v["sha256"]}
                                       for k, v in manifest["files"].items()],
           "prov": summary.get("provenance", {}) if isinstance(summary.get("provenance"), dict) else {},
           "manifest_json": json_for_script(manifest), "app_js": app_js, "csp": csp, "css": _static("report.css")}
    return _env().get_template("folder.html.j2").render(**ctx).encode("utf-8")


# ---------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------

_MANIFEST_RE = re.compile(rb'<script type="application/json" id="zerog-manifest">(.*?)</script>', re.S)


def embedded_manifest(report: bytes, *, where: str = "report") -> dict:
    """The manifest a report embeds (see :func:`manifest_of`)."""
    m = _MANIFEST_RE.search(report)
    if not m:
        raise ReportError(f"{where}: holds no zerog report manifest; expected a report written by `zerog report`",
                          path=where)
    try:
        data = json.loads(m.group(1).decode("utf-8"))
        files = data["files"]
        if not isinstance(files, dict):
            raise TypeError
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        raise ReportError(f"{where}: its manifest is not readable JSON; expected a report written by `zerog report`",
                          path=where) from None
    return data


@dataclass(frozen=True)
class Verification:
    """What :func:`verify` found.

    matches : the folder holds every file the report states, byte for byte, and no other file of zerog's
    problems : one sentence per difference (a changed, missing or extra file)
    checked : how many files were compared
    """

    matches: bool
    problems: tuple
    checked: int


def verify(report: str | os.PathLike, folder: str | os.PathLike) -> Verification:
    """Whether ``folder`` still holds the files the report ``report`` states (by size and SHA-256).

    Every file the report's manifest lists must be in the folder with the same bytes; a file of zerog's
    manifest there that the report does not list (other than the report itself) is a difference too.
    """
    report = Path(report)
    try:
        body = report.read_bytes()
    except OSError as e:
        raise ReportError(f"{report}: cannot be read ({e.strerror or e}); expected a report file", path=str(report)) from None
    stated = embedded_manifest(body, where=str(report))["files"]
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder; expected the run folder the report was made from", path=str(folder))
    problems = []
    for name in sorted(stated):
        entry = stated[name]
        p = folder / name
        try:
            data = p.read_bytes()
        except OSError:
            problems.append(f"{name}: the report states it ({entry.get('bytes')} bytes) but the folder has no such file")
            continue
        if len(data) != entry.get("bytes") or _sha(data) != entry.get("sha256"):
            problems.append(f"{name}: changed: the report states {entry.get('bytes')} bytes with SHA-256 "
                            f"{entry.get('sha256')}, the folder holds {len(data)} bytes with SHA-256 {_sha(data)}")
    listed = manifest_files(folder)
    if listed is None:  # a study's or an analysis's folder: its regular files
        listed = {p.name: {} for p in folder.iterdir() if p.is_file() and not p.is_symlink() and not p.name.startswith(".")}
    listed = {k for k, v in listed.items() if not (isinstance(v, dict) and v.get("folder"))}
    for name in sorted(listed - set(stated) - {REPORT_NAME}):
        problems.append(f"{name}: in the folder but not in the report (written later?)")
    return Verification(not problems, tuple(problems), len(stated))


def escape(text: str) -> str:
    """HTML-escaped text (quotes too)."""
    return _html.escape(text, quote=True)
