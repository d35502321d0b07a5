"""Serial arms described by Denavit–Hartenberg parameters plus inertial data.

Conventions (SI units throughout: metres, radians, kilograms, kg·m²):

*Standard* D-H (Denavit & Hartenberg 1955, as in Corke's toolbox), link i maps
frame i-1 to frame i::

    (i-1)T(i) = Rz(theta_i) · Tz(d_i) · Tx(a_i) · Rx(alpha_i)

and joint i turns (or slides) about z(i-1).

*Modified* D-H (Craig 1986), link i carries a(i-1) and alpha(i-1) in its ``a``
and ``alpha`` fields::

    (i-1)T(i) = Rx(alpha_(i-1)) · Tx(a_(i-1)) · Rz(theta_i) · Tz(d_i)

and joint i turns (or slides) about z(i).

In both, the joint variable q_i adds to ``theta`` (revolute) or to ``d``
(prismatic), so ``theta`` / ``d`` hold the joint's offset. A link's centre of
mass ``com`` and its inertia tensor about the centre of mass ``inertia`` are
expressed in link frame i, the frame link i's transform ends in.

Validation is strict: a link whose inertia could not belong to a real body
raises :class:`~zerog.errors.ArmError`. Published tables sometimes hold such
values (the classic PUMA 560 tables give link 1 an axial inertia but zero mass,
and link 3 an inertia that breaks the triangle inequality); a link accepts them
only when told so, check by check, with ``waive={"massless-inertia"}`` or
``waive={"triangle"}``. The catalogue says where it does that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable, Literal, Sequence

import numpy as np

from .errors import ArgumentError, ArmError
from .validate import number

__all__ = ["Link", "Arm", "require_arm", "WAIVABLE_CHECKS", "friction_torque", "joint_torque", "torque_offsets", "COULOMB_SMOOTHING"]

#: Velocity scale ε (rad/s or m/s) of the smooth Coulomb law τc·tanh(q̇/ε).
COULOMB_SMOOTHING = 1e-3

JointType = Literal["revolute", "prismatic"]
Convention = Literal["standard", "modified"]

#: The physical-consistency checks a link may waive for published data.
WAIVABLE_CHECKS = frozenset({"triangle", "massless-inertia"})

_IDENTITY = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def _who(name: str, index: int | None) -> str:
    label = f"link {index + 1}" if index is not None else "link"
    return f"{label} ({name!r})" if name else (label if index is not None else "link (unnamed)")


def _finite(value, *, who: str, fname: str, unit: str = "", lo=None) -> float:
    """One number (≥ lo, if given), or an ArmError naming the link and field (:func:`zerog.validate.number`)."""
    return number(value, f"{who}: {fname}", error=ArmError, unit=unit, lo=lo, field=fname)


def _inertia_matrix(value, *, who: str) -> np.ndarray:
    """Accept a 3×3 matrix, the 6 numbers (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 diagonal numbers."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArmError(
            f"{who}: inertia = {value!r} is not numeric; expected a 3×3 matrix, "
            "6 numbers (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 numbers (Ixx, Iyy, Izz) in kg·m²",
            field="inertia",
        ) from None
    if arr.shape == (3, 3):
        mat = arr
    elif arr.shape == (6,):
        xx, yy, zz, xy, yz, xz = arr
        mat = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    elif arr.shape == (3,):
        mat = np.diag(arr)
    else:
        raise ArmError(
            f"{who}: inertia has shape {arr.shape}; expected (3, 3), (6,) or (3,)",
            field="inertia",
        )
    if not np.all(np.isfinite(mat)):
        raise ArmError(f"{who}: inertia = {mat.tolist()} holds NaN or inf; expected finite numbers", field="inertia")
    return mat


@dataclass(frozen=True)
class Link:
    """One link of a serial arm: its D-H row, its joint, and its mass properties.

    Parameters
    ----------
    a, alpha, d, theta : float
        D-H parameters in m and rad. Under the *modified* convention ``a`` and
        ``alpha`` are a(i-1) and alpha(i-1) (Craig). ``theta`` (revolute) or
        ``d`` (prismatic) is the offset the joint variable adds to.
    joint : {"revolute", "prismatic"}
    mass : float
        kg, ≥ 0.
    com : (3,) floats
        Centre of mass in link frame i, m.
    inertia : (3, 3), (6,) or (3,) floats
        Inertia tensor about the centre of mass, in link frame i's axes, kg·m².
        Six numbers are read as (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) (Corke's order),
        three as the diagonal. Stored as a 3×3 tuple of tuples.
    limits : (lo, hi)
        Joint limits (rad or m), lo < hi; ±inf for none.
    name : str
        Shown in every error about this link.
    waive : set of str
        Physical checks to skip for published data: ``"triangle"`` (principal
        moments need not obey the triangle inequality) and
        ``"massless-inertia"`` (a link of zero mass may have inertia). Finite
        numbers, symmetry and positive semi-definiteness are never waived.
    viscous, coulomb : float
        Joint friction, ≥ 0: viscous b (N·m·s/rad or N·s/m) and Coulomb τc
        (N·m or N). The joint's drive supplies τ_f = b·q̇ + τc·tanh(q̇/ε) on
        top of the rigid-body torque (see :func:`zerog.arm.friction_torque`).
        Rigid-body dynamics (inverse/forward dynamics) exclude it; the rig
        simulation and its error budget include it, and so do the joint
        torques ``zerog run`` reports for every field (:func:`joint_torque`).
    velocity_limit, acceleration_limit : float
        The joint's speed and acceleration limits, > 0 (rad/s, rad/s²; m/s,
        m/s² for a prismatic joint); inf for none. ``zerog excite`` keeps them.
    torque_offset : float
        The joint torque's constant offset o (N·m or N, any sign): what the
        joint's torque reading holds at rest without load (a sensor bias, or a
        constant load such as a cable's). It adds to the joint torques
        ``zerog run`` reports (:func:`joint_torque`); it moves nothing, so the
        simulations leave it out.

    >>> Link(a=0.3, mass=2.0, com=(-0.15, 0, 0)).com
    (-0.15, 0.0, 0.0)
    """

    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    theta: float = 0.0
    joint: JointType = "revolute"
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, float, float], ...] = ((0.0,) * 3,) * 3
    limits: tuple[float, float] = (-math.inf, math.inf)
    name: str = ""
    waive: frozenset[str] = field(default_factory=frozenset)
    viscous: float = 0.0
    coulomb: float = 0.0
    torque_offset: float = 0.0
    velocity_limit: float = math.inf
    acceleration_limit: float = math.inf

    def __post_init__(self) -> None:
        _validate_link(self, None)

    # ---- convenient views -------------------------------------------------
    @property
    def revolute(self) -> bool:
        return self.joint == "revolute"

    @property
    def r(self) -> np.ndarray:
        """Centre of mass as a new (3,) array, m, in link frame i."""
        return np.array(self.com)

    @property
    def I(self) -> np.ndarray:  # noqa: E743 - the textbook symbol
        """Inertia about the centre of mass as a new (3, 3) array, kg·m², link frame i."""
        return np.array(self.inertia)


def _validate_link(link: Link, index: int | None) -> None:
    """Normalise a link's fields in place (it is frozen: via object.__setattr__) and check them."""
    try:
        _check_link_fields(link, index)
    except ArmError as err:
        err.link, err.name = index, link.name if isinstance(link.name, str) else ""
        raise


def _check_link_fields(link: Link, index: int | None) -> None:
    name = link.name
    if not isinstance(name, str):
        raise ArmError(f"{_who('', index)}: name = {name!r}; expected a string", link=index, field="name")
    who = _who(name, index)
    setf = lambda k, v: object.__setattr__(link, k, v)  # noqa: E731

    for fname in ("a", "alpha", "d", "theta"):
        unit = "m" if fname in ("a", "d") else "rad"
        setf(fname, _finite(getattr(link, fname), who=who, fname=fname, unit=unit))

    if link.joint not in ("revolute", "prismatic"):
        raise ArmError(
            f"{who}: joint = {link.joint!r}; expected 'revolute' or 'prismatic'", link=index, name=name, field="joint"
        )

    setf("mass", mass := _finite(link.mass, who=who, fname="mass", unit="kg", lo=0))

    try:
        com = tuple(float(c) for c in link.com)
    except (TypeError, ValueError):
        raise ArmError(f"{who}: com = {link.com!r}; expected 3 numbers (x, y, z) in m", link=index, name=name, field="com") from None
    if len(com) != 3 or not all(math.isfinite(c) for c in com):
        raise ArmError(f"{who}: com = {com!r}; expected 3 finite numbers (x, y, z) in m", link=index, name=name, field="com")
    setf("com", com)

    waive = frozenset([link.waive] if isinstance(link.waive, str) else link.waive)
    unknown = waive - WAIVABLE_CHECKS
    if unknown:
        raise ArmError(
            f"{who}: waive = {sorted(unknown)!r} names no check; expected a subset of {sorted(WAIVABLE_CHECKS)}",
            link=index, name=name, field="waive",
        )
    setf("waive", waive)

    mat = _inertia_matrix(link.inertia, who=who)
    scale = max(1.0, float(np.max(np.abs(mat))))
    tol = 1e-9 * scale
    asym = float(np.max(np.abs(mat - mat.T)))
    if asym > tol:
        raise ArmError(
            f"{who}: inertia is not symmetric (largest |I - Iᵀ| = {asym:.3g} kg·m²); "
            "expected a symmetric tensor (Ixy = Iyx, Iyz = Izy, Ixz = Izx)",
            link=index, name=name, field="inertia",
        )
    mat = 0.5 * (mat + mat.T)
    principal = np.linalg.eigvalsh(mat)
    if principal[0] < -tol:
        raise ArmError(
            f"{who}: inertia is not positive semi-definite (principal moments {np.round(principal, 12).tolist()} kg·m²); "
            "expected every principal moment ≥ 0",
            link=index, name=name, field="inertia",
        )
    if "triangle" not in waive:
        for k in range(3):
            others = principal.sum() - principal[k]
            if principal[k] > others + tol:
                raise ArmError(
                    f"{who}: inertia breaks the triangle inequality: principal moment {principal[k]:.6g} kg·m² "
                    f"exceeds the sum of the other two ({others:.6g} kg·m²); expected each principal moment ≤ the sum "
                    "of the other two, as for any real body (pass waive={'triangle'} to keep published data as is)",
                    link=index, name=name, field="inertia",
                )
    if mass == 0.0 and np.any(mat != 0.0) and "massless-inertia" not in waive:
        raise ArmError(
            f"{who}: inertia is non-zero but mass = 0; expected a massless link to have zero inertia "
            "(pass waive={'massless-inertia'} to keep published data as is)",
            link=index, name=name, field="inertia",
        )
    setf("inertia", tuple(tuple(float(x) for x in row) for row in mat))

    try:
        lo, hi = link.limits
    except (TypeError, ValueError):
        raise ArmError(f"{who}: limits = {link.limits!r}; expected a pair (lo, hi)", link=index, name=name, field="limits") from None
    unit = "rad" if link.joint == "revolute" else "m"
    lo_f, hi_f = (number(v, f"{who}: limits[{k}]", error=ArmError, unit=unit, allow_inf=True, field="limits",
                         expected=f"a number in {unit} or ±inf") for k, v in ((1, lo), (2, hi)))
    if not lo_f < hi_f:
        raise ArmError(
            f"{who}: limits = ({lo_f!r}, {hi_f!r}) {unit}; expected lo < hi",
            link=index, name=name, field="limits",
        )
    setf("limits", (lo_f, hi_f))
    for fname, unit in (("viscous", "N·m·s/rad"), ("coulomb", "N·m")):
        setf(fname, _finite(getattr(link, fname), who=who, fname=fname, unit=unit, lo=0))
    setf("torque_offset", _finite(link.torque_offset, who=who, fname="torque_offset", unit="N·m"))
    for fname, unit in (("velocity_limit", "rad/s"), ("acceleration_limit", "rad/s²")):
        setf(fname, number(getattr(link, fname), f"{who}: {fname}", error=ArmError, unit=unit, lo=0, lo_open=True,
                           allow_inf=True, field=fname, expected=f"a number > 0 in {unit}, or inf for none"))


def _as_transform(value, *, what: str) -> tuple[tuple[float, ...], ...]:
    """Check a 4×4 rigid transform (orthonormal rotation, det +1, last row 0 0 0 1)."""
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArmError(f"arm {what} = {value!r}; expected a 4×4 homogeneous transform", field=what) from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ArmError(f"arm {what} has shape {T.shape} or non-finite entries; expected a finite 4×4 transform", field=what)
    R = T[:3, :3]
    if (
        np.max(np.abs(R.T @ R - np.eye(3))) > 1e-9
        or abs(np.linalg.det(R) - 1.0) > 1e-9
        or np.max(np.abs(T[3] - [0, 0, 0, 1])) > 0
    ):
        raise ArmError(
            f"arm {what} is not a rigid transform; expected an orthonormal rotation with det +1 and last row (0, 0, 0, 1)",
            field=what,
        )
    return tuple(tuple(float(x) for x in row) for row in T)


@dataclass(frozen=True)
class Arm:
    """A serial arm: its links in order from the base, and the D-H convention they use.

    Parameters
    ----------
    links : sequence of Link
    convention : {"standard", "modified"}
    base : (4, 4)
        Pose of frame 0 in the world (identity by default). Gravity acts along
        the world's -z.
    tool : (4, 4)
        Pose of the end-effector in the last link frame (identity by default).
    name : str

    >>> from math import pi
    >>> arm = Arm([Link(a=1.0), Link(a=1.0)])
    >>> arm.n, arm.convention
    (2, 'standard')
    """

    links: tuple[Link, ...]
    convention: Convention = "standard"
    base: tuple[tuple[float, ...], ...] = _IDENTITY
    tool: tuple[tuple[float, ...], ...] = _IDENTITY
    name: str = ""

    def __post_init__(self) -> None:
        links = tuple(self.links) if isinstance(self.links, Iterable) else self.links
        if not isinstance(links, tuple) or not links:
            raise ArmError(f"arm links = {self.links!r}; expected a non-empty sequence of Link", field="links")
        for i, link in enumerate(links):
            if not isinstance(link, Link):
                raise ArmError(f"arm links[{i}] = {link!r}; expected a zerog.Link", link=i, field="links")
        object.__setattr__(self, "links", links)
        if self.convention not in ("standard", "modified"):
            raise ArmError(
                f"arm convention = {self.convention!r}; expected 'standard' (D-H) or 'modified' (Craig)",
                field="convention",
            )
        object.__setattr__(self, "base", _as_transform(self.base, what="base"))
        object.__setattr__(self, "tool", _as_transform(self.tool, what="tool"))

    # ---- sizes and stacked parameters ----------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    @property
    def revolute(self) -> np.ndarray:
        """(n,) bool: True where the joint is revolute."""
        return np.array([lk.revolute for lk in self.links])

    @property
    def qlim(self) -> np.ndarray:
        """(n, 2) joint limits, rad or m (±inf where there is none)."""
        return np.array([lk.limits for lk in self.links], dtype=float)

    @property
    def qd_max(self) -> np.ndarray:
        """(n,) joint speed limits, rad/s or m/s (inf where there is none)."""
        return np.array([lk.velocity_limit for lk in self.links], dtype=float)

    @property
    def qdd_max(self) -> np.ndarray:
        """(n,) joint acceleration limits, rad/s² or m/s² (inf where there is none)."""
        return np.array([lk.acceleration_limit for lk in self.links], dtype=float)

    @property
    def masses(self) -> np.ndarray:
        """(n,) link masses, kg."""
        return np.array([lk.mass for lk in self.links])

    def dh(self) -> np.ndarray:
        """(n, 4) table of (a, alpha, d, theta) rows, in m and rad, as stored."""
        return np.array([(lk.a, lk.alpha, lk.d, lk.theta) for lk in self.links])

    def with_link(self, index: int, **changes) -> "Arm":
        """A copy of the arm with link ``index`` (0-based) changed, e.g. ``arm.with_link(1, mass=3.0)``."""
        links = list(self.links)
        links[index] = replace(links[index], **changes)
        return replace(self, links=tuple(links))

    # ---- convention conversion -----------------------------------------------
    def to_modified(self) -> "Arm":
        """The same physical arm described in modified (Craig) D-H.

        Standard frame i equals modified frame i · Tx(a_i)·Rx(alpha_i); the
        modified link i takes (a, alpha) of standard link i-1 (zero for the
        first), and the last link's (a_n, alpha_n) move into the tool. Centres
        of mass and inertias are re-expressed in the new link frames.
        """
        if self.convention == "modified":
            return self
        links = []
        prev_a, prev_alpha = 0.0, 0.0
        for lk in self.links:
            S = _tx_rx(lk.a, lk.alpha)  # modified frame i -> standard frame i
            com = S[:3, :3] @ np.array(lk.com) + S[:3, 3]
            inertia = S[:3, :3] @ np.array(lk.inertia) @ S[:3, :3].T
            links.append(replace(lk, a=prev_a, alpha=prev_alpha, com=tuple(com), inertia=inertia))
            prev_a, prev_alpha = lk.a, lk.alpha
        tool = _tx_rx(prev_a, prev_alpha) @ np.array(self.tool)
        return Arm(links, convention="modified", base=self.base, tool=tool, name=self.name)

    def to_standard(self) -> "Arm":
        """The same physical arm described in standard D-H (inverse of :meth:`to_modified`).

        Modified link 1's (a0, alpha0) move into the base; standard link i takes
        (a, alpha) of modified link i+1 (zero for the last).
        """
        if self.convention == "standard":
            return self
        L = self.links
        base = np.array(self.base) @ _tx_rx(L[0].a, L[0].alpha)
        links = []
        for i, lk in enumerate(L):
            a, alpha = (L[i + 1].a, L[i + 1].alpha) if i + 1 < len(L) else (0.0, 0.0)
            S = _tx_rx(a, alpha)  # modified frame i -> standard frame i
            R = S[:3, :3]
            com = R.T @ (np.array(lk.com) - S[:3, 3])
            inertia = R.T @ np.array(lk.inertia) @ R
            links.append(replace(lk, a=a, alpha=alpha, com=tuple(com), inertia=inertia))
        return Arm(links, convention="standard", base=base, tool=self.tool, name=self.name)


def _tx_rx(a: float, alpha: float) -> np.ndarray:
    """Tx(a)·Rx(alpha) as a 4×4 array."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1.0, 0, 0, a], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def arm_from_rows(
    rows: Sequence[dict], *, convention: Convention = "standard", name: str = "", **arm_kw
) -> Arm:
    """Build an arm from one mapping of :class:`Link` fields per link.

    Unlike ``Arm([Link(**r) for r in rows])``, an invalid row is reported with
    its number (1-based, as in every message; ``err.link`` is the 0-based index)
    as well as its name.

    >>> arm_from_rows([{"a": 1.0}, {"a": 0.5, "name": "forearm"}]).n
    2
    """
    links = []
    for i, row in enumerate(rows):
        try:
            links.append(Link(**row))
        except ArmError as err:
            nm = row.get("name", "") if isinstance(row, dict) else ""
            msg = str(err).replace(_who(nm, None), _who(nm, i), 1)
            raise ArmError(msg, link=i, name=nm, field=err.field) from None
        except TypeError as err:  # an unknown field name
            raise ArmError(f"{_who(row.get('name', ''), i)}: {err}; expected fields of zerog.Link", link=i, field="") from None
    return Arm(links, convention=convention, name=name, **arm_kw)


def friction_torque(arm: Arm, qd) -> np.ndarray:
    """Joint friction the drives overcome, (..., n): b·q̇ + τc·tanh(q̇/ε), ε = COULOMB_SMOOTHING.

    >>> arm = Arm([Link(viscous=0.5, coulomb=2.0)])
    >>> friction_torque(arm, [1.0]).round(6).tolist()
    [2.5]
    """
    qd = np.asarray(qd, dtype=float)
    b = np.array([lk.viscous for lk in arm.links])
    c = np.array([lk.coulomb for lk in arm.links])
    return b * qd + c * np.tanh(qd / COULOMB_SMOOTHING)


def torque_offsets(arm: Arm) -> np.ndarray:
    """(n,) the joints' torque offsets o, N·m (N for a prismatic joint)."""
    return np.array([lk.torque_offset for lk in arm.links], dtype=float)


def joint_torque(arm: Arm, tau_rigid, qd) -> np.ndarray:
    """The joint torques as the joints read them, (..., n): τ_rb + b·q̇ + τc·tanh(q̇/ε) + o.

    ``tau_rigid``: the rigid-body torques (..., n) of a field (inverse dynamics);
    ``qd``: the joint velocities (..., n), rad/s or m/s. With no friction and no
    offset on any link, ``tau_rigid`` itself (a new array).

    >>> arm = Arm([Link(viscous=0.5, coulomb=2.0, torque_offset=-0.25)])
    >>> joint_torque(arm, [[1.0]], [[1.0]]).round(6).tolist()
    [[3.25]]
    """
    tau = np.array(tau_rigid, dtype=float)
    return tau + friction_torque(arm, qd) + torque_offsets(arm)


def require_arm(arm, what: str = "arm") -> None:
    """Raise :class:`~zerog.errors.ArgumentError` unless ``arm`` is a :class:`zerog.Arm`."""
    if not isinstance(arm, Arm):
        hint = f" (for a catalogue arm by name: zerog.get_arm({arm!r}))" if isinstance(arm, str) else ""
        text = repr(arm)
        text = text if len(text) <= 80 else text[:77] + "..."
        raise ArgumentError(f"{what} = {text}; expected a zerog.Arm{hint}")
