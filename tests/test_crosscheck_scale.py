"""The scale of the cross-check against MuJoCo follows the physics (issue 19, item 1).

A torque made of parts that cancel (an arm held still with every link offloaded exactly: 42 N·m of weight
against 42 N·m of lift) is judged against the magnitudes it is made of, ``crosscheck.scale_Nm``
(zerog.compare.crosscheck_scale), not against its own peak of ~0 or a 1e-6 N·m floor. The references
here are MuJoCo's: its bodies' centres of mass and joint anchors for the scale of a hold, its torques
for the effect of a wrong mass.
"""

import dataclasses
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from zerog import job
from zerog.checks import TOLERANCES
from zerog.crosscheck import mujoco as zm
from zerog.scenario import from_data, loads_text
from zerog.scenario.loading import builtin_path

G = 9.81
TOL = TOLERANCES["inverse_vs_mujoco"]

#: (catalogue arm, [arm.parameters] lines, hold pose in degrees, 1-based suspended links or None for all)
ARMS = {
    "paper": ("paper", "", [-50.0, 40.0, -100.0], [2, 3]),  # the issue's case
    "puma560": ("puma560-consistent", "", [10.0, 30.0, -60.0, 20.0, 45.0, 10.0], None),
    "ur5": ("ur5", "", [10.0, -60.0, 60.0, -90.0, 90.0, 10.0], None),
    # 10⁴ times the paper arm's masses (tens of tonnes, 10⁵ N·m of weight): the rounding of that weight's
    # moment about the vertical joint 1 (1.3e-12 N·m measured) is beyond 1e-6 of a 1e-6 N·m floor
    "paper-heavy": ("paper", "[arm.parameters]\nm1 = 5e4\nm2 = 3e4\nm3 = 2e4\n", [-50.0, 40.0, -100.0], [2, 3]),
}

FIELDS = {
    "offloaded exactly": 'type = "offload"\ng = 9.81\nunloading_error = 0.0\nadded_mass = {zeros}\n{suspended}',
    "plain 1 g": 'type = "ground"\ng = 9.81',
    "orbit": 'type = "orbit"',
}


def _scenario(arm: str, field: str, q0, *, params: str = "", qdd=None, samples: int = 3, duration: float = 0.2):
    n = len(q0)
    return loads_text(f"""
name = "hold"
[arm]
catalogue = "{arm}"
{params}
[field]
{field}
[trajectory]
type = "uniform-acceleration"
q0_deg = {list(q0)}
qdd_deg_s2 = {list(qdd or [0.0] * n)}
duration = {duration}
samples = {samples}
[run]
crosscheck = true
compare = []
""", file="hold.toml")


def _hold_scale_by_mujoco(sc, suspended_all: bool, offloaded: bool, g: float) -> np.ndarray:
    """The scale of a hold from MuJoCo's own kinematics: the arm at rest has no inertial or Coriolis torque,
    so joint j's scale is the weight and lift it carries, each force times its distance from the joint:
    g·Σ_{k ≥ j} m_k·|c_k − a_j|·(1 + [link k offloaded]), c_k MuJoCo's centre of mass of body k (``xipos``),
    a_j its anchor of joint j (``xanchor``); with δ = 0 and no added mass the lift of link k is m_k·g at c_k."""
    import mujoco

    arm = sc.arm
    mj = zm.build(arm, sc.field)
    d = mujoco.MjData(mj.model)
    d.qpos[:] = sc.trajectory(sc.t[0])[0]
    mujoco.mj_kinematics(mj.model, d)
    body = [mujoco.mj_name2id(mj.model, mujoco.mjtObj.mjOBJ_BODY, f"link{k + 1}") for k in range(arm.n)]
    lifted = set() if not offloaded else set(range(arm.n)) if suspended_all else set(sc.field.suspended)
    out = np.zeros(arm.n)
    for j in range(arm.n):
        for k in range(j, arm.n):
            lever = np.linalg.norm(d.xipos[body[k]] - d.xanchor[j])
            out[j] += g * arm.links[k].mass * lever * (1 + (k in lifted))
    return out


@pytest.mark.parametrize("name", sorted(ARMS))
def test_holds_pass_against_the_scale_of_the_weight_and_lift(name):
    """The issue's hold (the paper arm, links 2 and 3 offloaded exactly, at rest), the same for the PUMA 560
    and the UR5 with every link offloaded, and for an arm 10⁴ times heavier; each also in plain 1 g and in
    orbit. Every one passes inverse_vs_mujoco through zerog.job with MuJoCo; ``scale_Nm`` is MuJoCo's
    weight-and-lift moments (above, to 1e-9 of them; orbit: 0, so the 1e-6 N·m floor holds) and the
    model's torque of the offloaded hold is 0 to the rounding of that scale."""
    arm, params, q0, suspended = ARMS[name]
    n = len(q0)
    susp = "" if suspended is None else f"suspended_links = {suspended}"
    for fname, field in FIELDS.items():
        sc = _scenario(arm, field.format(zeros=[0] * n, suspended=susp), q0, params=params)
        jr = job.compute(sc, forward_check=False)
        s = job.summary(jr)
        cc = s["crosscheck"]
        assert s["checks"]["passed"], (name, fname, s["checks"])
        assert max(cc["max_rel_error"]) <= TOL, (name, fname, cc["max_rel_error"])
        assert cc["relative_to"] == "max(scale_Nm, 1e-06 N·m) per joint" and "|inertial|" in cc["scale_is"]
        g = 0.0 if fname == "orbit" else G
        ref = _hold_scale_by_mujoco(sc, suspended is None, fname == "offloaded exactly", g)
        assert np.allclose(cc["scale_Nm"], ref, rtol=1e-9, atol=1e-12 * max(ref.max(), 1.0)), (name, fname)
        if fname == "offloaded exactly":  # the torque is a cancellation: 0 to the rounding of its parts
            assert np.all(np.max(np.abs(jr.test.tau), axis=0) <= 1e-13 * np.asarray(cc["scale_Nm"]) + 1e-300)
            assert max(cc["scale_Nm"][1:3]) > 1e6 * max(cc["max_abs_error_Nm"])  # parts far above the difference


def test_an_exactly_offloaded_motion_passes():
    """Offloaded exactly and moving (the issue's arm at 5, -5, 10 °/s²): the torque is the orbit torque, small,
    beside 60 N·m of weight and lift; the check passes and the scale holds the weight and lift."""
    arm, params, q0, suspended = ARMS["paper"]
    field = FIELDS["offloaded exactly"].format(zeros=[0, 0, 0], suspended=f"suspended_links = {suspended}")
    sc = _scenario(arm, field, q0, qdd=[5.0, -5.0, 10.0], samples=5, duration=1.0)
    s = job.summary(job.compute(sc, forward_check=False))
    assert s["checks"]["passed"] and max(s["crosscheck"]["max_rel_error"]) <= TOL
    ref = _hold_scale_by_mujoco(sc, False, True, G)  # at rest the weight and lift alone; moving adds inertia
    assert np.all(np.asarray(s["crosscheck"]["scale_Nm"]) >= ref * (1 - 1e-9))


def _paper_motion_in_1g():
    data = tomllib.loads(builtin_path("paper").read_text())
    data["field"] = {"type": "ground", "g": G}
    data["run"]["compare"] = []
    sc = from_data(data)
    return dataclasses.replace(sc, t=sc.t[::100])  # 21 of the 2001 samples over the 20 s


@pytest.fixture(scope="module")
def paper_motion_1g():
    """The paper's motion in plain 1 g, and MuJoCo's torques of the true arm on it with their parts."""
    sc = _paper_motion_in_1g()
    q, qd, qdd = sc.trajectory(sc.t)
    z = np.zeros_like(q)
    from zerog import Orbit

    total = zm.inverse(zm.build(sc.arm, sc.field), q, qd, qdd)
    orbit = zm.build(sc.arm, Orbit())
    inertial, coriolis = zm.inverse(orbit, q, z, qdd), zm.inverse(orbit, q, qd, z)
    return sc, total, inertial, coriolis


@pytest.mark.parametrize("eps", [3e-6, 3e-7])
def test_a_wrong_mass_fails_by_the_arithmetic(eps, paper_motion_1g, monkeypatch):
    """zerog's model with link 3's mass off by ε against MuJoCo with the true arm, on the paper's motion in 1 g.

    The arithmetic: link 3 of the paper arm is a point mass and joint 3 carries link 3 alone, so every part
    of τ₃ (inertial, Coriolis, weight) is proportional to m₃ and the model's τ₃ is (1 + ε)·τ₃: the
    difference is ε·|τ₃(t)|, the figure ε·peak|τ₃| / S₃. S₃ = peak(|inertial₃| + |Coriolis₃| + m₃·g·r₃),
    r₃ = √((l₃/2)² + d₃²) = 0.4123 m the distance of link 3's centre of mass from joint 3 (MuJoCo's parts
    here); peak|τ₃|/S₃ = 0.964 on this motion. So the check fails iff ε > 1e-6/0.964: ε = 3e-6 fails,
    ε = 3e-7 passes. A mass off by exactly 1e-6 gives 0.964e-6 and passes: one part off by a relative ε
    moves a figure by at most ε under any scale that bounds the rounding of the parts (the old scale, the
    peak of τ, gave exactly ε: a verdict left to rounding). On the other joints the figure is smaller
    (link 3 is one of the masses joint 2 carries; joint 1 is vertical). Under the paper's own field the
    unloading device set from m₃ carries the changed weight too, and only inertia and δ·weight show: the
    figure there is 2.2e-3·ε on joint 3 (measured), so a mass must be off by ~5e-4 to fail."""
    sc, total, inertial, coriolis = paper_motion_1g
    true = sc.arm
    wrong = true.with_link(2, mass=true.links[2].mass * (1 + eps))
    real_build = zm.build
    monkeypatch.setattr(zm, "build", lambda arm, field, **kw: real_build(true, field, **kw))  # MuJoCo: the true arm
    s = job.summary(job.compute(dataclasses.replace(sc, arm=wrong), forward_check=False))
    lk = true.links[2]
    r3 = float(np.hypot(lk.com[0], true.links[2].d))
    assert r3 == pytest.approx(0.41231056, rel=1e-8)
    S3 = np.max(np.abs(inertial[:, 2]) + np.abs(coriolis[:, 2]) + lk.mass * G * r3)
    assert s["crosscheck"]["scale_Nm"][2] == pytest.approx(S3, rel=2 * eps)  # the model's parts are ε heavier
    expected = eps * np.max(np.abs(total[:, 2])) / S3
    cc = s["crosscheck"]
    assert cc["max_rel_error"][2] == pytest.approx(expected, rel=1e-4)
    assert int(np.argmax(cc["max_rel_error"])) == 2
    assert expected > 2 * TOL or expected < TOL / 2  # the arithmetic decides, not the rounding
    inv = next(c for c in s["checks"]["items"] if c["name"] == "inverse_vs_mujoco")
    if expected > TOL:
        assert not inv["passed"] and inv["joint"] == 3 and s["checks"]["failed"] == ["inverse_vs_mujoco"]
    else:
        assert inv["passed"] and s["checks"]["passed"]


HOLD_TOML = """
name = "hold"
description = "the paper arm held still, links 2 and 3 offloaded exactly"
[arm]
catalogue = "paper"
[field]
type = "offload"
g = 9.81
unloading_error = 0.0
added_mass = [0, 0, 0]
suspended_links = [2, 3]
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0, 0, 0]
duration = 0.5
samples = 6
[run]
crosscheck = true
"""


def test_zerog_run_on_the_issues_hold_exits_0(tmp_path):
    """The issue's scenario through the CLI: `zerog run` exits 0 (it exited 3), the table gives each joint's
    scale beside its figure, summary.json states the scale per joint and in words."""
    (tmp_path / "hold.toml").write_text(HOLD_TOML)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "zerog.cli", "run", "hold.toml", "--out", str(out)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "its scale" in proc.stdout and "FAILED" not in proc.stdout
    s = json.loads((out / "summary.json").read_text())
    cc = s["crosscheck"]
    assert s["checks"]["passed"] and s["checks"]["failed"] == []
    assert len(cc["scale_Nm"]) == 3 and cc["scale_Nm"][1] > 60.0 and "weight" in cc["scale_is"]
    assert max(cc["max_rel_error"]) <= TOL
