"""`zerog run` end to end: the paper's experiment, its files, figures and acceptance figures."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import zerog
from zerog import job
from zerog.report import figures as F
from zerog.scenario import load, loads_text
from helpers import HANG_S, csv_module_text

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# paper_run: the session fixture of conftest.py (one `zerog run` of the default scenario, shared with test_tables)


def test_files_exist_and_parse(paper_run):
    out, stdout = paper_run
    names = sorted(p.name for p in out.iterdir())
    assert names == [".zerog-manifest.json", "fields.png", "ground_test_vs_orbit.png", "joint1_crosscheck.png", "joint2_crosscheck.png",
                     "joint3_crosscheck.png", "summary.json", "timeseries.csv"]
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == "t_s" and "tau2_offload_model_Nm" in header and "tau2_offload_mujoco_Nm" in header
    assert "tau3_orbit_model_Nm" in header and "tau1_ground_model_Nm" in header and "q1_rad" in header
    assert body.shape == (2001, len(header))
    assert body[0, 0] == 0.0 and body[-1, 0] == 20.0
    for name in names:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == PNG_MAGIC
    assert "wrote 7 files" in stdout


def test_summary_keys_and_acceptance(paper_run):
    """Issue 4's acceptance: model vs MuJoCo ≤ 1e-9 of each joint's peak torque (from the summary's absolute
    figures and peaks; its judged figure, of each joint's scale, is smaller still: the scale is never below
    the peak); the forward run under the model torques within 1e-8 rad of the motion over 20 s."""
    out, _ = paper_run
    s = json.loads((out / "summary.json").read_text())
    cc = s["crosscheck"]
    assert len(cc["max_rel_error"]) == 3 and max(cc["max_rel_error"]) <= 1e-9
    of_peak = np.array(cc["max_abs_error_Nm"]) / np.array(s["offload"]["peak_torque_Nm"])
    assert np.all(of_peak <= 1e-9) and np.all(np.array(cc["max_rel_error"]) <= of_peak)
    assert np.all(np.array(cc["scale_Nm"]) >= np.array(s["offload"]["peak_torque_Nm"]))
    assert len(cc["max_abs_error_Nm"]) == 3
    assert max(cc["forward_max_angle_error_rad"]) <= 1e-8
    for key in ("offload", "orbit", "ground"):
        assert len(s[key]["peak_torque_Nm"]) == 3 and len(s[key]["rms_torque_Nm"]) == 3
    assert len(s["ground_vs_orbit"]["max_abs_diff_Nm"]) == 3
    # joint 1 turns about the vertical: gravity has no say in it, 1 g equals orbit there
    assert s["ground"]["peak_torque_Nm"][0] == pytest.approx(s["orbit"]["peak_torque_Nm"][0], rel=1e-12)


def test_csv_torques_match_an_independent_evaluation(paper_run):
    """The CSV holds the paper's motion, and torques an independent engine confirms: its orbit and 1 g
    columns against MuJoCo built here for those fields, its model column against MuJoCo for the compound
    field (the run's own MuJoCo column is compared too, but that is a check of the file: the same
    engine). That the parts add up to the model column is a check of the file's bookkeeping only."""
    from zerog.crosscheck import mujoco as zm

    out, _ = paper_run
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    h = rows[0]
    body = np.array(rows[1:], dtype=float)
    col = lambda name: body[:, h.index(name)]  # noqa: E731
    cols = lambda fmt: np.stack([col(fmt.format(j)) for j in (1, 2, 3)], -1)  # noqa: E731
    q, qd, qdd = cols("q{}_rad"), cols("qd{}_rad_s"), cols("qdd{}_rad_s2")
    # the paper's motion: (0.5, -0.5, 1) °/s² from rest
    assert np.allclose(qdd, np.radians([0.5, -0.5, 1.0]), rtol=0, atol=1e-15)
    assert np.allclose(q[-1] - q[0], np.radians([100.0, -100.0, 200.0]), atol=1e-12)
    arm = zerog.paper_arm()
    every = slice(None, None, 20)  # 101 of the 2001 samples: MuJoCo's loop is per sample
    for key, field in (("orbit", zerog.Orbit()), ("ground", zerog.Ground()), ("offload", zerog.Offload.paper(arm))):
        ref = zm.inverse(zm.build(arm, field), q[every], qd[every], qdd[every])
        got = cols(f"tau{{}}_{key}_model_Nm")[every]
        assert np.all(np.max(np.abs(got - ref), axis=0) <= 1e-10 * np.max(np.abs(ref), axis=0)), key
    model, mj = cols("tau{}_offload_model_Nm"), cols("tau{}_offload_mujoco_Nm")
    assert np.max(np.abs(model - mj)) < 1e-12
    parts = sum(cols(f"tau{{}}_offload_{p}_Nm") for p in ("inertial", "coriolis", "gravity", "external"))
    assert np.max(np.abs(parts - model)) < 1e-15


def test_run_timeseries_is_the_csv_writers_text(paper_run):
    """Re-serialising the run's own CSV numbers through the csv writer gives the file back byte for byte."""
    out, _ = paper_run
    data = (out / "timeseries.csv").read_bytes()
    rows = list(csv.reader(data.decode("utf-8").splitlines()))
    assert csv_module_text(rows[0], np.array(rows[1:], dtype=float)) == data


def test_figures_have_the_expected_axes():
    t = np.linspace(0, 1, 50)
    a = np.sin(t)[:, None] * np.ones((1, 3))
    fig = F.crosscheck_figure(t, a[:, 0], a[:, 0] + 1e-13, joint=0, name="upright", revolute=True,
                              field_label="compound force field")
    assert len(fig.axes) == 2
    assert fig.axes[0].get_ylabel() == "joint 1 torque [N·m]" and fig.axes[1].get_xlabel() == "time [s]"
    # the legend sits below the plots (a figure legend), off the data
    assert fig.axes[0].get_legend() is None
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["zerog model", "MuJoCo", "zerog − MuJoCo (lower axis)"]
    fig = F.ground_vs_orbit_figure(t, a, 0.5 * a, names=["a", "b", "c"], revolute=[True, True, False], test_label="test")
    # two axes per joint: the torques, and below them ground test − orbit (0.5·a here) alone on its own axis
    assert len(fig.axes) == 6 and fig.axes[4].get_ylabel() == "joint 3 [N]"
    for j in range(3):
        lines = [ln for ln in fig.axes[2 * j + 1].get_lines() if ln.get_label() == "ground test − orbit (lower axis)"]
        assert len(lines) == 1 and np.allclose(lines[0].get_ydata(), 0.5 * a[:, j])
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    assert F.png_bytes(fig)[:8] == PNG_MAGIC
    # fields: plain 1 g in its own panel (right column), never on the ground test's and orbit's axis
    fig = F.fields_figure(t, {"test": a, "orbit (0 g)": 0.5 * a, "plain 1 g": 40 * a}, names=["a", "b", "c"],
                          revolute=[True, True, True])
    assert len(fig.axes) == 6
    for j in range(3):
        left = {ln.get_label() for ln in fig.axes[2 * j].get_lines()}
        right = {ln.get_label() for ln in fig.axes[2 * j + 1].get_lines()}
        assert left == {"test", "orbit (0 g)"} and right == {"plain 1 g (right panels)"}


PUMA_SCENARIO = """
name = "puma-quintic"
description = "PUMA 560 in plain 1 g along a quintic through three postures"
[arm]
catalogue = "puma560-consistent"
[field]
type = "ground"
[trajectory]
type = "quintic"
times = [0.0, 1.5, 3.0]
waypoints_deg = [[0, 10, -20, 0, 10, 0], [30, 40, -60, 20, 30, 10], [60, 20, -40, -10, 0, 20]]
samples = 301
[run]
compare = ["orbit"]
"""


def test_a_different_arm_field_and_trajectory_runs(tmp_path):
    sc = loads_text(PUMA_SCENARIO, file="puma.toml")
    jr = job.compute(sc, forward_check=False)
    files = job.write(jr, tmp_path / "puma")
    s = json.loads((tmp_path / "puma" / "summary.json").read_text())
    assert s["scenario"]["field"] == "ground" and len(s["ground"]["peak_torque_Nm"]) == 6
    assert max(s["crosscheck"]["max_rel_error"]) <= 1e-9
    assert len([f for f in files if f.suffix == ".png"]) == 6 + 2
    # the quintic passes through its middle waypoint at t = 1.5 s
    k = int(np.argmin(np.abs(jr.test.t - 1.5)))
    assert np.allclose(jr.test.q[k], np.radians([30, 40, -60, 20, 30, 10]), atol=1e-12)


def test_builtin_scenario_loads_from_anywhere():
    sc = load("paper")
    assert sc.source == "builtin:paper" and sc.arm.n == 3 and sc.t[-1] == 20.0
    assert isinstance(sc.field, zerog.Offload) and sc.field.suspended == (1, 2)
    assert sc.field.added_mass == (0.0, 3.0, 2.0) and sc.field.unloading_error == -0.005


def test_cli_error_exit_status(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm]\ncatalogue = 'paper'\n[field]\ntype = 'vacuum'\n")
    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "run", str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 2
    assert 'field.type = "vacuum": expected one of' in proc.stderr and "Traceback" not in proc.stdout + proc.stderr
    assert not (tmp_path / "o").exists()


def test_cli_export_round_trip(tmp_path):
    """`zerog export ur5 --format urdf` writes a file that MuJoCo loads with the UR5's six joints."""
    import mujoco

    target = tmp_path / "ur5.urdf"
    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "export", "ur5", "--format", "urdf", "--out", str(target)],
                          capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    model = mujoco.MjModel.from_xml_string(target.read_text())
    assert model.njnt == 6


def test_help_imports_nothing_heavy():
    """DESIGN: `zerog --help` must not import sympy, MuJoCo or numba (nor scipy, matplotlib)."""
    code = ("import sys, runpy; sys.argv = ['zerog', '--help']\n"
            "try:\n    runpy.run_module('zerog.cli', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numba', 'sympy', 'mujoco', 'scipy', 'matplotlib') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_paper_crosscheck_figures_as_before(paper_run):
    """The MuJoCo checks give the figures they gave before issue 22's speed-ups, within 1e-12: MuJoCo's torques
    in timeseries.csv (repr precision) every 100th sample, within 1e-12 of each joint's peak, and the cross-check's
    figures in summary.json (relative errors and angle errors within 1e-12 absolute, N·m errors within 1e-12 of
    the torque scale). Reference: tests/mujoco_paper_before.json, recorded from main (commit 91103af) before the
    changes by zerog.job.compute(load("paper")). The rig's are in tests/test_mujoco_figures_kept.py."""
    from pathlib import Path

    recorded = json.loads((Path(__file__).parent / "mujoco_paper_before.json").read_text(encoding="utf-8"))
    rel = 1e-12
    out, _ = paper_run
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))["crosscheck"]
    before = recorded["crosscheck"]
    for k in ("max_rel_error", "forward_max_angle_error_rad"):
        assert np.max(np.abs(np.subtract(s[k], before[k]))) <= rel, k
    scale = np.asarray(before["scale_Nm"])
    assert np.max(np.abs(np.subtract(s["max_abs_error_Nm"], before["max_abs_error_Nm"])) / scale) <= rel
    with (out / "timeseries.csv").open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    cols = [i for i, h in enumerate(rows[0]) if "_mujoco_" in h]
    tau = np.array([[float(r[i]) for i in cols] for r in rows[1:]])[::recorded["every"]]
    ref = np.asarray(recorded["mujoco_tau"])
    assert tau.shape == ref.shape
    assert np.all(np.max(np.abs(tau - ref), axis=0) <= rel * np.max(np.abs(ref), axis=0))
