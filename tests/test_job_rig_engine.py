"""zerog run's rig-in-the-loop run: the compiled engine by default, simulate_rig as [engine] type = "reference".

The reference is zerog.rig.simulate_rig at rtol = atol = 1e-12 (scipy's DOP853, split at the sample instants
and the motion's breakpoints); the compiled engine is zerog.study.batched's fixed-step RK4 with step doubling.
Both integrate the same model, so every series the reports use must agree: the torques and the budget parts
within 1e-6 of each joint's peak torque (the issue's figure; the floor of 1e-3 N·m keeps a joint that holds
no torque from being judged against rounding), the motion and the rig's states to what that torque
agreement implies (1e-7 rad, m), on the shipped paper-rig (shortened) and on a static hold.
"""

import numpy as np
import pytest
from helpers import paper_rig_variant

from zerog import checks, job
from zerog.errors import StudyError
from zerog.rig import simulate_rig

AGREE = 1e-6
SERIES = ("q", "qd", "boom", "boom_cmd", "boom_rate", "carriage", "carriage_cmd", "carriage_rate", "offset",
          "cable_length")


def _paper_rig(duration=1.0, samples=51, **changes):
    return paper_rig_variant(changes, duration=duration, samples=samples, file="test", crosscheck=False)


@pytest.fixture(scope="module")
def runs():
    """(scenario, compiled RigResult, its engine section, reference RigResult) for paper-rig and a hold."""
    out = {}
    for name, sc in (("paper-rig", _paper_rig()),
                     ("hold", _paper_rig(duration=0.5, samples=26, trajectory__qdd_deg_s2=[0.0, 0.0, 0.0]))):
        rr, info = job.rig_run(sc)
        ref = simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g, rtol=1e-12, atol=1e-12)
        out[name] = (sc, rr, info, ref)
    return out


@pytest.mark.parametrize("name", ["paper-rig", "hold"])
def test_the_compiled_engine_runs_and_agrees_with_simulate_rig(runs, name):
    sc, rr, info, ref = runs[name]
    assert info["type"] == "batched" and info["requested"] == "auto"
    assert info["passed"] and 0 <= info["integration_error_est"] <= info["tolerance"] == 1e-6
    scale = np.maximum(np.max(np.abs(ref.tau), axis=0), 1e-3)
    assert np.all(np.max(np.abs(rr.tau - ref.tau), axis=0) <= AGREE * scale)
    assert np.all(np.max(np.abs(rr.tau_orbit - ref.tau_orbit), axis=0) <= 1e-12 * scale)
    assert np.all(np.max(np.abs(rr.tau_model - ref.tau_model), axis=0) <= 1e-12 * scale)
    for p, v in ref.budget.parts.items():
        assert np.all(np.max(np.abs(rr.budget.parts[p] - v), axis=0) <= AGREE * scale), p
        assert np.array_equal(rr.budget.model_parts[p], ref.budget.model_parts[p]), p
    assert rr.budget.closure_error < 1e-9
    # the tensions to 1e-6 of the static tension; the cable angles to what arccos near vertical allows
    assert np.all(np.abs(rr.tension - ref.tension) <= AGREE * np.abs(ref.tension))
    assert np.max(np.abs(rr.cable_angle - ref.cable_angle)) < 1e-7
    assert np.max(np.abs(rr.horizontal_force - ref.horizontal_force)) < AGREE * np.max(ref.tension)
    for s in SERIES:
        assert np.max(np.abs(getattr(rr, s) - getattr(ref, s))) < 1e-7, s
    for s in ("qdd", "boom_acc", "carriage_acc"):  # accelerations: to 1e-6 of the largest
        a, b = getattr(rr, s), getattr(ref, s)
        assert np.max(np.abs(a - b)) <= AGREE * max(np.max(np.abs(b)), 1e-3), s


def test_reference_on_request_and_auto_falls_back_saying_why():
    """[engine] type = "reference" runs simulate_rig itself; a measurement interval that is not a whole number
    of steps (30 Hz on 1 ms) makes auto fall back to it with the reason, and batched refuse."""
    sc = _paper_rig(duration=0.2, samples=11, engine__type="reference")
    rr, info = job.rig_run(sc)
    ref = simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
    assert info["type"] == "reference" and "integration_error_est" not in info
    assert np.array_equal(rr.tau, ref.tau)
    sc30 = _paper_rig(duration=0.2, samples=11, rig__measurement__rate_hz=30.0)
    rr, info = job.rig_run(sc30)
    assert info["type"] == "reference" and "rate_hz" in info["fallback_reason"]
    with pytest.raises(StudyError, match="rate_hz"):
        job.rig_run(_paper_rig(duration=0.2, samples=11, rig__measurement__rate_hz=30.0, engine__type="batched"))


def test_an_estimate_beyond_its_tolerance_fails_the_run(runs):
    sc, rr, info, ref = runs["paper-rig"]
    judged = checks.verdicts({"rig_engine": info})
    assert [c.name for c in judged] == ["rig_engine_error"] and judged[0].passed
    tight = checks.verdicts({"rig_engine": {**info, "tolerance": info["integration_error_est"] / 2}})
    assert checks.failed(tight) and "BEYOND" in tight[0].sentence()
