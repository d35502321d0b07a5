"""What a rig run computes and shows: its summary.json sections, timeseries.csv columns and figures.

In a run with a rig, **the ground test is the rig in the loop** (:func:`zerog.rig.simulate_rig`:
sampled measurement, servos, cables, unloaders). Beside it stands **the paper's model of this
rig**: the compound field the rig realises in its ideal limit (:meth:`zerog.rig.Rig.field`,
infinitely fast servos, continuous measurement) along the reference motion. The budget splits
both against orbit by the same parts, so part by part the difference is what the rig in the loop
adds to the paper's model (see :mod:`zerog.rig.sim`).

:mod:`zerog.job` decides how files are written; this module decides what a rig run puts in them.
"""

from __future__ import annotations

import numpy as np

from .. import compare
from ..fields import describe, target_name
from ..rig.columns import csv_columns, servo_rows
from ..crosscheck.rig_tolerance import TOLERANCES, TOLERANCE_BASIS, torque_scale
from . import figures as F
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: the run's module imports this one (RigResult._repr_html_)
    from ..rig.sim import RigResult

__all__ = ["GROUND_TEST", "PAPER_MODEL", "summary", "crosscheck", "csv_columns", "figures", "servo_rows", "noise_driven"]

#: What "ground test" means in a rig run, and what the paper-model curve is (labels of the table, summary, figures).
GROUND_TEST = "rig in the loop"
PAPER_MODEL = "paper's model of this rig"

_WHAT_TEST = ("the arm on its rig in the loop ({engine}): sampled measurement, servo dynamics and "
              "limits, cable angles, unloader dynamics, joint friction, tracking")


def engine_text(rig_engine: dict | None) -> str:
    """Which engine ran the rig (the ``rig_engine`` section of :func:`zerog.job.rig_run`), in a few words."""
    if not rig_engine or rig_engine.get("type") == "reference":
        text = "zerog.rig.simulate_rig"
        if rig_engine and rig_engine.get("fallback_reason"):
            text += f", the compiled engine not applying: {rig_engine['fallback_reason']}"
        return text
    return (f"compiled RK4, zerog.study.batched, {rig_engine['dt_s'] * 1e3:g} ms steps, estimated error "
            f"{rig_engine['integration_error_est']:.1e} of peak torque, tolerance {rig_engine['tolerance']:g}")
_WHAT_MODEL = ("the paper's compound field of this rig, Rig.field (its ideal limit: infinitely fast servos, continuous "
               "measurement, vertical cables), along the reference motion")


def _lst(a) -> list[float]:
    return [float(x) for x in np.asarray(a).ravel()]


def noise_driven(rr: RigResult, part: np.ndarray, *, share: float = 0.002) -> np.ndarray:
    """Per joint, whether a budget curve (K, n) is driven by the measurement noise.

    True where the measurement is noisy and the curve's sample-to-sample jitter (RMS of its
    deviation from a 5-sample moving mean) exceeds ``share`` of the joint's largest budget
    value (the largest |part| or |total|): jitter one can see at the budget figure's scale.
    """
    n = part.shape[1]
    if rr.rig.measurement.noise_rad == 0 or part.shape[0] < 10:
        return np.zeros(n, dtype=bool)
    b = rr.budget
    scale = np.max(np.abs(np.stack([b.total, *b.parts.values()])), axis=(0, 1))  # (n,)
    kernel = np.ones(5) / 5.0
    out = np.zeros(n, dtype=bool)
    for j in range(n):
        x = part[:, j]
        smooth = np.convolve(x, kernel, mode="same")
        jitter = np.sqrt(np.mean((x[2:-2] - smooth[2:-2]) ** 2))
        out[j] = jitter > share * max(float(scale[j]), 1e-300)
    return out


def crosscheck(rr: RigResult, mj: dict, *, engine: str = "mujoco", rig_engine: dict | None = None) -> dict:
    """The ``crosscheck`` section of a rig run: zerog's rig run against the same rig in MuJoCo.

    Per joint the largest torque difference relative to the physical scale of
    :func:`zerog.crosscheck.mujoco_rig.torque_scale` (the larger of the joint's peak |τ_MuJoCo| and the
    peak 1 g torque of the same motion, arm plus hooks), and for reference relative to the joint's own
    peak; per cable the largest cable-angle difference (rad); each against its stated tolerance
    (:data:`zerog.crosscheck.mujoco_rig.TOLERANCES`); ``passed`` is False beyond either (or for NaN).
    """
    diff = compare.max_abs_diff(rr.tau, mj["tau"])
    scale = torque_scale(rr.arm, rr.rig, rr.q, rr.qd, rr.qdd, mj["tau"], g=rr.g)
    rel = diff / scale
    dang = np.max(np.abs(rr.cable_angle - mj["cable_angle"]), axis=0)
    ok = bool(np.all(rel <= TOLERANCES["torque_rel"]) and np.all(dang <= TOLERANCES["cable_angle_rad"]))
    return {
        "engine": engine, "what": f"the rig run ({engine_text(rig_engine)}) against the same rig in MuJoCo "
                                  "(zerog.crosscheck.mujoco_rig.run_rig): same controller, sample instants and noise",
        "max_torque_rel_diff": _lst(rel),
        "relative_to": ("torque scale per joint: max(peak |tau_mujoco|, peak |tau_1g| of the same motion (arm and "
                        f"hooks in 1 g, no cables), {compare.TORQUE_FLOOR:g} N·m) "
                        "(zerog.crosscheck.mujoco_rig.torque_scale)"),
        "torque_scale_Nm": _lst(scale),
        "max_torque_rel_diff_of_own_peak": _lst(compare.max_rel_diff(rr.tau, mj["tau"])),
        "max_abs_error_Nm": _lst(diff),
        "max_cable_angle_diff_rad": _lst(dang),
        "max_tension_diff_N": _lst(np.max(np.abs(rr.tension - mj["tension"]), axis=0)),
        "max_angle_diff_rad": _lst(np.max(np.abs(rr.q - mj["q"]), axis=0)),
        "cables": [f"link {s.link + 1}" for s in rr.rig.suspensions],
        "tolerance": dict(TOLERANCES),
        "tolerance_basis": TOLERANCE_BASIS,
        "passed": ok,
    }


def summary(rr: RigResult, *, mujoco: dict | None = None, engine: str = "mujoco", rig_engine: dict | None = None) -> dict:
    """summary.json sections of a rig run: ``ground_test``, ``paper_model``, ``ground_vs_orbit``, ``budget``, ``rig``,
    and with ``mujoco`` (a :func:`zerog.crosscheck.mujoco_rig.run_rig` result) ``crosscheck``; ``rig_engine``
    (:func:`zerog.job.rig_run`) names the engine that ran the rig in ``ground_test.what``.

    All per joint (1-based in every label); torques N·m (N for prismatic joints).
    """
    b = rr.budget
    field = rr.rig.field(rr.arm, rr.g, target_g=rr.target_g)
    rows = servo_rows(rr)
    at = np.argmax(np.abs(b.total), axis=0)  # (n,) sample of each joint's peak |total|
    n = rr.arm.n
    diff = b.difference
    rms_total = compare.rms(b.total)
    noisy = {p: noise_driven(rr, v).tolist() for p, v in {**b.parts, "total": b.total}.items()}
    extra = {} if mujoco is None else {"crosscheck": crosscheck(rr, mujoco, engine=engine, rig_engine=rig_engine)}
    return extra | {
        "ground_test": {"is": GROUND_TEST, "what": _WHAT_TEST.format(engine=engine_text(rig_engine)),
                        "peak_torque_Nm": _lst(compare.peak(rr.tau)), "rms_torque_Nm": _lst(compare.rms(rr.tau))},
        "paper_model": {"is": PAPER_MODEL, "what": _WHAT_MODEL, "field": describe(field, rr.arm),
                        "unloading_error": (list(field.unloading_error) if isinstance(field.unloading_error, tuple)
                                            else field.unloading_error),
                        **({} if not rr.target_g else {
                            "unloading_error_vs_target": [list(field.target_errors(rr.arm))[k] for k in field.suspended],
                            "unloading_error_vs_target_links": [k + 1 for k in field.suspended]}),
                        "suspended_links": [s + 1 for s in field.suspended],
                        "peak_torque_Nm": _lst(compare.peak(rr.tau_model)),
                        "rms_torque_Nm": _lst(compare.rms(rr.tau_model)),
                        "rig_minus_model_max_abs_Nm": _lst(compare.max_abs_diff(rr.tau, rr.tau_model))},
        "ground_vs_orbit": {"test_field": "rig", "ground_test": GROUND_TEST,
                            "max_abs_diff_Nm": _lst(compare.max_abs_diff(rr.tau, rr.tau_orbit)),
                            "paper_model_max_abs_diff_Nm": _lst(compare.max_abs_diff(rr.tau_model, rr.tau_orbit))},
        **({} if rr.tau_target is None else {"ground_vs_target": {
            "test_field": "rig", "ground_test": GROUND_TEST, "target": target_name(rr.target_g),
            "g_m_s2": rr.target_g,
            "max_abs_diff_Nm": _lst(compare.max_abs_diff(rr.tau, rr.tau_target)),
            "paper_model_max_abs_diff_Nm": _lst(compare.max_abs_diff(rr.tau_model, rr.tau_target))}}),
        "budget": {
            "definition": (f"total = tau_ground_test(t) - tau_{'orbit' if rr.tau_target is None else 'target'}(t) "
                           "of the reference motion"
                           + ("" if rr.tau_target is None else
                              f" (the arm on a fixed base at the target's {rr.target_g:g} m/s², "
                              f"{target_name(rr.target_g)}; residual gravity is against the target's weight)")
                           + ", ground test = rig in "
                           "the loop; model_* the same split of the paper's model of this rig (Rig.field); "
                           "difference_* = rig - model part by part; each set adds up to its total"),
            "against": target_name(rr.target_g),
            "parts": {p: _lst(compare.peak(v)) for p, v in b.parts.items()},
            "total_peak_Nm": _lst(compare.peak(b.total)),
            "closure_error_Nm": float(b.closure_error),
            "model_parts": {p: _lst(compare.peak(v)) for p, v in b.model_parts.items()},
            "model_total_peak_Nm": _lst(compare.peak(b.model_total)),
            "model_closure_error_Nm": float(b.model_closure_error),
            "difference_parts": {p: _lst(compare.peak(v)) for p, v in diff.items()},
            "difference_total_peak_Nm": _lst(compare.peak(b.total - b.model_total)),
            "at_peak": {"t_s": _lst(rr.t[at]),
                        "parts_Nm": {p: [float(v[at[j], j]) for j in range(n)] for p, v in b.parts.items()},
                        "total_Nm": [float(b.total[at[j], j]) for j in range(n)],
                        "model_total_Nm": [float(b.model_total[at[j], j]) for j in range(n)]},
            "rms_Nm": {p: _lst(compare.rms(v)) for p, v in b.parts.items()},
            "rms_total_Nm": _lst(rms_total),
            "noise_driven": noisy,
        },
        "rig": {
            "cables": [f"link {s.link + 1}" for s in rr.rig.suspensions],
            "suspended_links": [s.link + 1 for s in rr.rig.suspensions],
            "max_cable_angle_deg": _lst(np.degrees(np.max(rr.cable_angle, axis=0))),
            "min_tension_N": _lst(np.min(rr.tension, axis=0)),
            "max_tension_N": _lst(np.max(rr.tension, axis=0)),
            "servos": [r[0] for r in rows],
            "max_servo_speed": [float(np.max(np.abs(r[4]))) for r in rows],
            "max_servo_accel": [float(np.max(np.abs(r[5]))) for r in rows],
            "servo_units": [r[1] for r in rows],
            "max_tracking_error_rad": _lst(np.max(np.abs(rr.q - rr.q_ref), axis=0)),
        },
    }


def figures(rr: RigResult, *, names, revolute, plain_tau=None, mujoco: dict | None = None) -> list[tuple[str, object]]:
    """The rig run's figures: (file name, matplotlib Figure) pairs; with ``mujoco``, ``jointN_crosscheck.png``."""
    rev = revolute
    out = []
    if mujoco is not None:
        for j in range(rr.arm.n):
            out.append((f"joint{j + 1}_crosscheck.png",
                        F.crosscheck_figure(rr.t, rr.tau[:, j], mujoco["tau"][:, j], joint=j, name=names[j],
                                            revolute=bool(rev[j]), field_label="rig in the loop",
                                            ref_label="MuJoCo rig")))
    out += [("ground_test_vs_orbit.png",
            F.ground_vs_orbit_figure(rr.t, rr.tau, rr.tau_orbit, names=names, revolute=rev,
                                   test_label=f"ground test ({GROUND_TEST})", model_tau=rr.tau_model,
                                   model_label=f"{PAPER_MODEL} (Rig.field)"))]
    if rr.tau_target is not None:  # the test stands for the Moon, Mars, ...: the question is how far from there
        where = target_name(rr.target_g)
        out.append(("ground_test_vs_target.png",
                    F.ground_vs_orbit_figure(rr.t, rr.tau, rr.tau_target, names=names, revolute=rev,
                                             test_label=f"ground test ({GROUND_TEST})", model_tau=rr.tau_model,
                                             model_label=f"{PAPER_MODEL} (Rig.field)", reference=where,
                                             reference_label=f"{where} ({rr.target_g:g} m/s²)")))
    taus = {f"ground test ({GROUND_TEST})": rr.tau, f"{PAPER_MODEL} (Rig.field)": rr.tau_model,
            "orbit (0 g)": rr.tau_orbit}
    if rr.tau_target is not None:
        taus[f"{target_name(rr.target_g)} ({rr.target_g:g} m/s²)"] = rr.tau_target
    if plain_tau is not None:
        taus["plain 1 g"] = plain_tau
    out.append(("fields.png", F.fields_figure(rr.t, taus, names=names, revolute=rev)))
    m = rr.rig.measurement
    note = None
    if m.noise_rad > 0 and m.rate_hz:
        note = (f"bands: curves driven by the measurement noise (σ = {np.degrees(m.noise_rad):.3g}° at "
                f"{m.rate_hz:g} Hz, through the servo commands);\nband = their range over 5 samples, line = its mean")
    for j in range(rr.arm.n):
        noisy = {p: bool(noise_driven(rr, v)[j]) for p, v in {**rr.budget.parts, "total": rr.budget.total}.items()}
        out.append((f"budget_joint{j + 1}.png",
                    F.budget_figure(rr.t, rr.budget.total, rr.budget.parts, joint=j, name=names[j],
                                    revolute=bool(rev[j]), model_total=rr.budget.model_total, noisy=noisy,
                                    noise_note=note)))
    out.append(("cable_angles.png", F.cable_figure(rr.t, np.degrees(rr.cable_angle),
                                                   labels=[f"cable to link {s.link + 1}" for s in rr.rig.suspensions])))
    out.append(("servos.png", F.servo_figure(rr.t, [(r[0], r[1], r[2], r[3], r[4], r[6]) for r in servo_rows(rr)])))
    return out
