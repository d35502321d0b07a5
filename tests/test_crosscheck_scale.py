"""The scale of the cross-check against MuJoCo follows the physics (issue 19, item 1).

A torque made of parts that cancel (an arm held still with every link offloaded exactly: 30 N·m of weight
against 30 N·m of lift on the paper arm's joint 2) is judged against 1e-6 of the magnitudes it is made of,
``crosscheck.scale_Nm`` (zerog.compare.crosscheck_scale), not against its own peak of ~0 or a 1e-6 N·m floor;
any other torque against its own peak. The references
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
    """The scale of a hold from MuJoCo. At rest there is no inertial or Coriolis torque: joint j's parts are
    the weight and the lift it carries. With δ = 0 and no added mass, link k's lift is m_k·g at its centre of
    mass, so over the links joint j moves |lift_j| = |weight_j| where all of them are offloaded (the UR5, the
    PUMA; the paper arm's joints 2 and 3) and 0 in orbit: |weight_j| is MuJoCo's 1 g torque at rest. The
    scale is the largest of MuJoCo's own |τ_j| in the field, 1e-6 (zerog.compare.CANCELLATION_SHARE) of
    those parts, and 1e-7 (zerog.compare.MOMENT_ALLOWANCE) of the moments, g·Σ_{k ≥ j} m_k·|c_k − a_j|·(1 +
    [link k offloaded]), c_k MuJoCo's centre of mass of body k (``xipos``), a_j its anchor of joint j
    (``xanchor``): it holds on the paper arm's vertical joint 1, whose weight and lift torques are 0."""
    import mujoco

    from zerog import Ground

    arm = sc.arm
    q0 = sc.trajectory(sc.t[0])[0]
    mj = zm.build(arm, sc.field)
    d = mujoco.MjData(mj.model)
    d.qpos[:] = q0
    mujoco.mj_kinematics(mj.model, d)
    body = [mujoco.mj_name2id(mj.model, mujoco.mjtObj.mjOBJ_BODY, f"link{k + 1}") for k in range(arm.n)]
    lifted = set() if not offloaded else set(range(arm.n)) if suspended_all else set(sc.field.suspended)
    moments = np.zeros(arm.n)
    for j in range(arm.n):
        for k in range(j, arm.n):
            lever = np.linalg.norm(d.xipos[body[k]] - d.xanchor[j])
            moments[j] += g * arm.links[k].mass * lever * (1 + (k in lifted))
    z = np.zeros(arm.n)
    weight = np.abs(zm.inverse(zm.build(arm, Ground(g)), q0, z, z)) if g else z
    carried_lifted = np.array([all(k in lifted for k in range(j, arm.n)) for j in range(arm.n)])
    parts = weight * (1 + carried_lifted)
    if not suspended_all and offloaded:  # the paper arm: joint 1 carries link 1 unlifted, but is vertical
        assert list(sc.field.suspended) == [1, 2] and weight[0] < 1e-12 * moments[0]
        parts[0] = 0.0
    own = np.abs(zm.inverse(mj, q0, z, z))
    return np.maximum.reduce([own, 1e-6 * parts, 1e-7 * moments])


@pytest.mark.parametrize("name", sorted(ARMS))
def test_holds_pass_against_the_scale_of_the_weight_and_lift(name):
    """The issue's hold (the paper arm, links 2 and 3 offloaded exactly, at rest), the same for the PUMA 560
    and the UR5 with every link offloaded, and for an arm 10⁴ times heavier; each also in plain 1 g and in
    orbit. Every one passes inverse_vs_mujoco through zerog.job with MuJoCo; ``scale_Nm`` is as MuJoCo
    gives it (above, to 1e-9: the 1 g weight itself in 1 g, 1e-6 of weight plus lift where they cancel;
    orbit: 0, so the 1e-6 N·m floor holds) and the model's torque of the offloaded hold is 0 to the
    rounding of its parts."""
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
            assert np.max(np.abs(jr.test.tau)) <= 1e-7 * max(cc["scale_Nm"])  # 1e-13 of the parts
            assert max(cc["scale_Nm"][1:3]) > 1e3 * max(cc["max_abs_error_Nm"])  # 1e-6 of them ≫ the difference


def test_an_exactly_offloaded_motion_passes():
    """Offloaded exactly and moving (the issue's arm at 5, -5, 10 °/s²): the torque is the orbit torque, small,
    beside 60 N·m of weight and lift; the check passes and the scale is at least 1e-6 of the weight and lift."""
    arm, params, q0, suspended = ARMS["paper"]
    field = FIELDS["offloaded exactly"].format(zeros=[0, 0, 0], suspended=f"suspended_links = {suspended}")
    sc = _scenario(arm, field, q0, qdd=[5.0, -5.0, 10.0], samples=5, duration=1.0)
    s = job.summary(job.compute(sc, forward_check=False))
    assert s["checks"]["passed"] and max(s["crosscheck"]["max_rel_error"]) <= TOL
    ref = _hold_scale_by_mujoco(sc, False, True, G)  # at rest 1e-6 of the weight and lift; moving adds inertia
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
    weight = zm.inverse(zm.build(sc.arm, sc.field), q, z, z)
    return sc, total, inertial, coriolis, weight


@pytest.mark.parametrize("eps", [2e-6, 5e-7])
def test_a_wrong_mass_fails_by_the_arithmetic(eps, paper_motion_1g, monkeypatch):
    """zerog's model with link 3's mass off by ε against MuJoCo with the true arm, on the paper's motion in 1 g.

    The arithmetic: link 3 of the paper arm is a point mass and joint 3 carries link 3 alone, so every part
    of τ₃ (inertial, Coriolis, weight) is proportional to m₃ and the model's τ₃ is (1 + ε)·τ₃: the
    difference is ε·|τ₃(t)|. τ₃ is no cancellation (it is nearly all weight), so its scale is its own peak,
    (1 + ε)·peak|τ₃| (MuJoCo's τ₃ here), and the figure is ε/(1 + ε): ε = 2e-6 fails, ε = 5e-7 passes (a
    mass off by exactly 1e-6 sits on the tolerance itself, its verdict left to rounding). On the other
    joints the figure is smaller (link 3 is one of the masses they carry)."""
    sc, total, inertial, coriolis, weight = paper_motion_1g
    true = sc.arm
    wrong = true.with_link(2, mass=true.links[2].mass * (1 + eps))
    real_build = zm.build
    monkeypatch.setattr(zm, "build", lambda arm, field, **kw: real_build(true, field, **kw))  # MuJoCo: the true arm
    s = job.summary(job.compute(dataclasses.replace(sc, arm=wrong), forward_check=False))
    P3 = np.max(np.abs(total[:, 2]))
    S3 = np.max(np.abs(inertial[:, 2]) + np.abs(coriolis[:, 2]) + np.abs(weight[:, 2]))
    assert P3 > 1e-6 * S3  # no cancellation: the peak is the scale
    assert s["crosscheck"]["scale_Nm"][2] == pytest.approx((1 + eps) * P3, rel=1e-9)
    expected = eps / (1 + eps)
    cc = s["crosscheck"]
    assert cc["max_rel_error"][2] == pytest.approx(expected, rel=1e-4)
    assert int(np.argmax(cc["max_rel_error"])) == 2
    assert expected > 1.5 * TOL or expected < TOL / 1.5  # the arithmetic decides, not the rounding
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
    assert len(cc["scale_Nm"]) == 3 and cc["scale_Nm"][1] > 60e-6 and "weight" in cc["scale_is"]  # 1e-6 of 60 N·m
    assert max(cc["max_rel_error"]) <= TOL


def test_the_mujoco_twin_lifts_its_stand_in_masses():
    """MuJoCo refuses a massless body, so a device of no added mass is a 1e-12 kg stand-in
    (zerog.crosscheck.mujoco.POINT_INERTIA); its cable carries it. The hold offloaded exactly then needs no
    torque in MuJoCo either: 0 to the rounding of 60 N·m (measured 3.6e-15 N·m; the stand-in's unlifted
    weight, 1e-12 kg · 9.81 m/s² · 1.35 m, gave 1.3e-11 N·m before). With real masses the force is the
    paper's (1 + δ)(m + M)·g exactly, as unloading_forces writes it."""
    import zerog
    from zerog import Offload

    arm = zerog.paper_arm()
    hold = Offload(added_mass=(0.0, 0.0, 0.0), unloading_error=0.0, suspended=(1, 2), g=G)
    mj = zm.build(arm, hold)
    assert mj.lift_forces == pytest.approx([(3.0 + zm.POINT_INERTIA) * G, (2.0 + zm.POINT_INERTIA) * G], rel=1e-15)
    z = np.zeros(3)
    tau = zm.inverse(mj, np.radians([-50.0, 40.0, -100.0]), z, z)
    assert np.max(np.abs(tau)) <= 1e-13
    paper = Offload.paper(arm)
    assert list(zm.build(arm, paper).lift_forces) == [F for *_, F in zm.unloading_forces(arm, paper)]


def test_the_crosscheck_figure_states_its_scale():
    from zerog.report import figures as F

    t = np.linspace(0.0, 1.0, 5)
    fig = F.crosscheck_figure(t, np.zeros(5), np.full(5, 2e-14), joint=1, name="arm 1", revolute=True,
                              field_label="compound force field", scale=84.0)
    assert "(2.4e-16 of its scale 84 N·m)" in fig.axes[0].get_title()
    fig = F.crosscheck_figure(t, np.zeros(5), np.full(5, 2e-14), joint=1, name="arm 1", revolute=True,
                              field_label="compound force field")  # no scale: of max(the reference's peak, 1e-6 N·m)
    assert "(2.0e-08 of peak)" in fig.axes[0].get_title()


def _prismatic_arm(convention):
    import zerog
    from zerog import Link

    return zerog.Arm([
        Link(a=0.3, alpha=1.2, mass=2.0, com=(-0.1, 0.02, 0.01), inertia=(0.05, 0.04, 0.03), name="a"),
        Link(joint="prismatic", d=0.2, alpha=-0.7, mass=1.5, com=(0, 0.05, -0.1), inertia=(0.02, 0.03, 0.025),
             limits=(-0.5, 0.5), name="b"),
        Link(a=0.4, mass=1.0, com=(-0.2, 0, 0), inertia=(0.01, 0.02, 0.02), name="c"),
    ], convention=convention)


@pytest.mark.parametrize("which", ["puma560-mdh", "prismatic-standard", "prismatic-modified"])
def test_static_moments_are_force_times_distance_by_mujoco(which, rng):
    """zerog.compare.static_moments against MuJoCo's bodies: per joint j, over the links k ≥ j, the weight
    (m_k + M_k)·g times the distance of their joint centre of mass (MuJoCo's link and device bodies, mass
    weighted) from MuJoCo's anchor of joint j, and the lift (1 + δ)(m_k + M_k)·g times the distance of
    the suspension point (the device body) from it; for a prismatic joint the forces alone. Modified D-H
    and prismatic joints, added masses, points off the centres of mass, δ ≠ 0."""
    import mujoco

    import zerog
    from zerog import Offload
    from zerog.compare import static_moments

    arm = zerog.puma560("modified", as_published=False) if which == "puma560-mdh" else \
        _prismatic_arm(which.split("-")[1])
    n = arm.n
    field = Offload(added_mass=(0.5,) * n, unloading_error=0.02, g=G,
                    points=[(0.05, -0.02, 0.03)] * n)
    q = rng.uniform(-0.4, 0.4, (4, n))
    weight, lift = static_moments(arm, field, q)
    mj = zm.build(arm, field)
    m, d = mj.model, mujoco.MjData(mj.model)
    bid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    for i in range(q.shape[0]):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        for j in range(n):
            w = ll = 0.0
            for k in range(j, n):
                lk, dev = bid(f"link{k + 1}"), bid(f"device{k + 1}")
                mk, Mk = arm.links[k].mass, field.added_mass[k]
                c = (mk * d.xipos[lk] + Mk * d.xipos[dev]) / (mk + Mk)
                lever_c = np.linalg.norm(c - d.xanchor[j]) if arm.links[j].revolute else 1.0
                lever_p = np.linalg.norm(d.xipos[dev] - d.xanchor[j]) if arm.links[j].revolute else 1.0
                w += (mk + Mk) * G * lever_c
                ll += (1 + 0.02) * (mk + Mk) * G * lever_p
            assert weight[i, j] == pytest.approx(w, rel=1e-12) and lift[i, j] == pytest.approx(ll, rel=1e-12)
