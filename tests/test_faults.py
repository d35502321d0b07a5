"""Numerical faults are caught with their own documented error, and results are never half-written.

- a massless distal chain: SingularMassMatrixError, from the API, the scenario loader and the CLI;
- an integration that blows up: IntegrationError keeping the partial result (time and state reached);
- IK targets out of reach: UnreachableError;
- NaN or inf in any input: the input's own error type;
- `zerog run` killed with SIGTERM (or Ctrl-C) before or while writing: earlier outputs byte-identical
  or replaced whole, no partial files, exit status 143 (130), a message saying what was not finished;
- a forward check that fails keeps the torques, writes the partial run and exits 1;
- every documented error type derives from ZerogError and is listed in the README.
"""

from __future__ import annotations

import csv
import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import zerog
from zerog import errors
from zerog.cli import app
from zerog.errors import (
    ArmError,
    JointLimitError,
    OutputError,
    ScenarioError,
    SingularMassMatrixError,
    TrajectoryError,
    UnreachableError,
    ZerogError,
)
from zerog.fields import FieldError
from zerog.scenario import load
from zerog.simulate import IntegrationError, OpenLoop, forward
from helpers import HANG_S

HERE = Path(__file__).parent
PNG_END = b"IEND\xaeB`\x82"

# ---------------------------------------------------------------------------
# singular mass matrix
# ---------------------------------------------------------------------------


def test_massless_distal_chain_api():
    """Joint 3 of the paper arm moves nothing once the second arm is massless: M(q) is singular."""
    arm = zerog.paper_arm(m3=0.0)
    q = np.radians([10.0, 20.0, 30.0])
    with pytest.raises(SingularMassMatrixError, match="singular"):
        zerog.forward_dynamics(arm, zerog.Orbit(), q, np.zeros(3), np.zeros(3))
    with pytest.raises(SingularMassMatrixError):
        forward(arm, zerog.Orbit(), q, np.zeros(3), (0.0, 1.0), OpenLoop(lambda t: np.zeros(3)))
    # the inverse problem is still fine: torques do not need M⁻¹
    assert np.all(np.isfinite(zerog.inverse_dynamics(arm, zerog.Ground(), q, np.ones(3), np.ones(3))))


def test_massless_distal_chain_stops_zerog_run_before_writing():
    """(The loader's message, file, line and key are pinned by the corpus in test_validation.py.)"""
    path = HERE / "bad_scenarios" / "massless_distal.toml"
    with pytest.raises(SingularMassMatrixError) as info:
        load(path)
    err = info.value
    assert isinstance(err, errors.DynamicsError) and isinstance(err, ZerogError)
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(HERE / "never-written")])
    assert res.exit_code == 2 and res.stderr == f"error: {err}\n"
    assert not (HERE / "never-written").exists()


# ---------------------------------------------------------------------------
# integration blow-up
# ---------------------------------------------------------------------------


def test_blow_up_raises_integration_error_with_the_partial_result():
    """One link turning about the vertical in orbit under τ = 10⁶·t N·m: I = m·(a/2)² = 0.0625 kg·m²,
    so q̇ = 8·10⁶·t² rad/s passes the 10⁶ rad/s blow-up bound at t = √(1/8) = 0.353553 s."""
    arm = zerog.Arm([zerog.Link(a=0.5, mass=1.0, com=(-0.25, 0.0, 0.0))])
    with pytest.raises(IntegrationError) as info:
        forward(arm, zerog.Orbit(), [0.0], [0.0], (0.0, 1.0), OpenLoop(lambda t: np.array([1e6 * t])))
    err = info.value
    assert isinstance(err, errors.DynamicsError) and isinstance(err, ZerogError)
    assert str(err).startswith("the state blew up at t = 0.353553 s")
    p = err.partial
    assert p is not None and p.status == "failed" and not p.completed and p.message == str(err)
    assert p.t[-1] == pytest.approx(math.sqrt(1 / 8), rel=1e-9)
    assert p.qd[-1, 0] == pytest.approx(1e6, rel=1e-9)
    assert np.all(np.isfinite(p.q)) and np.all(np.diff(p.t) > 0)


# ---------------------------------------------------------------------------
# IK out of reach
# ---------------------------------------------------------------------------


def test_ik_target_out_of_reach():
    arm = zerog.paper_arm()
    with pytest.raises(UnreachableError) as info:
        zerog.paper_ik(arm, [10.0, 0.0, 0.0])
    assert isinstance(info.value, errors.IKError) and info.value.distance > 8.0
    T = np.eye(4)
    T[:3, 3] = (5.0, 0.0, 0.0)
    with pytest.raises(UnreachableError) as info:
        zerog.ik(zerog.puma560(), T)
    assert info.value.distance > 3.0


# ---------------------------------------------------------------------------
# NaN and inf in inputs
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_refused(bad):
    for build, cls in [
        (lambda: zerog.Link(a=bad), ArmError),
        (lambda: zerog.Link(mass=bad), ArmError),
        (lambda: zerog.Link(mass=1.0, com=(0.0, bad, 0.0)), ArmError),
        (lambda: zerog.Link(mass=1.0, inertia=(1.0, 1.0, bad)), ArmError),
        (lambda: zerog.Ground(g=bad), FieldError),
        (lambda: zerog.Offload(added_mass=(0.0, bad), unloading_error=0.0), FieldError),
        (lambda: zerog.Offload(added_mass=(0.0, 1.0), unloading_error=bad), FieldError),
        (lambda: zerog.UniformAcceleration([0.0, bad], [0.0, 0.0], duration=1.0), TrajectoryError),
        (lambda: zerog.UniformAcceleration([0.0, 0.0], [0.0, 0.0], duration=bad), TrajectoryError),
        (lambda: zerog.Quintic([0.0, bad], [[0.0], [1.0]]), TrajectoryError),
    ]:
        with pytest.raises(cls):
            build()
    if math.isnan(bad):
        with pytest.raises(ArmError):
            zerog.Link(limits=(bad, 1.0))


def test_documented_errors_derive_from_zerog_error_and_are_in_the_readme():
    from zerog.crosscheck.mujoco import CrosscheckError
    from zerog.export import ExportError

    readme = (HERE.parent / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Errors"):]
    documented = [getattr(errors, n) for n in errors.__all__ if isinstance(getattr(errors, n), type)
                  and issubclass(getattr(errors, n), Exception) and not issubclass(getattr(errors, n), Warning)]
    documented += [FieldError, IntegrationError, CrosscheckError, ExportError]
    for cls in documented:
        assert issubclass(cls, ZerogError), cls
        assert re.search(rf"`(zerog\.)?{cls.__name__}`", section), cls.__name__
        assert cls.__doc__ and cls.__doc__.strip(), cls.__name__
    assert issubclass(OutputError, OSError) and issubclass(ScenarioError, ValueError)
    assert issubclass(JointLimitError, ValueError) and issubclass(SingularMassMatrixError, ArithmeticError)


# ---------------------------------------------------------------------------
# interrupted runs
# ---------------------------------------------------------------------------

SMALL = """\
name = "small"
[arm]
catalogue = "paper"
[field]
type = "offload"
unloading_error = {delta}
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 2.0
samples = 201
[run]
crosscheck = false
"""

#: Runs `zerog run ...` with a pause at a chosen point: after the compute has begun ("compute") or
#: after the second output file is in place ("write"); it writes the marker file when it gets there.
DRIVER = r"""
import sys, time, pathlib
marker, where = pathlib.Path(sys.argv[1]), sys.argv[2]
def pause():  # stands for work in progress: Python code that checks for signals between short steps (one long
    for _ in range(1200):  # sleep may miss a signal the kernel hands to another thread, e.g. rich's status thread)
        time.sleep(0.1)
import zerog.job as job
import zerog.report.files as files
if where == "compute":
    real = job.forward
    def paused(*a, **k):
        marker.write_text("computing")
        pause()
        return real(*a, **k)
    job.forward = paused
elif where == "write":
    real = files.write_bytes
    count = [0]
    def paused(path, data):
        out = real(path, data)
        count[0] += 1
        if count[0] == 2:
            marker.write_text("writing")
            pause()
        return out
    files.write_bytes = paused
    import zerog.report.outdir as outdir  # the staging writer holds its own reference to write_bytes
    outdir.write_bytes = paused
elif where == "fail-forward":
    from zerog.simulate import IntegrationError
    real = job.forward
    def failing(arm, field, q0, qd0, t_span, control, **kw):
        half = 0.5 * (t_span[0] + t_span[1])
        kw["t_eval"] = kw["t_eval"][kw["t_eval"] <= half]
        res = real(arm, field, q0, qd0, (t_span[0], half), control, **kw)
        raise IntegrationError(f"the state blew up at t = {res.t[-1]:.6g} s (injected by the test)", partial=res)
    job.forward = failing
from zerog.cli import app
sys.argv = ["zerog"] + sys.argv[3:]
app()
"""


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _zerog(args, cwd, where="none", marker=None, timeout=HANG_S):
    driver = Path(cwd) / "driver.py"
    driver.write_text(DRIVER)
    # SIGINT as at a terminal: a shell that starts the suite in the background passes SIGINT on ignored,
    # and Python then keeps it ignored (no KeyboardInterrupt), which is not the Ctrl-C this test sends.
    return subprocess.Popen([sys.executable, str(driver), str(marker or Path(cwd) / "marker"), where, *args],
                            cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _interrupt(args, cwd, where, sig, marker):
    proc = _zerog(args, cwd, where, marker)
    deadline = time.monotonic() + HANG_S
    while not marker.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never reached the pause"
        time.sleep(0.02)
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()  # the PID this test started, so that it holds no lock for the next test
        proc.communicate()
        raise
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An earlier run (δ = -0.5 %) in out/, and a complete run of the new scenario (δ = -5 %) elsewhere."""
    cwd = tmp_path_factory.mktemp("interrupt")
    (cwd / "old.toml").write_text(SMALL.format(delta=-0.005))
    (cwd / "new.toml").write_text(SMALL.format(delta=-0.05))
    for scen, folder in (("old.toml", "out"), ("new.toml", "reference")):
        proc = _zerog(["run", scen, "--out", folder], cwd)
        out, err = proc.communicate(timeout=HANG_S)
        assert proc.returncode == 0, out + err
    return cwd, _snapshot(cwd / "out"), _snapshot(cwd / "reference")


def _no_partial_files(folder: Path):
    """No temporary file in the folder (zerog's manifest aside), and no staging folder or lock left beside it."""
    inside = [p.name for p in folder.iterdir()
              if (p.name.endswith(".part") or p.name.startswith(".")) and p.name != ".zerog-manifest.json"]
    beside = [p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.zerog-")]
    return not inside and not beside


def test_sigterm_while_computing_leaves_everything_as_it_was(runs):
    cwd, old, _ = runs
    code, out, err = _interrupt(["run", "new.toml", "--out", "out"], cwd, "compute", signal.SIGTERM, cwd / "m1")
    assert code == 143, out + err
    assert re.fullmatch(r"interrupted by SIGTERM during [^:\n]+: nothing was written; out/ is as it was\.\n", err), err
    assert _snapshot(cwd / "out") == old  # byte-identical
    assert _no_partial_files(cwd / "out")


def test_ctrl_c_while_computing_exits_130(runs):
    cwd, old, _ = runs
    code, out, err = _interrupt(["run", "new.toml", "--out", "out"], cwd, "compute", signal.SIGINT, cwd / "m2")
    assert code == 130, out + err
    assert err.startswith("interrupted by Ctrl-C (SIGINT) during ") and "Traceback" not in err
    assert _snapshot(cwd / "out") == old


def test_sigterm_while_writing_leaves_the_earlier_run_whole_and_says_so(runs):
    """Killed after two of the four files were written (into the staging folder): the folder is still the
    earlier complete run, byte for byte, never a mix of two runs (issue #10 item 3); no staging folder,
    lock or temporary file is left."""
    cwd, old, reference = runs
    code, out, err = _interrupt(["run", "new.toml", "--out", "out"], cwd, "write", signal.SIGTERM, cwd / "m3")
    assert code == 143, out + err
    assert err == "interrupted by SIGTERM while writing to out/: nothing of this run was put in place; out/ is as it was.\n"
    now = _snapshot(cwd / "out")
    assert _no_partial_files(cwd / "out") and now == old
    assert reference["timeseries.csv"] != old["timeseries.csv"]  # the two runs differ: a mix would show
    assert reference["ground_test_vs_orbit.png"].endswith(PNG_END)


def test_a_failed_forward_check_keeps_the_torques_and_the_partial_run(tmp_path):
    (tmp_path / "s.toml").write_text(SMALL.format(delta=-0.005))
    proc = _zerog(["run", "s.toml", "--out", "out"], tmp_path, "fail-forward")
    out, err = proc.communicate(timeout=HANG_S)
    assert proc.returncode == 1, out + err
    lines = err.splitlines()
    assert lines[0] == ("error: the forward check under the model torques failed: the state blew up at t = 1 s "
                        "(injected by the test)")
    assert re.fullmatch(r"last state reached: t = 1 s, q = \(-49\.\d+°, 39\.\d+°, -99\.\d+°\), q̇ = \(.+\); the "
                        r"partial forward run is in out/forward_partial\.csv, the torques above are complete", lines[1])
    assert len(lines) == 2 and "wrote 5 files to out/" in out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "model_forward" not in summary and len(summary["offload"]["peak_torque_Nm"]) == 3
    with open(tmp_path / "out" / "forward_partial.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["t_s", "q1_rad", "q2_rad", "q3_rad"] and float(rows[-1][0]) == 1.0 and len(rows) == 102


def test_nan_joint_values_and_nan_torques_are_caught():
    """NaN into the API raises NonFiniteError naming where; a controller returning NaN ends the
    forward run with IntegrationError keeping the samples before it."""
    import numpy as np

    import zerog
    from zerog.simulate import OpenLoop, forward

    arm = zerog.paper_arm()
    q = np.zeros((4, 3))
    q[2, 1] = np.nan
    with pytest.raises(zerog.NonFiniteError, match=r"q holds nan at index \(2, 1\); expected finite joint values"):
        zerog.inverse_dynamics(arm, zerog.Orbit(), q, 0 * q, 0 * q)
    ctrl = OpenLoop(lambda t: np.array([0.0, 0.1, 0.0]) if t < 0.5 else np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(zerog.IntegrationError, match=r"NaN or inf torques .* at t = 0\.5") as info:
        forward(arm, zerog.Orbit(), np.zeros(3), np.zeros(3), (0.0, 1.0), ctrl, t_eval=np.linspace(0, 1, 11))
    part = info.value.partial
    assert part is not None and part.t[-1] < 0.5 and part.status == "failed"


@pytest.mark.parametrize("method", ["auto", "rnea", "lagrange"])
def test_nan_or_inf_in_any_input_is_named_by_every_method(method):
    """Every path names the input and the index of its NaN or inf (the compiled kernels used to call a NaN
    q an overflow "from finite inputs"), also where τ does not depend on that input: joint 1's angle of the
    paper arm (its axis is vertical) and q̇ of a lone prismatic joint (τ = m·(q̈ + g) by hand)."""
    import numpy as np

    import zerog
    from zerog import Arm, Link

    paper = zerog.paper_arm()
    slider = Arm([Link(a=0.0, alpha=0.0, d=0.0, theta=0.0, joint="prismatic", mass=2.0, com=(0.0, 0.0, 0.1),
                       inertia=((0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)), limits=(-1.0, 1.0))])
    cases = [(paper, "q", (2, 1), np.nan), (paper, "qd", (4000, 2), np.inf), (paper, "qdd", (9999, 0), -np.inf),
             (paper, "q", (5, 0), np.nan), (slider, "qd", (7, 0), np.nan), (slider, "qd", (9998, 0), np.inf)]
    for arm, name, idx, bad in cases:
        arrays = {k: np.zeros((10_000, arm.n)) for k in ("q", "qd", "qdd")}
        arrays[name][idx] = bad
        with pytest.raises(zerog.NonFiniteError,
                           match=rf"{name} holds {bad!r} at index \({idx[0]}, {idx[1]}\); expected finite joint values"):
            zerog.inverse_dynamics(arm, zerog.Ground(), arrays["q"], arrays["qd"], arrays["qdd"], method=method)
    tau = zerog.inverse_dynamics(slider, zerog.Ground(), [0.3], [5.0], [1.5], method=method)
    assert abs(tau[0] - 2.0 * (1.5 + 9.81)) < 1e-12  # the slider's axis is vertical: τ = m (q̈ + g)


def test_all_finite_fast_path_and_its_fallback():
    """The BLAS sum of squares decides only when it is finite: finite 1e200s overflow it and still pass;
    one NaN or inf anywhere fails, contiguous or not, small or large."""
    import numpy as np

    from zerog.kinematics import all_finite

    big = np.full((5000, 3), 1e200)
    assert all_finite(big) and all_finite(np.zeros((5000, 3))) and all_finite(np.ones(3))
    for bad in (np.nan, np.inf, -np.inf):
        for shape, idx in (((5000, 3), (4321, 2)), ((3,), (1,))):
            a = np.zeros(shape)
            a[idx] = bad
            assert not all_finite(a)
        a = big.copy()
        a[17, 0] = bad
        assert not all_finite(a) and not all_finite(a[:, ::2])  # a strided view takes the element-wise test


def test_every_error_and_warning_class_is_re_exported_from_zerog():
    """The README's promise (## Errors): every class of zerog.errors is importable from zerog itself."""
    import zerog

    missing = [n for n in errors.__all__ if isinstance(getattr(errors, n), type) and getattr(zerog, n, None)
               is not getattr(errors, n)]
    assert missing == []
    assert set(errors.__all__) - {"ZerogError"} <= set(zerog.__all__) | {"ZerogError"}
