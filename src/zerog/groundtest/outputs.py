"""What ``zerog analyse`` writes: summary.json, CSV tables and figures of an :class:`~zerog.groundtest.prediction.Analysis`.

Files (every one written atomically by :mod:`zerog.report.files`; summary.json last):

- ``parameters.csv``: every parameter, design value, estimate, std, 95 % interval, or why it is not identified;
- ``ground_torques.csv``: per sample, each joint's measured torque and the models' (rig as designed, as identified);
- ``target_torques.csv`` (a scenario with a ``[target]`` other than orbit): per sample, each joint's torque in
  the target environment from the test (τ_orbit + the arm's weight at g_t) with its 95 % band, zerog's model's;
- ``orbit_torques.csv``: per sample, each joint's orbit torque from the test with its 95 % band, zerog's model's,
  the identified friction, and whether the sample is valid (away from velocity reversals);
- ``ground_torques.png``, ``orbit_torques.png``;
- ``summary.json``: every identified value with its std and interval, named by suspension and joint (the actual
  unloading error of each suspension beside the designed one), the differentiator, the fit statistics, the ground
  residuals and the orbit comparison.
"""

from __future__ import annotations

import json
from pathlib import Path
import csv
import io

import numpy as np

from .identification import COND_LIMIT, FAR_DELTA, FAR_FACTOR, REL_HALF_WIDTH
from .prediction import Analysis
from .. import __version__
from ..report.figures import png_bytes, use_headless_backend
from ..report.files import csv_bytes
from ..report.outdir import write_run

__all__ = ["summary", "write_analysis", "analysis_outputs", "OUTPUT_PATTERNS", "IDENTIFICATION_METHOD"]

IDENTIFICATION_METHOD = ("inverse dynamic identification model, weighted least squares (Gautier & Khalil 1988; "
                         "Gautier 1997): torques linear in the rig's and joints' parameters, rows weighted by each "
                         "joint's residual std; the bias the differentiated angles' noise puts into the regressor "
                         "removed (bias-compensated least squares, the noise from the differentiator); a parameter "
                         "whose estimate leaves its physical bounds or whose interval is wider than half its scale "
                         "held at design, worst first; bounded least squares (scipy lsq_linear) within the physical "
                         "bounds, an active bound reported; covariance: Newey–West (HAC) sandwich over the residual's "
                         "scores; 95 % intervals from Student's t")


def _f(x):
    return None if x is None or not np.isfinite(x) else float(x)


def _param(p) -> dict:
    if not p.identified:
        return {"name": p.name, "identified": False, "reason": p.reason, "design": p.design, "unit": p.unit}
    out = {"name": p.name, "identified": True, "value": p.value, "std": p.std, "ci95": list(p.ci95),
           "design": p.design, "unit": p.unit}
    if p.combination:
        out["stands_for"] = p.combination_text()
    if p.bound:
        out["bound_active"] = p.bound
    if p.far_from_design:
        out["far_from_design"] = p.far_from_design
    if p.value_ls is not None:
        out["value_plain_least_squares"] = p.value_ls
    return out


def _inertial(idf) -> dict:
    return {"rank": idf.rank, "parameters": len(idf.parameters), "condition_number": idf.condition,
            "rank_tolerance": idf.rank_tol,
            "note": "the links' standard parameters (inertia about each link frame's origin, first moments, mass) with "
                    "the rig's and joints'; each identified value is a base parameter (stands_for), the others are "
                    "named as not identifiable",
            "base_parameters": [_param(p) for p in idf.parameters if p.identified],
            "not_identifiable": [p.name for p in idf.parameters if not p.identified]}


def summary(a: Analysis, files: list[str] | None = None) -> dict:
    """The analysis as a JSON-ready dict (SI units; joints and suspensions numbered from 1)."""
    idf, arm, n = a.identification, a.arm, a.arm.n
    joints = []
    for j in range(n):
        entry = {"joint": j + 1, "name": arm.links[j].name}
        for name in ("viscous", "coulomb", "offset"):
            try:
                p = idf[("j", j, name)]
            except KeyError:
                continue
            entry[name] = _param(p)
        entry["residual_std_Nm"] = float(idf.sigma_tau[j])
        joints.append(entry)
    st = a.ground.stats()
    ground = [{"joint": j + 1,
               "rms_designed_Nm": float(st["designed"]["rms"][j]), "nrms_designed": _f(st["designed"]["nrms"][j]),
               "max_abs_designed_Nm": float(st["designed"]["max_abs"][j]),
               "rms_identified_Nm": float(st["identified"]["rms"][j]), "nrms_identified": _f(st["identified"]["nrms"][j]),
               "max_abs_identified_Nm": float(st["identified"]["max_abs"][j])} for j in range(n)]
    o = a.orbit
    inside = o.inside()
    rmsd = o.rms_difference()
    orbit = [{"joint": j + 1, "rms_orbit_Nm": float(np.sqrt(np.mean(o.tau_orbit[o.valid, j] ** 2))),
              "mean_band95_Nm": _f(np.mean(o.band[o.valid, j])),
              "rms_model_minus_test_Nm": float(rmsd[j]), "model_inside_band_fraction": _f(inside[j])}
             for j in range(n)]
    agrees = bool(not o.refused and np.all(inside >= 0.90))
    return {
        "zerog": __version__,
        "kind": "ground-test analysis",
        "scenario": a.scenario_name,
        "log": {"file": a.log.file, "format": a.log.format, "samples": int(a.log.t.size), "rate_hz": a.log.rate_hz,
                "span_s": [float(a.log.t[0]), float(a.log.t[-1])], "channels": list(a.log.channels),
                "notes": list(a.notes)},
        "differentiator": a.derivatives.describe(),
        "identification": {
            "method": IDENTIFICATION_METHOD,
            "rig_model": (a.identification.refinement.method if a.identification.refinement is not None else
                          "carriage above each suspension point lagging by the servos' lag times (first order in the "
                          "lag), T = T_s − M_r·z̈; other rig dynamics stay in the residual (see residual_diagnostics)"),
            "rig_model_held_at_design": (list(a.identification.refinement.held)
                                         if a.identification.refinement is not None else None),
            "least_squares": None if a.least_squares is None else {
                "note": "the least-squares fit with the first-order lag model, for comparison (value_plain_least_"
                        "squares of each parameter is its plain, uncompensated estimate)",
                "suspensions": a.least_squares.suspensions(arm),
                "parameters_all": [_param(p) for p in a.least_squares.parameters]},
            "samples_used": a.used_samples, "parameters": len(idf.parameters), "rank": idf.rank,
            "condition_number": idf.condition, "well_conditioned": bool(idf.condition <= COND_LIMIT),
            "condition_number_all_free": idf.condition_all,
            "well_conditioned_criterion": f"condition number of the weighted, unit-norm-column regressor ≤ {COND_LIMIT:g}",
            "not_separated_combinations": idf.weak_text(),
            "noise_compensated": idf.compensated,
            "identified_criterion": f"estimate within its physical bounds (or its 95 % interval reaching them), and "
                                    f"95 % half-width ≤ {REL_HALF_WIDTH:g} × its scale (net lift: 1 % of the carried "
                                    f"weight; masses: max(|design|, |estimate|, 5 % of the link's mass); lags: "
                                    f"max(…, 10 ms); friction and offsets: max(…, 2 % of the joint's RMS torque))",
            "far_from_design_criterion": f"masses and lags more than a factor {FAR_FACTOR:g} from a non-zero design; "
                                         f"δ more than {100 * FAR_DELTA:g} points from its design",
            "residual_diagnostics": None if idf.diagnostics is None else idf.diagnostics.describe(),
            "residual_dof": idf.dof, "t95": idf.t95, "rank_tolerance": idf.rank_tol,
            "suspensions": idf.suspensions(arm),
            "servo_lags": [_param(p) for p in idf.parameters if p.key[0] == "r"],
            "joints": joints,
            "not_identifiable": [{"name": p.name, "reason": p.reason, "held_at_design": p.design, "unit": p.unit}
                                 for p in idf.parameters if not p.identified],
            "base_combinations": [{"name": p.name, "stands_for": p.combination_text()}
                                  for p in idf.parameters if p.identified and p.combination],
            "parameters_all": [_param(p) for p in idf.parameters],
        },
        "inertial_identification": None if a.inertial is None else _inertial(a.inertial),
        "physically_consistent_inertial": None if a.physical is None else a.physical.describe(),
        "ground_torques": {"residual": "measured − model; nrms = RMS / (max − min of the measured torque); over the "
                                       "samples away from velocity reversals",
                           "valid_samples": int(a.ground.valid.sum()),
                           "joints": ground},
        "orbit": {"definition": "τ_orbit = τ_measured − G(q) − Y·θ̂ (rigid-body torques of the motion run, no gravity, "
                                "no rig; friction reported apart); band: 95 % from the measurement noise and the "
                                "parameters' covariance",
                  "valid_samples": int(o.valid.sum()), "joints": orbit,
                  "refused": o.refused or None,
                  "model_agrees": agrees,
                  "model_agrees_criterion": "zerog's model orbit torques inside the 95 % band on ≥ 90 % of the valid "
                                            "samples of every joint"},
        "target": None if o.target_g <= 0 else {
            "gravity_m_s2": o.target_g,
            "definition": "τ_target = τ_orbit + G_t(q), G_t the holding torque of the arm's designed masses at the "
                          "target's gravity (no variance added: the band is τ_orbit's); model: zerog's inverse "
                          "dynamics of the motion at g_t",
            "joints": [{"joint": j + 1, "peak_target_Nm": float(np.max(np.abs(o.tau_target[o.valid, j]))),
                        "peak_target_model_Nm": float(np.max(np.abs(o.tau_target_model[o.valid, j]))),
                        "rms_model_minus_test_Nm": float(np.sqrt(np.mean(
                            (o.tau_target_model - o.tau_target)[o.valid, j] ** 2)))} for j in range(n)]},
        "files": files or [],
    }


def _figures(a: Analysis):
    import matplotlib

    use_headless_backend()  # in Jupyter the notebook's inline backend stays
    import matplotlib.pyplot as plt

    n = a.arm.n
    g = a.ground
    fig1, axes = plt.subplots(n, 2, figsize=(11, 2.6 * n), squeeze=False, sharex=True)
    for j in range(n):
        ax, ax2 = axes[j]
        ax.plot(g.t, g.measured[:, j], lw=0.8, color="0.3", label="measured")
        ax.plot(g.t, g.designed[:, j], lw=1.2, label="model, rig as designed")
        ax.plot(g.t, g.identified[:, j], lw=1.2, ls="--", label="model, rig as identified")
        ax.set_ylabel(f"joint {j + 1} torque [N·m]")
        ax2.plot(g.t, g.measured[:, j] - g.designed[:, j], lw=0.8, label="measured − designed")
        ax2.plot(g.t, g.measured[:, j] - g.identified[:, j], lw=0.8, label="measured − identified")
        ax2.set_ylabel("residual [N·m]")
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[0, 1].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig1.suptitle(f"Ground test {Path(a.log.file).name}: measured and predicted joint torques")
    fig1.tight_layout()
    o = a.orbit
    fig2, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), squeeze=False, sharex=True)
    for j in range(n):
        ax = axes[j, 0]
        ax.fill_between(o.t, o.tau_orbit[:, j] - o.band[:, j], o.tau_orbit[:, j] + o.band[:, j], color="C0", alpha=0.3,
                        lw=0, label="95 % band")
        ax.plot(o.t, o.tau_orbit[:, j], lw=0.8, color="C0", label="orbit, from the ground test")
        ax.plot(o.t, o.tau_model[:, j], lw=1.2, color="C3", ls="--", label="orbit, zerog model")
        ax.set_ylabel(f"joint {j + 1} torque [N·m]")
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("t [s]")
    fig2.suptitle("Orbit torques predicted from the ground test")
    fig2.tight_layout()
    return fig1, fig2


#: Name patterns of the files ``zerog analyse`` writes (a file zerog did not write matching one is refused
#: before anything is read or computed: :func:`zerog.report.outdir.claim`).
OUTPUT_PATTERNS = ("parameters.csv", "ground_torques.csv", "orbit_torques.csv", "target_torques.csv", "*.png",
                   "summary.json")


def analysis_outputs(a: Analysis) -> list[tuple[str, bytes]]:
    """Every output file of the analysis as (name, bytes), summary.json last."""
    import matplotlib.pyplot as plt

    n = a.arm.n
    outputs = []
    idf = a.identification
    rows = []
    header_p = ["name", "unit", "design", "value", "std", "ci95_low", "ci95_high", "identified"]
    for p in idf.parameters:
        rows.append([p.name, p.unit, repr(p.design), "" if p.value is None else repr(p.value),
                     "" if p.std is None else repr(p.std), "" if p.ci95 is None else repr(p.ci95[0]),
                     "" if p.ci95 is None else repr(p.ci95[1]), "yes" if p.identified else f"no: {p.reason}"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header_p)
    w.writerows(rows)
    outputs.append(("parameters.csv", buf.getvalue().encode("utf-8")))
    g = a.ground
    hdr = ["t_s"] + [f"tau{j}_{kind}_Nm" for kind in ("measured", "designed", "identified") for j in range(1, n + 1)]
    outputs.append(("ground_torques.csv", csv_bytes(hdr, np.column_stack([g.t, g.measured, g.designed, g.identified]))))
    o = a.orbit
    hdr = (["t_s"] + [f"tau{j}_orbit_Nm" for j in range(1, n + 1)] + [f"tau{j}_orbit_lo95_Nm" for j in range(1, n + 1)]
           + [f"tau{j}_orbit_hi95_Nm" for j in range(1, n + 1)] + [f"tau{j}_model_Nm" for j in range(1, n + 1)]
           + [f"tau{j}_friction_Nm" for j in range(1, n + 1)] + ["valid"])
    outputs.append(("orbit_torques.csv", csv_bytes(hdr, np.column_stack([o.t, o.tau_orbit, o.tau_orbit - o.band,
                                                                         o.tau_orbit + o.band, o.tau_model,
                                                                         o.tau_friction, o.valid.astype(float)]))))
    if o.target_g > 0:  # the scenario's [target]: the Moon's, Mars'… torques of the motion (prediction.py)
        hdr = (["t_s"] + [f"tau{j}_target_Nm" for j in range(1, n + 1)]
               + [f"tau{j}_target_lo95_Nm" for j in range(1, n + 1)] + [f"tau{j}_target_hi95_Nm" for j in range(1, n + 1)]
               + [f"tau{j}_target_model_Nm" for j in range(1, n + 1)] + ["valid"])
        outputs.append(("target_torques.csv", csv_bytes(hdr, np.column_stack([
            o.t, o.tau_target, o.tau_target - o.band, o.tau_target + o.band, o.tau_target_model,
            o.valid.astype(float)]))))
    for fig, name in zip(_figures(a), ("ground_torques.png", "orbit_torques.png")):
        outputs.append((name, png_bytes(fig)))
        plt.close(fig)
    names = [name for name, _ in outputs] + ["summary.json"]
    outputs.append(("summary.json", (json.dumps(summary(a, names), indent=2) + "\n").encode("utf-8")))
    return outputs


def write_analysis(a: Analysis, out) -> list[Path]:
    """Write every output file of the analysis in folder ``out`` as one whole run
    (:func:`zerog.report.outdir.write_run`); summary.json last. Returns the paths."""
    return write_run(Path(out), analysis_outputs(a))
