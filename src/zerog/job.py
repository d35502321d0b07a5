"""The main job: a scenario's torques by the model and by MuJoCo, beside orbit and 1 g.

:func:`compute` does all the work and touches no file; :func:`write` puts its
outcome into a folder (every file atomically); the CLI prints the table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field as dc_field, replace
from pathlib import Path
import json

import numpy as np

from . import checks, compare
from .fields import Ground, Offload, Orbit, describe, ground_g, target_name
from .scenario import Scenario
from .simulate import Feedforward, Result, compiled_forward_applies, forward, inverse
from .arm import friction_torque, torque_offsets
from .crosscheck import mujoco as zm
from .errors import DynamicsError, IntegrationError, SimulationError, ZerogError
from .report.provenance import geometry, provenance
from .report import figures as F
from .report.files import csv_bytes
from .report.outdir import write_run

__all__ = ["JobResult", "compute", "write", "summary", "crosscheck_scale", "FIELD_KEYS", "compute_keeping",
           "failure_outputs", "partial_forward_csv"]

#: summary.json key of each field type
FIELD_KEYS = {Offload: "offload", Ground: "ground", Orbit: "orbit"}


@dataclass(frozen=True, eq=False)
class JobResult:
    scenario: Scenario
    test: Result  # the scenario's own field, by the model
    mujoco_tau: np.ndarray | None  # (K, n) by mj_inverse
    compare: dict  # field key -> Result (orbit, ground)
    forward_mujoco: tuple | None  # (t, q) of MuJoCo's RK4 run under the model torques
    forward_model: Result | None  # zerog's own forward run (compiled RK4 with its error estimate, else solve_ivp)
    timings: dict = dc_field(default_factory=dict)
    mujoco_version: str = ""
    rig: object = None  # zerog.rig.RigResult when the scenario has a [rig]
    rig_mujoco: dict | None = None  # the same rig run in MuJoCo (zerog.crosscheck.mujoco_rig.run_rig)
    tolerances: dict = dc_field(default_factory=dict)  # check name -> tolerance, over zerog.checks.TOLERANCES
    rig_engine: dict | None = None  # which engine ran the rig and its error estimate (rig_run)
    cpu_timings: dict = dc_field(default_factory=dict)  # stage -> CPU s of this process (timings: wall s)

    # In a notebook (zerog.tables): the run's timeseries.csv as a DataFrame / Dataset, its checks, its summary.
    def to_dataframe(self, form: str = "wide"):
        """timeseries.csv of this run as a pandas DataFrame indexed by ``t_s``, the same columns (``form="long"``:
        one row per sample and series)."""
        from .tables import frame  # lazy: not loaded by zerog run paper

        return frame(*_csv(self), form=form)

    def to_xarray(self):
        """timeseries.csv of this run as an xarray Dataset over ``time``, ``joint``, ``cable``, ``part`` (the torque's
        parts; a rig's budget over ``budget_part``), units as attributes."""
        from .tables import dataset  # lazy: not loaded by zerog run paper

        return dataset(*_csv(self), attrs={"scenario": self.scenario.name, "arm": self.scenario.arm.name},
                       part_dims={"budget_parts": "budget_part"})

    def checks_dataframe(self):
        """The run's cross-checks, one row each: name, worst value, the joint or cable, tolerance, unit, passed."""
        import pandas as pd

        return pd.DataFrame(summary(self)["checks"]["items"])

    def _repr_html_(self) -> str:
        from .tables import html_run_summary  # lazy: not loaded by zerog run paper

        return html_run_summary(summary(self))
    floating: object = None  # zerog.floating_orbit.FloatingOrbit when [orbit] base = "free-floating"


def _joint_extra(sc: Scenario, res: Result) -> np.ndarray | None:
    """(K, n) the joints' friction and torque offsets along ``res`` (:func:`zerog.arm.joint_torque`), None if none."""
    arm = sc.arm
    if not any(lk.viscous or lk.coulomb or lk.torque_offset for lk in arm.links):
        return None
    return friction_torque(arm, res.qd) + torque_offsets(arm)


def compute(sc: Scenario, *, crosscheck: bool | None = None, forward_check: bool = True,
            mujoco_timestep: float = 5e-3, progress=None, tolerances: dict | None = None) -> JobResult:
    """Run ``sc``: inverse dynamics under its field, MuJoCo beside it, orbit and 1 g beside both.

    Every field's torques are those the joints read: the rigid-body torques plus the joints' friction and
    torque offsets (``arm.links[k].viscous``, ``coulomb``, ``torque_offset``; :func:`zerog.arm.joint_torque`),
    the same in every field (they depend on q̇ only); MuJoCo's torques get the same terms added, so the
    cross-check compares the rigid-body dynamics. ``tolerances`` overrides the stated tolerances of the
    cross-checks (:data:`zerog.checks.TOLERANCES`); :func:`summary` judges them.
    """
    say = progress or (lambda msg: None)
    crosscheck = sc.crosscheck if crosscheck is None else crosscheck
    timings = {}
    t0, c0 = time.perf_counter(), time.process_time()
    cpu = {}
    say("model torques")
    test = inverse(sc.arm, sc.field, sc.trajectory, sc.t, method=sc.method)
    extra = _joint_extra(sc, test)
    if extra is not None:
        test = replace(test, tau=test.tau + extra)
    timings["model"] = time.perf_counter() - t0
    cpu["model"] = time.process_time() - c0
    comps = {}
    for key in sc.compare:
        fld = Orbit() if key == "orbit" else Ground(ground_g(sc.field))
        if FIELD_KEYS[type(sc.field)] == key and sc.field == fld:
            comps[key] = test
        else:
            comps[key] = inverse(sc.arm, fld, sc.trajectory, sc.t, method=sc.method)
            if extra is not None:
                comps[key] = replace(comps[key], tau=comps[key].tau + extra)
    target_g = sc.target_g
    if target_g > 0:  # the environment the test stands for: the arm on a fixed base at the target's gravity
        comps["target"] = inverse(sc.arm, sc.target, sc.trajectory, sc.t, method=sc.method)
        if extra is not None:
            comps["target"] = replace(comps["target"], tau=comps["target"].tau + extra)
    mj_tau = fw_mj = fw_model = None
    version = ""
    has_rig = getattr(sc, "rig", None) is not None
    if crosscheck and not has_rig:  # with a rig, MuJoCo checks the ground test: the rig run (below)
        import mujoco

        version = mujoco.__version__
        say("MuJoCo inverse dynamics")
        t1, c1 = time.perf_counter(), time.process_time()
        mj = zm.build(sc.arm, sc.field, timestep=mujoco_timestep)
        mj_tau = zm.inverse(mj, test.q, test.qd, test.qdd)
        if extra is not None:
            mj_tau = mj_tau + extra
        timings["mujoco_inverse"] = time.perf_counter() - t1
        cpu["mujoco_inverse"] = time.process_time() - c1
        if forward_check:
            say("MuJoCo forward run (RK4) under the model torques")
            t1, c1 = time.perf_counter(), time.process_time()
            ff = Feedforward(sc.arm, sc.field, sc.trajectory)
            t_end = float(sc.t[-1] - sc.t[0])
            q0, qd0, _ = sc.trajectory(sc.t[0])
            ts, qs, _ = zm.forward(mj, q0, qd0, lambda tt: ff(tt + sc.t[0], None, None), t_end)
            fw_mj = (ts + sc.t[0], qs)
            timings["mujoco_forward"] = time.perf_counter() - t1
            cpu["mujoco_forward"] = time.process_time() - c1
    if forward_check:
        say("zerog forward run (compiled RK4) under the model torques")
        t1, c1 = time.perf_counter(), time.process_time()
        fw_model = model_forward(sc, {**checks.TOLERANCES, **(tolerances or {})}["forward_model_vs_motion"])
        timings["model_forward"] = time.perf_counter() - t1
        cpu["model_forward"] = time.process_time() - c1
    rig_result = rig_mj = None
    rig_engine = None
    if has_rig:
        say("arm and rig together (coupled run, error budget)")
        t1, c1 = time.perf_counter(), time.process_time()
        rig_result, rig_engine = rig_run(sc)  # against the [target] where there is one (rig_run)
        timings["rig"] = time.perf_counter() - t1
        cpu["rig"] = time.process_time() - c1
        if crosscheck:
            import mujoco

            from .crosscheck import mujoco_rig as zmr  # lazy: loads numba

            version = mujoco.__version__
            say("the rig run in MuJoCo (cross-check)")
            t1, c1 = time.perf_counter(), time.process_time()
            rig_mj = zmr.run_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
            timings["mujoco_rig"] = time.perf_counter() - t1
            cpu["mujoco_rig"] = time.process_time() - c1
    floating = None
    if sc.spacecraft is not None:  # [orbit] base = "free-floating"
        from . import floating_orbit  # lazy: not loaded by zerog run paper

        say("the arm on the free-floating spacecraft (momentum, RK4)")
        t1, c1 = time.perf_counter(), time.process_time()
        floating = floating_orbit.run(sc.arm, sc.spacecraft, sc.trajectory, sc.t, sc.orbit_step)
        timings["free_floating"] = time.perf_counter() - t1
        cpu["free_floating"] = time.process_time() - c1
    timings["total"] = time.perf_counter() - t0
    cpu["total"] = time.process_time() - c0
    return JobResult(sc, test, mj_tau, comps, fw_mj, fw_model, timings, version, rig_result, rig_mj,
                     dict(tolerances or {}), rig_engine, cpu, floating)


def rig_run(sc: Scenario):
    """The rig-in-the-loop run of ``sc`` by its ``[engine]``: (RigResult, the engine's summary section).

    ``auto`` / ``batched``: the compiled fixed-step RK4 of :mod:`zerog.study.batched`, at ``engine.dt``
    and half of it with step doubling, halving again while the estimate is over ``engine.tolerance``
    (:func:`zerog.study.batched.run_checked`); every series of the result is that run's
    (:func:`zerog.study.batched.rig_result`). Where the compiled engine does not apply (a measurement
    interval or sample spacing that is not a whole number of steps, a run whose state is not finite),
    ``auto`` falls back to ``reference`` and the section says why; ``batched`` raises the reason.
    ``reference``: :func:`zerog.rig.simulate_rig` (solve_ivp, DOP853 at its default tolerances).
    The section: ``type`` (the engine that ran), ``requested``, ``what``; for the compiled engine
    ``dt_s`` (the step of the reported run), ``integration_error_est`` and ``tolerance`` (fractions of
    each joint's peak torque); ``fallback_reason`` where auto fell back. The check ``rig_engine_error``
    (:mod:`zerog.checks`) fails when the estimate is over the tolerance.
    """
    from .rig import against_target, simulate_rig  # lazy: loads numba

    requested = getattr(sc, "engine", "auto")
    reason = None
    if requested in ("auto", "batched"):
        from .study import batched  # lazy: not loaded by zerog run paper

        try:
            runs, est, steps = batched.run_checked([sc], dt=sc.engine_dt, tolerance=sc.engine_tolerance)
            br, b = runs[0]
            if not (np.all(np.isfinite(br.Y[b])) and np.all(np.isfinite(br.tau[b]))):
                raise SimulationError(f"the compiled run's state is not finite (at {sc.engine_dt:g} s steps and finer)")
        except ZerogError as e:
            if requested == "batched":
                raise
            reason = str(e)
        else:
            e = float(est[0])
            return batched.rig_result(br, b, sc), {
                "type": "batched", "requested": requested,
                "what": "compiled fixed-step RK4 with step doubling (zerog.study.batched), the model of "
                        "zerog.rig.simulate_rig",
                "dt_s": float(steps[0]), "integration_error_est": e, "tolerance": float(sc.engine_tolerance),
                "relative_to": "each joint's peak torque", "passed": bool(e <= sc.engine_tolerance)}
    rr = simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
    if sc.target_g > 0:  # the budget against the target environment, as the compiled engine's is
        rr = against_target(rr, sc.target_g)
    info = {"type": "reference", "requested": requested,
            "what": "zerog.rig.simulate_rig: solve_ivp (DOP853, rtol = atol = 1e-10)"}
    if reason is not None:
        info["fallback_reason"] = reason
    return rr, info


def crosscheck_scale(jr: JobResult) -> np.ndarray:
    """The scale (n,) N·m (N) of the run's cross-check against MuJoCo, per joint (:data:`zerog.compare.SCALE_IS`).

    The peak |τ| over the motion, but at least 1e-6 of the peak of the sum of the magnitudes of the model
    torque's parts (inertial, Coriolis, weight, unloading, external) and 1e-7 of the weight and lift
    moments about the joint (:func:`zerog.compare.crosscheck_scale`), so that a torque made of parts that
    cancel (a hold with every link offloaded exactly: the paper arm's 30 N·m of weight on joint 2 against
    30 N·m of lift) is judged against what it is made of, not against the rounding left of their sum, while
    every other torque is judged against its own peak. ``max_rel_error`` is
    max |τ_model − τ_MuJoCo| over max(scale, :data:`zerog.compare.TORQUE_FLOOR`).
    """
    test = jr.test
    return compare.crosscheck_scale(jr.scenario.arm, jr.scenario.field, test.q, test.parts)


#: The forward check's RK4 run aims at an estimated integration error this fraction of the check's tolerance.
FORWARD_ERROR_SHARE = 1e-2
#: ... within at most this many steps.
FORWARD_MAX_STEPS = 200_000


def model_forward(sc: Scenario, tolerance: float) -> Result:
    """zerog's own forward run of ``sc`` under its model torques (a Feedforward), for ``forward_model_vs_motion``.

    The compiled RK4 integrator (:func:`zerog.simulate.forward`, ``integrator="auto"``) is asked
    for an estimated error of at most ``FORWARD_ERROR_SHARE · tolerance`` (rad, or m) on q; a run
    whose estimate stays beyond that is still returned (the check then adds the estimate to the
    figure, so a run that cannot be trusted to its tolerance fails the check, never passes it).
    Where the compiled path does not apply, solve_ivp (DOP853, rtol = atol = 1e-12) runs instead.
    Blow-ups and other faults raise :class:`~zerog.errors.IntegrationError` as before.
    """
    q0, qd0, _ = sc.trajectory(sc.t[0])
    args = (sc.arm, sc.field, q0, qd0, (sc.t[0], sc.t[-1]), Feedforward(sc.arm, sc.field, sc.trajectory))
    if not compiled_forward_applies(sc.arm, sc.field):
        return forward(*args, t_eval=sc.t, rtol=1e-12, atol=1e-12, stop_at_limits=False, integrator="solve_ivp")
    try:
        return forward(*args, t_eval=sc.t, rtol=0.0, atol=FORWARD_ERROR_SHARE * tolerance, stop_at_limits=False,
                       integrator="rk4", max_steps=FORWARD_MAX_STEPS)
    except IntegrationError as err:
        p = err.partial
        if p is None or p.q_error is None or p.t.shape != sc.t.shape:
            raise
        return p  # the whole run, its estimate beyond the share: the check's figure includes it


def _lst(a) -> list[float]:
    return [float(x) for x in np.asarray(a).ravel()]


def summary(jr: JobResult) -> dict:
    """The figures of summary.json (all per joint, SI units)."""
    sc, test = jr.scenario, jr.test
    key = FIELD_KEYS[type(sc.field)]
    out: dict = {
        "scenario": {"name": sc.name, "description": sc.description, "source": sc.source, "arm": sc.arm.name,
                     "joints": sc.arm.n, "field": key, "field_description": describe(sc.field, sc.arm),
                     "samples": int(sc.t.size), "t_start_s": float(sc.t[0]), "t_end_s": float(sc.t[-1]),
                     "method": sc.method, "target": target_name(sc.target_g),
                     "target_g_m_s2": float(sc.target_g)},
        "units": "torques in N·m (N for prismatic joints), angles in rad",
    }
    if jr.mujoco_tau is not None:
        scale = crosscheck_scale(jr)
        cc = {
            "engine": f"mujoco {jr.mujoco_version}",
            "max_rel_error": _lst(compare.max_rel_diff(test.tau, jr.mujoco_tau, scale=scale)),
            "relative_to": f"max(scale_Nm, {compare.TORQUE_FLOOR:g} N·m) per joint",
            "scale_Nm": _lst(scale),
            "scale_is": compare.SCALE_IS,
            "max_abs_error_Nm": _lst(compare.max_abs_diff(test.tau, jr.mujoco_tau)),
        }
        if jr.forward_mujoco is not None:
            ts, qs = jr.forward_mujoco
            qref = sc.trajectory(ts)[0]
            cc["forward_max_angle_error_rad"] = _lst(np.max(np.abs(qs - qref), axis=0))
        out["crosscheck"] = cc
    if jr.forward_model is not None:
        fm = jr.forward_model
        dev = np.abs(fm.q - test.q)
        mf = {"integrator": fm.integrator}
        if fm.q_error is not None:  # the figure bounds the exact run's distance: the deviation plus the estimate
            mf["max_angle_error_rad"] = _lst(np.max(dev + fm.q_error, axis=0))
            mf["max_deviation_rad"] = _lst(np.max(dev, axis=0))
            mf["integration_error_estimate_rad"] = _lst(np.max(fm.q_error, axis=0))
            mf["largest_step_s"] = float(fm.step)
        else:
            mf["max_angle_error_rad"] = _lst(np.max(dev, axis=0))
        out["model_forward"] = mf
    fields = {key: test, **jr.compare}
    for k, res in fields.items():
        out[k] = {"peak_torque_Nm": _lst(compare.peak(res.tau)), "rms_torque_Nm": _lst(compare.rms(res.tau)),
                  "g_m_s2": float(res.field.g)}
    out[key]["parts_peak_Nm"] = {p: _lst(compare.peak(getattr(test.parts, p))) for p in ("inertial", "coriolis", "gravity", "external")}
    extra = _joint_extra(sc, test)
    if extra is not None:  # the joints' friction and offsets, in the torques beside the rigid-body parts
        out[key]["parts_peak_Nm"]["joint_friction_offset"] = _lst(compare.peak(extra))
    if "orbit" in fields:
        out["ground_vs_orbit"] = {"test_field": key,
                                  "max_abs_diff_Nm": _lst(compare.max_abs_diff(test.tau, fields["orbit"].tau))}
    if "target" in fields:  # the question of a test that stands for the Moon, Mars, ...: how far from there
        out["ground_vs_target"] = {"test_field": key, "target": target_name(sc.target_g), "g_m_s2": sc.target_g,
                                   "max_abs_diff_Nm": _lst(compare.max_abs_diff(test.tau, fields["target"].tau))}
    if jr.rig is not None:  # the ground test is the rig in the loop (zerog.report.rig)
        from .report import rig as rig_report  # lazy: not loaded by zerog run paper

        out.update(rig_report.summary(jr.rig, mujoco=jr.rig_mujoco, engine=f"mujoco {jr.mujoco_version}",
                                      rig_engine=jr.rig_engine))
        if jr.rig_engine is not None:
            out["rig_engine"] = dict(jr.rig_engine)
    if jr.floating is not None:  # the free-floating orbit beside the fixed-base one and the ground test
        from . import floating_orbit  # lazy: not loaded by zerog run paper

        fixed = fields["orbit"].tau if "orbit" in fields else None
        if fixed is None:
            fixed = inverse(sc.arm, Orbit(), sc.trajectory, sc.t, method=sc.method).tau
        out["free_floating"] = floating_orbit.summary(jr.floating, fixed, test.tau, sc.spacecraft)
    judged = checks.verdicts(out, jr.tolerances)
    out["checks"] = {"passed": not checks.failed(judged), "failed": [c.name for c in checks.failed(judged)],
                     "items": [c.as_dict() for c in judged]}
    out["timings_s"] = {k: round(v, 4) for k, v in jr.timings.items()}

    out["geometry"] = geometry(sc)  # the arm's D-H frames and the rig's parts: the report's 3-D view
    out["provenance"] = provenance(sc)  # what made the figures: scenario text and hash, versions, date
    return out


def _csv(jr: JobResult):
    sc, test = jr.scenario, jr.test
    n = sc.arm.n
    key = FIELD_KEYS[type(sc.field)]
    rev = sc.arm.revolute
    qu, vu, au = (["rad" if r else "m" for r in rev], ["rad_s" if r else "m_s" for r in rev],
                  ["rad_s2" if r else "m_s2" for r in rev])
    tu = ["Nm" if r else "N" for r in rev]
    header = ["t_s"]
    cols = [test.t[:, None]]
    header += [f"q{j + 1}_{qu[j]}" for j in range(n)] + [f"qd{j + 1}_{vu[j]}" for j in range(n)] + \
              [f"qdd{j + 1}_{au[j]}" for j in range(n)]
    cols += [test.q, test.qd, test.qdd]
    header += [f"tau{j + 1}_{key}_model_{tu[j]}" for j in range(n)]
    cols.append(test.tau)
    if jr.mujoco_tau is not None:
        header += [f"tau{j + 1}_{key}_mujoco_{tu[j]}" for j in range(n)]
        cols.append(jr.mujoco_tau)
    for part in ("inertial", "coriolis", "gravity", "external"):
        header += [f"tau{j + 1}_{key}_{part}_{tu[j]}" for j in range(n)]
        cols.append(getattr(test.parts, part))
    extra = _joint_extra(sc, test)
    if extra is not None:  # the joints' friction and offsets: the parts and these add up to the model's torques
        header += [f"tau{j + 1}_joint_friction_offset_{tu[j]}" for j in range(n)]
        cols.append(extra)
    for k, res in jr.compare.items():
        header += [f"tau{j + 1}_{k}_model_{tu[j]}" for j in range(n)]
        cols.append(res.tau)
    if jr.floating is not None:  # the free-floating run: base pose, end effector, torques
        fo = jr.floating
        header += ["base_attitude_deg", "base_translation_m"] + [f"base_pose_{c}" for c in
                                                                  ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz")]
        header += [f"ee_{c}_free_floating_m" for c in "xyz"] + [f"ee_{c}_fixed_base_m" for c in "xyz"]
        header += [f"tau{j + 1}_free_floating_model_{tu[j]}" for j in range(n)]
        cols += [fo.attitude_deg[:, None], fo.translation_m[:, None], fo.pose, fo.ee_free, fo.ee_fixed, fo.tau]
    if jr.rig is not None:  # every rig series (zerog.report.rig.csv_columns)
        from .report import rig as rig_report  # lazy: not loaded by zerog run paper

        h, c = rig_report.csv_columns(jr.rig, jr.rig_mujoco)
        header += h
        cols.append(c)
    return header, np.hstack(cols)


FIELD_LABELS = {"offload": "compound force field", "ground": "1 g field", "orbit": "zero-g field"}


#: Name patterns of the files every run writes (a foreign file matching one is refused before computing;
#: forward_partial.csv, written only by a failed forward check, is checked when it is written).
OUTPUT_PATTERNS = ("timeseries.csv", "summary.json", "*.png")


def write(jr: JobResult, out_dir: str | Path, *, extra=(), report: bool = False) -> list[Path]:
    """Write timeseries.csv, the PNG figures and summary.json into ``out_dir`` as one whole run; return the paths.

    ``extra``: more (name, bytes) outputs of the same run (``forward_partial.csv``).
    ``report``: also write ``report.html`` (:mod:`zerog.report.html`), made from the run's other outputs before
    anything is put in place; it is one of the run's outputs (in the folder's manifest), and the manifest it
    embeds lists every other output.
    The folder ends up holding either its earlier complete run or this one
    (:func:`zerog.report.outdir.write_run`: staging and swap, zerog's manifest,
    a lock against a second writer); files zerog did not write are never
    touched, and one that an output would replace is refused.
    """
    out = Path(out_dir)
    sc, test = jr.scenario, jr.test
    key = FIELD_KEYS[type(sc.field)]
    names = [lk.name or f"link {j + 1}" for j, lk in enumerate(sc.arm.links)]
    rev = sc.arm.revolute
    figs: list[tuple[str, object]] = []
    if jr.mujoco_tau is not None:
        scale = crosscheck_scale(jr)
        for j in range(sc.arm.n):
            figs.append((f"joint{j + 1}_crosscheck.png",
                         F.crosscheck_figure(test.t, test.tau[:, j], jr.mujoco_tau[:, j], joint=j, name=names[j],
                                             revolute=bool(rev[j]), field_label=FIELD_LABELS[key],
                                             scale=float(scale[j]))))
    if jr.rig is not None:  # the ground test is the rig in the loop, the paper's model of the rig beside it
        from .report import rig as rig_report  # lazy: not loaded by zerog run paper

        plain = jr.compare["ground"].tau if "ground" in jr.compare else None
        figs += rig_report.figures(jr.rig, names=names, revolute=rev, plain_tau=plain, mujoco=jr.rig_mujoco)
    else:
        if "orbit" in jr.compare:
            figs.append(("ground_test_vs_orbit.png",
                         F.ground_vs_orbit_figure(test.t, test.tau, jr.compare["orbit"].tau, names=names, revolute=rev,
                                                test_label=f"ground test ({FIELD_LABELS[key]})")))
        if "target" in jr.compare:  # the test stands for the Moon, Mars, ...: the question is how far from there
            where = target_name(sc.target_g)
            figs.append(("ground_test_vs_target.png",
                         F.ground_vs_orbit_figure(test.t, test.tau, jr.compare["target"].tau, names=names,
                                                  revolute=rev, test_label=f"ground test ({FIELD_LABELS[key]})",
                                                  reference=where, reference_label=f"{where} ({sc.target_g:g} m/s²)")))
        labels = {"orbit": "orbit (0 g)", "ground": "plain 1 g", "target": f"{target_name(sc.target_g)} "
                  f"({sc.target_g:g} m/s²)"}
        taus = {f"ground test ({FIELD_LABELS[key]})" if key == "offload" else key: test.tau}
        taus.update({labels[k]: r.tau for k, r in jr.compare.items() if r is not test})
        if jr.floating is not None:
            taus["free-floating orbit"] = jr.floating.tau
        figs.append(("fields.png", F.fields_figure(test.t, taus, names=names, revolute=rev)))

    if jr.floating is not None:  # the base's attitude, the end-effector paths (zerog.report.floating)
        from .report import floating as floating_report  # lazy: not loaded by zerog run paper

        figs += floating_report.figures(jr.floating)
    header, table = _csv(jr)
    outputs = [("timeseries.csv", csv_bytes(header, table))]
    outputs += [(fname, (lambda fig=fig: F.png_bytes(fig))) for fname, fig in figs]
    outputs += list(extra)
    outputs.append(("summary.json", (json.dumps(summary(jr), indent=2) + "\n").encode("utf-8")))
    if report:
        from .report.html import REPORT_NAME, parse_run, render_run  # lazy: not loaded by zerog run paper

        outputs = [(name, value() if callable(value) else value) for name, value in outputs]
        outputs.append((REPORT_NAME, render_run(parse_run(dict(outputs), where=str(out)))))
    return write_run(out, outputs)


def compute_keeping(sc: Scenario, *, crosscheck: bool | None = None, progress=None, on_failure=None):
    """:func:`compute`, keeping what can be kept when a forward run fails: ``(result, failure)``.

    The policy of ``zerog run``: if a forward check raises a :class:`~zerog.errors.DynamicsError` (the motion
    cannot be integrated under the model torques), the torques are computed again without the forward checks,
    and the error comes back as ``failure`` (None when everything ran) for the caller to report; its
    ``partial`` run, if any, goes to ``forward_partial.csv`` (:func:`failure_outputs`). ``on_failure(err)`` is
    called inside the ``except`` block (the CLI shows the traceback there with ``--debug``).
    """
    try:
        return compute(sc, crosscheck=crosscheck, progress=progress), None
    except DynamicsError as err:
        if on_failure is not None:
            on_failure(err)
        return compute(sc, crosscheck=crosscheck, forward_check=False, progress=progress), err


def partial_forward_csv(partial) -> bytes:
    """The forward run a failure kept (``err.partial``: t, q, q̇, τ up to where it stopped) as CSV bytes."""
    n = partial.arm.n
    rev = partial.arm.revolute
    header = (["t_s"] + [f"q{j + 1}_{'rad' if rev[j] else 'm'}" for j in range(n)]
              + [f"qd{j + 1}_{'rad_s' if rev[j] else 'm_s'}" for j in range(n)]
              + [f"tau{j + 1}_{'Nm' if rev[j] else 'N'}" for j in range(n)])
    return csv_bytes(header, np.hstack([partial.t[:, None], partial.q, partial.qd, partial.tau]))


def failure_outputs(failure) -> list[tuple[str, bytes]]:
    """The extra outputs of a run whose forward check failed (``forward_partial.csv``), for :func:`write`."""
    partial = getattr(failure, "partial", None)
    return [("forward_partial.csv", partial_forward_csv(partial))] if partial is not None else []

