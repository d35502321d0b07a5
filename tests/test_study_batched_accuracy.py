"""The study's batched integrator with its error estimate, against a tight reference on a family of rigs.

Reference: :func:`zerog.rig.simulate_rig` (scipy DOP853, adaptive, split at the measurement
instants) at rtol = atol = 1e-12, an independent integrator of the same model. The family: 20
variants of the built-in paper-rig, seeded (numpy default_rng(19)), 1 s motions (10 ms samples):
servo bandwidths and damping, δ, reflected and hook masses per cable, the motion's accelerations
scaled up to 20×, and by turns low carriage acceleration limits, low speed limits on both servos,
a low boom acceleration limit; measurement continuous or sampled at 50/100/200 Hz with or without
latency (not a whole number of steps) and noise; one ideal rig. And the shipped paper-rig as it is
(1 s of its motion).

What is asserted:

- each row's reported torques (and budget parts) agree with the reference within
  ``AGREEMENT`` = 1e-6 of each joint's peak torque, the target of issue 19;
- each row's step-doubling estimate (:func:`zerog.study.batched.run_checked`) bounds its true error
  (the difference to the reference) above the reference's own floor, REF_FLOOR = 5e-8 of peak. Why
  that floor: DOP853's error control is not reliable across a servo's kink either; the references at
  rtol 1e-11 and 1e-12 differed by up to 5.6e-7 of peak on these rigs (measured), while the
  reference at 1e-12 and the batched RK4 at a fixed 0.125 ms, two independent integrators, agreed
  within 3.1e-8 on every rig: below ~5e-8 the comparison measures the reference, not the batch;
- the family does exercise what made the fixed 1 ms step miss (acceleration limits reached on
  the carriages and on the boom, speed limits, latency, noise), and rows were re-run at smaller
  steps because their estimate was over the tolerance;
- a row still over its tolerance at the finest step is marked (its status says so) and the study's
  summary states the worst estimate.
"""

import math

import numpy as np
import pytest
from helpers import paper_rig_variant

from zerog.rig import simulate_rig
from zerog.study.batched import AGREEMENT, TOLERANCE, budget_of, run_checked, simulate_batch
from zerog.study.objectives import LIMIT_REL_A, LIMIT_REL_V

REF_FLOOR = 5e-8  # of peak torque: below this the comparison measures the reference (see the module docstring)
DT = 1e-3


def _scenario(changes, duration=1.0, samples=101):
    return paper_rig_variant(changes, duration=duration, samples=samples, file="family", crosscheck=False)


def family(seed=19, count=20):
    """``count`` seeded variants of paper-rig (see the module docstring)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        ch = {
            "rig__rotation__bandwidth_hz": float(rng.uniform(1.0, 4.0)),
            "rig__linear__bandwidth_hz": float(rng.uniform(1.5, 6.0)),
            "rig__rotation__damping": float(rng.uniform(0.6, 1.0)),
            "rig__linear__damping": float(rng.uniform(0.6, 1.0)),
            "trajectory__qdd_deg_s2": [float(x) for x in rng.uniform(-1, 1, 3) * rng.uniform(1.0, 20.0)],
        }
        for k in (0, 1):
            ch[f"rig__suspension__{k}__unloading_error"] = float(rng.uniform(-0.02, 0.02))
            ch[f"rig__suspension__{k}__reflected_mass"] = float(rng.uniform(0.5, 4.0))
            ch[f"rig__suspension__{k}__hook_mass"] = float(rng.uniform(0.0, 0.4))
        kind = i % 5
        if kind in (1, 3):
            ch["rig__linear__a_max"] = float(rng.uniform(0.004, 0.03))
        if kind in (2, 3):
            ch["rig__linear__v_max"] = float(rng.uniform(0.003, 0.02))
            ch["rig__rotation__v_max_deg_s"] = float(rng.uniform(0.3, 3.0))
        if kind == 4:
            ch["rig__rotation__a_max_deg_s2"] = float(rng.uniform(0.2, 2.0))
        rate = [None, 50.0, 100.0, 200.0][int(rng.integers(0, 4))]
        if rate is None:
            ch["rig__measurement"] = {}
        else:
            ch["rig__measurement__rate_hz"] = rate
            ch["rig__measurement__latency_s"] = float(rng.choice([0.0, rng.uniform(0.0, 0.02)]))
            ch["rig__measurement__noise_deg"] = float(rng.choice([0.0, rng.uniform(0.0, 0.003)]))
            ch["rig__measurement__seed"] = int(rng.integers(0, 100))
        if i == 7:
            ch["rig__ideal"] = True
        if i == 15:  # a second real rig measuring continuously (its draws above kept, so the others stay as they are)
            ch = {k: v for k, v in ch.items() if not k.startswith("rig__measurement")}
            ch["rig__measurement"] = {}
        out.append(_scenario(ch))
    return out


@pytest.fixture(scope="session")
def runs():
    scs = family() + [_scenario({})]  # and the shipped paper-rig itself (1 s of its motion)
    refs = [simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g, rtol=1e-12, atol=1e-12) for sc in scs]
    checked = run_checked(scs, dt=DT, tolerance=TOLERANCE)
    return scs, refs, checked


def _true_error(br, b, rr):
    """max over samples, joints, τ and the budget parts of |batched − reference| / peak_j |τ_ref|."""
    peak = np.max(np.abs(rr.tau), axis=0)
    d = np.max(np.abs(br.tau[b] - rr.tau), axis=0)
    parts, _, _ = budget_of(br, b)
    for name, ref in rr.budget.parts.items():
        d = np.maximum(d, np.max(np.abs(parts[name] - ref), axis=0))
    return float(np.max(d / peak))


def test_family_agrees_with_tight_reference_within_1e_6_of_peak(runs):
    scs, refs, (got, est, steps) = runs
    assert len(scs) >= 20
    errs = [_true_error(br, b, rr) for (br, b), rr in zip(got, refs)]
    print("true error", " ".join(f"{e:.1e}" for e in errs))
    print("estimate  ", " ".join(f"{e:.1e}" for e in est))
    print("step (s)  ", " ".join(f"{h:.3g}" for h in steps))
    assert max(errs) < AGREEMENT, errs
    for (br, b), rr in zip(got, refs):
        assert np.max(np.abs(br.q[b] - rr.q)) < 1e-7  # rad: the motion itself


def test_estimate_bounds_the_true_error(runs):
    """Step doubling: for an error falling as h^p the finer run's error is |coarse − fine| / (2^p − 1);
    where a servo's limit puts a kink inside a step the error is irregular in the step (on this family
    the finer run's error reached 1.42× the bare difference), which the estimate's factor SAFETY = 2
    covers. The estimate is asserted to bound the true error, and not to overstate it by more than
    100× on the rigs whose error is above the reference's floor (it tracks it)."""
    scs, refs, (got, est, steps) = runs
    assert np.all(est <= TOLERANCE)  # every row ended within its tolerance: none is marked here
    for i, ((br, b), rr) in enumerate(zip(got, refs)):
        err = _true_error(br, b, rr)
        assert err <= max(est[i], REF_FLOOR), (i, err, est[i])
        if err > REF_FLOOR:
            assert est[i] < 100 * err, (i, err, est[i])


def test_family_exercises_limits_sampling_and_refinement(runs):
    """The reference reaches the carriages' and the boom's acceleration limits and the speed limits;
    sampled rigs with latency and noise are in the family; some rows needed steps below dt/2."""
    scs, refs, (got, est, steps) = runs
    a_lin = a_rot = v_any = 0
    for sc, rr in zip(scs, refs):
        lin, rot = sc.rig.linear, sc.rig.rotation
        a_lin += bool(np.any(np.abs(rr.carriage_acc) >= (1 - LIMIT_REL_A) * lin.a_max))
        a_rot += bool(np.any(np.abs(rr.boom_acc) >= (1 - LIMIT_REL_A) * rot.a_max))
        v_any += bool((math.isfinite(lin.v_max) and np.any(np.abs(rr.carriage_rate) >= (1 - LIMIT_REL_V) * lin.v_max))
                      or np.any(np.abs(rr.boom_rate) >= (1 - LIMIT_REL_V) * rot.v_max))
    meas = [sc.rig.measurement for sc in scs]
    assert a_lin >= 4 and a_rot >= 3 and v_any >= 3, (a_lin, a_rot, v_any)
    assert sum(m.rate_hz is not None and m.latency_s > 0 for m in meas) >= 4
    assert sum(m.rate_hz is not None and m.noise_rad > 0 for m in meas) >= 4
    assert sum(m.rate_hz is None and not sc.rig.ideal for m, sc in zip(meas, scs)) >= 2
    assert sum(sc.rig.ideal for sc in scs) >= 1
    assert np.sum(steps < DT / 2) >= 2, steps  # re-run at a smaller step because the first estimate was over
    assert np.all(steps >= DT / 16)


def test_a_row_over_its_tolerance_is_marked():
    """With a tolerance no step reaches (1e-14 of peak torque) and one halving allowed, the row comes
    back from the second pair (dt/2, dt/4), its estimate over the tolerance and a note saying so."""
    sc = family(count=2)[1]  # carriages at their acceleration limit, 200 Hz sampling with latency
    (row,) = simulate_batch([sc], dt=DT, tolerance=1e-14, max_halvings=1)
    assert row["engine_dt_s"] == DT / 4
    assert row["integration_error_est"] > 1e-14
    assert "over engine.tolerance" in row["integration_note"]
    (row,) = simulate_batch([sc], dt=DT)  # the default tolerance
    assert row["integration_note"] is None and row["integration_error_est"] <= TOLERANCE


STUDY = '''
base = "paper-rig"
objectives = ["peak_error_Nm", "servo_limit_time_s"]
[set]
"trajectory.duration" = 0.6
"trajectory.samples" = 31
[plan]
type = "grid"
[[parameter]]
key = "rig.linear.a_max"
values = [2.0, 0.01]
[engine]
tolerance = {tol}
'''


@pytest.mark.parametrize("tol", [1e-6, 1e-13])
def test_study_rows_carry_the_estimate_and_the_summary_the_worst(tmp_path, tol):
    """A study's chunk (zerog.study.engine.run_chunk, what each Dask task runs) and its summary
    (zerog.study.analysis.analyse): every row has integration_error_est and engine_dt_s; the summary's
    worst estimate is the column's maximum; rows over engine.tolerance are marked in their status."""
    import pyarrow as pa

    from zerog.study.analysis import analyse
    from zerog.study.engine import objective_columns, run_chunk
    from zerog.study.execute import _base_structure, plan_table
    from zerog.study.results import write_results
    from zerog.study.spec import load_study

    p = tmp_path / "s.toml"
    p.write_text(STUDY.format(tol=tol))
    st = load_study(p)
    assert st.engine_tolerance == tol
    ids, vals = plan_table(st)
    n, cables = _base_structure(st)
    cols = run_chunk(st, ids, vals, n, cables)
    table = pa.table(cols)
    write_results(tmp_path, table)
    est, step = np.array(cols["integration_error_est"]), np.array(cols["engine_dt_s"])
    assert np.all(np.isfinite(est)) and np.all(est > 0)
    assert np.all((step <= st.dt / 2) & (step >= st.dt / 16))
    summ = analyse(st, table, None, tmp_path, objective_columns(st, n, cables))
    integ = summ["integration"]
    assert integ["worst_error_est"] == est.max() and integ["tolerance"] == tol
    over = est > tol
    assert integ["over_tolerance"] == int(over.sum())
    for s, o in zip(cols["status"], over):
        assert (s != "ok") == bool(o) and (not o or "over engine.tolerance" in s)
    if tol == 1e-13:
        assert over.all() and np.all(step == st.dt / 16)  # re-run at every halving, then marked
    else:
        assert not over.any()
    header = (tmp_path / "results.csv").read_text().splitlines()[0]
    assert "integration_error_est" in header and "engine_dt_s" in header


@pytest.mark.parametrize("bad", ["0.0", "-1e-6", '"1e-6"'])
def test_engine_tolerance_is_validated(bad):
    """engine.tolerance must be a number > 0: the study file's error names the key and what was expected."""
    from zerog.errors import StudyError
    from zerog.study.spec import loads_study

    with pytest.raises(StudyError) as e:
        loads_study(STUDY.replace("tolerance = {tol}", f"tolerance = {bad}"), file="s.toml")
    assert "engine.tolerance" in str(e.value) and "expected a fraction of each joint's peak torque > 0" in str(e.value)
