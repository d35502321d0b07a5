"""Every command leaves through one output module (zerog.report.outdir): issue #21, Deliver 1.

The issue's cases: `zerog analyse d/ground_torques.csv --out d` replaced the measured log with its output
table, and `zerog study S --out v` replaced a user's results.csv; both exited 0. Here each command (analyse,
excite, study, export) refuses, before computing anything, a folder where a file zerog did not write matches
one of its outputs (exit status 2), and leaves the file byte for byte; a file zerog wrote (in its manifest) is
replaced as before.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from zerog.cli import app
from zerog.errors import OutputError
from zerog.report.outdir import MANIFEST

runner = CliRunner()

MEASURED = b"t_s,q1_rad\n0.0,0.1\n# the only copy of Tuesday's test\n"


def test_analyse_refuses_to_replace_the_measured_log_it_reads(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    log = d / "ground_torques.csv"
    log.write_bytes(MEASURED)
    r = runner.invoke(app, ["analyse", str(log), "--scenario", "paper-rig", "--out", str(d)])
    assert r.exit_code == 2, r.output
    assert "ground_torques.csv, which this run would replace" in r.stderr, r.stderr
    assert log.read_bytes() == MEASURED
    assert sorted(p.name for p in d.iterdir()) == ["ground_torques.csv"]  # nothing read, nothing written


def test_excite_refuses_a_users_trajectory_before_designing(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "trajectory.csv").write_bytes(MEASURED)
    r = runner.invoke(app, ["excite", "--scenario", "paper-rig", "--out", str(out), "--harmonics", "1",
                            "--starts", "1"])
    assert r.exit_code == 2, r.output
    assert "trajectory.csv, which this run would replace" in r.stderr, r.stderr
    assert (out / "trajectory.csv").read_bytes() == MEASURED and sorted(p.name for p in out.iterdir()) == [
        "trajectory.csv"]


STUDY = '''
base = "paper-rig"
objectives = ["peak_error_Nm"]
[set]
"trajectory.duration" = 0.3
"trajectory.samples" = 16
[plan]
type = "random"
samples = 2
seed = 1
[[parameter]]
name = "delta"
keys = ["rig.suspension[1].unloading_error"]
distribution = { type = "uniform", low = -0.01, high = 0.0 }
'''


def test_study_refuses_a_users_results_csv_before_any_cluster(tmp_path):
    from zerog.study import run

    s = tmp_path / "s.toml"
    s.write_text(STUDY)
    v = tmp_path / "v"
    v.mkdir()
    (v / "results.csv").write_bytes(MEASURED)
    with pytest.raises(OutputError, match="results.csv, which this run would replace"):
        run(s, v, workers=1, analyse=False)
    assert (v / "results.csv").read_bytes() == MEASURED and sorted(p.name for p in v.iterdir()) == ["results.csv"]
    r = runner.invoke(app, ["study", str(s), "--out", str(v), "--workers", "1"])
    assert r.exit_code == 2 and "results.csv" in r.stderr, r.output
    assert (v / "results.csv").read_bytes() == MEASURED


def test_export_refuses_a_users_file_and_replaces_its_own(tmp_path):
    mine = tmp_path / "paper.urdf"
    mine.write_bytes(b"<robot name='hand-edited'/>")
    r = runner.invoke(app, ["export", "paper", "--out", str(mine)])
    assert r.exit_code == 2 and "paper.urdf, which this run would replace" in r.stderr, r.output
    assert mine.read_bytes() == b"<robot name='hand-edited'/>"
    ours = tmp_path / "ours.urdf"
    for _ in range(2):  # the second time the file is zerog's own (in the manifest): replaced
        r = runner.invoke(app, ["export", "paper", "--out", str(ours)])
        assert r.exit_code == 0, r.output
    assert ours.read_text().startswith("<robot")
    assert set(json.loads((tmp_path / MANIFEST).read_text())["files"]) == {"ours.urdf"}
