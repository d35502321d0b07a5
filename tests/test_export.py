"""URDF and MJCF export: MuJoCo, loading the written text, reproduces zerog's kinematics and torques."""

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

import zerog
from conftest import random_q
from zerog import Ground, Link, Offload, Orbit
from zerog.crosscheck import mujoco as zm
from zerog.export import FORMATS, ExportError, export, matrix_to_rpy, rpy_to_matrix, to_mjcf, to_urdf


def _rot(axis, angle):
    """Rodrigues' rotation, written independently of zerog.export."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _pose(axis, angle, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _rot(axis, angle), p
    return T


PRISMATIC_LINKS = [
    Link(a=0.3, alpha=1.2, mass=2, com=(-0.1, 0.02, 0.01), inertia=(0.05, 0.04, 0.03), name="a"),
    Link(joint="prismatic", d=0.2, alpha=-0.7, mass=1.5, com=(0, 0.05, -0.1), inertia=(0.02, 0.03, 0.025),
         limits=(-0.5, 0.5), name="b"),
    Link(a=0.4, mass=1.0, com=(-0.2, 0, 0), inertia=(0.01, 0.02, 0.02), name="c"),
]
# a base whose rotation sits exactly at URDF's gimbal lock (pitch = +90°), and a full inertia tensor
GIMBAL_BASE = _pose((0, 1, 0), math.pi / 2, (0.1, -0.2, 0.3)) @ _pose((1, 0, 0), 0.4, (0, 0, 0))

ARMS = {
    "paper": zerog.paper_arm(),
    "puma560-consistent": zerog.puma560(as_published=False),
    "puma560-mdh-consistent": zerog.puma560("modified", as_published=False),
    "ur5": zerog.ur5(),
    "prismatic-standard": zerog.Arm(PRISMATIC_LINKS, convention="standard", base=_pose((1, 2, 3), 0.7, (0.1, 0.2, 0.3)),
                                    tool=_pose((-1, 0, 2), 1.1, (0.05, 0, 0.1))),
    "prismatic-modified": zerog.Arm(PRISMATIC_LINKS, convention="modified", base=GIMBAL_BASE,
                                    tool=_pose((0, 0, 1), -2.0, (0.0, 0.1, 0.0))),
    "massless-link": zerog.Arm([
        Link(a=0.5, alpha=0.3, theta=0.2, name="massless"),
        Link(a=0.4, d=0.1, mass=1.0, com=(-0.2, 0.01, 0),
             inertia=((0.01, 0.001, -0.002), (0.001, 0.02, 0.0005), (-0.002, 0.0005, 0.02)), name="forearm"),
    ]),
}


def _load_urdf(arm, **kw):
    urdf = to_urdf(arm, **kw)
    m = mujoco.MjModel.from_xml_string(urdf)
    m.opt.gravity[:] = (0.0, 0.0, -9.81)
    return urdf, m


def _mj_inverse(m, q, qd, qdd):
    d = mujoco.MjData(m)
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], qd[i], qdd[i]
        mujoco.mj_inverse(m, d)
        out[i] = d.qfrc_inverse
    return out


def _states(arm, rng, k=100):
    return random_q(arm, rng, (k,)), rng.uniform(-1.5, 1.5, (k, arm.n)), rng.uniform(-3, 3, (k, arm.n))


def _close(theirs, ours, rel=1e-9):
    err = np.max(np.abs(theirs - ours))
    assert err < rel * np.max(np.abs(ours)), f"max error {err:.3g} vs max torque {np.max(np.abs(ours)):.3g}"


# ---- URDF ----------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_in_mujoco_gives_zerog_torques(name, rng):
    """MuJoCo floors masses/inertias at 1e-12 (massless joint frames, point masses): agreement ~1e-12."""
    arm = ARMS[name]
    _, m = _load_urdf(arm)
    # the arm's joints, in its order, one dof each, and nothing else that acts
    assert [m.joint(i).name for i in range(m.njnt)] == [f"joint{k + 1}" for k in range(arm.n)]
    assert m.nq == m.nv == arm.n and list(m.jnt_qposadr) == list(range(arm.n)) == list(m.jnt_dofadr)
    assert list(m.jnt_type) == [mujoco.mjtJoint.mjJNT_HINGE if r else mujoco.mjtJoint.mjJNT_SLIDE for r in arm.revolute]
    assert m.ngeom == 0 and m.nu == 0
    assert not np.any(m.dof_damping) and not np.any(m.dof_armature) and not np.any(m.dof_frictionloss)
    q, qd, qdd = _states(arm, rng)
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Ground(), q, qd, qdd))
    m.opt.gravity[:] = 0.0
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Orbit(), q, qd, qdd))


@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_frames_are_the_dh_frames_and_tool_pose_matches_fk(name, rng):
    arm = ARMS[name]
    _, m = _load_urdf(arm)
    d = mujoco.MjData(m)
    tool = m.body("tool").id
    massive = [lk.name or f"link{k + 1}" for k, lk in enumerate(arm.links)]
    for q in random_q(arm, rng, (25,)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T = zerog.fk(arm, q)
        assert np.max(np.abs(d.xpos[tool] - T[:3, 3])) < 1e-12
        assert np.max(np.abs(d.xmat[tool].reshape(3, 3) - T[:3, :3])) < 1e-12
        F = zerog.frames(arm, q)
        for k, lname in enumerate(massive):
            b = m.body(lname).id
            assert np.max(np.abs(d.xpos[b] - F[k + 1, :3, 3])) < 1e-12
            assert np.max(np.abs(d.xmat[b].reshape(3, 3) - F[k + 1, :3, :3])) < 1e-12


@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_joints_and_limits(name):
    arm = ARMS[name]
    urdf, m = _load_urdf(arm)
    root = ET.fromstring(urdf)  # well-formed
    assert root.tag == "robot"
    moving = [j for j in root.iter("joint") if j.get("type") != "fixed"]
    assert [j.get("name") for j in moving] == [f"joint{k + 1}" for k in range(arm.n)]
    for k, (j, lk) in enumerate(zip(moving, arm.links)):
        lim = j.find("limit")
        lo, hi = lk.limits
        assert j.find("axis").get("xyz") == "0 0 1"
        assert (lim.get("effort"), lim.get("velocity")) == ("0.0", "0.0")
        if lk.revolute and math.isinf(lo):
            assert j.get("type") == "continuous" and lim.get("lower") is None and not m.jnt_limited[k]
        else:
            assert j.get("type") == lk.joint
            assert (float(lim.get("lower")), float(lim.get("upper"))) == (lo, hi)
            assert m.jnt_limited[k] and tuple(m.jnt_range[k]) == (lo, hi)
    # inertials hold the zerog numbers as they are, in the D-H link frames
    for lk in arm.links:
        inertial = root.find(f"link[@name='{lk.name}']/inertial")
        assert float(inertial.find("mass").get("value")) == lk.mass
        assert tuple(float(x) for x in inertial.find("origin").get("xyz").split()) == lk.com
        I = inertial.find("inertia").attrib
        assert [float(I[k]) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")] == [
            lk.inertia[0][0], lk.inertia[0][1], lk.inertia[0][2], lk.inertia[1][1], lk.inertia[1][2], lk.inertia[2][2]]


def test_urdf_names_are_escaped_and_made_unique(rng):
    weird = 'elbow <"&\'> 1'
    links = [Link(a=0.3, mass=1.0, com=(-0.1, 0, 0), inertia=(0.01, 0.01, 0.01), name=n)
             for n in (weird, "tool", "world", "dup", "dup", "")]
    arm = zerog.Arm(links, name='r&d <arm>')
    urdf, m = _load_urdf(arm)
    root = ET.fromstring(urdf)
    assert root.get("name") == 'r&d <arm>'
    names = [ln.get("name") for ln in root.iter("link")]
    assert len(names) == len(set(names))
    assert {weird, "tool_2", "world_2", "dup", "dup_2", "link6", "world", "base_link", "tool"} <= set(names)
    assert m.body(weird).id > 0 and to_urdf(arm, name="x").startswith('<robot name="x">')
    q, qd, qdd = _states(arm, rng, 10)
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Ground(), q, qd, qdd))


def test_urdf_refuses_limits_it_cannot_write():
    free_slider = zerog.Arm([Link(a=0.3, mass=1.0), Link(joint="prismatic", mass=1.0, name="slider")])
    with pytest.raises(ExportError, match=r"link 1 \('slider'\): prismatic joint limits \(-inf, inf\) m cannot be written"
                                          r".*arm.with_link\(1, limits=\(lo, hi\)\)"):
        to_urdf(free_slider)
    one_sided = zerog.Arm([Link(a=0.3, mass=1.0, limits=(0.0, math.inf))])
    with pytest.raises(ValueError, match="revolute joint limits \\(0.0, inf\\) rad"):
        to_urdf(one_sided)
    with pytest.raises(ExportError, match="effort"):
        to_urdf(zerog.paper_arm(), effort=(1.0, 2.0))


def test_urdf_effort_velocity_and_plain_urdf(rng):
    arm = zerog.ur5()
    urdf = to_urdf(arm, effort=[150, 150, 150, 28, 28, 28], velocity=3.14, mujoco=False)
    root = ET.fromstring(urdf)
    assert root.find("mujoco") is None
    assert [j.find("limit").get("effort") for j in root.iter("joint") if j.get("type") != "fixed"] == ["150.0"] * 3 + ["28.0"] * 3
    # MuJoCo's defaults for URDF fuse the static bodies (tool, each D-H link into its joint frame),
    # read effort as a joint force clamp, and still give the same torques for an arm with real inertias
    m = mujoco.MjModel.from_xml_string(urdf)
    m.opt.gravity[:] = (0, 0, -9.81)
    assert m.nbody == arm.n + 1 and np.all(m.jnt_actfrclimited) and m.jnt_actfrcrange[3, 1] == 28
    q, qd, qdd = _states(arm, rng, 20)
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Ground(), q, qd, qdd))
    # ... but refuse a point mass's zero inertia: the reason for the <mujoco> extension
    with pytest.raises(ValueError, match="inertia"):
        mujoco.MjModel.from_xml_string(to_urdf(zerog.paper_arm(), mujoco=False))


# ---- MJCF ----------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mjcf_loads_and_gives_zerog_torques(name, rng):
    """As the cross-check: point masses and massless links carry 1e-12 kg, kg·m² in MuJoCo."""
    arm = ARMS[name]
    q, qd, qdd = _states(arm, rng)
    for field in (Ground(), Offload(added_mass=(1.5,) * arm.n, unloading_error=-0.005,
                                    points=[(0.1, 0.02, -0.03)] * arm.n)):
        m = mujoco.MjModel.from_xml_string(to_mjcf(arm, field))
        assert [m.joint(i).name for i in range(m.njnt)] == [f"q{k + 1}" for k in range(arm.n)]
        _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, field, q, qd, qdd), rel=1e-10)
    m = mujoco.MjModel.from_xml_string(to_mjcf(arm))  # Orbit by default
    assert not np.any(m.opt.gravity)
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Orbit(), q, qd, qdd), rel=1e-10)


@pytest.mark.parametrize("name", ["paper", "ur5", "prismatic-modified"])
def test_mjcf_numbers_round_trip_exactly(name):
    """MuJoCo's writer prints 6 significant digits; the exported numbers are the spec's doubles."""
    arm = ARMS[name]
    field = Offload.paper(arm) if name == "paper" else Ground(g=9.80665123)
    built = zm.build(arm, field).model
    m = mujoco.MjModel.from_xml_string(to_mjcf(arm, field))
    for attr in ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia",
                 "jnt_pos", "jnt_axis", "jnt_range"):
        assert np.max(np.abs(getattr(m, attr) - getattr(built, attr))) <= 1e-15, attr
    assert np.array_equal(m.opt.gravity, built.opt.gravity)
    assert "0.707107 " not in to_mjcf(zerog.ur5())


def test_mjcf_offload_paper_field(rng):
    arm = zerog.paper_arm()
    field = Offload.paper(arm)
    xml = to_mjcf(arm, field)
    assert xml.count("gravcomp=") == 2  # links 2 and 3 are suspended
    q, qd, qdd = _states(arm, rng)
    _close(_mj_inverse(mujoco.MjModel.from_xml_string(xml), q, qd, qdd), zerog.inverse_dynamics(arm, field, q, qd, qdd),
           rel=1e-10)


def test_mjcf_refuses_what_the_crosscheck_refuses():
    with pytest.raises(zm.CrosscheckError, match="comoving"):
        to_mjcf(zerog.paper_arm(), Offload(added_mass=(0, 3, 2), added_mass_model="vertical"))


# ---- rpy -----------------------------------------------------------------------


def _rz(a):
    return _rot((0, 0, 1), a)


def test_rpy_is_urdfs_fixed_axis_convention(rng):
    r, p, y = rng.uniform(-3, 3, 3)
    assert np.allclose(rpy_to_matrix([r, p, y]), _rz(y) @ _rot((0, 1, 0), p) @ _rot((1, 0, 0), r), atol=1e-15)
    assert np.array_equal(rpy_to_matrix(np.zeros(3)), np.eye(3))


def test_rpy_round_trips_on_random_rotations(rng):
    quat = rng.normal(size=(2000, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    R = np.array([_rot(qv[1:], 2 * math.atan2(np.linalg.norm(qv[1:]), qv[0])) for qv in quat])
    rpy = matrix_to_rpy(R)
    assert np.max(np.abs(rpy_to_matrix(rpy) - R)) < 1e-14
    assert np.all(np.abs(rpy[:, 1]) <= math.pi / 2) and np.all(np.abs(rpy[:, [0, 2]]) <= math.pi)
    # away from gimbal lock the angles themselves come back
    angles = np.column_stack([rng.uniform(-3.1, 3.1, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3.1, 3.1, 500)])
    assert np.max(np.abs(matrix_to_rpy(rpy_to_matrix(angles)) - angles)) < 1e-12


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-9, -math.pi / 2 + 1e-13, math.pi / 2 - 1e-6])
def test_rpy_at_and_near_gimbal_lock(pitch, rng):
    for r, y in rng.uniform(-3.1, 3.1, (50, 2)):
        R = _rz(y) @ _rot((0, 1, 0), pitch) @ _rot((1, 0, 0), r)
        rpy = matrix_to_rpy(R)
        assert np.max(np.abs(rpy_to_matrix(rpy) - R)) < 1e-14
        assert abs(rpy[1] - pitch) < 1e-6
    # the exact matrix at gimbal lock, with exact zeros where cos(pitch) multiplies
    s = math.copysign(1.0, pitch)
    R = np.array([[0.0, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, 0.0]])
    assert np.max(np.abs(rpy_to_matrix(matrix_to_rpy(R)) - R)) < 1e-15


def test_rpy_shapes():
    assert matrix_to_rpy(np.broadcast_to(np.eye(3), (4, 2, 3, 3))).shape == (4, 2, 3)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        matrix_to_rpy(np.eye(4))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        rpy_to_matrix([1.0, 2.0])


# ---- dispatch ------------------------------------------------------------------


def test_export_dispatches_and_names_the_bad_format():
    arm = zerog.paper_arm()
    assert FORMATS == ("urdf", "mjcf")
    assert export(arm, "urdf") == to_urdf(arm) and export(arm, "URDF", name="p") == to_urdf(arm, name="p")
    assert export(arm, "mjcf", field=Ground()) == to_mjcf(arm, Ground())
    with pytest.raises(ValueError, match=r"^unknown export format 'step'; expected one of 'urdf', 'mjcf'$"):
        export(arm, "step")
    with pytest.raises(ExportError, match="unknown export format 3"):
        export(arm, 3)
