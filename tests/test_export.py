"""URDF and MJCF export: MuJoCo and yourdfpy, loading the written text, reproduce zerog's kinematics and torques.

Independent references: MuJoCo (``mj_inverse``, ``mj_kinematics``) and yourdfpy
(its own URDF parser and forward kinematics) read the exported text; poses are
compared with :func:`zerog.fk`/:func:`zerog.frames`, torques with zerog's
inverse dynamics (itself checked against MuJoCo and the paper's printed
equations in ``test_dynamics.py``) and, for the paper arm, directly with the
Euler–Lagrange torques of the printed energies (Eq. 7–8, ``helpers.paper_printed_torques``).
yourdfpy's reading of a URDF also gives static torques (M(q)·q̈ + ∂P/∂q from its
link poses and inertials, by finite differences), compared with both.
"""

import io
import math
import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

import yourdfpy
import zerog
from helpers import mj_inverse as _mj_inverse
from helpers import paper_printed_torques, random_q
from zerog import Ground, Link, Offload, Orbit
from zerog.crosscheck import mujoco as zm
from zerog.export import (ACTUATOR_DATA, FORMATS, ExportError, export, matrix_to_rpy, rpy_to_matrix, to_mjcf, to_urdf,
                          xml_name)

#: XML 1.0 NCName restricted to ASCII, the names the exporter promises (a valid identifier in URDF tools).
NCNAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\Z")
#: the three arms the brief names for pose and torque agreement
MAIN = ["paper", "puma560-consistent", "ur5"]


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


def _massive_links(urdf, arm):
    """The URDF link carrying arm link k's mass, read off the joint tree (child of joint k, or of its fixed offset)."""
    root = ET.fromstring(urdf)
    child = {j.get("name"): j.find("child").get("link") for j in root.iter("joint")}
    suffix = "_offset" if arm.convention == "standard" else ""
    return [child[f"joint{k + 1}{suffix}"] for k in range(arm.n)]


def _names_are_valid(root, tags):
    """Every name attribute of these tags an ASCII NCName, unique within its tag."""
    for tag in tags:
        names = [el.get("name") for el in root.iter(tag) if el.get("name") is not None]
        assert all(NCNAME.match(nm) for nm in names), (tag, [nm for nm in names if not NCNAME.match(nm)])
        assert len(names) == len(set(names)), (tag, names)


def _load_urdf(arm, **kw):
    urdf = to_urdf(arm, **kw)
    m = mujoco.MjModel.from_xml_string(urdf)
    m.opt.gravity[:] = (0.0, 0.0, -9.81)
    return urdf, m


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
    massive = _massive_links(to_urdf(arm), arm)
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
    effort, velocity = ACTUATOR_DATA[arm.name][:2] if arm.name in ACTUATOR_DATA else ((0.0,) * arm.n,) * 2
    for k, (j, lk) in enumerate(zip(moving, arm.links)):
        lim = j.find("limit")
        lo, hi = lk.limits
        assert j.find("axis").get("xyz") == "0 0 1"
        assert (float(lim.get("effort")), float(lim.get("velocity"))) == (effort[k], velocity[k])
        if lk.revolute and math.isinf(lo):
            assert j.get("type") == "continuous" and lim.get("lower") is None and not m.jnt_limited[k]
        else:
            assert j.get("type") == lk.joint
            assert (float(lim.get("lower")), float(lim.get("upper"))) == (lo, hi)
            assert m.jnt_limited[k] and tuple(m.jnt_range[k]) == (lo, hi)
    # inertials hold the zerog numbers as they are, in the D-H link frames
    for lname, lk in zip(_massive_links(urdf, arm), arm.links):
        inertial = root.find(f"link[@name='{lname}']/inertial")
        assert float(inertial.find("mass").get("value")) == lk.mass
        assert tuple(float(x) for x in inertial.find("origin").get("xyz").split()) == lk.com
        I = inertial.find("inertia").attrib
        assert [float(I[k]) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")] == [
            lk.inertia[0][0], lk.inertia[0][1], lk.inertia[0][2], lk.inertia[1][1], lk.inertia[1][2], lk.inertia[2][2]]


def test_urdf_names_are_valid_identifiers_and_unique(rng):
    weird = 'elbow <"&\'> 1'
    names_in = (weird, "tool", "world", "dup", "dup", "", "2nd stage", "Ellbogen-ä", "joint1_frame", "--")
    links = [Link(a=0.3, mass=1.0, com=(-0.1, 0, 0), inertia=(0.01, 0.01, 0.01), name=n) for n in names_in]
    arm = zerog.Arm(links, name='r&d <arm>')
    urdf, m = _load_urdf(arm)
    root = ET.fromstring(urdf)
    assert root.get("name") == "r_d_arm"
    _names_are_valid(root, ("robot", "link", "joint"))
    # the same link k under a readable valid name; clashes with fixed names and repeats get _2, _3 ...
    assert _massive_links(urdf, arm) == ["elbow_1", "tool_2", "world_2", "dup", "dup_2", "link6", "_2nd_stage",
                                         "Ellbogen-a", "joint1_frame_2", "link10"]
    # the arm's own names are kept in the header comment, beside the valid ones
    comment = ET.fromstring(urdf, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))[0].text
    assert "elbow_1 = link 1 'elbow <\"&\\'> 1'" in comment and "Ellbogen-a = link 8 'Ellbogen-ä'" in comment
    assert m.body("elbow_1").id > 0 and to_urdf(arm, name="x").startswith('<robot name="x">')
    assert yourdfpy.URDF.load(io.StringIO(urdf)).validate()
    q, qd, qdd = _states(arm, rng, 10)
    _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, Ground(), q, qd, qdd))


def test_xml_name():
    assert [xml_name(t, "f") for t in ("wrist 1", "a.b-c_d", " x ", "ü", "3", "_ok", "<>")] == [
        "wrist_1", "a.b-c_d", "x", "u", "_3", "ok", "f"]


def test_urdf_refuses_limits_it_cannot_write():
    free_slider = zerog.Arm([Link(a=0.3, mass=1.0), Link(joint="prismatic", mass=1.0, name="slider")])
    with pytest.raises(ExportError, match=r"link 2 \('slider'\): prismatic joint limits \(-inf, inf\) m cannot be written"
                                          r".*arm.with_link\(1, limits=\(lo, hi\)\) \(0-based index\)"):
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
    assert "velocity 3.14 rad/s (given)" in urdf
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


def test_urdf_effort_and_velocity_sources_are_said():
    """UR5: Universal Robots' published 150/150/150/28/28/28 N·m and 180 °/s; an arm without data: 0, said so."""
    ur5 = to_urdf(zerog.ur5())
    lims = [j.find("limit") for j in ET.fromstring(ur5).iter("joint") if j.get("type") != "fixed"]
    assert [float(lim.get("effort")) for lim in lims] == [150, 150, 150, 28, 28, 28]
    assert all(float(lim.get("velocity")) == math.radians(180) for lim in lims)
    assert "published data of the ur5 (Universal Robots" in ur5 and ur5.count("(published)") == 12
    paper = to_urdf(zerog.paper_arm())
    assert "zerog's default 0, meaning not known" in paper and paper.count("effort 0 N m (default), velocity 0 rad/s (default)") == 3
    mixed = to_urdf(zerog.ur5(), velocity=1.0)
    assert "Joint limit effort: published data" in mixed and "velocity: given to the exporter" in mixed
    # the comments are well-formed XML comments, and yourdfpy reads the same numbers
    u = yourdfpy.URDF.load(io.StringIO(ur5))
    assert [u.joint_map[f"joint{k + 1}"].limit.effort for k in range(6)] == [150, 150, 150, 28, 28, 28]


def _yourdfpy_static_torques(u, links, q, qdd, g, h=1e-6):
    """τ = M(q)·q̈ + ∂P/∂q at q̇ = 0 from what yourdfpy read: its link poses, masses, centres of mass, inertias.

    P = Σ m·g·z_com; M = Σ m·Jvᵀ·Jv + Jωᵀ·(R·I·Rᵀ)·Jω, with the centre-of-mass Jacobian Jv and the angular
    Jacobian Jω (column j: the axial vector of R(q + h·e_j)·R(q − h·e_j)ᵀ over 2h) by central differences
    of yourdfpy's forward kinematics. Nothing of zerog is used.
    """
    names = u.actuated_joint_names

    def poses(qv):
        u.update_cfg(dict(zip(names, qv)))
        out = []
        for lname in links:
            T, inertial = u.get_transform(lname, "world"), u.link_map[lname].inertial
            out.append((T[:3, :3], T[:3, :3] @ inertial.origin[:3, 3] + T[:3, 3]))
        return out

    n = len(q)
    plus, minus = [], []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        plus.append(poses(q + e))
        minus.append(poses(q - e))
    at = poses(q)
    M, dP = np.zeros((n, n)), np.zeros(n)
    for i, lname in enumerate(links):
        inertial = u.link_map[lname].inertial
        m, R = inertial.mass, at[i][0]
        Jv = np.column_stack([(plus[j][i][1] - minus[j][i][1]) / (2 * h) for j in range(n)])
        W = [plus[j][i][0] @ minus[j][i][0].T for j in range(n)]
        Jw = np.column_stack([np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / (4 * h) for w in W])
        M += m * Jv.T @ Jv + Jw.T @ (R @ inertial.inertia @ R.T) @ Jw
        dP += m * g * Jv[2]
    return M @ qdd + dP


@pytest.mark.parametrize("name", MAIN)
def test_urdf_as_yourdfpy_reads_it_gives_the_torques(name, rng):
    """Static torques (q̇ = 0) from yourdfpy's reading of the URDF equal zerog's and MuJoCo's on the same file."""
    arm = ARMS[name]
    urdf = to_urdf(arm)
    u = yourdfpy.URDF.load(io.StringIO(urdf))
    m = mujoco.MjModel.from_xml_string(urdf)
    m.opt.gravity[:] = (0.0, 0.0, -9.81)
    links = _massive_links(urdf, arm)
    q, _, qdd = _states(arm, rng, 4)
    ours = np.array([_yourdfpy_static_torques(u, links, qi, ai, 9.81) for qi, ai in zip(q, qdd)])
    _close(ours, zerog.inverse_dynamics(arm, Ground(), q, 0 * q, qdd), rel=1e-8)  # measured ~1.5e-10
    _close(ours, _mj_inverse(m, q, 0 * q, qdd), rel=1e-8)


def test_urdf_of_published_data_that_mujoco_refuses_says_so():
    """The as-published PUMA 560 (link 1 massless with inertia, link 3 breaking the triangle inequality)."""
    urdf = to_urdf(zerog.puma560())
    comment = ET.fromstring(urdf, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))[1].text
    assert "link 1 (massless-inertia, triangle); link 3 (triangle)" in comment and "balanceinertia" in comment
    with pytest.raises(ValueError, match="inertia"):
        mujoco.MjModel.from_xml_string(urdf)
    assert yourdfpy.URDF.load(io.StringIO(urdf)).validate()  # still a valid URDF
    assert "waived" not in to_urdf(zerog.puma560(as_published=False))


def test_urdf_in_yourdfpy(rng):
    """An independent URDF reader: valid, the same tool pose as zerog.fk, the D-H frames, limits and inertials."""
    for name in MAIN + ["puma560-mdh-consistent", "prismatic-modified"]:
        arm = ARMS[name]
        urdf = to_urdf(arm)
        u = yourdfpy.URDF.load(io.StringIO(urdf))
        assert u.validate(), name
        assert u.actuated_joint_names == [f"joint{k + 1}" for k in range(arm.n)]
        _names_are_valid(ET.fromstring(urdf), ("robot", "link", "joint"))
        massive = _massive_links(urdf, arm)
        for k, (lname, lk) in enumerate(zip(massive, arm.links)):
            joint = u.joint_map[f"joint{k + 1}"]
            if math.isfinite(lk.limits[0]):
                assert (joint.limit.lower, joint.limit.upper) == lk.limits
            inertial = u.link_map[lname].inertial
            assert inertial.mass == lk.mass and np.array_equal(inertial.inertia, np.array(lk.inertia))
            assert np.array_equal(inertial.origin[:3, 3], lk.com) and np.array_equal(inertial.origin[:3, :3], np.eye(3))
        for q in random_q(arm, rng, (10,)):
            u.update_cfg(dict(zip(u.actuated_joint_names, q)))
            assert np.max(np.abs(u.get_transform("tool", "world") - zerog.fk(arm, q))) < 1e-12, name
            F = zerog.frames(arm, q)
            for k, lname in enumerate(massive):
                assert np.max(np.abs(u.get_transform(lname, "world") - F[k + 1])) < 1e-12, (name, lname)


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
                 "jnt_pos", "jnt_axis"):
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


def _xml_path(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("name", MAIN)
def test_mjcf_tool_site_frames_and_torques(name, rng, tmp_path):
    """Loaded from a file: the site 'tool' is zerog.fk's pose, bodies the D-H frames, mj_inverse zerog's torques."""
    arm = ARMS[name]
    q, qd, qdd = _states(arm, rng, 40)
    for fname, field in (("orbit", Orbit()), ("ground", Ground()), ("offload", Offload.paper(arm))):
        m = mujoco.MjModel.from_xml_path(_xml_path(tmp_path, f"{fname}.xml", to_mjcf(arm, field)))
        assert np.array_equal(m.opt.gravity, (0.0, 0.0, -field.g))
        _close(_mj_inverse(m, q, qd, qdd), zerog.inverse_dynamics(arm, field, q, qd, qdd), rel=1e-10)
    d = mujoco.MjData(m)
    tool = m.site("tool").id
    for qi in q[:15]:
        d.qpos[:] = qi
        mujoco.mj_kinematics(m, d)
        T, F = zerog.fk(arm, qi), zerog.frames(arm, qi)
        assert np.max(np.abs(d.site_xpos[tool] - T[:3, 3])) < 1e-12
        assert np.max(np.abs(d.site_xmat[tool].reshape(3, 3) - T[:3, :3])) < 1e-12
        for k in range(arm.n):
            b = m.body(f"link{k + 1}").id
            assert np.max(np.abs(d.xpos[b] - F[k + 1, :3, 3])) < 1e-12
            assert np.max(np.abs(d.xmat[b].reshape(3, 3) - F[k + 1, :3, :3])) < 1e-12


def test_mjcf_paper_arm_gives_the_printed_equations(rng):
    """The paper's Eq. 7–8 (no lateral offset d3 there): ground (a = g) and its offload (M = m, a = −δ·g)."""
    arm = zerog.paper_arm(d3=0.0)
    m2, m3 = arm.links[1].mass, arm.links[2].mass
    q, qd, qdd = _states(arm, rng, 40)
    for field, (M2, M3, a) in ((Ground(), (0.0, 0.0, 9.81)), (Offload.paper(arm), (m2, m3, 0.005 * 9.81))):
        printed = paper_printed_torques(q, qd, qdd, M2=M2, M3=M3, a=a)
        _close(_mj_inverse(mujoco.MjModel.from_xml_string(to_mjcf(arm, field)), q, qd, qdd), printed, rel=1e-10)
    _, m = _load_urdf(arm)  # the URDF in MuJoCo at 9.81 m/s²: the printed ground torques too
    _close(_mj_inverse(m, q, qd, qdd), paper_printed_torques(q, qd, qdd, M2=0.0, M3=0.0, a=9.81), rel=1e-10)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mjcf_geometry_is_visual_only(name, rng):
    """Capsules and spheres neither collide nor weigh: masses and inertias are the arm's, the same without them."""
    arm = ARMS[name]
    field = Offload(added_mass=(1.5,) * arm.n, unloading_error=-0.005)
    xml = to_mjcf(arm, field)
    m = mujoco.MjModel.from_xml_string(xml)
    root = ET.fromstring(xml)
    for parent in root.iter():
        for geom in [c for c in parent if c.tag == "geom"]:
            parent.remove(geom)
    bare = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    assert bare.ngeom == 0 and m.ngeom >= 2 * arm.n
    for attr in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass"):
        assert np.array_equal(getattr(m, attr), getattr(bare, attr)), attr
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)
    for k, lk in enumerate(arm.links):  # the arm's own numbers (1e-12 where MuJoCo needs a positive value)
        b = m.body(f"link{k + 1}").id
        assert m.body_mass[b] == (lk.mass if lk.mass > 0 else 1e-12)
        assert m.body_geomnum[b] >= 1  # something to see on every link
        ev = np.linalg.eigvalsh(np.array(lk.inertia)) if np.any(lk.inertia) else np.full(3, 1e-12)
        assert np.allclose(np.sort(m.body_inertia[b]), ev, rtol=1e-12, atol=1e-15)
        assert np.max(np.abs(m.body_ipos[b] - lk.com)) < 1e-15
    q, qd, qdd = _states(arm, rng, 20)
    _close(_mj_inverse(m, q, qd, qdd), _mj_inverse(bare, q, qd, qdd), rel=1e-14)


def _capsule_ends(m, d, g):
    half = m.geom_size[g, 1] * d.geom_xmat[g].reshape(3, 3)[:, 2]
    return d.geom_xpos[g] - half, d.geom_xpos[g] + half


@pytest.mark.parametrize("name", ["paper", "puma560-consistent", "puma560-mdh-consistent", "ur5"])
def test_mjcf_capsules_follow_the_dh_segments(name, rng):
    """Link k's capsules run O(k-1) → O(k-1) + d·z(k-1) → O(k) (standard) or O(k-1) → O(k-1) + a·x(k-1) → O(k)
    (modified), in the world at random postures, from zerog.frames; the joint cylinder sits on the joint axis."""
    arm = ARMS[name]
    m = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    d = mujoco.MjData(m)
    for q in random_q(arm, rng, (10,)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        F = zerog.frames(arm, q)
        for k, lk in enumerate(arm.links):
            O0, O1 = F[k, :3, 3], F[k + 1, :3, 3]
            if arm.convention == "standard":
                corner, axis_at, axis = O0 + lk.d * F[k, :3, 2], O0, F[k, :3, 2]
                first, second = ("d", lk.d), ("a", lk.a)
            else:
                corner, axis_at, axis = O0 + lk.a * F[k, :3, 0], O1, F[k + 1, :3, 2]
                first, second = ("a", lk.a), ("d", lk.d)
            for (seg, length), (p0, p1) in ((first, (O0, corner)), (second, (corner, O1))):
                gname = f"link{k + 1}_{seg}"
                if abs(length) < 1e-9:
                    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname) == -1
                    continue
                g = m.geom(gname).id
                assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
                ends = np.array(_capsule_ends(m, d, g))  # a capsule is symmetric: either way round
                assert min(np.max(np.abs(ends - (p0, p1))), np.max(np.abs(ends - (p1, p0)))) < 1e-12, gname
            g = m.geom(f"link{k + 1}_joint").id
            assert np.max(np.abs(d.geom_xpos[g] - axis_at)) < 1e-12
            assert abs(abs(d.geom_xmat[g].reshape(3, 3)[:, 2] @ axis) - 1) < 1e-12
            if lk.mass > 0:
                g = m.geom(f"link{k + 1}_com").id
                assert np.max(np.abs(d.geom_xpos[g] - F[k + 1, :3, :3] @ lk.com - O1)) < 1e-12


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mjcf_joint_ranges_are_the_limits_and_names_are_valid(name):
    arm = ARMS[name]
    xml = to_mjcf(arm, Offload.paper(arm))
    root = ET.fromstring(xml)
    assert root.find("compiler").get("angle") == "radian"  # so range is read in rad
    m = mujoco.MjModel.from_xml_string(xml)
    for k, lk in enumerate(arm.links):
        lo, hi = lk.limits
        if math.isinf(lo):
            assert not m.jnt_limited[k]
        else:
            assert m.jnt_limited[k] and tuple(m.jnt_range[k]) == (lo, hi)
            el = root.find(f".//joint[@name='q{k + 1}']")
            assert el.get("limited") == "true" and tuple(map(float, el.get("range").split())) == (lo, hi)
    _names_are_valid(root, ("body", "joint", "geom", "site"))


def test_mjcf_refuses_a_one_sided_limit_and_a_bad_radius():
    one_sided = zerog.Arm([Link(a=0.3, mass=1.0, com=(-0.1, 0, 0), inertia=(0.01, 0.01, 0.01), limits=(0.0, math.inf))])
    with pytest.raises(ExportError, match=r"link 1 \(''\): joint limits \(0.0, inf\) rad have one infinite end"):
        to_mjcf(one_sided)
    for bad in (0.0, -1.0, math.nan, "thick"):
        with pytest.raises(ExportError, match="radius = .*; expected a positive finite number of metres"):
            to_mjcf(zerog.paper_arm(), radius=bad)
    m = mujoco.MjModel.from_xml_string(to_mjcf(zerog.paper_arm(), radius=0.02))
    assert m.geom_size[m.geom("link2_a").id, 0] == 0.02


def test_cli_export_mjcf_field_choice(tmp_path):
    """`--field orbit|ground|offload` sets the MJCF's gravity (and offload's unloading); orbit by default."""
    from typer.testing import CliRunner

    from zerog.cli import app

    arm = zerog.paper_arm()
    runner = CliRunner()
    for field, g in ((None, 0.0), ("orbit", 0.0), ("ground", 9.81), ("offload", 9.81)):
        out = tmp_path / f"{field}.xml"
        res = runner.invoke(app, ["export", "paper", "--format", "mjcf", "--out", str(out)]
                            + ([] if field is None else ["--field", field]))
        assert res.exit_code == 0, res.output
        m = mujoco.MjModel.from_xml_path(str(out))
        assert tuple(m.opt.gravity) == (0.0, 0.0, -g)
        assert out.read_text().count("gravcomp=") == (2 if field == "offload" else 0)
    q = np.array([[0.3, -0.4, 0.9]])
    _close(_mj_inverse(m, q, 0 * q, 0 * q), zerog.inverse_dynamics(arm, Offload.paper(arm), q, 0 * q, 0 * q), rel=1e-10)
    res = runner.invoke(app, ["export", "paper", "--format", "mjcf", "--field", "vacuum"])
    assert res.exit_code == 2 and "--field 'vacuum'" in res.output and "orbit, ground or offload" in res.output
    res = runner.invoke(app, ["export", "paper", "--format", "urdf", "--field", "ground"])
    assert res.exit_code == 2 and "URDF carries no gravity" in res.output
    res = runner.invoke(app, ["export", "ur5", "--format", "urdf", "--out", str(tmp_path / "ur5.urdf")])
    assert res.exit_code == 0 and mujoco.MjModel.from_xml_path(str(tmp_path / "ur5.urdf")).njnt == 6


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
