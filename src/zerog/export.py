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

Joints are named ``joint1`` … ``jointn``, in the arm's order. A revolute joint
with no limits at all becomes ``continuous``; a prismatic joint, or a joint
with one infinite limit, cannot be written (URDF limits are finite) and raises
:class:`ExportError`. zerog models no actuators: the ``effort`` and
``velocity`` attributes URDF requires of ``<limit>`` are placeholders, 0 by
default (MuJoCo reads effort > 0 as the joint's ``actuatorfrcrange`` and 0 as
no clamp, and ignores velocity; a tool that enforces them may read 0 as
"cannot move" — pass real values with ``effort=`` and ``velocity=``).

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
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Sequence

import numpy as np

from .arm import Arm
from .errors import ExportError, ShapeError

__all__ = [
    "FORMATS",
    "ExportError",
    "export",
    "to_urdf",
    "to_mjcf",
    "matrix_to_rpy",
    "rpy_to_matrix",
    "MUJOCO_MASS_FLOOR",
]

#: The export formats :func:`export` knows.
FORMATS = ("urdf", "mjcf")

#: Lower bound on mass (kg) and principal inertia (kg·m²) the URDF's MuJoCo
#: extension asks MuJoCo's compiler for (``boundmass`` / ``boundinertia``);
#: the same value as :data:`zerog.crosscheck.mujoco.POINT_INERTIA`.
MUJOCO_MASS_FLOOR = 1e-12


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
    effort: float | Sequence[float] = 0.0,
    velocity: float | Sequence[float] = 0.0,
    mujoco: bool = True,
) -> str:
    """The arm as a URDF robot (see the module docstring for the layout).

    Parameters
    ----------
    arm : Arm
    name : str, optional
        The robot's name; default the arm's name, or ``"arm"``.
    effort, velocity : float or (n,) floats
        URDF ``<limit>`` effort (N·m or N) and velocity (rad/s or m/s). Not
        part of the zerog model: placeholders, 0 by default.
    mujoco : bool
        Add MuJoCo's ``<mujoco><compiler .../></mujoco>`` extension (keep
        static bodies, floor masses and inertias at 1e-12) so that
        ``mujoco.MjModel.from_xml_string`` loads the file as is.

    Link names are the arm's link names (``link<k>`` for an unnamed one), made
    unique with a ``_2``, ``_3`` … suffix where they repeat or clash with
    ``world``, ``base_link`` or ``tool``. Names are written by ElementTree,
    which escapes them.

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
    effort_ = _per_joint(effort, n, "effort")
    velocity_ = _per_joint(velocity, n, "velocity")
    for k, lk in enumerate(arm.links):
        lo, hi = lk.limits
        unlimited_revolute = lk.revolute and math.isinf(lo) and math.isinf(hi)
        if not unlimited_revolute and (math.isinf(lo) or math.isinf(hi)):
            unit = "rad" if lk.revolute else "m"
            raise ExportError(
                f"link {k} ({lk.name!r}): {lk.joint} joint limits ({lo!r}, {hi!r}) {unit} cannot be written to URDF, "
                "which needs finite lower and upper limits for a prismatic joint or a limited revolute one "
                f"(a revolute joint with no limits at all becomes 'continuous'); give finite limits with "
                f"arm.with_link({k}, limits=(lo, hi))"
            )

    used = {"world", "base_link", "tool"}
    link_names = [_unique(lk.name or f"link{k + 1}", used) for k, lk in enumerate(arm.links)]
    frame_names = (
        [_unique(f"joint{k + 1}_frame", used) for k in range(n)] if arm.convention == "standard" else []
    )

    robot = ET.Element("robot", name=name if name is not None else (arm.name or "arm"))
    robot.append(ET.Comment(
        f" written by zerog: {n} joints, {arm.convention} D-H; every massive link's frame is its D-H link frame; "
        "SI units; limit effort/velocity are placeholders, not part of the zerog model "
    ))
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


def to_mjcf(arm: Arm, field=None) -> str:
    """The arm in ``field`` (default :class:`~zerog.Orbit`: no gravity) as MuJoCo MJCF.

    The model is :func:`zerog.crosscheck.mujoco.build`'s, written with
    ``MjSpec.to_xml()``; numbers are rewritten at full precision and an
    offload field's unloading forces become ``gravcomp`` (module docstring).
    Joints ``q1`` … ``qn`` in the arm's order, bodies ``link1`` … ``linkn``
    in their D-H frames.

    Raises
    ------
    zerog.crosscheck.mujoco.CrosscheckError
        Where the cross-check cannot represent the arm or field (a singular
        or triangle-breaking inertia; the 'vertical' added-mass model).
    """
    import mujoco

    from .crosscheck.mujoco import build
    from .fields import Orbit

    mj = build(arm, Orbit() if field is None else field)
    root = ET.fromstring(mj.spec.to_xml(), parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    _exact_numbers(root, mj.spec)

    g = -float(mj.model.opt.gravity[2])
    bodies = {el.get("name"): el for el in root.iter("body")}
    for b, force in zip(mj.lift_bodies, mj.lift_forces):
        mass = float(mj.model.body_mass[b])
        if force != 0.0:
            # gravcomp·mass·g upward at the body's centre of mass = the unloading force
            bodies[mujoco.mj_id2name(mj.model, mujoco.mjtObj.mjOBJ_BODY, b)].set("gravcomp", _num(force / (mass * g)))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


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

    Keyword arguments go to that function (``field=`` for MJCF; ``name=``,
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
