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

from .arm import Arm, require_arm
from . import ik_closed_form as _cf
from .errors import ArgumentError, IKNotFoundError, NonFiniteError, ShapeError, SingularityWarning, UnreachableError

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
    require_real(q, what)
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


def require_real(x, what: str = "q") -> None:
    """An ArgumentError if ``x`` holds complex numbers (converting them to float would drop the imaginary part)."""
    kind = x.dtype.kind if isinstance(x, np.ndarray) else (
        "c" if isinstance(x, complex) else (np.asarray(x).dtype.kind if isinstance(x, (list, tuple)) else ""))
    if kind == "c":
        raise ArgumentError(f"{what} holds complex numbers; expected real joint values (zerog never drops an "
                            "imaginary part: pass x.real if that is what is meant)")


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
# Inverse kinematics: closed forms where the D-H table has one, else numeric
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
        Damped-least-squares iterations used, summed over restarts, for the
        slowest target (0 when every target was met by a closed form as is).
    min_singular_value : (...) array
        Smallest singular value of the task Jacobian at the solution; near 0
        means the solution sits at a singularity (a SingularityWarning is then
        issued).
    closed_form : (...) bool array
        True where the solution came from the arm's closed form (see :func:`ik`).
    """

    q: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    iterations: int
    min_singular_value: np.ndarray
    closed_form: np.ndarray | None = None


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


def _residual(arm: Arm, q: np.ndarray, t: np.ndarray, position_only: bool) -> np.ndarray:
    """(M, 3) or (M, 6) error [position m; rotation vector rad] from fk(q) to targets t."""
    return _error(fk(arm, q), t, position_only)


def _error(T: np.ndarray, t: np.ndarray, position_only: bool) -> np.ndarray:
    """:func:`_residual` from tool poses T (M, 4, 4) already computed."""
    if position_only:
        return t - T[..., :3, 3]
    return np.concatenate([t[..., :3, 3] - T[..., :3, 3], _orientation_error(T[..., :3, :3], t[..., :3, :3])], axis=-1)


def _tool_jacobian(arm: Arm, F: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """(M, 6, n) Jacobian of the tool origin from frames F (M, n + 1, 4, 4) already computed."""
    z, o = _axes(arm, F)
    p = (F[..., -1, :, :] @ tool)[..., :3, 3]
    return _point_jacobian(arm, z, o, p, arm.n - 1)


def _lm(arm: Arm, q: np.ndarray, t: np.ndarray, position_only: bool, tol: float, max_iter: int,
        lo=None, hi=None, group: np.ndarray | None = None, counts: np.ndarray | None = None):
    """Levenberg–Marquardt from the (M, n) starts q towards targets t, each step projected onto the limits.

    Step dq = (JᵀJ + λI)⁻¹·Jᵀe, kept only if it lowers |e|; λ is divided by 10 after a kept step
    (down to 1e-12, where the step is Gauss–Newton's) and multiplied by 10 after a refused one.
    A joint at a limit that the step pushes further out is held there and the step recomputed
    without it, so that the other joints make up for it. A start stops when |e| < tol, or when
    λ passes 1e8 (stalled: a local minimum, or a limit).

    ``lo``, ``hi`` ((n,) or (M, n)) replace the arm's limits (±inf: a joint left free). Starts
    that share a ``group`` number (M,) all stop once one of them with ``counts`` (M,) True has
    met the target.

    Returns q (M, n), |e|² (M,), iterations (int).
    """
    lo = np.broadcast_to(arm.qlim[:, 0] if lo is None else lo, q.shape)
    hi = np.broadcast_to(arm.qlim[:, 1] if hi is None else hi, q.shape)
    rows = 3 if position_only else 6
    q = np.clip(q, lo, hi)
    tool = np.array(arm.tool)
    F = frames(arm, q)
    e = _error(F[..., -1, :, :] @ tool, t, position_only)
    err = np.einsum("...i,...i->...", e, e)
    lam = np.full(len(q), 1e-3)
    act = err >= tol * tol
    eye = np.eye(arm.n)
    if group is not None:
        counts = np.ones(len(q), dtype=bool) if counts is None else counts
        gdone = np.zeros(int(group.max()) + 1 if group.size else 0, dtype=bool)
    it = 0
    for _ in range(max_iter):
        if group is not None:
            gdone[group[counts & (err < tol * tol)]] = True
            act &= ~gdone[group]
        idx = np.flatnonzero(act)
        if idx.size == 0:
            break
        it += 1
        J = _tool_jacobian(arm, F[idx], tool)[..., :rows, :]
        qi, li, hi_ = q[idx], lo[idx], hi[idx]
        dq = _damped_step(J, e[idx], lam[idx], eye)
        held = ((qi <= li) & (dq < 0)) | ((qi >= hi_) & (dq > 0))
        if held.any():
            rows_h = np.flatnonzero(held.any(axis=1))
            Jh = J[rows_h] * ~held[rows_h, None, :]
            dq[rows_h] = _damped_step(Jh, e[idx][rows_h], lam[idx][rows_h], eye)
        qn = np.clip(qi + dq, li, hi_)
        Fn = frames(arm, qn)
        en = _error(Fn[..., -1, :, :] @ tool, t[idx], position_only)
        errn = np.einsum("...i,...i->...", en, en)
        better = errn < err[idx]
        ib = idx[better]
        q[ib], e[ib], err[ib], F[ib] = qn[better], en[better], errn[better], Fn[better]
        lam[ib] = np.maximum(lam[ib] / 10.0, 1e-12)
        lam[idx[~better]] *= 10.0
        act[idx] = (err[idx] >= tol * tol) & (lam[idx] < 1e8)
    return q, err, it


def _damped_step(J: np.ndarray, e: np.ndarray, lam: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(JᵀJ + λI)⁻¹·Jᵀe for stacks J (M, m, n), e (M, m), λ (M,): (M, n)."""
    H = np.einsum("...ji,...jk->...ik", J, J) + lam[:, None, None] * eye
    g = np.einsum("...ji,...j->...i", J, e)
    return np.linalg.solve(H, g[..., None])[..., 0]


def _reach_ball(arm: Arm) -> tuple[np.ndarray, float]:
    """A ball (centre (3,) in the world, m; radius, m) that holds every tool position the arm can reach.

    Each link moves the next frame's origin by a vector of length √(a² + d²) (both conventions:
    Tz(d)·Tx(a) or Tx(a)…Tz(d) with a ⊥ d), the tool by its own offset. The first revolute
    joint does better: its frame-1 origin lies on a circle of radius |a1| about (0, 0, d1)
    (standard D-H) or at the fixed point Rx(α0)·(a0, 0, d1) (modified). A prismatic joint
    counts its largest |d| within its limits (infinite without limits).
    """
    base = np.array(arm.base)
    lk0 = arm.links[0]
    start, slack, centre = 0, 0.0, np.zeros(3)
    if lk0.revolute:
        start = 1
        if arm.convention == "standard":
            centre, slack = np.array([0.0, 0.0, lk0.d]), abs(lk0.a)
        else:
            ca, sa = math.cos(lk0.alpha), math.sin(lk0.alpha)
            centre = np.array([lk0.a, -sa * lk0.d, ca * lk0.d])
    radius = slack + float(np.linalg.norm(np.array(arm.tool)[:3, 3]))
    for lk in arm.links[start:]:
        d = abs(lk.d) if lk.revolute else max(abs(lk.d + lk.limits[0]), abs(lk.d + lk.limits[1]))
        radius += math.hypot(lk.a, d)
    return base[:3, :3] @ centre + base[:3, 3], radius


def _closed_form_structure(arm: Arm):
    """(kind, standard-D-H arm) when the arm's table has a closed form (see :mod:`zerog.ik_closed_form`), else None."""
    if arm.n != 6 or not bool(np.all(arm.revolute)):
        return None
    std = arm.to_standard()
    kind = _cf.structure(std.dh())
    return None if kind is None else (kind, std)


def _closed_form(arm: Arm, kind: str, std: Arm, t: np.ndarray, ref: np.ndarray, tol: float):
    """Closed-form solutions of full-pose targets t (B, 4, 4), closest to ref (B, n).

    Each branch's angles are brought into the limits by whole turns (the turn nearest ref),
    refined by at most 5 damped-least-squares steps, and kept only if fk meets the target within
    tol (the error norm of :func:`ik`). Returns q (B, n), met (B,), proven (B,) — True where no
    branch exists or every one lies outside the limits by more than 1e-6 rad (and no angle was
    left free by a singular target), which proves the target unreachable — and iterations.
    """
    dh = std.dh()
    off = dh[:, 3]
    chain = np.linalg.inv(np.array(std.base)) @ t @ np.linalg.inv(np.array(std.tool))
    br = _cf.branches(kind, dh, chain, ref + off)
    qb = br.theta - off  # (B, 8, n)
    lim = arm.qlim
    two_pi = 2.0 * math.pi
    k0 = np.round((ref[:, None, :] - np.nan_to_num(qb)) / two_pi)
    reps = qb[..., None] + two_pi * (k0[..., None] + np.arange(-2, 3))  # (B, 8, n, 5)
    lo, hi = lim[:, 0, None], lim[:, 1, None]
    inside = (reps >= lo - 1e-10) & (reps <= hi + 1e-10)
    far_out = ~((reps >= lo - 1e-6) & (reps <= hi + 1e-6)).any(axis=-1).all(axis=-1)  # (B, 8): a joint has no turn inside
    dist = np.where(inside, np.abs(reps - ref[:, None, :, None]), np.inf)
    pick = np.take_along_axis(reps, np.argmin(dist, axis=-1)[..., None], axis=-1)[..., 0]
    usable = br.exists & inside.any(axis=-1).all(axis=-1)
    proven = ~br.free & np.all(br.impossible | (br.exists & far_out), axis=1)
    B, n = ref.shape
    q = np.tile(ref, (1, 1))
    met = np.zeros(B, dtype=bool)
    b_idx, k_idx = np.nonzero(usable)
    it = 0
    if b_idx.size:
        qc, err, it = _lm(arm, pick[b_idx, k_idx], t[b_idx], False, tol, 5)
        ok = err < tol * tol
        cost = np.full((B, 8), np.inf)
        cost[b_idx[ok], k_idx[ok]] = np.einsum("ij,ij->i", qc[ok] - ref[b_idx[ok]], qc[ok] - ref[b_idx[ok]])
        best = np.argmin(cost, axis=1)
        met = np.isfinite(cost[np.arange(B), best])
        qfull = np.full((B, 8, n), np.nan)
        qfull[b_idx, k_idx] = qc
        q = np.where(met[:, None], qfull[np.arange(B), best], ref)
    return q, met, proven & ~met, it


def ik(
    arm: Arm,
    target,
    q0=None,
    *,
    position_only: bool | None = None,
    tol: float = 1e-12,
    max_iter: int = 100,
    restarts: int = 100,
    seed: int = 0,
) -> IKResult:
    """Inverse kinematics within the joint limits: a closed form where the arm has one, else numeric.

    **Closed forms** (full-pose targets of 6R arms, recognised from the D-H table, so any arm of the
    same geometry gets them; :mod:`zerog.ik_closed_form` gives the derivations): joints 2, 3, 4
    parallel as on the Universal Robots arms, or a spherical wrist after two intersecting axes as
    on the PUMA 560. All 8 branches are computed, each brought into the limits by whole turns,
    checked by fk, and the one closest to ``q0`` (Euclidean, in joint space) is returned.

    **Numeric** (every other arm, position-only targets, and any target a closed form did not
    meet): Levenberg–Marquardt ``dq = (JᵀJ + λI)⁻¹ Jᵀ e`` with λ adapted per target (a step that
    does not lower the error is refused and λ raised), each step projected onto the joint
    limits, from ``q0`` and then from random postures inside the limits (seeded, so
    reproducible).

    A solution is accepted when the error norm — position in m and orientation in rad, stacked —
    is below ``tol``.

    Parameters
    ----------
    target : (..., 4, 4) pose or (..., 3) position in the world, m
    q0 : (n,) or (..., n) array, optional
        Initial guess, and the posture the closed form's choice stays closest to (default: the
        middle of the limits, 0 where unlimited).
    position_only : bool, optional
        Match only the tool position. Default: True for a (..., 3) target,
        False for a (..., 4, 4) one.
    tol : float
        Convergence threshold on the error norm.
    max_iter, restarts : int
        Iterations per start, and random starts after ``q0``, of the numeric solver.

    Returns
    -------
    IKResult, with ``q`` of shape (..., n)

    Raises
    ------
    UnreachableError
        Only when the target is proven out of reach: it lies beyond a bound on the arm's reach
        (every link moves the next frame's origin by √(a² + d²), the tool by its offset,
        measured from the first joint's axis), or no branch of the closed form exists, or every
        branch has a joint outside its limits by more than 1e-6 rad. ``distance`` is the
        smallest position error the numeric solver reached (from ``q0``).
    IKNotFoundError
        When no solution was found but the target is not proven unreachable (numeric solver
        only: a target within reach whose every start ended in a local minimum or on a limit).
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
        ref = np.broadcast_to((lo + hi) / 2.0, (B, arm.n)).copy()
    else:
        ref = np.broadcast_to(as_joint_array(arm, q0, "q0"), batch + (arm.n,)).reshape(B, arm.n).copy()
    ref = np.clip(ref, lim[:, 0], lim[:, 1])

    best_q = ref.copy()
    done = np.zeros(B, dtype=bool)
    proven = np.zeros(B, dtype=bool)
    closed = np.zeros(B, dtype=bool)
    iters = 0
    cf = None if position_only else _closed_form_structure(arm)
    if cf is not None:
        q_cf, met, proven, iters = _closed_form(arm, cf[0], cf[1], tflat, ref, tol)
        best_q[met] = q_cf[met]
        done |= met
        closed = met.copy()

    # A bound on the reach proves some targets unreachable outright.
    centre, radius = _reach_ball(arm)
    p = tflat if position_only else tflat[:, :3, 3]
    out = np.linalg.norm(p - centre, axis=-1) - radius
    beyond = ~done & (out > 1e-9 * max(radius, 1.0))
    proven |= beyond

    # Numeric: from q0; then rounds of random starts inside the limits, each used twice: as is,
    # and after a solve with the revolute joints unlimited whose result is brought into the
    # limits by whole turns (this finds solutions whose basin the limits cut off). A proven
    # target gets only the start from q0, for the distance it reports.
    rng = np.random.default_rng(seed)
    best_e = np.where(done, 0.0, np.inf)
    rev = arm.revolute
    free_lim = np.where(rev[:, None], np.array([-np.inf, np.inf]), lim)
    mid = (lo + hi) / 2.0
    per_round = 10
    n_rounds = 1 + -(-max(restarts, 0) // per_round)
    for r in range(n_rounds):
        idx = np.flatnonzero(~done if r == 0 else ~done & ~proven)
        if idx.size == 0:
            break
        if r == 0:
            who = idx
            qa, err, it = _lm(arm, ref[idx], tflat[idx], position_only, tol, max_iter)
        else:
            k = min(per_round, restarts - (r - 1) * per_round)
            one = np.repeat(idx, k)
            raw = rng.uniform(lo, hi, size=(one.size, arm.n))
            who = np.concatenate([one, one])
            limited = np.arange(who.size) >= one.size
            lo2 = np.where(limited[:, None], lim[:, 0], free_lim[:, 0])
            hi2 = np.where(limited[:, None], lim[:, 1], free_lim[:, 1])
            qa, err, it = _lm(arm, np.concatenate([raw, raw]), tflat[who], position_only, tol, max_iter,
                              lo=lo2, hi=hi2, group=who, counts=limited)
            iters += it
            # the unlimited runs' results, brought into the limits by whole turns, start again
            qf = qa[~limited]
            qf = np.where(rev, qf - 2.0 * np.pi * np.round((qf - mid) / (2.0 * np.pi)), qf)
            met_lim = np.zeros(B, dtype=bool)
            met_lim[who[limited & (err < tol * tol)]] = True
            again = ~met_lim[one]
            qa2, err2, it = _lm(arm, qf[again], tflat[one[again]], position_only, tol, max_iter,
                                group=one[again])
            who = np.concatenate([who[limited], one[again]])
            qa = np.concatenate([qa[limited], qa2])
            err = np.concatenate([err[limited], err2])
        iters += it
        order = np.lexsort((err, who))
        first = order[np.unique(who[order], return_index=True)[1]]  # each target's best run
        w, eb = who[first], err[first]
        better = eb < best_e[w]
        best_e[w[better]] = eb[better]
        best_q[w[better]] = qa[first][better]
        done[w[eb < tol * tol]] = True

    if not np.all(done):
        failed = np.flatnonzero(~done)
        unproven = failed[~proven[failed]]
        worst = int(unproven[0]) if unproven.size else int(failed[np.argmax(best_e[failed])])
        e = _residual(arm, best_q[worst : worst + 1], tflat[worst : worst + 1], position_only)[0]
        dist = float(np.linalg.norm(e[:3]))
        where = f" {np.unravel_index(worst, batch)}" if batch else ""
        extra = "" if position_only else f", orientation error {np.degrees(np.linalg.norm(e[3:])):.3g}°"
        starts = 1 if proven[worst] else 1 + 2 * max(restarts, 0)
        closest = f"the closest the arm came is {dist:.4g} m away{extra}, after {starts} starts"
        if unproven.size:
            raise IKNotFoundError(
                f"no inverse-kinematics solution found for target{where} within the joint limits "
                f"({unproven.size} of {B} targets): {closest}; this does not prove the target unreachable "
                "(try another q0, more restarts, or a larger tol)",
                distance=dist,
            )
        if beyond[worst]:
            why = (f"it lies {out[worst] + radius:.4g} m from the centre of the arm's reach, beyond the "
                   f"{radius:.4g} m that the links can span")
        else:
            why = "no branch of the arm's closed-form solution exists within the joint limits"
        raise UnreachableError(
            f"target{where} is out of reach within the joint limits: {why}; {closest}",
            distance=dist,
        )
    rows = slice(0, 3) if position_only else slice(0, 6)
    e = _residual(arm, best_q, tflat, position_only)
    J = jacobian(arm, best_q)[..., rows, :]
    smin = np.linalg.svd(J, compute_uv=False)[..., -1]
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
        closed_form=closed.reshape(batch),
    )
