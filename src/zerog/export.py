"""Write an arm out as URDF or as MuJoCo's MJCF.

:func:`to_urdf` writes the arm as a URDF robot, :func:`to_mjcf` as the MuJoCo
model the cross-check uses (:func:`zerog.crosscheck.mujoco.build`), and
:func:`export` picks one by name. SI units (m, rad, kg, kg·m²) in both.

URDF layout
-----------
URDF has no world pose and rotates (or slides) each child link about an
``axis`` through the child's own origin. The chain written is::

    world ──fixed (arm.base)──> base_link                                 frame 0
      modified D-H, per joint k:
        ──joint k (origin Rx(α)·Tx(a)·Rz(θ)·Tz(d), axis z)──> link k      D-H frame k
      standard D-H, per joint k:
        ──joint k (origin identity, axis z)──> joint k frame               massless
        ──fixed (origin Rz(θ)·Tz(d)·Tx(a)·Rx(α))──> link k                D-H frame k
    link n ──fixed (arm.tool)──> tool

so that every link that carries mass has the zerog D-H link frame as its
frame, and its ``<inertial>`` holds the zerog numbers as they are: mass, the
centre of mass as the inertial origin (rpy 0) and the full inertia tensor
about the centre of mass in the link frame. Under standard D-H joint k turns
about z(k-1) through origin k-1, which is not an axis through frame k's origin
(unless a_k = 0), so a massless link per joint carries the joint: frame
"joint k frame" = frame k-1 turned by q_k, and a fixed joint adds the constant
part of the D-H transform (Rz(θ+q)·Tz(d)·Tx(a)·Rx(α) = Rz(q)·Rz(θ)·Tz(d)·Tx(a)·Rx(α);
for a prismatic joint Tz(q) likewise comes first). Under modified D-H the joint
acts about the child's own z, so one URDF joint per link suffices.

Joints are named ``joint1`` … ``jointn``, in the arm's order; links carry the
arm's link names made valid XML identifiers (NCName: ``"upper arm"`` →
``upper_arm``, see :func:`xml_name`) and unique, with the arm's own names in
the header comment. A revolute joint with no limits at all becomes
``continuous``; a prismatic joint, or a joint with one infinite limit, cannot
be written (URDF limits are finite) and raises :class:`ExportError`. The
``effort`` and ``velocity`` URDF requires of ``<limit>`` come from the arm's
published actuator data where zerog has it (:data:`ACTUATOR_DATA`: the UR5's
150/150/150/28/28/28 N·m and 180°/s), else they are 0, "not known"
(:data:`DEFAULT_EFFORT`, :data:`DEFAULT_VELOCITY`); values passed as
``effort=``/``velocity=`` win. A comment in the file's header and in each
joint says which. (MuJoCo reads effort > 0 as the joint's
``actuatorfrcrange`` and 0 as no clamp, and ignores velocity; a tool that
enforces them may read 0 as "cannot move": pass real values for such a tool.)

MuJoCo and this URDF
--------------------
MuJoCo's URDF importer fuses fixed-joint (static) bodies into their parents by
default, which would drop the ``tool`` body and merge each standard-D-H link
into its joint frame, and it refuses a moving body with zero mass (the
massless joint frames, a massless link) or zero principal inertia (a point
mass such as the paper arm's links 2 and 3). The URDF therefore carries
MuJoCo's own extension element (other URDF readers ignore it; leave it out
with ``mujoco=False``)::

    <mujoco><compiler fusestatic="false" boundmass="1e-12" boundinertia="1e-12"/></mujoco>

which keeps every link as a body (so ``tool`` and each D-H frame can be read
off ``data.xpos``/``xmat``) and lifts masses and principal moments below
1e-12 kg, kg·m² to that floor — the floor the cross-check uses for the same
bodies (:data:`zerog.crosscheck.mujoco.POINT_INERTIA`); its effect on joint
torques is of order 1e-12 × (accelerations, g). The numbers in the URDF stay
the zerog ones (zero where zerog has zero).

MJCF
----
:func:`to_mjcf` writes ``MjSpec.to_xml()`` of the cross-check model. MuJoCo's
XML writer prints numbers with ``%g`` (6 significant digits; ``0.707107`` for
cos 45°), which moves torques by ~1e-8 relative; every number the model is
built from (body poses, inertials, joint axes and anchors, gravity) is
rewritten at full double precision from the spec. An :class:`~zerog.Offload`
field's unloading force, which the cross-check applies at run time through
``xfrc_applied``, is written as the ``gravcomp`` of each device body (an
upward force at that body's centre of mass, the suspension point), so the
MJCF alone carries the compound force field; ``mj_inverse`` counts it among
the passive forces, so ``qfrc_inverse`` is the joint torque.

On top of the cross-check model the MJCF has what a user needs to look at it
and run it: ``<option gravity>`` always written (the field's; 0 in orbit),
``range`` on every limited joint (rad, the compiler's ``angle="radian"``),
and visual geometry that changes no number of the dynamics — capsules along
the D-H segments, a cylinder on each joint axis, spheres at the centres of
mass and suspension points, a site at the tool frame — with ``contype="0"
conaffinity="0" density="0"`` and ``<compiler inertiafromgeom="false">`` (see
:func:`to_mjcf`).
"""

from __future__ import annotations

import math
import re
import unicodedata
import xml.etree.ElementTree as ET
from typing import Sequence
from pathlib import Path

import numpy as np

from .arm import Arm
from .errors import ExportError, OutputError, ShapeError
from .crosscheck.mujoco import build
from .fields import Offload, Orbit
from .report.files import check_target_file
from .report.outdir import claim, write_run

__all__ = [
    "FORMATS",
    "ExportError",
    "export",
    "export_file",
    "to_urdf",
    "to_mjcf",
    "matrix_to_rpy",
    "rpy_to_matrix",
    "MUJOCO_MASS_FLOOR",
    "ACTUATOR_DATA",
    "DEFAULT_EFFORT",
    "DEFAULT_VELOCITY",
    "xml_name",
    "actuator_limits",
]

#: The export formats :func:`export` knows.
FORMATS = ("urdf", "mjcf")

#: Lower bound on mass (kg) and principal inertia (kg·m²) the URDF's MuJoCo
#: extension asks MuJoCo's compiler for (``boundmass`` / ``boundinertia``);
#: the same value as :data:`zerog.crosscheck.mujoco.POINT_INERTIA`.
MUJOCO_MASS_FLOOR = 1e-12


#: Published actuator limits of catalogue arms, by arm name: per joint the
#: largest torque (N·m, URDF ``effort``) and speed (rad/s, URDF ``velocity``),
#: and where they come from. The UR5 (CB3): Universal Robots, "Max. joint
#: torques" (support article; 150 N·m on the base, shoulder and elbow, 28 N·m
#: on the wrists) and the UR5 user manual (CB3, v3.13: 180°/s on every joint),
#: the figures Universal Robots' ROS 2 description carries in its
#: ``config/ur5/joint_limits.yaml``. The paper arm and the PUMA 560 tables
#: publish none.
ACTUATOR_DATA: dict[str, tuple[tuple[float, ...], tuple[float, ...], str]] = {
    "ur5": ((150.0, 150.0, 150.0, 28.0, 28.0, 28.0), (math.pi,) * 6,
            "Universal Robots: Max. joint torques article; UR5 CB3 user manual v3.13, 180 deg/s"),
}

#: URDF ``effort`` (N·m or N) and ``velocity`` (rad/s or m/s) written for a
#: joint whose arm has no actuator data and for which none is given: 0, read
#: as "not known". URDF requires both attributes; MuJoCo's URDF reader takes
#: effort 0 as "no force clamp" and ignores velocity, but a simulator or
#: planner that enforces them may read 0 as "cannot move": pass real values
#: with ``to_urdf(..., effort=..., velocity=...)`` for such tools.
DEFAULT_EFFORT = 0.0
DEFAULT_VELOCITY = 0.0


def actuator_limits(arm: Arm, effort=None, velocity=None) -> tuple[np.ndarray, np.ndarray, str, str]:
    """Per-joint (effort, velocity) for the URDF ``<limit>``, and where each comes from.

    ``effort``/``velocity`` given (a number or one per joint) win; else the
    arm's published data (:data:`ACTUATOR_DATA`, matched by the arm's name and
    joint count); else :data:`DEFAULT_EFFORT` / :data:`DEFAULT_VELOCITY`. The
    sources are ``"given"``, ``"published"`` or ``"default"``.

    >>> import zerog
    >>> e, v, e_src, v_src = actuator_limits(zerog.paper_arm())
    >>> e.tolist(), e_src, actuator_limits(zerog.ur5(), velocity=2.0)[2:]
    ([0.0, 0.0, 0.0], 'default', ('published', 'given'))
    """
    n = arm.n
    data = ACTUATOR_DATA.get(arm.name)
    if data is not None and (len(data[0]) != n or len(data[1]) != n):
        data = None

    def pick(value, what: str, k: int) -> tuple[np.ndarray, str]:
        if value is not None:
            return _per_joint(value, n, what), "given"
        if data is not None:
            return np.array(data[k], dtype=float), "published"
        return np.full(n, DEFAULT_EFFORT if k == 0 else DEFAULT_VELOCITY), "default"

    e, e_src = pick(effort, "effort", 0)
    v, v_src = pick(velocity, "velocity", 1)
    return e, v, e_src, v_src


def _source_text(arm: Arm, source: str) -> str:
    if source == "given":
        return "given to the exporter"
    if source == "published":
        return f"published data of the {arm.name} ({ACTUATOR_DATA[arm.name][2]})"
    return "zerog's default 0, meaning not known (the arm carries no actuator data; pass real values for a tool that enforces them)"


# ---- rotations ---------------------------------------------------------------


def rpy_to_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll–pitch–yaw as a rotation: R = Rz(yaw)·Ry(pitch)·Rx(roll).

    Parameters
    ----------
    rpy : (..., 3) array, rad

    Returns
    -------
    (..., 3, 3) array

    >>> bool(np.allclose(rpy_to_matrix([0.0, 0.0, math.pi / 2]), [[0, -1, 0], [1, 0, 0], [0, 0, 1]]))
    True
    """
    rpy = np.asarray(rpy, dtype=float)
    if rpy.shape[-1:] != (3,):
        raise ShapeError(f"rpy has shape {rpy.shape}; expected (..., 3) angles (roll, pitch, yaw) in rad")
    cr, sr = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    cp, sp = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cy, sy = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_rpy(R) -> np.ndarray:
    """Roll, pitch, yaw (rad) with R = Rz(yaw)·Ry(pitch)·Rx(roll), URDF's ``rpy``.

    Pitch lies in [-π/2, π/2], roll and yaw in [-π, π]. At gimbal lock
    (pitch = ±π/2, where only roll ∓ yaw is defined) the split between roll
    and yaw is arbitrary but the angles still give back R to rounding: roll
    comes from the last row, then yaw from the two columns that Rx(roll)
    leaves, and pitch from what remains, so no step divides by cos(pitch)
    and near gimbal lock the error in R stays at rounding level.

    Parameters
    ----------
    R : (..., 3, 3) rotation matrices

    Returns
    -------
    (..., 3) array (roll, pitch, yaw)

    >>> matrix_to_rpy(rpy_to_matrix([0.1, -0.2, 0.3])).round(12).tolist()
    [0.1, -0.2, 0.3]
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ShapeError(f"R has shape {R.shape}; expected (..., 3, 3) rotation matrices")
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    cr, sr = np.cos(roll), np.sin(roll)
    # R·Rx(roll)ᵀ = Rz(yaw)·Ry(pitch); its y column is (-sin yaw, cos yaw, 0).
    yaw = np.arctan2(sr * R[..., 0, 2] - cr * R[..., 0, 1], cr * R[..., 1, 1] - sr * R[..., 1, 2])
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Rz(yaw)ᵀ·R has first column (cos pitch, 0, -sin pitch).
    pitch = np.arctan2(-R[..., 2, 0], cy * R[..., 0, 0] + sy * R[..., 1, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


# ---- small helpers -----------------------------------------------------------


def _num(x: float) -> str:
    """A float written so that reading it back gives the same double (``-0.0`` written as 0)."""
    return repr(float(x) + 0.0)


def _nums(values) -> str:
    return " ".join(_num(v) for v in np.ravel(values))


def _origin(parent: ET.Element, T: np.ndarray, *, rpy=None) -> None:
    rpy = matrix_to_rpy(T[:3, :3]) if rpy is None else rpy
    ET.SubElement(parent, "origin", xyz=_nums(T[:3, 3]), rpy=_nums(rpy))


def _unique(name: str, used: set[str]) -> str:
    out, k = name, 2
    while out in used:
        out, k = f"{name}_{k}", k + 1
    used.add(out)
    return out


def xml_name(text: str, fallback: str) -> str:
    """``text`` as an XML NCName of ASCII letters, digits, ``_``, ``.``, ``-``: a valid identifier.

    Accents are dropped (``é`` → ``e``), every other character outside that set
    becomes ``_`` (runs of them one ``_``; no ``_``, ``.`` or ``-`` at the
    ends), and a name that does not start with a letter gets the prefix
    ``_``. A name with no letter or digit left becomes ``fallback``.

    >>> xml_name("upper arm", "link2"), xml_name('elbow <"&> 1', "x"), xml_name("2nd", "x"), xml_name("", "link3")
    ('upper_arm', 'elbow_1', '_2nd', 'link3')
    """
    ascii_ = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    out = re.sub(r"[^A-Za-z0-9_.-]+", "_", ascii_).strip("_.-")
    if not re.search(r"[A-Za-z0-9]", out):
        return fallback
    return out if re.match(r"[A-Za-z_]", out) else "_" + out


def _comment_text(text: str) -> str:
    """``text`` padded for an XML comment, with no ``--`` (which a comment may not hold)."""
    return " " + re.sub(r"-(?=-)", "- ", text).rstrip("-") + " "


def _per_joint(value, n: int, what: str) -> np.ndarray:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (n,))
    except (TypeError, ValueError):
        raise ExportError(f"{what} = {value!r}; expected a number or {n} numbers (one per joint)") from None
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ExportError(f"{what} = {value!r}; expected finite numbers ≥ 0")
    return arr


# ---- URDF --------------------------------------------------------------------


def to_urdf(
    arm: Arm,
    *,
    name: str | None = None,
    effort: float | Sequence[float] | None = None,
    velocity: float | Sequence[float] | None = None,
    mujoco: bool = True,
) -> str:
    """The arm as a URDF robot (see the module docstring for the layout).

    Parameters
    ----------
    arm : Arm
    name : str, optional
        The robot's name; default the arm's name, or ``"arm"``.
    effort, velocity : float or (n,) floats, optional
        URDF ``<limit>`` effort (N·m or N) and velocity (rad/s or m/s).
        Default: the arm's published actuator data (:data:`ACTUATOR_DATA`,
        today the UR5), else 0 (:data:`DEFAULT_EFFORT`, "not known"). A
        comment in each joint says which.
    mujoco : bool
        Add MuJoCo's ``<mujoco><compiler .../></mujoco>`` extension (keep
        static bodies, floor masses and inertias at 1e-12) so that
        ``mujoco.MjModel.from_xml_string`` loads the file as is.

    Link names are the arm's link names made valid XML identifiers
    (:func:`xml_name`: ``"upper arm"`` → ``upper_arm``; ``link<k>`` for an
    unnamed one), then unique with a ``_2``, ``_3`` … suffix where they repeat
    or clash with ``world``, ``base_link``, ``tool`` or a joint frame; the
    robot's name likewise. The arm's own names are kept in a comment.

    Raises
    ------
    ExportError
        For a prismatic joint, or a joint with one infinite limit: URDF needs
        finite limits there (give them with ``arm.with_link(k, limits=(lo, hi))``).

    >>> import zerog
    >>> urdf = to_urdf(zerog.paper_arm())
    >>> urdf.count('type="revolute"'), urdf.count('<inertial>')
    (3, 3)
    """
    n = arm.n
    effort_, velocity_, effort_src, velocity_src = actuator_limits(arm, effort, velocity)
    for k, lk in enumerate(arm.links):
        lo, hi = lk.limits
        unlimited_revolute = lk.revolute and math.isinf(lo) and math.isinf(hi)
        if not unlimited_revolute and (math.isinf(lo) or math.isinf(hi)):
            unit = "rad" if lk.revolute else "m"
            raise ExportError(
                f"link {k + 1} ({lk.name!r}): {lk.joint} joint limits ({lo!r}, {hi!r}) {unit} cannot be written to URDF, "
                "which needs finite lower and upper limits for a prismatic joint or a limited revolute one "
                f"(a revolute joint with no limits at all becomes 'continuous'); give finite limits with "
                f"arm.with_link({k}, limits=(lo, hi)) (0-based index)"
            )

    used = {"world", "base_link", "tool"}
    frame_names = (
        [_unique(f"joint{k + 1}_frame", used) for k in range(n)] if arm.convention == "standard" else []
    )
    link_names = [_unique(xml_name(lk.name, f"link{k + 1}"), used) for k, lk in enumerate(arm.links)]

    robot_name = name if name is not None else (arm.name or "arm")
    robot = ET.Element("robot", name=xml_name(robot_name, "arm"))
    robot.append(ET.Comment(_comment_text(
        f"written by zerog from arm {robot_name!r}: {n} joints, {arm.convention} D-H; every massive link's frame "
        "is its D-H link frame; SI units (m, rad, kg, kg m^2). Links: "
        + ", ".join(f"{ln} = link {k + 1} {lk.name!r}" for k, (ln, lk) in enumerate(zip(link_names, arm.links)))
        + (f". Joint limit effort and velocity: {_source_text(arm, effort_src)}." if effort_src == velocity_src else
           f". Joint limit effort: {_source_text(arm, effort_src)}; velocity: {_source_text(arm, velocity_src)}.")
    )))
    waived = [f"link {k + 1} ({', '.join(sorted(lk.waive))})" for k, lk in enumerate(arm.links) if lk.waive]
    if waived:
        robot.append(ET.Comment(_comment_text(
            "published inertias kept as they are, with physical checks waived: " + "; ".join(waived) + ". MuJoCo "
            "refuses an inertia that breaks the triangle inequality: its compiler option balanceinertia=\"true\" "
            "loads it with the inertia adjusted to obey it (torques then differ from zerog's); or export a "
            "physically consistent variant of the arm.")))
    if mujoco:
        ext = ET.SubElement(robot, "mujoco")
        ET.SubElement(ext, "compiler", fusestatic="false",
                      boundmass=_num(MUJOCO_MASS_FLOOR), boundinertia=_num(MUJOCO_MASS_FLOOR))

    def link(lname: str) -> ET.Element:
        return ET.SubElement(robot, "link", name=lname)

    def fixed(jname: str, parent: str, child: str, T: np.ndarray, rpy=None) -> None:
        j = ET.SubElement(robot, "joint", name=jname, type="fixed")
        _origin(j, T, rpy=rpy)
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)

    link("world")
    fixed("base_joint", "world", "base_link", np.array(arm.base))
    link("base_link")

    parent = "base_link"
    for k, lk in enumerate(arm.links):
        jname = f"joint{k + 1}"
        lo, hi = lk.limits
        jtype = "prismatic" if not lk.revolute else ("continuous" if math.isinf(lo) else "revolute")
        ct, st, ca, sa = math.cos(lk.theta), math.sin(lk.theta), math.cos(lk.alpha), math.sin(lk.alpha)
        if arm.convention == "standard":
            # joint about z(k-1) through origin k-1, then the constant Rz(θ)·Tz(d)·Tx(a)·Rx(α)
            origin, origin_rpy = np.eye(4), (0.0, 0.0, 0.0)
            child = frame_names[k]
            offset = np.eye(4)
            offset[:3, 3] = (lk.a * ct, lk.a * st, lk.d)
            offset_rpy = (lk.alpha, 0.0, lk.theta)  # Rz(θ)·Rx(α) is rpy (α, 0, θ) exactly
        else:
            # Rx(α)·Tx(a)·Rz(θ)·Tz(d), then the joint about the link's own z
            origin = np.array([[ct, -st, 0.0, lk.a], [st * ca, ct * ca, -sa, -sa * lk.d],
                               [st * sa, ct * sa, ca, ca * lk.d], [0.0, 0.0, 0.0, 1.0]])
            origin_rpy, child = None, link_names[k]
        j = ET.SubElement(robot, "joint", name=jname, type=jtype)
        _origin(j, origin, rpy=origin_rpy)
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "axis", xyz="0 0 1")
        lim = {"effort": _num(effort_[k]), "velocity": _num(velocity_[k])}
        if jtype != "continuous":
            lim = {"lower": _num(lo), "upper": _num(hi), **lim}
        eu, vu = ("N m", "rad/s") if lk.revolute else ("N", "m/s")
        j.append(ET.Comment(_comment_text(
            f"effort {effort_[k]:g} {eu} ({effort_src}), velocity {velocity_[k]:g} {vu} ({velocity_src}); see the header")))
        ET.SubElement(j, "limit", lim)
        if arm.convention == "standard":
            link(child)
            fixed(f"{jname}_offset", child, link_names[k], offset, rpy=offset_rpy)

        body = link(link_names[k])
        inertial = ET.SubElement(body, "inertial")
        ET.SubElement(inertial, "origin", xyz=_nums(lk.com), rpy=_nums((0.0, 0.0, 0.0)))
        ET.SubElement(inertial, "mass", value=_num(lk.mass))
        I = np.array(lk.inertia)
        ET.SubElement(inertial, "inertia", ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]),
                      iyy=_num(I[1, 1]), iyz=_num(I[1, 2]), izz=_num(I[2, 2]))
        parent = link_names[k]

    fixed("tool_joint", parent, "tool", np.array(arm.tool))
    link("tool")
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


# ---- MJCF --------------------------------------------------------------------


#: Colours (rgba) of the MJCF's visual geometry.
_RGBA = {"link": ("0.62 0.66 0.74 1", "0.86 0.56 0.24 1"), "joint": "0.22 0.22 0.25 1", "com": "0.85 0.12 0.12 1",
         "device": "0.15 0.75 0.3 0.45", "tool": "0.95 0.8 0.15 1", "base": "0.4 0.4 0.4 1"}

#: Visual radius of the MJCF's capsules, as a fraction of the arm's D-H length
#: Σ(|a| + |d|) + |tool offset| (a paper arm of 2.4 m gets 6 cm, a UR5 3 cm).
RADIUS_FRACTION = 0.025


def to_mjcf(arm: Arm, field=None, *, radius: float | None = None) -> str:
    """The arm in ``field`` (default :class:`~zerog.Orbit`: no gravity) as MuJoCo MJCF to look at and to simulate.

    The model is :func:`zerog.crosscheck.mujoco.build`'s, written with
    ``MjSpec.to_xml()``; numbers are rewritten at full precision and an
    offload field's unloading forces become ``gravcomp`` (module docstring).
    Joints ``q1`` … ``qn`` in the arm's order, bodies ``link1`` … ``linkn``
    in their D-H frames. On top of that model:

    - ``<option gravity>`` is the field's, always written (0 in orbit);
    - each joint with finite limits is ``limited="true"`` with ``range`` its
      limits (rad, ``<compiler angle="radian">``; m for a prismatic joint);
      a joint with no limits is unlimited;
    - visual geometry, which neither collides (``contype="0"
      conaffinity="0"``) nor weighs anything (``density="0"``, and
      ``<compiler inertiafromgeom="false">``: each body's mass and inertia
      stay the explicit ``<inertial>``): per link a capsule along each D-H
      segment (``link<k>_d`` along the offset d on the joint axis,
      ``link<k>_a`` along the common normal a; a segment of zero length is
      left out), a cylinder on the joint axis (``link<k>_joint``), a sphere
      at the centre of mass (``link<k>_com``, links with mass); a sphere at
      each suspension point (``device<k>_point``), a capsule to the tool
      frame (``tool_segment``) and a site ``tool`` at the tool frame, whose
      pose is :func:`zerog.fk`'s. Under standard D-H both segments of link k
      are fixed in body k (from origin k-1 along z(k-1) by d, then along x(k)
      by a); under modified D-H the a segment runs along x(k-1) in body k-1
      and the d segment along z(k) in body k. A prismatic joint's d capsule
      is drawn at its q = 0 length and slides with the link.

    Parameters
    ----------
    radius : float, optional
        Capsule radius, m; default :data:`RADIUS_FRACTION` of the arm's D-H
        length (1 cm for an arm of zero length).

    Raises
    ------
    ExportError
        For a joint with one finite and one infinite limit (MJCF ranges are
        finite), or a radius that is not a positive finite number.
    zerog.crosscheck.mujoco.CrosscheckError
        Where the cross-check cannot represent the arm or field (a singular
        or triangle-breaking inertia; the 'vertical' added-mass model).
    """
    import mujoco

    for k, lk in enumerate(arm.links):
        lo, hi = lk.limits
        if math.isinf(lo) != math.isinf(hi):
            unit = "rad" if lk.revolute else "m"
            raise ExportError(
                f"link {k + 1} ({lk.name!r}): joint limits ({lo!r}, {hi!r}) {unit} have one infinite end, which an MJCF "
                f"range cannot hold; expected both finite or both infinite; give them with arm.with_link({k}, limits=(lo, hi)) "
                "(0-based index)"
            )
    field = Orbit() if field is None else field
    r = _radius(arm, radius)
    mj = build(arm, field)
    root = ET.fromstring(mj.spec.to_xml(), parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    _exact_numbers(root, mj.spec)

    g = -float(mj.model.opt.gravity[2])
    bodies = {el.get("name"): el for el in root.iter("body")}
    for b, force in zip(mj.lift_bodies, mj.lift_forces):
        mass = float(mj.model.body_mass[b])
        if force != 0.0:
            # gravcomp·mass·g upward at the body's centre of mass = the unloading force
            bodies[mujoco.mj_id2name(mj.model, mujoco.mjtObj.mjOBJ_BODY, b)].set("gravcomp", _num(force / (mass * g)))

    compiler = root.find("compiler")
    if compiler is None:
        compiler = ET.Element("compiler")
        root.insert(0, compiler)
    compiler.set("angle", "radian")
    compiler.set("inertiafromgeom", "false")
    option = root.find("option")
    if option is None:
        option = ET.Element("option")
        root.insert(list(root).index(compiler) + 1, option)
    option.set("gravity", _nums(mj.spec.option.gravity))
    joints = {el.get("name"): el for el in root.iter("joint")}
    for k, lk in enumerate(arm.links):
        lo, hi = lk.limits
        if math.isfinite(lo):
            joints[f"q{k + 1}"].set("limited", "true")
            joints[f"q{k + 1}"].set("range", _nums((lo, hi)))
        else:
            joints[f"q{k + 1}"].set("limited", "false")
    _add_visuals(arm, mj.spec, bodies, r)

    field_text = {"Orbit": "orbit (no gravity)", "Ground": f"ground, plain gravity {g:g} m/s^2"}.get(
        type(field).__name__, f"offload: gravity {g:g} m/s^2, unloading forces as each device body's gravcomp")
    root.insert(0, ET.Comment(_comment_text(
        f"written by zerog from arm {arm.name or 'arm'!r}: {arm.n} joints q1..q{arm.n}, {arm.convention} D-H, bodies "
        f"link1..link{arm.n} in their D-H frames; SI units, angles in rad; field {field_text}. Joint ranges are the "
        "arm's limits. The geoms are for looking at only: no contacts (contype/conaffinity 0), no mass (density 0; "
        "inertia from the explicit inertials); site 'tool' is the tool frame."
        + (" Each offload device body sits at its suspension point." if isinstance(field, Offload) else "")
    )))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _radius(arm: Arm, radius) -> float:
    if radius is None:
        length = sum(abs(lk.a) + abs(lk.d) for lk in arm.links) + float(np.linalg.norm(np.array(arm.tool)[:3, 3]))
        return RADIUS_FRACTION * length if length > 0 else 0.01
    try:
        r = float(radius)
    except (TypeError, ValueError):
        r = math.nan
    if not (math.isfinite(r) and r > 0):
        raise ExportError(f"radius = {radius!r}; expected a positive finite number of metres")
    return r


def _geom(body: ET.Element, name: str, gtype: str, rgba: str, size, *, fromto=None, pos=None) -> None:
    attrs = {"name": name, "type": gtype, "size": " ".join(f"{x:.6g}" for x in size)}
    if fromto is not None:
        attrs["fromto"] = _nums(fromto)
    if pos is not None:
        attrs["pos"] = _nums(pos)
    attrs.update(contype="0", conaffinity="0", density="0", group="1", rgba=rgba)
    el = ET.Element("geom", attrs)
    kids = list(body)
    first_body = next((i for i, c in enumerate(kids) if c.tag == "body"), len(kids))
    body.insert(first_body, el)


def _segment(body: ET.Element, name: str, p0, p1, r: float, rgba: str) -> None:
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    if np.linalg.norm(p1 - p0) > 1e-9:
        _geom(body, name, "capsule", rgba, (r,), fromto=np.concatenate([p0, p1]))


def _add_visuals(arm: Arm, spec, bodies: dict, r: float) -> None:
    """Capsules along the D-H segments, joint cylinders, centre-of-mass and suspension spheres, the tool site."""
    zero = np.zeros(3)
    _geom(bodies["base"], "base_plate", "cylinder", _RGBA["base"], (2.0 * r,), fromto=(0, 0, -r, 0, 0, 0))
    joints = {j.name: j for j in spec.joints}
    for k, lk in enumerate(arm.links):
        body = bodies[f"link{k + 1}"]
        colour = _RGBA["link"][k % 2]
        if arm.convention == "standard":
            sa, ca = math.sin(lk.alpha), math.cos(lk.alpha)
            # origin k-1, and origin k-1 moved by d along z(k-1), in frame k: Rx(-α)·(-a, 0, -d), (-a, 0, 0)
            _segment(body, f"link{k + 1}_d", (-lk.a, -lk.d * sa, -lk.d * ca), (-lk.a, 0, 0), r, colour)
            _segment(body, f"link{k + 1}_a", (-lk.a, 0, 0), zero, r, colour)
        else:
            parent = bodies["base" if k == 0 else f"link{k}"]
            _segment(parent, f"link{k + 1}_a", zero, (lk.a, 0, 0), r, colour)
            _segment(body, f"link{k + 1}_d", (0, 0, -lk.d), zero, r, colour)
        j = joints[f"q{k + 1}"]
        axis, pos = np.asarray(j.axis, dtype=float), np.asarray(j.pos, dtype=float)
        axis = axis / np.linalg.norm(axis)
        _geom(body, f"link{k + 1}_joint", "cylinder", _RGBA["joint"], (1.4 * r,),
              fromto=np.concatenate([pos - 1.5 * r * axis, pos + 1.5 * r * axis]))
        if lk.mass > 0:
            _geom(body, f"link{k + 1}_com", "sphere", _RGBA["com"], (1.3 * r,), pos=lk.com)
        dev = bodies.get(f"device{k + 1}")
        if dev is not None:
            # translucent and larger than the centre-of-mass sphere, which it often surrounds
            _geom(dev, f"device{k + 1}_point", "sphere", _RGBA["device"], (1.7 * r,), pos=zero)
    last = bodies[f"link{arm.n}"]
    tool = np.array(arm.tool)
    _segment(last, "tool_segment", zero, tool[:3, 3], 0.6 * r, _RGBA["tool"])
    quat = _quat_of(tool[:3, :3])
    site = ET.Element("site", name="tool", pos=_nums(tool[:3, 3]), quat=_nums(quat), size=f"{0.5 * r:.6g}",
                      rgba=_RGBA["tool"], group="1")
    kids = list(last)
    last.insert(next((i for i, c in enumerate(kids) if c.tag == "body"), len(kids)), site)


def _quat_of(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, by MuJoCo's own conversion."""
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _exact_numbers(root: ET.Element, spec) -> None:
    """Rewrite the numbers MuJoCo's writer rounded to 6 digits, from the spec's doubles."""

    def put(el: ET.Element, attr: str, value, default) -> None:
        value = np.asarray(value, dtype=float)
        if attr in el.attrib or not np.array_equal(value, np.asarray(default, dtype=float)):
            el.set(attr, _nums(value))

    option = root.find("option")
    if option is not None:
        for attr in ("timestep", "gravity"):
            if attr in option.attrib:
                option.set(attr, _nums(getattr(spec.option, attr)))
    bodies = {el.get("name"): el for el in root.iter("body")}
    for b in spec.bodies:
        el = bodies.get(b.name)
        if el is None:  # the world body
            continue
        put(el, "pos", b.pos, (0, 0, 0))
        put(el, "quat", b.quat, (1, 0, 0, 0))
        inertial = el.find("inertial")
        if inertial is None or not b.explicitinertial:
            continue
        inertial.set("pos", _nums(b.ipos))
        inertial.set("mass", _num(b.mass))
        if np.all(np.isfinite(b.fullinertia)):
            for attr in ("quat", "diaginertia", "axisangle", "xyaxes", "zaxis", "euler"):
                inertial.attrib.pop(attr, None)
            inertial.set("fullinertia", _nums(b.fullinertia))
    joints = {el.get("name"): el for el in root.iter("joint")}
    for j in spec.joints:
        el = joints.get(j.name)
        if el is not None:
            put(el, "pos", j.pos, (0, 0, 0))
            put(el, "axis", j.axis, (0, 0, 1))


# ---- dispatch ----------------------------------------------------------------


def export(arm: Arm, fmt: str, **kwargs) -> str:
    """The arm as text in format ``fmt``: ``"urdf"`` (:func:`to_urdf`) or ``"mjcf"`` (:func:`to_mjcf`).

    Keyword arguments go to that function (``field=``, ``radius=`` for MJCF; ``name=``,
    ``effort=``, ``velocity=``, ``mujoco=`` for URDF).

    >>> import zerog
    >>> export(zerog.paper_arm(), "step")
    Traceback (most recent call last):
    ...
    zerog.errors.ExportError: unknown export format 'step'; expected one of 'urdf', 'mjcf'
    """
    key = fmt.lower() if isinstance(fmt, str) else fmt
    if key == "urdf":
        return to_urdf(arm, **kwargs)
    if key == "mjcf":
        return to_mjcf(arm, **kwargs)
    raise ExportError(f"unknown export format {fmt!r}; expected one of {', '.join(repr(f) for f in FORMATS)}")


def export_file(arm: Arm, fmt: str, path, **kwargs):
    """Write :func:`export`'s text to file ``path``; return the path written (``zerog export --out``).

    The file's folder goes through zerog's output module (:mod:`zerog.report.outdir`, "added files"): before
    anything is computed, a target that exists and is not a regular file is refused, and so is a file there that
    zerog did not write (not in the folder's ``.zerog-manifest.json``, or edited since); the file is then written
    atomically and listed in that manifest, zerog's other files there kept.

    Raises
    ------
    OutputError
        The target is refused or cannot be written (nothing is changed then).
    ExportError
        ``fmt`` or an option is not one this exporter knows.
    """
    p = Path(path)
    check_target_file(p, what="--out")  # a folder, FIFO, device or link: refused, whatever the manifest says
    with claim(p.parent, [p.name]):
        text = export(arm, fmt, **kwargs)
        try:
            return write_run(p.parent, [(p.name, text.encode("utf-8"))], whole=False)[0]
        except OutputError as err:
            err.while_writing = True  # the command's exit status 1 (a refusal before computing is 2)
            raise
