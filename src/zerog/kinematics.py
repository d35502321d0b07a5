"""Forward kinematics, Jacobians and inverse kinematics of any serial arm.

Every function takes joint arrays of shape ``(..., n)`` — any leading batch
shape — and loops only over the arm's links, never over samples. Positions are
in metres in frame 0 of the arm's world (the arm's ``base`` pose applied),
angles in radians; z of the world points up.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .arm import Arm
from .errors import NonFiniteError, ShapeError, SingularityWarning, UnreachableError
from .validate import require_arm

__all__ = [
    "link_transforms",
    "frames",
    "fk",
    "com_positions",
    "joint_axes",
    "jacobian",
    "com_jacobians",
    "point_motion",
    "ik",
    "IKResult",
]


def all_finite(arr: np.ndarray) -> bool:
    """True if every element of the float array ``arr`` is finite.

    A large contiguous array is first summed in squares by BLAS, one pass that allocates nothing
    (``np.isfinite(arr).all()`` writes a boolean array first): the sum is finite when every element
    is, unless it overflows (elements beyond about 1e154), and then the element-wise test decides.
    """
    if arr.size >= 4096 and arr.flags.c_contiguous:
        v = arr.reshape(-1)
        with np.errstate(over="ignore", invalid="ignore"):
            ss = float(v @ v)
        if math.isfinite(ss):
            return True
    return bool(np.isfinite(arr).all())


def as_joint_array(arm: Arm, q, what: str = "q", *, finite: bool = True) -> np.ndarray:
    """``q`` as a float array of shape (..., n); a ShapeError or NonFiniteError says what was expected.

    ``finite=False`` leaves out the test for NaN and inf, for a caller that tests its result instead
    and then names the input (:func:`require_finite`).
    """
    if type(arm) is not Arm:
        require_arm(arm)
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise ShapeError(f"{what} is not numeric; expected (..., {arm.n}) numbers") from None
    if arr.ndim == 0 or arr.shape[-1] != arm.n:
        raise ShapeError(
            f"{what} has shape {arr.shape}; expected (..., {arm.n}) for this {arm.n}-joint arm"
        )
    if finite:
        require_finite(arr, what)
    return arr


def require_finite(arr: np.ndarray, what: str = "q") -> None:
    """A NonFiniteError naming the first NaN or inf of the joint array ``arr`` (called ``what``), if any."""
    if not all_finite(arr):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise NonFiniteError(f"{what} holds {float(arr[tuple(bad)])!r} at index {tuple(int(i) for i in bad)}; "
                             "expected finite joint values")


def link_transforms(arm: Arm, q) -> np.ndarray:
    """Each link's transform (i-1)T(i) at joint values q.

    Parameters
    ----------
    q : (..., n) array, rad (revolute) or m (prismatic)

    Returns
    -------
    (..., n, 4, 4) array
    """
    q = as_joint_array(arm, q)
    dh = arm.dh()
    a, alpha, d0, th0 = dh.T
    rev = arm.revolute
    theta = th0 + np.where(rev, q, 0.0)
    d = d0 + np.where(rev, 0.0, q)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.broadcast_to(np.cos(alpha), q.shape), np.broadcast_to(np.sin(alpha), q.shape)
    a = np.broadcast_to(a, q.shape)
    zero, one = np.zeros(q.shape), np.ones(q.shape)
    if arm.convention == "standard":
        # Rz(theta) Tz(d) Tx(a) Rx(alpha)
        rows = [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [zero, sa, ca, d],
            [zero, zero, zero, one],
        ]
    else:
        # Rx(alpha) Tx(a) Rz(theta) Tz(d)
        rows = [
            [ct, -st, zero, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [zero, zero, zero, one],
        ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def frames(arm: Arm, q) -> np.ndarray:
    """Poses of frames 0..n in the world at joint values q.

    Frame 0 is the arm's base (``arm.base``); frame i is link i's frame
    (the frame its D-H transform ends in). The tool is not applied.

    Returns
    -------
    (..., n + 1, 4, 4) array
    """
    A = link_transforms(arm, q)
    out = np.empty(A.shape[:-3] + (arm.n + 1, 4, 4))
    out[..., 0, :, :] = np.array(arm.base)
    for i in range(arm.n):
        out[..., i + 1, :, :] = out[..., i, :, :] @ A[..., i, :, :]
    return out


def fk(arm: Arm, q) -> np.ndarray:
    """End-effector pose (tool frame) in the world at joint values q.

    Parameters
    ----------
    q : (..., n) array

    Returns
    -------
    (..., 4, 4) array

    >>> from zerog import paper_arm
    >>> fk(paper_arm(d3=0.0), [0.0, 0.0, 0.0])[:3, 3].round(6).tolist()  # stretched out along x0
    [1.8, 0.0, 0.5]
    """
    return frames(arm, q)[..., -1, :, :] @ np.array(arm.tool)


def com_positions(arm: Arm, q) -> np.ndarray:
    """Centre of mass of every link in the world at joint values q.

    Returns
    -------
    (..., n, 3) array, m
    """
    F = frames(arm, q)[..., 1:, :, :]
    com = np.array([lk.com for lk in arm.links])  # (n, 3)
    return np.einsum("...ij,...j->...i", F[..., :3, :3], com) + F[..., :3, 3]


def joint_axes(arm: Arm, q) -> tuple[np.ndarray, np.ndarray]:
    """Direction and one point of every joint axis in the world.

    Under standard D-H joint i acts along z(i-1) through the origin of frame
    i-1; under modified D-H along z(i) through the origin of frame i.

    Returns
    -------
    z, o : (..., n, 3) arrays (unit vectors; points in m)
    """
    return _axes(arm, frames(arm, q))


def _axes(arm: Arm, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_axes` from frames already computed, F = frames(arm, q)."""
    sel = F[..., :-1, :, :] if arm.convention == "standard" else F[..., 1:, :, :]
    return sel[..., :3, 2], sel[..., :3, 3]


def _point_jacobian(arm: Arm, z: np.ndarray, o: np.ndarray, p: np.ndarray, link: int) -> np.ndarray:
    """(..., 6, n) geometric Jacobian [v; w] of world point p (..., 3) carried by link ``link``."""
    rev = arm.revolute
    lin = np.where(rev[:, None], np.cross(z, p[..., None, :] - o), z)  # (..., n, 3)
    ang = np.where(rev[:, None], z, 0.0)
    J = np.concatenate([lin, ang], axis=-1)  # (..., n, 6)
    J[..., link + 1 :, :] = 0.0  # joints beyond the link do not move it
    return np.swapaxes(J, -1, -2)


def jacobian(arm: Arm, q, *, link: int | None = None, point=None) -> np.ndarray:
    """Geometric Jacobian of a point fixed on one link, in world axes.

    ``J @ qd`` gives the point's linear velocity (rows 0–2, m/s) and the link's
    angular velocity (rows 3–5, rad/s).

    Parameters
    ----------
    q : (..., n) array
    link : int, optional
        0-based link index (``arm.links[link]``, whose frame is frame link+1);
        negative indices count from the end. Default: the end-effector.
    point : (3,) or (..., 3) array, optional
        The point in that link's frame, m. Default: the tool origin when
        ``link`` is omitted, otherwise the link frame's origin.

    Returns
    -------
    (..., 6, n) array
    """
    F = frames(arm, q)
    z, o = _axes(arm, F)
    if link is None:
        k = arm.n - 1
        T = F[..., -1, :, :] @ np.array(arm.tool)
        local = np.zeros(3) if point is None else np.asarray(point, dtype=float)
    else:
        if not -arm.n <= link < arm.n:
            raise ShapeError(f"link = {link}; expected a link index in [{-arm.n}, {arm.n - 1}] for this arm")
        k = link % arm.n
        T = F[..., k + 1, :, :]
        local = np.zeros(3) if point is None else np.asarray(point, dtype=float)
    if local.shape[-1:] != (3,):
        raise ShapeError(f"point has shape {local.shape}; expected (3,) or (..., 3) in m")
    p = np.einsum("...ij,...j->...i", T[..., :3, :3], local) + T[..., :3, 3]
    return _point_jacobian(arm, z, o, p, k)


def com_jacobians(arm: Arm, q) -> np.ndarray:
    """Geometric Jacobian of every link's centre of mass.

    Returns
    -------
    (..., n, 6, n) array: entry [..., k, :, :] is the Jacobian of link k's
    centre of mass (linear rows) and of link k's angular velocity.
    """
    F = frames(arm, q)
    z, o = _axes(arm, F)
    com = np.array([lk.com for lk in arm.links])
    Fl = F[..., 1:, :, :]
    p = np.einsum("...kij,kj->...ki", Fl[..., :3, :3], com) + Fl[..., :3, 3]
    return np.stack([_point_jacobian(arm, z, o, p[..., k, :], k) for k in range(arm.n)], axis=-3)


def point_motion(arm: Arm, q, qd, qdd, *, link: int, point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration in the world of a point fixed on one link.

    Recursion from the base (at rest) along the joint axes: ω_k = ω_(k−1) + z_k·q̇_k,
    α_k = α_(k−1) + z_k·q̈_k + ω_(k−1) × z_k·q̇_k for revolute joints; a prismatic joint
    adds z_k·q̇_k to the velocity and z_k·q̈_k + 2·ω_(k−1) × z_k·q̇_k to the acceleration
    of the point of link k at o_k. With q̈ = 0 the acceleration is J̇·q̇.

    Parameters
    ----------
    q, qd, qdd : (..., n) arrays (they broadcast)
    link : 0-based link index
    point : (3,) point in that link's frame, m

    Returns
    -------
    p, v, a : (..., 3) arrays, m, m/s, m/s²
    """
    q = as_joint_array(arm, q)
    qd = as_joint_array(arm, qd, "qd")
    qdd = as_joint_array(arm, qdd, "qdd")
    F = frames(arm, q)
    z, o = _axes(arm, F)
    shape = np.broadcast_shapes(q.shape, qd.shape, qdd.shape)[:-1] + (3,)
    w = np.zeros(shape)
    al = np.zeros(shape)
    v_prev = np.zeros(shape)
    a_prev = np.zeros(shape)
    p_prev = np.zeros(shape)
    k_link = link % arm.n
    for k in range(k_link + 1):
        r = o[..., k, :] - p_prev
        v_o = v_prev + np.cross(w, r)
        a_o = a_prev + np.cross(al, r) + np.cross(w, np.cross(w, r))
        zq = z[..., k, :] * qd[..., k, None]
        if arm.links[k].revolute:
            al = al + z[..., k, :] * qdd[..., k, None] + np.cross(w, zq)
            w = w + zq
        else:
            a_o = a_o + z[..., k, :] * qdd[..., k, None] + 2.0 * np.cross(w, zq)
            v_o = v_o + zq
        v_prev, a_prev, p_prev = v_o, a_o, o[..., k, :]
    T = F[..., k_link + 1, :, :]
    p = np.einsum("...ij,j->...i", T[..., :3, :3], np.asarray(point, dtype=float)) + T[..., :3, 3]
    r = p - p_prev
    v = v_prev + np.cross(w, r)
    a = a_prev + np.cross(al, r) + np.cross(w, np.cross(w, r))
    return p, v, a


# ---------------------------------------------------------------------------
# Numeric inverse kinematics
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class IKResult:
    """Solution of :func:`ik`.

    Attributes
    ----------
    q : (..., n) array
        Joint values within the arm's limits.
    position_error : (...) array, m
    orientation_error : (...) array, rad (zeros for a position-only target)
    iterations : int
        Iterations used, summed over restarts, for the slowest target.
    min_singular_value : (...) array
        Smallest singular value of the task Jacobian at the solution; near 0
        means the solution sits at a singularity (a SingularityWarning is then
        issued).
    """

    q: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: int
    min_singular_value: np.ndarray


def _orientation_error(R: np.ndarray, Rd: np.ndarray) -> np.ndarray:
    """Rotation vector of Rd·Rᵀ (world axes), (..., 3): axis × angle taking R to Rd."""
    E = Rd @ np.swapaxes(R, -1, -2)
    cos = np.clip((np.trace(E, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]], axis=-1)
    s = np.sin(angle)
    small = s < 1e-6
    scale = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, s)))
    vec = w * scale[..., None]
    # near angle = pi the antisymmetric part vanishes: use the symmetric part
    near_pi = small & (cos < 0)
    if np.any(near_pi):
        B = (E[near_pi] + np.eye(3)) / 2.0
        idx = np.argmax(np.diagonal(B, axis1=-2, axis2=-1), axis=-1)
        axis = B[np.arange(len(idx)), :, idx]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        vec[near_pi] = axis * angle[near_pi][..., None]
    return vec


def ik(
    arm: Arm,
    target,
    q0=None,
    *,
    position_only: bool | None = None,
    tol: float = 1e-12,
    max_iter: int = 100,
    restarts: int = 20,
    seed: int = 0,
) -> IKResult:
    """Numeric inverse kinematics by damped least squares, within the joint limits.

    Levenberg–Marquardt steps ``dq = (JᵀJ + λI)⁻¹ Jᵀ e`` with λ = ½|e|² + 1e-9
    (the damping vanishes as the error does, so convergence ends quadratic), each
    step projected onto the joint limits. A target not met from ``q0`` is
    retried from random postures inside the limits (seeded, so reproducible).

    Parameters
    ----------
    target : (..., 4, 4) pose or (..., 3) position in the world, m
    q0 : (n,) or (..., n) array, optional
        Initial guess (default: the middle of the limits, 0 where unlimited).
    position_only : bool, optional
        Match only the tool position. Default: True for a (..., 3) target,
        False for a (..., 4, 4) one.
    tol : float
        Convergence threshold on the error norm (position in m and orientation
        in rad stacked).

    Returns
    -------
    IKResult, with ``q`` of shape (..., n)

    Raises
    ------
    UnreachableError
        If some target is not met within the limits; the message gives the
        smallest error reached, i.e. how far out of reach the target is.
    """
    tgt = np.asarray(target, dtype=float)
    if position_only is None:
        position_only = tgt.shape[-2:] != (4, 4)
    if position_only:
        if tgt.shape[-2:] == (4, 4):
            tgt = tgt[..., :3, 3]
        if tgt.shape[-1:] != (3,):
            raise ShapeError(f"target has shape {tgt.shape}; expected (..., 3) positions or (..., 4, 4) poses")
        batch = tgt.shape[:-1]
    else:
        if tgt.shape[-2:] != (4, 4):
            raise ShapeError(f"target has shape {tgt.shape}; expected (..., 4, 4) poses for a full-pose solve")
        batch = tgt.shape[:-2]
    if not np.all(np.isfinite(tgt)):
        raise ShapeError("target holds NaN or inf; expected finite positions/poses")
    B = int(np.prod(batch)) if batch else 1
    tflat = tgt.reshape((B,) + tgt.shape[len(batch):])

    lim = arm.qlim
    lo = np.where(np.isfinite(lim[:, 0]), lim[:, 0], -np.pi)
    hi = np.where(np.isfinite(lim[:, 1]), lim[:, 1], np.pi)
    if q0 is None:
        q = np.broadcast_to((lo + hi) / 2.0, (B, arm.n)).copy()
    else:
        q = np.broadcast_to(as_joint_array(arm, q0, "q0"), batch + (arm.n,)).reshape(B, arm.n).copy()
    q = np.clip(q, lim[:, 0], lim[:, 1])
    rng = np.random.default_rng(seed)
    rows = slice(0, 3) if position_only else slice(0, 6)

    def residual(qs, ts):
        T = fk(arm, qs)
        if position_only:
            return ts - T[..., :3, 3]
        e_p = ts[..., :3, 3] - T[..., :3, 3]
        e_o = _orientation_error(T[..., :3, :3], ts[..., :3, :3])
        return np.concatenate([e_p, e_o], axis=-1)

    best_q = q.copy()
    best_e = np.full(B, np.inf)
    done = np.zeros(B, dtype=bool)
    iters = 0
    for attempt in range(restarts + 1):
        active = ~done
        if not np.any(active):
            break
        if attempt > 0:
            q[active] = rng.uniform(lo, hi, size=(int(active.sum()), arm.n))
        qa, ta = q[active], tflat[active]
        for _ in range(max_iter):
            e = residual(qa, ta)
            err = np.einsum("...i,...i->...", e, e)
            if np.all(err < tol**2):
                break
            J = jacobian(arm, qa)[..., rows, :]
            lam = 0.5 * err + 1e-9
            H = np.einsum("...ji,...jk->...ik", J, J) + lam[:, None, None] * np.eye(arm.n)
            g = np.einsum("...ji,...j->...i", J, e)
            qa = np.clip(qa + np.linalg.solve(H, g[..., None])[..., 0], lim[:, 0], lim[:, 1])
            iters += 1
        e = residual(qa, ta)
        err = np.einsum("...i,...i->...", e, e)
        idx = np.flatnonzero(active)
        better = err < best_e[idx]
        best_e[idx[better]] = err[better]
        best_q[idx[better]] = qa[better]
        done[idx[err < tol**2]] = True

    if not np.all(done):
        worst = int(np.flatnonzero(~done)[np.argmax(best_e[~done])])
        e = residual(best_q[worst : worst + 1], tflat[worst : worst + 1])[0]
        dist = float(np.linalg.norm(e[:3]))
        where = f" (target {np.unravel_index(worst, batch) if batch else ''})" if batch else ""
        extra = "" if position_only else f", orientation error {np.degrees(np.linalg.norm(e[3:])):.3g}°"
        raise UnreachableError(
            f"target{where} is out of reach within the joint limits: the closest the arm came is "
            f"{dist:.4g} m away{extra}, after {restarts + 1} starts",
            distance=dist,
        )
    e = residual(best_q, tflat)
    J = jacobian(arm, best_q)[..., rows, :]
    sv = np.linalg.svd(J, compute_uv=False)
    smin = sv[..., -1] if J.shape[-2] <= arm.n else sv[..., -1]
    if np.any(smin < 1e-6):
        warnings.warn(
            f"inverse kinematics solution sits at a singularity (smallest singular value of the Jacobian "
            f"{float(smin.min()):.2g}): nearby targets may need large joint motions",
            SingularityWarning,
            stacklevel=2,
        )
    pos_err = np.linalg.norm(e[..., :3], axis=-1)
    ori_err = np.zeros(B) if position_only else np.linalg.norm(e[..., 3:], axis=-1)
    return IKResult(
        q=best_q.reshape(batch + (arm.n,)),
        position_error=pos_err.reshape(batch),
        orientation_error=ori_err.reshape(batch),
        iterations=iters,
        min_singular_value=smin.reshape(batch),
    )
