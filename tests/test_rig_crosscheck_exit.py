"""A rig run whose MuJoCo cross-check misses its stated tolerance is a failure: the table flags it and the
exit status says so (3, the CLI's "not confirmed"; TEAM.md: "output flags it and the exit status says so"), with
every file still written. End to end, from a real rig run and its real MuJoCo run (zerog.checks is unit-tested on
hand-made summaries in test_output.py)."""

import json

from typer.testing import CliRunner

from zerog.cli import app
from zerog.crosscheck import mujoco_rig
from zerog.scenario.loading import builtin_path


def _short_rig(tmp_path):
    src = builtin_path("paper-rig").read_text()
    assert "duration = 20.0" in src and "samples = 2001" in src
    path = tmp_path / "short-rig.toml"
    path.write_text(src.replace("duration = 20.0", "duration = 0.5").replace("samples = 2001", "samples = 6"))
    return path


def test_rig_crosscheck_beyond_tolerance_exits_3(tmp_path, monkeypatch):
    """The short paper-rig run agrees with MuJoCo to ~1e-7 of peak (mujoco_rig's docstring); with the stated
    tolerances set to 0 that agreement is beyond them, so the run must say so and exit 3."""
    monkeypatch.setitem(mujoco_rig.TOLERANCES, "torque_rel", 0.0)
    monkeypatch.setitem(mujoco_rig.TOLERANCES, "cable_angle_rad", 0.0)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(_short_rig(tmp_path)), "--out", str(out)])
    text = " ".join(res.output.split())
    assert res.exit_code == 3, text
    assert "BEYOND TOLERANCE" in text and "cross-check failed" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["crosscheck"]["passed"] is False
    assert max(s["crosscheck"]["max_torque_rel_diff"]) > 0.0

