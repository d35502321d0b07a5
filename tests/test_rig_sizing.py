"""rig size: unsuspended links, and what the measurement noise adds to the servos."""

import math
import subprocess
import sys

import numpy as np
import pytest

import zerog
from zerog.rig import BalanceBeam, Measurement, Rig, Servo, Suspension, simulate_rig
from zerog.rig.sizing import size_rig
from helpers import HANG_S

G = 9.81
ARM = zerog.paper_arm()
TRAJ = zerog.UniformAcceleration(q0=np.radians([-50.0, 40.0, -100.0]), qdd=np.radians([0.5, -0.5, 1.0]), duration=20.0)


def test_an_unsuspended_gravity_loaded_link_is_named():
    """Only link 3 on a cable: link 2 (arm 1, 3 kg at 0.5 m from joint 2) keeps its weight. θ2 runs from 40° through
    0° (horizontal) to −60°, so joint 2 carries up to m·g·0.5 m = 3·9.81·0.5 = 14.715 N·m from it, which no δ
    scales; the δ bound then comes from the joints the cable loads, not from joint 2."""
    rig = Rig((Suspension(2, BalanceBeam.matching(2.0, 2.0, unloading_error=-0.005)),))
    t = np.linspace(0, 20, 201)
    s = size_rig(ARM, rig, TRAJ, t, max_cable_angle_deg=0.1, g=G)
    hits = {(u.joint, u.link): u for u in s.unloaded}
    assert set(hits) == {(1, 1)}  # joint 2 from link 2 (0-based); the upright's weight loads no joint
    assert hits[(1, 1)].peak_torque == pytest.approx(3.0 * G * 0.5, rel=1e-4)
    assert s.unfixable_joints == (1,)
    msg = " ".join(s.messages(ARM))
    assert "joint 2 carries up to 14.7 N·m of gravity from link 2 (arm 1), which no cable holds" in msg
    assert "no unloading accuracy δ fixes that; suspend link 2" in msg
    assert s.limiting_joint == 2  # joint 3, the one the cable loads
    # with both arms suspended nothing is unloaded and the bound is the old one
    full = size_rig(ARM, Rig.paper(ARM), TRAJ, t, max_cable_angle_deg=0.1, g=G)
    assert full.unloaded == () and full.unfixable_joints == ()


def test_cli_rig_size_names_the_unloaded_link(tmp_path):
    from zerog.scenario.loading import builtin_path

    src = (builtin_path("paper-rig").read_text()
           .replace("[[rig.suspension]]\nlink = 2", "[[rig.suspension]]\nlink = 99", 1))
    # keep only the link 3 suspension: drop the first [[rig.suspension]] block
    head, rest = src.split("[[rig.suspension]]\nlink = 99", 1)
    rest = rest.split("[[rig.suspension]]", 1)[1]
    path = tmp_path / "one-cable.toml"
    path.write_text((head + "[[rig.suspension]]" + rest).replace("suspended_links = [2, 3]", "suspended_links = [3]"))
    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "rig", "size", str(path), "--max-cable-angle-deg", "0.1"],
                          capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stderr
    out = " ".join(proc.stdout.split())
    assert "joint 2 carries up to 14.7 N·m of gravity from link 2 (arm 1), which no cable holds" in out
    assert "no unloading accuracy δ fixes that" in out


def test_sizing_says_what_the_noise_adds_and_the_run_agrees():
    """Noise-free commands need tiny accelerations; a run with σ = 1e-4 rad at 50 Hz shows the servos
    answering command steps at every sample: the sized noise_accel (ω²·3√2·σ_cmd) is within a factor 2 of
    the run's peak, and the motion-only figure is far below it (the run and the sizing differ for that reason)."""
    meas = Measurement(rate_hz=50.0, noise_rad=1e-4, seed=3)
    servo = Servo(bandwidth_hz=3.0, damping=0.9)
    rig = Rig.paper(ARM, rotation=servo, linear=servo, measurement=meas)
    t = np.linspace(0, 2, 101)
    s = size_rig(ARM, rig, TRAJ, t, max_cable_angle_deg=0.5, g=G)
    run = simulate_rig(ARM, rig, TRAJ, t, g=G, rtol=1e-8, atol=1e-10)
    boom = float(np.max(np.abs(run.boom_acc)))
    need = s.servos[0]
    assert need.max_accel < 0.1 * boom  # the motion alone does not explain the run (measured: 5 %)
    assert 0.5 < need.noise_accel / boom < 2.0
    assert need.noise_accel == pytest.approx(servo.omega**2 * 3 * math.sqrt(2) * 1e-4, rel=1e-6)
