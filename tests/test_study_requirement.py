"""Two routes to one number: the unloading accuracy |δ| a δ-only study derives (grid, then
bisection with extra runs) and the one `zerog rig size` computes from the rig's residual-gravity
formula (|δ| ≤ min_j f·peak|τ_orbit,j| / max|τ_hold,j|, zerog.rig.sizing) for the same motion
and fraction f = 1 %. The study measures the residual-gravity part of the coupled run's budget;
sizing never runs the rig."""

import json

import numpy as np

from zerog.rig.sizing import size_rig
from zerog.scenario import builtin_path, load


def test_delta_requirement_matches_rig_size(tmp_path):
    from zerog.study import run

    text = builtin_path("paper-rig").read_text(encoding="utf-8")
    text = text.replace("duration = 20.0", "duration = 2.0").replace("samples = 2001", "samples = 201")
    (tmp_path / "motion.toml").write_text(text)
    (tmp_path / "s.toml").write_text('''
base = "motion.toml"
objectives = ["residual_gravity_peak_fraction", "peak_error_fraction"]
requirements = ["residual_gravity_peak_fraction <= 0.01"]
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error", "rig.suspension[2].unloading_error"]
range = { from = -4e-5, to = 0.0, n = 5 }
[analysis]
tolerance = 1e-10
''')
    run(tmp_path / "s.toml", tmp_path / "out", workers=1)
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    req = summ["requirement"]["parameters"]["delta"]
    sc = load(tmp_path / "motion.toml")
    sizing = size_rig(sc.arm, sc.rig, sc.trajectory, sc.t, max_cable_angle_deg=1.0, torque_fraction=0.01,
                      g=sc.field.g)
    # the grid's interpolation (the residual is linear in δ) and the bisection, against sizing
    assert req["admissible"] == "at or above the threshold"
    assert np.isclose(-req["threshold"], sizing.max_abs_delta, rtol=1e-4), (req, sizing.max_abs_delta)
    assert np.isclose(-req["threshold_bisection"], sizing.max_abs_delta, rtol=1e-4)
    bis = summ["requirement"]["bisection"][0]
    assert abs(bis["bracket"][1] - bis["bracket"][0]) <= 1e-10 and bis["rounds"] > 5
    print(f"|δ| study grid {-req['threshold']:.6e}, bisection {-req['threshold_bisection']:.6e}, "
          f"rig size {sizing.max_abs_delta:.6e}")
    assert any(k for k in summ if "requirement" in k)
