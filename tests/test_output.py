"""Output safety: nothing lost, never a mix of two runs, nothing written where the user did not ask.

Regression tests for issue #10 items 1–3 (data loss), 10 (a cross-check
beyond its tolerance is a failure), 11 (no tracebacks) and the command-line
parts of 12. Every test works inside its own tmp_path; the only process one
starts is its own, stopped by its own PID.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from zerog.cli import app
from zerog.errors import MujocoWarning, OutputError
from zerog.report import outdir
from zerog.report.files import write_bytes
from helpers import HANG_S

runner = CliRunner()

SMALL = """\
name = "small"
description = "{description}"
[arm]
catalogue = "paper"
[field]
type = "offload"
unloading_error = -0.005
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 1.0
samples = 21
[run]
crosscheck = false
{run}
"""


def scenario(folder: Path, run: str = "", description: str = "small", name: str = "s.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(SMALL.format(run=run, description=description), encoding="utf-8")
    return path


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# ---------------------------------------------------------------------------
# item 1: only regular files are replaced; links are refused
# ---------------------------------------------------------------------------


def test_export_refuses_a_fifo_a_symlink_and_a_folder(tmp_path):
    """The issue's case: `zerog export paper --out X` replaced a device or FIFO with a regular file."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    res = runner.invoke(app, ["export", "paper", "--out", str(fifo)])
    assert res.exit_code == 2 and "exists and is a FIFO (named pipe)" in res.stderr
    assert fifo.is_fifo()
    target = tmp_path / "real.urdf"
    target.write_text("mine")
    link = tmp_path / "link.urdf"
    link.symlink_to(target)
    res = runner.invoke(app, ["export", "paper", "--out", str(link)])
    assert res.exit_code == 2 and "is a symbolic link" in res.stderr
    assert link.is_symlink() and target.read_text() == "mine"
    dev_link = tmp_path / "null-link"  # a link to the null device: refused as a link, the device never touched
    dev_link.symlink_to(os.devnull)
    assert runner.invoke(app, ["export", "paper", "--out", str(dev_link)]).exit_code == 2
    res = runner.invoke(app, ["export", "paper", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "is a folder; expected a file name" in res.stderr
    ok = runner.invoke(app, ["export", "paper", "--out", str(tmp_path / "paper.urdf")])
    assert ok.exit_code == 0 and (tmp_path / "paper.urdf").read_text().startswith("<robot")


def test_every_writer_refuses_non_regular_targets(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="exists and is a FIFO"):
        write_bytes(fifo, b"x")
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="exists and is a folder"):
        write_bytes(tmp_path / "d", b"x")
    # inside a run folder: a link planted where an output goes is foreign, refused, left alone
    out = tmp_path / "out"
    outdir.write_run(out, [("a.csv", b"1")])
    (out / "a.csv").unlink()
    (out / "a.csv").symlink_to(tmp_path / "elsewhere.csv")
    with pytest.raises(OutputError, match="a.csv, which this run would replace"):
        outdir.write_run(out, [("a.csv", b"2")])
    assert (out / "a.csv").is_symlink() and not (tmp_path / "elsewhere.csv").exists()


# ---------------------------------------------------------------------------
# item 2: run.out outside the scenario's folder; foreign files
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("out", ['"../elsewhere"', '"{abs}"', '"~/home-out"'])
def test_run_out_outside_the_scenario_folder_needs_the_command_line(tmp_path, monkeypatch, out):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    target = tmp_path / "abs-out"
    path = scenario(tmp_path / "scen", run="out = " + out.format(abs=target))
    for cmd in ("check", "run"):
        res = runner.invoke(app, [cmd, str(path)])
        assert res.exit_code == 2, res.output
        assert "outside the scenario's folder" in res.stderr and "--allow-outside" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scen"]  # nothing created anywhere
    assert runner.invoke(app, ["check", str(path), "--allow-outside"]).exit_code == 0
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "chosen")])  # the command line says so
    assert res.exit_code == 0 and (tmp_path / "chosen" / "summary.json").is_file()


def test_inside_the_scenario_folder_is_fine(tmp_path):
    path = scenario(tmp_path, run='out = "results/one"')
    res = runner.invoke(app, ["run", str(path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "results" / "one" / "summary.json").is_file()


def test_a_file_zerog_did_not_write_is_never_overwritten_or_deleted(tmp_path):
    """The issue's case: a user's own summary.json, fields.png, forward_partial.csv in the output folder."""
    path = scenario(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("my own notes")
    (out / "forward_partial.csv").write_text("my data")
    res = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 2 and "zerog never overwrites a file it did not write" in res.stderr
    assert "holds summary.json, which this run would replace" in res.stderr
    assert snapshot(out) == {"forward_partial.csv": b"my data", "summary.json": b"my own notes"}
    (out / "summary.json").unlink()
    (out / "notes.txt").write_text("keep me")
    res = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "keep me" and (out / "forward_partial.csv").read_text() == "my data"
    listed = json.loads((out / outdir.MANIFEST).read_text())
    assert listed["complete"] is True and "notes.txt" not in listed["files"] and "summary.json" in listed["files"]
    # a zerog output the user edited since is theirs now: not overwritten either
    (out / "fields.png").write_bytes(b"edited by hand")
    res = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 2 and "fields.png" in res.stderr
    assert (out / "fields.png").read_bytes() == b"edited by hand"


# ---------------------------------------------------------------------------
# item 3: the folder is the old complete run or the new complete run
# ---------------------------------------------------------------------------


def test_a_new_run_swaps_in_whole_and_takes_the_stale_outputs_away(tmp_path):
    """A run into a folder of an earlier rig run left the rig figures behind."""
    out = tmp_path / "out"
    outdir.write_run(out, [("timeseries.csv", b"old"), ("budget_joint1.png", b"rig"), ("summary.json", b"{}")])
    before = os.stat(out).st_ino
    outdir.write_run(out, [("timeseries.csv", b"new"), ("summary.json", b"{1}")])
    assert snapshot(out).keys() == {outdir.MANIFEST, "timeseries.csv", "summary.json"}
    assert (out / "timeseries.csv").read_bytes() == b"new" and os.stat(out).st_ino != before  # swapped, not edited
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder, no lock left beside it


def test_interrupted_while_staging_leaves_the_earlier_run_byte_for_byte(tmp_path):
    out = tmp_path / "out"
    outdir.write_run(out, [("timeseries.csv", b"old"), ("summary.json", b"{}")])
    old = snapshot(out)

    def interrupt():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        outdir.write_run(out, [("timeseries.csv", b"new"), ("fields.png", interrupt), ("summary.json", b"{1}")])
    assert snapshot(out) == old and [p.name for p in tmp_path.iterdir()] == ["out"]


def test_interrupted_in_place_marks_no_complete_run_and_the_next_run_finishes(tmp_path):
    """Among foreign files the run is written in place; the manifest always lists zerog's own files."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep")

    def interrupt():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        outdir.write_run(out, [("timeseries.csv", b"new"), ("fields.png", interrupt)])
    manifest = json.loads((out / outdir.MANIFEST).read_text())
    assert manifest["complete"] is False and "timeseries.csv" in manifest["files"]
    outdir.write_run(out, [("timeseries.csv", b"newer"), ("fields.png", b"png")])  # timeseries.csv is ours: replaced
    assert (out / "timeseries.csv").read_bytes() == b"newer" and (out / "mine.txt").read_text() == "keep"
    assert json.loads((out / outdir.MANIFEST).read_text())["complete"] is True


def test_leftovers_of_a_killed_run_are_cleared_by_the_next(tmp_path):
    out = tmp_path / "out"
    outdir.write_run(out, [("a.csv", b"1")])
    stale = tmp_path / ".out.zerog-stage-abc123"
    stale.mkdir()
    (stale / "a.csv").write_bytes(b"half")
    outdir.write_run(out, [("a.csv", b"2")])
    assert not stale.exists() and (out / "a.csv").read_bytes() == b"2"


LOCK_HOLDER = textwrap.dedent("""
    import sys, time
    from zerog.report.outdir import output_lock
    with output_lock(sys.argv[1]):
        print("locked", flush=True)
        time.sleep(60)
""")


def test_a_second_writer_is_refused_while_the_first_writes(tmp_path):
    """Two `zerog run` into one folder at once both exited 0 and left it mixed."""
    path = scenario(tmp_path)
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        res = runner.invoke(app, ["run", str(path), "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert f"is being written by another zerog run (process {holder.pid})" in res.stderr
        assert not out.exists()
    finally:
        holder.send_signal(signal.SIGTERM)
        holder.wait(timeout=HANG_S)
    assert runner.invoke(app, ["run", str(path), "--out", str(out)]).exit_code == 0  # free again


# ---------------------------------------------------------------------------
# item 10: a cross-check beyond its tolerance is a failed check (exit 3)
# ---------------------------------------------------------------------------

HANGING = """\
name = "hanging"
[arm]
catalogue = "paper"
[field]
type = "ground"
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 10.0
samples = 101
[run]
compare = []
"""


def test_a_cross_check_beyond_its_tolerance_fails_the_run(tmp_path):
    """The arm hanging in 1 g, replayed open loop under its own torques, is unstable: MuJoCo's RK4 run (5 ms
    steps) drifts off the motion by far more than the stated 1e-3 rad within 10 s, so the torques are not
    confirmed. The run writes everything, flags it, and exits 3 — it used to print "stays within" and exit 0."""
    path = tmp_path / "hanging.toml"
    path.write_text(HANGING)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MujocoWarning)
        res = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 3, res.output
    assert "FAILED" in res.stdout and "cross-check failed: forward_mujoco_vs_motion" in res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["checks"]["passed"] is False and s["checks"]["failed"] == ["forward_mujoco_vs_motion"]
    item = next(c for c in s["checks"]["items"] if c["name"] == "forward_mujoco_vs_motion")
    assert item["value"] == max(s["crosscheck"]["forward_max_angle_error_rad"]) > 10 * item["tolerance"]
    assert next(c for c in s["checks"]["items"] if c["name"] == "inverse_vs_mujoco")["passed"]
    assert (out / "timeseries.csv").is_file()


# ---------------------------------------------------------------------------
# items 11 and 12: no tracebacks, no surprises
# ---------------------------------------------------------------------------


def test_long_path_components_give_a_message_not_a_traceback(tmp_path):
    long = "a" * 300
    path = scenario(tmp_path)
    for args in (["run", str(path), "--out", str(tmp_path / long)], ["run", str(path), "--out", str(tmp_path / long / "x")],
                 ["export", "paper", "--out", str(tmp_path / long)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, res.output
        assert "300 bytes long; file systems allow at most 255" in res.stderr and "Traceback" not in res.stderr
    path = scenario(tmp_path, run=f'out = "{long}"', name="long.toml")
    res = runner.invoke(app, ["check", str(path)])
    assert res.exit_code == 2 and "300 bytes long" in res.stderr


def test_empty_out_and_infinite_options_are_refused(tmp_path):
    path = scenario(tmp_path)
    res = runner.invoke(app, ["run", str(path), "--out", ""])
    assert res.exit_code == 2 and "--out '' is empty" in res.stderr and not (tmp_path / "zerog-out").exists()
    assert runner.invoke(app, ["export", "paper", "--out", ""]).exit_code == 2
    res = runner.invoke(app, ["rig", "size", "paper-rig", "--max-cable-angle-deg", "5", "--torque-fraction", "inf"])
    assert res.exit_code == 2 and "--torque-fraction = inf; expected a finite number > 0 and ≤ 1" in res.stderr


def test_escape_sequences_from_a_scenario_never_reach_the_terminal(tmp_path):
    path = scenario(tmp_path, description="\\u001b]0;owned\\u0007\\u001b[2J red")
    res = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0 and "\x1b" not in res.stdout and "\x07" not in res.stdout
    assert "small: \\x1b]0;owned\\x07\\x1b[2J red" in res.stdout


def test_mujoco_writes_no_log_file_into_the_current_folder(tmp_path, monkeypatch):
    """An unstable MuJoCo step used to append to MUJOCO_LOG.TXT in the current folder."""
    import mujoco

    import zerog.crosscheck  # noqa: F401 - installs the handler

    monkeypatch.chdir(tmp_path)
    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/><geom size="0.1" mass="1"/></body>'
                                       "</worldbody></mujoco>")
    d = mujoco.MjData(m)
    d.qvel[:] = 1e300
    with pytest.warns(MujocoWarning, match="The simulation is unstable"):
        mujoco.mj_step(m, d)
    assert list(tmp_path.iterdir()) == []


SIGINT_WHILE_IMPORTING = textwrap.dedent("""
    import builtins, os, signal, sys
    real = builtins.__import__
    def hook(name, *args, **kw):
        if name == "zerog.cli":  # the moment `zerog` imports the package: a Ctrl-C arrives
            os.kill(os.getpid(), signal.SIGINT)
        return real(name, *args, **kw)
    builtins.__import__ = hook
    sys.argv = ["zerog", "check", "paper"]
    import zerog_launch
    zerog_launch.main()
""")


def test_ctrl_c_while_starting_is_one_line_and_exit_130():
    from importlib.metadata import entry_points

    assert [e.value for e in entry_points(group="console_scripts") if e.name == "zerog"] == ["zerog_launch:main"]
    proc = subprocess.run([sys.executable, "-c", SIGINT_WHILE_IMPORTING], capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == "interrupted by Ctrl-C (SIGINT) while starting: nothing was done.\n" and proc.stdout == ""



def test_a_rig_run_is_judged_against_the_tolerances_its_cross_check_states():
    """The rig's MuJoCo cross-check states its own tolerances; a figure beyond one fails the run too."""
    import zerog.checks as checks
    from zerog.errors import CrosscheckFailure

    s = {"crosscheck": {"max_torque_rel_diff": [1e-7, 2e-5, 0.0], "max_cable_angle_diff_rad": [1e-9, float("nan")],
                        "tolerance": {"torque_rel": 1e-5, "cable_angle_rad": 1e-6}}}
    judged = {c.name: c for c in checks.verdicts(s)}
    assert set(judged) == {"rig_torque_vs_mujoco", "rig_cable_angle_vs_mujoco"}
    assert (judged["rig_torque_vs_mujoco"].joint, judged["rig_torque_vs_mujoco"].passed) == (2, False)
    assert (judged["rig_cable_angle_vs_mujoco"].joint, judged["rig_cable_angle_vs_mujoco"].passed) == (2, False)  # NaN
    with pytest.raises(CrosscheckFailure) as info:
        checks.confirm({"checks": {"items": [c.as_dict() for c in judged.values()]}})
    assert info.value.checks == ("rig_torque_vs_mujoco", "rig_cable_angle_vs_mujoco")
    assert "on cable 2" in str(info.value)


def test_a_folder_whose_parent_is_not_writable_is_locked_and_written_in_place(tmp_path, monkeypatch):
    """`--out ~` or `--out .` where the parent folder is not the user's: no staging or lock file beside it.
    (Simulated: the tests may run as root, whom permissions do not stop.)"""
    out = tmp_path / "out"
    outdir.write_run(out, [("a.csv", b"1"), ("b.csv", b"1")])
    monkeypatch.setattr(outdir, "_parent_writable", lambda real: False)
    seen = []
    monkeypatch.setattr(outdir, "_staged", lambda *a: seen.append("staged"))
    inode = os.stat(out).st_ino

    def spy():
        seen.append(sorted(p.name for p in tmp_path.iterdir()) + sorted(p.name for p in out.iterdir()))
        return b"2"

    outdir.write_run(out, [("a.csv", spy)])
    assert "staged" not in seen and os.stat(out).st_ino == inode
    assert seen == [["out", ".zerog-lock", outdir.MANIFEST, "a.csv", "b.csv"]]  # the lock inside while writing
    assert snapshot(out).keys() == {outdir.MANIFEST, "a.csv"} and (out / "a.csv").read_bytes() == b"2"
