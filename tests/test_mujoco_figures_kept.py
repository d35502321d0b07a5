"""The MuJoCo checks give the figures they gave before issue 22's speed-ups, within 1e-12 (issue 22).

Reference: the figures recorded from main before the changes (tests/mujoco_rig_before.json: commit 91103af,
``zerog.crosscheck.mujoco_rig.run_rig`` with the Python control callback calling the numba kernels, on a
0.5 s paper-rig, a 0.3 s static hold of it and, every 100th sample, the shipped 20 s paper-rig through
``zerog.job.compute``, with its summary's cross-check figures; tests/mujoco_paper_before.json: the same commit,
``zerog.job.compute(load("paper"))``: the MuJoCo torques every 100th sample and the cross-check figures, asked
in tests/test_run.py on the `zerog run` that file shares).
Each series is asked within 1e-12 of its own scale (its peak, at least 1 for the rates that stay near zero in
a hold: rad/s, m/s); the figures that are themselves differences (relative errors, angle errors in rad) within
1e-12 absolute. Both MuJoCo callbacks of the rig twin, the compiled one MuJoCo calls itself (the default) and
the Python one (``native=False``), are asked on the short runs.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import paper_rig_variant

from zerog.crosscheck import mujoco_rig as zmr

HERE = Path(__file__).parent
RIG = json.loads((HERE / "mujoco_rig_before.json").read_text(encoding="utf-8"))
REL = 1e-12
SERIES = ("q", "qd", "tau", "boom", "boom_cmd", "carriage", "carriage_cmd", "tension", "cable_angle",
          "cable_length", "offset", "beam")


def _assert_series_kept(run: dict, ref: dict, every: int = 1):
    for k in SERIES:
        a, b = np.asarray(run[k])[::every], np.asarray(ref[k], dtype=float)
        assert a.shape == b.shape, k
        floor = 1.0 if k == "qd" else 0.0
        scale = max(float(np.nanmax(np.abs(b))), floor)
        assert np.array_equal(np.isnan(a), np.isnan(b)), k
        assert np.nanmax(np.abs(a - b)) <= REL * scale, (k, np.nanmax(np.abs(a - b)), scale)


@pytest.mark.parametrize("native", [True, False], ids=["compiled-callback", "python-callback"])
@pytest.mark.parametrize("name,changes,duration,samples", [
    ("paper-rig-0.5s", {}, 0.5, 26),
    ("hold-0.3s", {"trajectory__qdd_deg_s2": [0.0, 0.0, 0.0]}, 0.3, 16)], ids=["paper-rig", "hold"])
def test_rig_twin_runs_as_before(name, changes, duration, samples, native):
    sc = paper_rig_variant(changes, duration=duration, samples=samples, file="test", crosscheck=True)
    run = zmr.run_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g, native=native)
    assert run["callback"] == ("compiled" if native else "python")
    _assert_series_kept(run, RIG[name])


@pytest.mark.parametrize("beam", ["drum", "lever"])
def test_compiled_callback_runs_the_python_callbacks_run_on_the_other_branches(beam):
    """The branches the shipped paper-rig does not take: a constant-force unloader beside a beam, Coulomb
    friction on every joint, continuous measurement (the command law on MuJoCo's own site positions), both beam
    models. Reference: the Python callback (the same kernels called from Python at each stage), which the
    compiled one must reproduce to rounding: 1e-12 of each series' scale."""
    import dataclasses

    from zerog.rig.parts import Measurement

    sc = paper_rig_variant({"rig__suspension__1__unloader": "constant-force", "rig__suspension__1__reflected_mass": 0.0,
                            "arm__coulomb": [0.05, 0.1, 0.02]}, duration=0.5, samples=26, file="test", crosscheck=True)
    rig = dataclasses.replace(sc.rig, measurement=Measurement())
    a, b = (zmr.run_rig(sc.arm, rig, sc.trajectory, sc.t, g=sc.field.g, native=nv, beam=beam) for nv in (True, False))
    assert (a["callback"], b["callback"]) == ("compiled", "python")
    _assert_series_kept(a, {k: b[k] for k in SERIES})
    assert np.all(np.isnan(a["beam"][:, 1])) and np.all(np.isfinite(a["beam"][:, 0]))  # the constant-force cable


def test_paper_rig_crosscheck_figures_as_before():
    """The shipped paper-rig through the main job: the MuJoCo run's series and the check's figures."""
    from zerog import job
    from zerog.report import rig as rig_report
    from zerog.scenario import load

    ref = RIG["paper-rig"]
    jr = job.compute(load("paper-rig"), forward_check=False)
    _assert_series_kept(jr.rig_mujoco, ref, every=ref["every"])
    cc = rig_report.crosscheck(jr.rig, jr.rig_mujoco, engine=f"mujoco {jr.mujoco_version}", rig_engine=jr.rig_engine)
    before = ref["summary_crosscheck"]
    for k in ("max_torque_rel_diff", "max_torque_rel_diff_of_own_peak", "max_cable_angle_diff_rad",
              "max_angle_diff_rad"):
        assert np.max(np.abs(np.subtract(cc[k], before[k]))) <= REL, k
    for k in ("max_abs_error_Nm", "max_tension_diff_N"):  # N·m, N: against the torque scale, the peak tension
        scale = np.max(before["torque_scale_Nm"]) if k == "max_abs_error_Nm" else np.max(np.abs(ref["tension"]))
        assert np.max(np.abs(np.subtract(cc[k], before[k]))) <= REL * scale, k
    assert np.allclose(cc["torque_scale_Nm"], before["torque_scale_Nm"], rtol=REL, atol=0)


def test_a_stage_the_compiled_callback_refuses_reruns_with_the_python_callback(monkeypatch):
    """A fault put into the compiled callback's grid (its times shifted by a third of a half step, so no stage
    lands on it): the callback stops the run at the first stage, and run_rig runs it again with the Python
    callback, whose run is the recorded one."""
    from zerog.crosscheck import _mujoco_rig_native as native

    if not native.AVAILABLE:
        pytest.skip("MuJoCo's shared library is not found: the compiled callback does not run here")
    set_grid = native.Context.set_grid

    def shifted(self, t0, half, start, size, ref):
        set_grid(self, t0 + half / 3.0, half, start, size, ref)

    monkeypatch.setattr(native.Context, "set_grid", shifted)
    sc = paper_rig_variant({"trajectory__qdd_deg_s2": [0.0, 0.0, 0.0]}, duration=0.3, samples=16, file="test",
                           crosscheck=True)
    run = zmr.run_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g)
    assert run["callback"] == "python"
    _assert_series_kept(run, RIG["hold-0.3s"])
