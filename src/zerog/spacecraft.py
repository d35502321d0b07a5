"""The arm on a free-floating spacecraft: a system of 6 + n degrees of freedom.

Frames and reference points (the same in every function here)
-----------------------------------------------------------------
- **World**: an inertial frame; no gravity acts (orbit: the whole system falls freely, so only
  the relative motion is modelled).
- **Body frame** b of the spacecraft: fixed in its rigid body; its origin o is any point of the
  body (not necessarily the centre of mass). The spacecraft's centre of mass ``com`` and its
  inertia about that centre ``inertia`` are given in body axes.
- The arm's **frame 0** sits at ``Spacecraft.mount`` (a 4×4 pose in the body frame); the arm's own
  ``base`` (its fixed-base pose in the world) is not used on a floating base.
  :meth:`Spacecraft.initial_pose` gives the body pose at which frame 0 is where the fixed-base
  arm has it, so that free-floating and fixed-base paths start together.

State and generalized coordinates (the conventions of MuJoCo's free joint)
--------------------------------------------------------------------------
- base **pose** ``(..., 7)``: ``(x, y, z, qw, qx, qy, qz)``: the body origin o in world
  coordinates (m) and the unit quaternion, **scalar first**, that turns body axes into world axes
  (``R(quat) @ v_body = v_world``);
- base **twist** ``(..., 6)``: ``(v_o, ω)``: the velocity of the body origin o in **world axes**
  (m/s) and the body's angular velocity in **body axes** (rad/s); the quaternion moves as
  ``d quat/dt = ½ quat ⊗ (0, ω)``;
- base **acceleration** ``(..., 6)``: ``(d v_o/dt, dω/dt)``, the time derivatives of those two
  (world-axes m/s², body-axes rad/s²);
- base **wrench** ``(..., 6)``: ``(F, N_o)``, the external force on the spacecraft in **world
  axes** (N) and the external moment about the body origin o in **body axes** (N·m): the
  generalized force dual to the twist (power = F·v_o + N_o·ω);
- joints: ``q, q̇, q̈, τ`` ``(..., n)`` as everywhere in zerog (D-H joint variables).

The generalized velocity is ν = (v_o, ω, q̇) (6 + n) and the equations of motion are
``H(pose, q)·ν̇ + C(pose, q, ν) = (F, N_o, τ)``, H the generalized inertia matrix of
:func:`mass_matrix` with blocks H_bb (6×6 base), H_bm (6×n coupling) and H_mm (n×n, the
fixed-base arm's joint-space inertia).

Base modes
----------
``base="free-floating"`` (no attitude or position control: the base moves as the arm reacts on
it) or ``base="fixed"`` (the base is held: base acceleration zero; the wrench is what holds it;
today's fixed-base orbit).

Numerics: a Newton–Euler recursion of base + arm in numba (``zerog.dynamics._floating_kernels``):
inverse dynamics in link coordinates on blocks of samples (the fixed-base RNEA's kernel from the moving
base), H by its columns (unit accelerations), forward dynamics by Cholesky of H, runs by classical RK4
with the quaternion renormalised after each step. The kernels' module says, with measured figures, why
the numeric recursion and not a generated kernel is the route here. SI units throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from .arm import Arm
from .errors import ArgumentError, ShapeError, SingularMassMatrixError, SpacecraftError
from .validate import number
from .kinematics import com_positions, fk, jacobian

__all__ = [
    "Spacecraft", "BaseMode", "inverse_dynamics", "forward_dynamics", "mass_matrix", "bias", "momentum",
    "system_com", "generalized_jacobian", "reaction_wrench", "free_floating_response", "FloatingRun",
    "prescribed_run", "forward_run", "quat_to_matrix", "matrix_to_quat", "mounted_arm", "end_effector",
]

BaseMode = Literal["free-floating", "fixed"]
_MODES = ("free-floating", "fixed")
_IDENTITY = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))


@dataclass(frozen=True)
class Spacecraft:
    """The rigid base an arm is mounted on, free to move in space.

    Parameters
    ----------
    mass : float
        kg, > 0.
    inertia : (3, 3), (6,) (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or (3,) diagonal
        Inertia tensor about the spacecraft's centre of mass, in body axes, kg·m²; positive definite.
    com : (3,)
        Centre of mass in the body frame, m.
    mount : (4, 4)
        Pose of the arm's frame 0 in the body frame (a rigid transform).
    name : str

    >>> sc = Spacecraft(mass=100.0, inertia=(10.0, 12.0, 8.0))
    >>> sc.com, sc.inertia[1][1]
    ((0.0, 0.0, 0.0), 12.0)
    """

    mass: float
    inertia: tuple
    com: tuple = (0.0, 0.0, 0.0)
    mount: tuple = _IDENTITY
    name: str = ""

    def __post_init__(self) -> None:
        setf = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        who = f"Spacecraft {self.name!r}" if self.name else "Spacecraft"
        setf("mass", number(self.mass, f"{who} mass", error=SpacecraftError, unit="kg", lo=0, lo_open=True))
        try:
            arr = np.array(self.inertia, dtype=float)
        except (TypeError, ValueError):
            raise SpacecraftError(f"{who} inertia = {self.inertia!r} is not numeric; expected a 3×3 matrix, "
                                  "6 numbers (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) or 3 numbers in kg·m²") from None
        if arr.shape == (6,):
            xx, yy, zz, xy, yz, xz = arr
            arr = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        elif arr.shape == (3,):
            arr = np.diag(arr)
        if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
            raise SpacecraftError(f"{who} inertia has shape {arr.shape} or non-finite entries; expected finite "
                                  "(3, 3), (6,) or (3,) numbers in kg·m²")
        scale = max(1.0, float(np.abs(arr).max()))
        if np.abs(arr - arr.T).max() > 1e-9 * scale:
            raise SpacecraftError(f"{who} inertia is not symmetric; expected Ixy = Iyx, Iyz = Izy, Ixz = Izx")
        arr = 0.5 * (arr + arr.T)
        ev = np.linalg.eigvalsh(arr)
        if ev[0] <= 0.0:
            raise SpacecraftError(f"{who} inertia has principal moments {ev.tolist()} kg·m²; expected every one > 0 "
                                  "(a spacecraft is a body of finite size)")
        if ev[2] > ev[0] + ev[1] + 1e-9 * scale:
            raise SpacecraftError(f"{who} inertia breaks the triangle inequality (principal moments {ev.tolist()} "
                                  "kg·m²); expected each principal moment ≤ the sum of the other two")
        setf("inertia", tuple(tuple(float(x) for x in row) for row in arr))
        try:
            com = tuple(float(c) for c in self.com)
        except (TypeError, ValueError):
            raise SpacecraftError(f"{who} com = {self.com!r}; expected 3 numbers (x, y, z) in m") from None
        if len(com) != 3 or not all(math.isfinite(c) for c in com):
            raise SpacecraftError(f"{who} com = {self.com!r}; expected 3 finite numbers (x, y, z) in m")
        setf("com", com)
        T = np.array(self.mount, dtype=float) if not isinstance(self.mount, str) else np.zeros(0)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)) or np.abs(T[:3, :3].T @ T[:3, :3] - np.eye(3)).max() > 1e-9 \
                or abs(np.linalg.det(T[:3, :3]) - 1.0) > 1e-9 or np.abs(T[3] - [0, 0, 0, 1]).max() > 0:
            raise SpacecraftError(f"{who} mount is not a rigid 4×4 transform; expected the pose of the arm's frame 0 "
                                  "in the body frame (orthonormal rotation, det +1, last row 0 0 0 1)")
        setf("mount", tuple(tuple(float(x) for x in row) for row in T))

    def scaled(self, factor: float) -> "Spacecraft":
        """The same spacecraft with its mass and inertia multiplied by ``factor`` (> 0)."""
        f = number(factor, "Spacecraft.scaled factor", error=SpacecraftError, lo=0, lo_open=True)
        return replace(self, mass=self.mass * f, inertia=np.array(self.inertia) * f)

    def initial_pose(self, arm: Arm) -> np.ndarray:
        """(7,) the body pose (x, y, z, qw, qx, qy, qz; scalar-first, body → world) that puts the arm's
        frame 0 at ``arm.base``, where the fixed-base arm has it: T_world_body = arm.base · mount⁻¹."""
        T = np.array(arm.base) @ np.linalg.inv(np.array(self.mount))
        return np.concatenate([T[:3, 3], matrix_to_quat(T[:3, :3])])


def quat_to_matrix(quat) -> np.ndarray:
    """(..., 3, 3) rotation (body → world) of unit quaternions (..., 4) (w, x, y, z), scalar first."""
    qa = np.asarray(quat, dtype=float)
    w, x, y, z = (qa[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quat(R) -> np.ndarray:
    """(4,) the unit quaternion (w, x, y, z), scalar first and w ≥ 0, of one rotation matrix (3, 3)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def mounted_arm(arm: Arm, sc: Spacecraft) -> Arm:
    """The arm with its ``base`` set to the mount: its kinematics (:func:`zerog.fk`, :func:`zerog.jacobian`)
    are then in the spacecraft's body frame."""
    return replace(arm, base=sc.mount)


@dataclass(frozen=True, eq=False)
class _Pack:
    dh: np.ndarray
    trig: np.ndarray
    rev: np.ndarray
    modified: bool
    mount: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    bm: float
    bc: np.ndarray
    bI: np.ndarray


def _pack(arm: Arm, sc: Spacecraft, *, base_inertia: bool = True) -> _Pack:
    if not isinstance(arm, Arm):
        raise ArgumentError(f"arm = {arm!r}; expected a zerog.Arm")
    if not isinstance(sc, Spacecraft):
        raise ArgumentError(f"spacecraft = {sc!r}; expected a zerog.spacecraft.Spacecraft")
    c = np.ascontiguousarray
    dh = c(arm.dh())
    return _Pack(dh=dh, trig=c(np.stack([np.cos(dh[:, 1]), np.sin(dh[:, 1])], -1)), rev=arm.revolute.astype(np.int8),
                 modified=arm.convention == "modified", mount=c(np.array(sc.mount)),
                 mass=c(arm.masses.astype(float)), com=c(np.array([lk.com for lk in arm.links], dtype=float)),
                 inertia=c(np.array([lk.inertia for lk in arm.links], dtype=float)),
                 bm=float(sc.mass) if base_inertia else 0.0, bc=c(np.array(sc.com, dtype=float)),
                 bI=c(np.array(sc.inertia, dtype=float)) if base_inertia else np.zeros((3, 3)))


def _links(pk: _Pack) -> tuple[np.ndarray, np.ndarray]:
    """(joint, link): the arm's constants of the link-coordinate kernel (no added masses or lifts on orbit)."""
    # lazy: the blocked kernel's module loads numba
    from .dynamics._rnea_blocked import pack_links
    from .dynamics.rnea import Packed

    n = pk.mass.shape[0]
    z, z3 = np.zeros(n), np.zeros((n, 3))
    joint, link, _ = pack_links(Packed(dh=pk.dh, trig=pk.trig, rev=pk.rev, modified=pk.modified, base=pk.mount,
                                       mass=pk.mass, com=pk.com, inertia=pk.inertia, vmass=z, vpoint=z3, lift=z,
                                       lpoint=z3, g=0.0))
    return joint, link


def _mode(base: str) -> bool:
    if base not in _MODES:
        raise SpacecraftError(f"base = {base!r}; expected one of {list(_MODES)}")
    return base == "fixed"


def _loose(x, last: int, what: str) -> np.ndarray:
    """x as a float array of shape (..., last), its values not checked (the inverse-dynamics kernel counts NaN,
    ±inf and non-unit quaternions as it reads them; :func:`_generalized_force` then checks in full)."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{what} is not numeric; expected (..., {last}) numbers") from None
    if a.ndim == 0 or a.shape[-1] != last:
        raise ShapeError(f"{what} has shape {a.shape}; expected (..., {last})")
    return a


def _arr(x, last: int, what: str) -> np.ndarray:
    a = _loose(x, last, what)
    if not np.all(np.isfinite(a)):
        raise ShapeError(f"{what} holds NaN or inf; expected finite numbers")
    return a


def _pose(x) -> np.ndarray:
    p = _arr(x, 7, "pose (x, y, z, qw, qx, qy, qz)")
    nq = np.linalg.norm(p[..., 3:], axis=-1)
    if np.any(np.abs(nq - 1.0) > 1e-6):
        raise SpacecraftError(f"pose quaternion norm {float(nq.flat[np.argmax(np.abs(nq - 1.0))]):.9g}; expected a unit "
                              "quaternion (w, x, y, z), scalar first (norm 1 within 1e-6)")
    return p


def _flat(arrs, lasts):
    """Broadcast the batch shapes of arrays with given last sizes; return batch and (B, last) contiguous arrays."""
    batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
    B = int(np.prod(batch)) if batch else 1
    out = [np.ascontiguousarray(np.broadcast_to(a, batch + (k,)).reshape(B, k)) for a, k in zip(arrs, lasts)]
    return batch, out


def _cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Concatenate two (..., k) arrays along the last axis after broadcasting their batch shapes."""
    batch = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    return np.concatenate([np.broadcast_to(a, batch + a.shape[-1:]), np.broadcast_to(b, batch + b.shape[-1:])], -1)


def _generalized_force(arm, pk, pose, twist, q, qd, acc, qdd):
    from .dynamics import _floating_kernels as K  # lazy: loads numba

    n = arm.n
    batch, (P, TW, Q, QD, A, QDD) = _flat([pose, twist, q, qd, acc, qdd], [7, 6, n, n, 6, n])
    out = np.empty((P.shape[0], 6 + n))
    joint, link = _links(pk)
    bad = K.inverse_blocked(P, TW, A, Q, QD, QDD, joint, link, pk.mount[:3, :3].copy(), pk.mount[:3, 3].copy(), pk.bm,
                            pk.bc, pk.bI, out)
    if bad:  # some input was NaN or ±inf or a quaternion not a unit one: the full checks name which
        _pose(pose)
        for x, k, w in ((twist, 6, "twist"), (q, n, "q"), (qd, n, "qd"), (acc, 6, "base_acc"), (qdd, n, "qdd")):
            _arr(x, k, w)
    return out.reshape(batch + (6 + n,))


def inverse_dynamics(arm: Arm, sc: Spacecraft, pose, twist, q, qd, base_acc, qdd, *,
                     base: BaseMode = "free-floating") -> tuple[np.ndarray, np.ndarray]:
    """The base wrench and joint torques that give the accelerations (base_acc, q̈) at the state.

    Parameters
    ----------
    pose : (..., 7) base pose (x, y, z, qw, qx, qy, qz): body origin in the world (m), unit quaternion scalar
        first, body → world.
    twist : (..., 6) (v_o world axes m/s, ω body axes rad/s).
    q, qd, qdd : (..., n) joints.
    base_acc : (..., 6) (d v_o/dt world axes m/s², dω/dt body axes rad/s²).
    base : "free-floating" or "fixed" (twist and base_acc are then taken as zero).

    Returns
    -------
    wrench : (..., 6) (F world axes N, N_o about the body origin, body axes N·m): the external wrench on the
        spacecraft these accelerations need (zero for a free-floating motion that conserves momentum; with
        ``base="fixed"`` the wrench that holds the base).
    tau : (..., n) joint torques, N·m (N for a prismatic joint).
    """
    fixed = _mode(base)
    pk = _pack(arm, sc)
    pose = _loose(pose, 7, "pose (x, y, z, qw, qx, qy, qz)")
    twist, base_acc = _loose(twist, 6, "twist"), _loose(base_acc, 6, "base_acc")
    if fixed:
        _arr(twist, 6, "twist"), _arr(base_acc, 6, "base_acc")
        twist, base_acc = np.zeros(6), np.zeros(6)
    q, qd, qdd = (_loose(x, arm.n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    u = _generalized_force(arm, pk, pose, twist, q, qd, base_acc, qdd)
    return u[..., :6], u[..., 6:]


def bias(arm: Arm, sc: Spacecraft, pose, twist, q, qd) -> np.ndarray:
    """C (..., 6 + n): the generalized force at zero generalized acceleration (velocity terms; no gravity on orbit),
    in the order (F world, N_o body, τ)."""
    pk = _pack(arm, sc)
    q, qd = _loose(q, arm.n, "q"), _loose(qd, arm.n, "qd")
    return _generalized_force(arm, pk, _loose(pose, 7, "pose (x, y, z, qw, qx, qy, qz)"), _loose(twist, 6, "twist"),
                              q, qd, np.zeros(6), np.zeros(arm.n))


def mass_matrix(arm: Arm, sc: Spacecraft, pose, q) -> np.ndarray:
    """H (..., 6 + n, 6 + n), the generalized inertia matrix for ν = (v_o world, ω body, q̇).

    Blocks: ``H[:6, :6]`` the base's (the whole system's inertia seen from the body origin: ``H[:3, :3]`` =
    total mass·𝟙), ``H[:6, 6:]`` the base–arm coupling, ``H[6:, 6:]`` the arm's (equal to the fixed-base
    joint-space inertia). Rows 0–2 are world axes, rows 3–5 body axes about the body origin o, so that
    ``H @ ν`` is (linear momentum world axes, angular momentum about o in body axes, joint momenta).
    """
    from .dynamics import _floating_kernels as K  # lazy: loads numba

    pk = _pack(arm, sc)
    n = arm.n
    batch, (P, Q) = _flat([_pose(pose), _arr(q, n, "q")], [7, n])
    out = np.empty((P.shape[0], 6 + n, 6 + n))
    K.mass_batch(P, Q, pk.dh, pk.trig, pk.rev, pk.modified, pk.mount, pk.mass, pk.com, pk.inertia, pk.bm, pk.bc,
                 pk.bI, out)
    return out.reshape(batch + (6 + n, 6 + n))


def forward_dynamics(arm: Arm, sc: Spacecraft, pose, twist, q, qd, tau, wrench=None, *,
                     base: BaseMode = "free-floating") -> tuple[np.ndarray, np.ndarray]:
    """Base and joint accelerations under joint torques τ and an external base wrench.

    ``pose``, ``twist``, ``q``, ``qd`` as in :func:`inverse_dynamics`; ``tau`` (..., n);
    ``wrench`` (..., 6) (F world axes N, N_o about the body origin in body axes N·m), zero if None.
    Returns ``(base_acc (..., 6) (d v_o/dt world, dω/dt body), qdd (..., n))``; with ``base="fixed"``
    base_acc is zero (the twist is taken as zero) and q̈ that of the arm on the held base.

    Raises SingularMassMatrixError where H is not positive definite.
    """
    from .dynamics import _floating_kernels as K  # lazy: loads numba

    fixed = _mode(base)
    pk = _pack(arm, sc)
    n = arm.n
    pose, twist = _pose(pose), _arr(twist, 6, "twist")
    if fixed:
        twist = np.zeros(6)
    q, qd, tau = (_arr(x, n, w) for x, w in ((q, "q"), (qd, "qd"), (tau, "tau")))
    wrench = np.zeros(6) if wrench is None else _arr(wrench, 6, "wrench")
    u = _cat(wrench, tau)
    batch, (P, TW, Q, QD, U) = _flat([pose, twist, q, qd, u], [7, 6, n, n, 6 + n])
    out = np.empty((P.shape[0], 6 + n))
    pivot = np.empty(P.shape[0])
    K.forward_batch(P, TW, Q, QD, U, fixed, pk.dh, pk.trig, pk.rev, pk.modified, pk.mount, pk.mass, pk.com,
                    pk.inertia, pk.bm, pk.bc, pk.bI, out, pivot)
    if np.any(pivot == 0.0):
        raise SingularMassMatrixError("the generalized inertia matrix is not positive definite at "
                                      f"{int(np.sum(pivot == 0.0))} sample(s); expected a body of positive mass and "
                                      "inertia (check the arm's and spacecraft's mass properties)")
    out = out.reshape(batch + (6 + n,))
    return out[..., :6], out[..., 6:]


def system_com(arm: Arm, sc: Spacecraft, pose, q) -> np.ndarray:
    """(..., 3) the centre of mass of spacecraft + arm, world coordinates, m."""
    pose = _pose(pose)
    q = _arr(q, arm.n, "q")
    cb = com_positions(mounted_arm(arm, sc), q)  # (..., n, 3) body frame
    m = arm.masses
    M = sc.mass + m.sum()
    c_body = (sc.mass * np.array(sc.com) + np.einsum("k,...ki->...i", m, cb)) / M
    R = quat_to_matrix(pose[..., 3:])
    return pose[..., :3] + np.einsum("...ij,...j->...i", R, c_body)


def momentum(arm: Arm, sc: Spacecraft, pose, twist, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """Linear momentum P (..., 3) (kg·m/s) and angular momentum L (..., 3) (kg·m²/s) about the system's centre
    of mass, both in **world axes**.

    From the generalized momentum H·ν: its rows 0–2 are P, rows 3–5 the angular momentum L_o about the
    body origin o in body axes; L = R·L_o − (c − o) × P, c the system's centre of mass.
    """
    pose, twist = _pose(pose), _arr(twist, 6, "twist")
    q, qd = _arr(q, arm.n, "q"), _arr(qd, arm.n, "qd")
    H = mass_matrix(arm, sc, pose, q)
    nu = _cat(twist, qd)
    h = np.einsum("...ij,...j->...i", H[..., :6, :], nu)
    R = quat_to_matrix(pose[..., 3:])
    P = h[..., :3]
    c = system_com(arm, sc, pose, q)
    L = np.einsum("...ij,...j->...i", R, h[..., 3:6]) - np.cross(c - pose[..., :3], P)
    return P, L


def _ee_jacobians(arm, sc, pose, q):
    """(J_b (..., 6, 6), J_m (..., 6, n), p_ee world): end-effector twist (linear world, angular world)
    = J_b·(v_o, ω) + J_m·q̇, at the tool origin."""
    ma = mounted_arm(arm, sc)
    R = quat_to_matrix(pose[..., 3:])
    Jbody = jacobian(ma, q)  # (..., 6, n) body axes
    r = fk(ma, q)[..., :3, 3]  # tool origin, body frame
    batch = np.broadcast_shapes(R.shape[:-2], r.shape[:-1])
    R = np.broadcast_to(R, batch + (3, 3))
    r = np.broadcast_to(r, batch + (3,))
    rx = np.zeros(batch + (3, 3))
    rx[..., 0, 1], rx[..., 0, 2], rx[..., 1, 2] = -r[..., 2], r[..., 1], -r[..., 0]
    rx[..., 1, 0], rx[..., 2, 0], rx[..., 2, 1] = r[..., 2], -r[..., 1], r[..., 0]
    Jb = np.zeros(batch + (6, 6))
    Jb[..., :3, :3] = np.eye(3)
    Jb[..., :3, 3:] = -R @ rx
    Jb[..., 3:, 3:] = R
    Jm = np.concatenate([R @ Jbody[..., :3, :], R @ Jbody[..., 3:, :]], -2)
    p_ee = pose[..., :3] + np.einsum("...ij,...j->...i", R, r)
    return Jb, Jm, p_ee


def generalized_jacobian(arm: Arm, sc: Spacecraft, pose, q, *, base: BaseMode = "free-floating") -> np.ndarray:
    """J* (..., 6, n): the end-effector twist from the joint rates under zero momentum (Umetani & Yoshida 1989).

    The end effector is the tool origin; rows 0–2 its linear velocity, rows 3–5 its angular velocity, both
    in **world axes**. With zero linear and angular momentum H_bb·(v_o, ω) + H_bm·q̇ = 0, so
    (v_o, ω) = −H_bb⁻¹·H_bm·q̇ and J* = J_m − J_b·H_bb⁻¹·H_bm, J_b and J_m the end effector's Jacobians
    with respect to the base twist and the joint rates. ``base="fixed"``: J_m, the fixed-base Jacobian in
    world axes.
    """
    fixed = _mode(base)
    pose, q = _pose(pose), _arr(q, arm.n, "q")
    Jb, Jm, _ = _ee_jacobians(arm, sc, pose, q)
    if fixed:
        return Jm
    H = mass_matrix(arm, sc, pose, q)
    return Jm - Jb @ np.linalg.solve(H[..., :6, :6], H[..., :6, 6:])


def end_effector(arm: Arm, sc: Spacecraft, pose, q) -> np.ndarray:
    """(..., 4, 4) the tool frame's pose in the world for the base at ``pose``."""
    pose, q = _pose(pose), _arr(q, arm.n, "q")
    T = np.zeros(pose.shape[:-1] + (4, 4))
    T[..., :3, :3] = quat_to_matrix(pose[..., 3:])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1.0
    return T @ fk(mounted_arm(arm, sc), q)


def reaction_wrench(arm: Arm, sc: Spacecraft, pose, twist, q, qd, base_acc, qdd) -> tuple[np.ndarray, np.ndarray]:
    """The wrench the arm exerts on the spacecraft at its mount: force (..., 3) N and moment (..., 3) N·m about the
    **spacecraft's centre of mass**, both in **body axes** (what its attitude control must absorb).

    It is minus the wrench the arm needs from its base: the inverse dynamics of the arm on a massless base.
    """
    pk = _pack(arm, sc, base_inertia=False)
    pose = _pose(pose)
    twist, base_acc = _arr(twist, 6, "twist"), _arr(base_acc, 6, "base_acc")
    q, qd, qdd = (_arr(x, arm.n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    u = _generalized_force(arm, pk, pose, twist, q, qd, base_acc, qdd)
    R = quat_to_matrix(pose[..., 3:])
    F_body = -np.einsum("...ji,...j->...i", R, u[..., :3])
    N_o = -u[..., 3:6]
    return F_body, N_o - np.cross(np.array(sc.com), F_body)


def free_floating_response(arm: Arm, sc: Spacecraft, pose, twist, q, qd, qdd) -> tuple[np.ndarray, np.ndarray]:
    """With no external wrench on the base and the joints accelerating at q̈: (base_acc (..., 6), τ (..., n)).

    base_acc solves H_bb·base_acc = −H_bm·q̈ − C_b (C the :func:`bias`); τ = H_mb·base_acc + H_mm·q̈ + C_m:
    the joint torques of the free-floating arm for a prescribed joint motion.

    As the spacecraft's mass and inertia grow by a factor s, H_bb ≈ s·H₀ while H_bm, H_mm stay, and from rest
    with zero momentum the base twist is −H_bb⁻¹·H_bm·q̇ = O(1/s); so base_acc = O(1/s) and
    τ − τ_fixed = H_mb·base_acc + (velocity terms) = O(1/s): the free-floating torques tend to the fixed-base
    ones as 1/s (tests/test_spacecraft.py measures the rate).
    """
    pose, twist = _pose(pose), _arr(twist, 6, "twist")
    q, qd, qdd = (_arr(x, arm.n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    H = mass_matrix(arm, sc, pose, q)
    C = bias(arm, sc, pose, twist, q, qd)
    qdd_b = np.broadcast_to(qdd, H.shape[:-2] + (arm.n,))
    rhs = -np.einsum("...ij,...j->...i", H[..., :6, 6:], qdd_b) - C[..., :6]
    acc = np.linalg.solve(H[..., :6, :6], rhs[..., None])[..., 0]
    tau = (np.einsum("...ij,...j->...i", H[..., 6:, :6], acc) + np.einsum("...ij,...j->...i", H[..., 6:, 6:], qdd_b)
           + C[..., 6:])
    return acc, tau


@dataclass(frozen=True, eq=False)
class FloatingRun:
    """A run of spacecraft + arm at fixed steps.

    Attributes
    ----------
    t : (K,) s
    pose : (K, 7) base pose (x, y, z world m; qw, qx, qy, qz scalar first, body → world)
    twist : (K, 6) base twist (v_o world m/s, ω body rad/s)
    q, qd : (K, n) joints
    base : "free-floating" or "fixed"
    min_pivot : the smallest Cholesky pivot ratio of H met (conditioning evidence)
    """

    t: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    base: str
    min_pivot: float


def prescribed_run(arm: Arm, sc: Spacecraft, trajectory, t_end: float, dt: float, pose0=None) -> FloatingRun:
    """The base's motion while the joints follow ``trajectory`` (a :class:`zerog.Trajectory`), with zero momentum.

    Momentum conservation gives the base twist at every instant, (v_o, ω) = −H_bb⁻¹·H_bm·q̇; the base pose is
    integrated from it by RK4 at step ``dt`` (the joints are evaluated at each stage's time), the quaternion
    renormalised after each step. ``pose0`` (7,) defaults to :meth:`Spacecraft.initial_pose`.
    """
    from .dynamics import _floating_kernels as K  # lazy: loads numba

    pk = _pack(arm, sc)
    t_end = number(t_end, "prescribed_run t_end", error=SpacecraftError, unit="s", lo=0, lo_open=True)
    dt = number(dt, "prescribed_run dt", error=SpacecraftError, unit="s", lo=0, lo_open=True)
    steps = max(1, int(round(t_end / dt)))
    x0 = sc.initial_pose(arm) if pose0 is None else _pose(pose0).reshape(7)
    ts = np.arange(2 * steps + 1) * (0.5 * dt)
    qs, qds, _ = trajectory(ts)
    QS, QDS = np.ascontiguousarray(qs, dtype=float), np.ascontiguousarray(qds, dtype=float)
    X = np.empty((steps + 1, 7))
    V = np.empty((steps + 1, 6))
    mp = np.empty(1)
    K.prescribed_run(np.ascontiguousarray(x0, dtype=float), QS, QDS, dt, pk.dh, pk.trig, pk.rev, pk.modified,
                     pk.mount, pk.mass, pk.com, pk.inertia, pk.bm, pk.bc, pk.bI, X, V, mp)
    return FloatingRun(t=ts[::2].copy(), pose=X, twist=V, q=QS[::2].copy(), qd=QDS[::2].copy(),
                       base="free-floating", min_pivot=float(mp[0]))


def forward_run(arm: Arm, sc: Spacecraft, tau, dt: float, *, pose0=None, twist0=None, q0=None, qd0=None,
                wrench=None, base: BaseMode = "free-floating") -> FloatingRun:
    """Integrate base + arm under joint torques held over each step (zero-order hold), classical RK4.

    ``tau`` (K, n): the torques over steps 0..K−1 (N·m); ``wrench`` (K, 6) or (6,) the external base wrench
    (F world N, N_o about the body origin in body axes N·m), zero if None. Initial state: ``pose0`` (7,)
    (default :meth:`Spacecraft.initial_pose`), ``twist0`` (6,) (v_o world, ω body; default 0), ``q0``, ``qd0``
    (n,) (default 0). The quaternion is renormalised after every step. Returns K + 1 states.
    """
    from .dynamics import _floating_kernels as K  # lazy: loads numba

    fixed = _mode(base)
    pk = _pack(arm, sc)
    n = arm.n
    dt = number(dt, "forward_run dt", error=SpacecraftError, unit="s", lo=0, lo_open=True)
    tau = _arr(tau, n, "tau")
    if tau.ndim != 2:
        raise ShapeError(f"tau has shape {tau.shape}; expected (steps, {n})")
    steps = tau.shape[0]
    w = np.zeros((steps, 6)) if wrench is None else np.broadcast_to(_arr(wrench, 6, "wrench"), (steps, 6))
    U = np.ascontiguousarray(np.concatenate([w, tau], -1))
    x0 = np.concatenate([sc.initial_pose(arm) if pose0 is None else _pose(pose0).reshape(7),
                         np.zeros(n) if q0 is None else _arr(q0, n, "q0").reshape(n),
                         np.zeros(6) if twist0 is None or fixed else _arr(twist0, 6, "twist0").reshape(6),
                         np.zeros(n) if qd0 is None else _arr(qd0, n, "qd0").reshape(n)])
    X = np.empty((steps + 1, 13 + 2 * n))
    mp = np.empty(1)
    K.rk4_run(x0, U, dt, fixed, pk.dh, pk.trig, pk.rev, pk.modified, pk.mount, pk.mass, pk.com, pk.inertia, pk.bm,
              pk.bc, pk.bI, X, mp)
    if mp[0] == 0.0:
        raise SingularMassMatrixError("the generalized inertia matrix became singular during the run; expected a body "
                                      "of positive mass and inertia")
    return FloatingRun(t=np.arange(steps + 1) * dt, pose=X[:, :7], twist=X[:, 7 + n:13 + n], q=X[:, 7:7 + n],
                       qd=X[:, 13 + n:], base=base, min_pivot=float(mp[0]))
