"""The seed paper's 3-joint arm, and its equations exactly as printed.

The paper ("Robot modeling and simulation analysis of micro-gravity
conditions") describes a 3-joint sampling arm: an upright of height l1 turning
about the vertical (shoulder yaw θ1), a first arm l2 (shoulder pitch θ2) and a
second arm l3 with lateral offset d3 (elbow pitch θ3). Table 1 and Eq. 1–3 give
its standard D-H model:

====  =====  ======  =====  =====
link  a_i    α_i     d_i    θ_i
====  =====  ======  =====  =====
1     0      90°     l1     θ1
2     l2     0       0      θ2
3     l3     0       d3     θ3
====  =====  ======  =====  =====

Its dynamics (Fig. 3, Eq. 7–8) use a simplified mass model, which
:func:`paper_arm` reproduces: link 1 a solid cylinder of radius R1 turning about
its own (vertical) axis, links 2 and 3 point masses at mid-length.

The paper measures θ2 from the downward vertical in its dynamics, while D-H
θ2 = 0 points the first arm horizontally: see :func:`paper_angles`.

The paper gives no numbers for lengths, masses, R1, d3 or joint limits; the
defaults below are zerog's choice (a bench-scale sampling arm), not the paper's.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..arm import Arm, Link
from ..errors import ArgumentError, ShapeError, SingularityWarning, SingularTargetError, UnreachableError

__all__ = [
    "PAPER_DEFAULTS",
    "paper_arm",
    "paper_angles",
    "dh_angles",
    "paper_eq1_3",
    "paper_eq5",
    "paper_ik",
    "PaperIK",
    "paper_torques",
]

#: Our choice for everything the paper leaves out (SI units). The paper prints
#: no numbers for its arm; these describe a bench-scale sampling arm.
PAPER_DEFAULTS: dict[str, float] = {
    "l1": 0.5,  # m, height of the upright (joint 2 above the base)
    "l2": 1.0,  # m, first arm
    "l3": 0.8,  # m, second arm
    "d3": 0.1,  # m, lateral offset of the second arm (Table 1)
    "R1": 0.05,  # m, radius of the upright, a solid cylinder
    "m1": 5.0,  # kg, upright
    "m2": 3.0,  # kg, first arm (point mass at l2/2)
    "m3": 2.0,  # kg, second arm (point mass at l3/2)
}


def paper_arm(**overrides: float) -> Arm:
    """The seed paper's arm (Table 1) with its simplified mass model.

    Keyword overrides (SI units): ``l1, l2, l3, d3, R1, m1, m2, m3``; defaults
    in :data:`PAPER_DEFAULTS` are zerog's choice, the paper gives no numbers.

    - link 1 (upright): solid cylinder of mass m1, radius R1, height l1, its
      centre of mass at height l1/2. Only its axial inertia ½·m1·R1² enters the
      dynamics (Eq. 7's ¼·m1·R1²·θ̇1²); the transverse moments
      m1·(3R1² + l1²)/12 are kept so the body is a real one.
    - links 2 and 3: point masses m2, m3 at mid-length (zero inertia).
    - joint limits: none in the paper; ±180° on every joint.

    >>> arm = paper_arm(d3=0.0, m2=4.0)
    >>> arm.n, arm.links[1].mass, arm.links[2].com
    (3, 4.0, (-0.4, 0.0, 0.0))
    """
    unknown = set(overrides) - set(PAPER_DEFAULTS)
    if unknown:
        raise ArgumentError(
            f"paper_arm() got unknown parameter(s) {sorted(unknown)}; expected some of {list(PAPER_DEFAULTS)}"
        )
    p = {**PAPER_DEFAULTS, **overrides}
    l1, l2, l3, d3, R1, m1, m2, m3 = (p[k] for k in ("l1", "l2", "l3", "d3", "R1", "m1", "m2", "m3"))
    lim = (-math.pi, math.pi)
    # In frame 1 (after Rx(90°)) the base's vertical z0 is y1; the upright's
    # centre of mass is l1/2 below the frame-1 origin.
    I_axial = 0.5 * m1 * R1**2
    I_trans = m1 * (3 * R1**2 + l1**2) / 12.0
    links = (
        Link(a=0.0, alpha=math.pi / 2, d=l1, mass=m1, com=(0.0, -l1 / 2, 0.0),
             inertia=(I_trans, I_axial, I_trans), limits=lim, name="upright"),
        Link(a=l2, alpha=0.0, d=0.0, mass=m2, com=(-l2 / 2, 0.0, 0.0), limits=lim, name="arm 1"),
        Link(a=l3, alpha=0.0, d=d3, mass=m3, com=(-l3 / 2, 0.0, 0.0), limits=lim, name="arm 2"),
    )
    return Arm(links, convention="standard", name="paper")


def paper_angles(q_dh) -> np.ndarray:
    """Map D-H joint angles to the angles of the paper's dynamics (Eq. 7–8).

    The paper measures θ2 from the downward vertical; D-H θ2 = 0 points arm 1
    horizontally, so θ2_paper = θ2_DH + 90°. θ1 and θ3 are the same in both.

    Parameters
    ----------
    q_dh : (..., 3) array, rad

    >>> paper_angles([0.1, 0.0, 0.3]).round(6).tolist()
    [0.1, 1.570796, 0.3]
    """
    q = np.array(q_dh, dtype=float)
    if q.shape[-1:] != (3,):
        raise ShapeError(f"q has shape {q.shape}; expected (..., 3) joint angles of the paper arm")
    q[..., 1] += math.pi / 2
    return q


def dh_angles(q_paper) -> np.ndarray:
    """Inverse of :func:`paper_angles`: θ2_DH = θ2_paper − 90°."""
    q = np.array(q_paper, dtype=float)
    if q.shape[-1:] != (3,):
        raise ShapeError(f"q has shape {q.shape}; expected (..., 3) joint angles of the paper arm")
    q[..., 1] -= math.pi / 2
    return q


def paper_eq1_3(q, *, l1: float, l2: float, l3: float, d3: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """0T1, 1T2, 2T3 exactly as printed in Eq. 1–3 (D-H angles), each (..., 4, 4)."""
    q = np.asarray(q, dtype=float)
    c1, s1, c2, s2, c3, s3 = np.cos(q[..., 0]), np.sin(q[..., 0]), np.cos(q[..., 1]), np.sin(q[..., 1]), np.cos(q[..., 2]), np.sin(q[..., 2])
    z, o = np.zeros_like(c1), np.ones_like(c1)
    T01 = np.stack([np.stack(r, -1) for r in (
        [c1, z, s1, z],
        [s1, z, -c1, z],
        [z, o, z, l1 * o],
        [z, z, z, o])], -2)
    T12 = np.stack([np.stack(r, -1) for r in (
        [c2, -s2, z, l2 * c2],
        [s2, c2, z, l2 * s2],
        [z, z, o, z],
        [z, z, z, o])], -2)
    T23 = np.stack([np.stack(r, -1) for r in (
        [c3, -s3, z, l3 * c3],
        [s3, c3, z, l3 * s3],
        [z, z, o, d3 * o],
        [z, z, z, o])], -2)
    return T01, T12, T23


def paper_eq5(q, *, l1: float, l2: float, l3: float, d3: float) -> np.ndarray:
    """The end-effector pose 0T3 from the n, o, a, p of Eq. 5, term by term as printed.

    Parameters
    ----------
    q : (..., 3) D-H joint angles, rad

    Returns
    -------
    (..., 4, 4) array
    """
    q = np.asarray(q, dtype=float)
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    c3, s3 = np.cos(q[..., 2]), np.sin(q[..., 2])
    n = [c1 * c2 * c3 - c1 * s2 * s3, c2 * c3 * s1 - s1 * s2 * s3, c2 * s3 + c3 * s2]
    o_ = [-c1 * c2 * s3 - c1 * c3 * s2, -c2 * s1 * s3 - c3 * s1 * s2, c2 * c3 - s2 * s3]
    a = [s1, -c1, np.zeros_like(c1)]
    p = [
        d3 * s1 + l2 * c1 * c2 - c1 * l3 * s2 * s3 + c1 * c2 * c3 * l3,
        c2 * l2 * s1 - c1 * d3 + c2 * c3 * l3 * s1 - l3 * s1 * s2 * s3,
        l1 + l2 * s2 + c2 * l3 * s3 + c3 * l3 * s2,
    ]
    T = np.zeros(q.shape[:-1] + (4, 4))
    for row in range(3):
        T[..., row, 0], T[..., row, 1], T[..., row, 2], T[..., row, 3] = n[row], o_[row], a[row], p[row]
    T[..., 3, 3] = 1.0
    return T


# ---------------------------------------------------------------------------
# Closed-form inverse kinematics
# ---------------------------------------------------------------------------

#: The four branches :func:`paper_ik` returns, in order.
BRANCHES = ("front/up", "front/down", "back/up", "back/down")


@dataclass(frozen=True)
class PaperIK:
    """Every closed-form solution of the paper arm for a target position.

    Attributes
    ----------
    q : (..., 4, 3) array, rad
        One row per branch, in the order of ``branches``.
    branches : tuple of str
        ``"front"``: arm 1 leans toward the target; ``"back"``: θ1 turned by
        about 180° and the arm reaching back over the upright. ``"up"`` /
        ``"down"``: the elbow above / below the line from the shoulder to the
        target.
    within_limits : (..., 4) bool array
        Whether each branch respects the arm's joint limits.
    singular : (...) array of str
        ``""`` for a regular target, otherwise which singularity it sits at
        (``"elbow stretched"``, ``"elbow folded"``, ``"on the offset
        cylinder"``); there some branches coincide.
    """

    q: np.ndarray
    branches: tuple[str, ...]
    within_limits: np.ndarray
    singular: np.ndarray


def _check_paper_structure(arm: Arm) -> None:
    dh = arm.dh()
    ok = (
        arm.n == 3
        and arm.convention == "standard"
        and all(lk.revolute for lk in arm.links)
        and np.allclose(dh[:, 0], [0.0, dh[1, 0], dh[2, 0]])
        and np.allclose(dh[:, 1], [math.pi / 2, 0.0, 0.0])
        and abs(dh[1, 2]) == 0.0
        and np.allclose(dh[:, 3], 0.0)
        and dh[1, 0] > 0
        and dh[2, 0] > 0
        and np.allclose(arm.base, np.eye(4))
        and np.allclose(arm.tool, np.eye(4))
    )
    if not ok:
        raise ShapeError(
            "paper_ik needs an arm with the paper's structure (Table 1: standard D-H, 3 revolute joints, "
            "alpha = (90°, 0, 0), a1 = 0, d2 = 0, zero theta offsets, identity base and tool); "
            "use zerog.ik for other arms"
        )


def paper_ik(arm: Arm, position, *, tol: float = 1e-9) -> PaperIK:
    """Closed-form inverse kinematics of the paper arm: every branch for each target.

    Derivation (Eq. 5): with r = l2·c2 + l3·c23 and z = p_z − l1 = l2·s2 + l3·s23,
    p_x = r·c1 + d3·s1 and p_y = r·s1 − d3·c1, so ρ² = p_x² + p_y² = r² + d3²,
    r = ±√(ρ² − d3²) (front/back) and θ1 = atan2(p_y, p_x) − atan2(−d3, r).
    The planar pair then gives c3 = (r² + z² − l2² − l3²)/(2·l2·l3),
    s3 = ±√(1 − c3²) (elbow) and θ2 = atan2(z, r) − atan2(l3·s3, l2 + l3·c3).

    Parameters
    ----------
    arm : Arm with the paper's structure (see :func:`paper_arm`)
    position : (..., 3) target positions in frame 0, m

    Returns
    -------
    PaperIK, ``q`` of shape (..., 4, 3)

    Raises
    ------
    UnreachableError
        A target lies beyond the arm's reach, within its inner hole, or within
        the cylinder of radius |d3| about joint 1; the message says by how much.
    SingularTargetError
        A target on joint 1's axis with d3 = 0: θ1 is then undetermined.

    >>> arm = paper_arm()
    >>> sol = paper_ik(arm, [1.0, 0.3, 0.9])
    >>> sol.q.shape, sol.branches[0]
    ((4, 3), 'front/up')
    """
    _check_paper_structure(arm)
    l1, l2, l3, d3 = arm.links[0].d, arm.links[1].a, arm.links[2].a, arm.links[2].d
    p = np.asarray(position, dtype=float)
    if p.shape[-1:] != (3,):
        raise ShapeError(f"position has shape {p.shape}; expected (..., 3) in m")
    if not np.all(np.isfinite(p)):
        raise ShapeError("position holds NaN or inf; expected finite coordinates in m")
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    rho2 = px**2 + py**2
    z = pz - l1
    scale = l2 + l3 + abs(d3)

    inside = rho2 < d3**2 * (1 - tol) - tol * scale**2
    r_abs = np.sqrt(np.maximum(rho2 - d3**2, 0.0))
    D = np.hypot(r_abs, z)
    reach, hole = l2 + l3, abs(l2 - l3)
    too_far = D > reach * (1 + tol)
    too_near = D < hole * (1 - tol) - tol * scale
    bad = inside | too_far | too_near
    if np.any(bad):
        k = np.flatnonzero(bad.ravel())[0]
        idx = np.unravel_index(k, bad.shape) if bad.shape else ()
        where = f"target {tuple(int(i) for i in idx)} " if bad.shape else "target "
        tgt = p.reshape(-1, 3)[k]
        Dk, rk = float(D.ravel()[k]), math.sqrt(float(rho2.ravel()[k]))
        if bool(inside.ravel()[k]):
            dist = abs(d3) - rk
            msg = (f"{where}{np.round(tgt, 6).tolist()} m is out of reach by {dist:.6g} m: it lies {rk:.6g} m "
                   f"from joint 1's axis, inside the cylinder of radius |d3| = {abs(d3):.6g} m the arm cannot enter")
        elif bool(too_far.ravel()[k]):
            dist = Dk - reach
            msg = (f"{where}{np.round(tgt, 6).tolist()} m is out of reach by {dist:.6g} m: it lies {Dk:.6g} m from "
                   f"the shoulder (in the arm's plane) but l2 + l3 = {reach:.6g} m")
        else:
            dist = hole - Dk
            msg = (f"{where}{np.round(tgt, 6).tolist()} m is out of reach by {dist:.6g} m: it lies {Dk:.6g} m from "
                   f"the shoulder (in the arm's plane), closer than |l2 - l3| = {hole:.6g} m")
        raise UnreachableError(msg, distance=float(dist))

    on_axis = (abs(d3) <= tol * scale) & (rho2 <= (tol * scale) ** 2)
    if np.any(on_axis):
        k = np.flatnonzero(on_axis.ravel())[0]
        raise SingularTargetError(
            f"target {np.round(p.reshape(-1, 3)[k], 6).tolist()} m lies on joint 1's axis and d3 = 0: "
            "every θ1 reaches it (θ1 is undetermined); move the target off the axis or fix θ1 and solve the plane"
        )

    c3 = np.clip((D**2 - l2**2 - l3**2) / (2 * l2 * l3), -1.0, 1.0)
    s3_abs = np.sqrt(1.0 - c3**2)
    rows = []
    for sign_r in (1.0, -1.0):
        r = sign_r * r_abs
        th1 = np.arctan2(py, px) - np.arctan2(-d3, r)
        for elbow_up in (True, False):
            # elbow above the shoulder→target line  ⇔  s3·sign(r) < 0
            s3 = -sign_r * s3_abs if elbow_up else sign_r * s3_abs
            th3 = np.arctan2(s3, c3)
            th2 = np.arctan2(z, r) - np.arctan2(l3 * s3, l2 + l3 * c3)
            rows.append(np.stack([th1, th2, th3], axis=-1))
    q = np.stack(rows, axis=-2)
    q = (q + math.pi) % (2 * math.pi) - math.pi  # wrap into [-pi, pi)
    lim = arm.qlim
    within = np.all((q >= lim[:, 0] - 1e-12) & (q <= lim[:, 1] + 1e-12), axis=-1)

    singular = np.full(p.shape[:-1], "", dtype=object)
    singular = np.where(np.abs(D - reach) <= 1e-7 * scale, "elbow stretched", singular)
    singular = np.where(np.abs(D - hole) <= 1e-7 * scale, "elbow folded", singular)
    singular = np.where((singular == "") & (r_abs <= 1e-7 * scale), "on the offset cylinder", singular)
    if np.any(singular != ""):
        warnings.warn(
            f"target sits at a singularity ({', '.join(sorted(set(np.ravel(singular)) - {''}))}): some branches "
            "coincide and nearby targets may need large joint motions",
            SingularityWarning,
            stacklevel=2,
        )
    return PaperIK(q=q, branches=BRANCHES, within_limits=within, singular=singular)


# ---------------------------------------------------------------------------
# The paper's dynamics: Eq. 10–12 (T_a) of the printed Eq. 7 (K_a) and Eq. 8 (P_a), worked by hand
# ---------------------------------------------------------------------------


def paper_torques(q, qd, qdd, *, l2: float, l3: float, R1: float, m1: float, m2: float, m3: float,
                  M2: float = 0.0, M3: float = 0.0, a: float) -> np.ndarray:
    """T_a1, T_a2, T_a3 of Eq. 10–12: the Euler–Lagrange torques of Eq. 7–8, worked by hand.

    Paper angles q (θ2 from the downward vertical), rates and accelerations,
    each (..., 3); returns (..., 3) in N·m. The upright's height l1 does not
    enter (it shifts P_a by a constant). With A = m2 + M2, B = m3 + M3,
    ρ = l2·s2 + ½·l3·s23 (the horizontal reach of arm 2's centre of mass),
    Eq. 7 is K = ½·q̇ᵀ·M·q̇ with

    - M11 = ½·m1·R1² + ¼·A·l2²·s2² + B·ρ², M12 = M13 = 0,
    - M22 = ¼·A·l2² + B·l2² + ¼·B·l3² + B·l2·l3·c3,
    - M23 = ¼·B·l3² + ½·B·l2·l3·c3,  M33 = ¼·B·l3²,

    and Eq. 8 gives ∂P/∂θ2 = a·(½·A·l2·s2 + B·l2·s2 + ½·B·l3·s23),
    ∂P/∂θ3 = ½·B·a·l3·s23. Then (Eq. 10–12):

    - T1 = M11·θ̈1 + θ̇1·(½·A·l2²·s2·c2·θ̇2 + 2·B·ρ·ρ̇),
      ρ̇ = l2·c2·θ̇2 + ½·l3·c23·(θ̇2 + θ̇3);
    - T2 = M22·θ̈2 + M23·θ̈3 − B·l2·l3·s3·θ̇3·(θ̇2 + ½·θ̇3)
      − ½·θ̇1²·(½·A·l2²·s2·c2 + 2·B·ρ·(l2·c2 + ½·l3·c23)) + ∂P/∂θ2;
    - T3 = M23·θ̈2 + M33·θ̈3 + ½·B·l2·l3·s3·θ̇2² − ½·θ̇1²·B·ρ·l3·c23 + ∂P/∂θ3.
    """
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    A, B = m2 + M2, m3 + M3
    s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
    s3, c3 = np.sin(q[..., 2]), np.cos(q[..., 2])
    s23, c23 = np.sin(q[..., 1] + q[..., 2]), np.cos(q[..., 1] + q[..., 2])
    t1, t2, t3 = qd[..., 0], qd[..., 1], qd[..., 2]
    a1, a2, a3 = qdd[..., 0], qdd[..., 1], qdd[..., 2]
    rho = l2 * s2 + 0.5 * l3 * s23
    rho_d = l2 * c2 * t2 + 0.5 * l3 * c23 * (t2 + t3)
    M11 = 0.5 * m1 * R1**2 + 0.25 * A * l2**2 * s2**2 + B * rho**2
    M22 = 0.25 * A * l2**2 + B * l2**2 + 0.25 * B * l3**2 + B * l2 * l3 * c3
    M23 = 0.25 * B * l3**2 + 0.5 * B * l2 * l3 * c3
    M33 = 0.25 * B * l3**2
    T1 = M11 * a1 + t1 * (0.5 * A * l2**2 * s2 * c2 * t2 + 2 * B * rho * rho_d)
    T2 = (M22 * a2 + M23 * a3 - B * l2 * l3 * s3 * t3 * (t2 + 0.5 * t3)
          - 0.5 * t1**2 * (0.5 * A * l2**2 * s2 * c2 + 2 * B * rho * (l2 * c2 + 0.5 * l3 * c23))
          + a * (0.5 * A * l2 * s2 + B * l2 * s2 + 0.5 * B * l3 * s23))
    T3 = (M23 * a2 + M33 * a3 + 0.5 * B * l2 * l3 * s3 * t2**2
          - 0.5 * t1**2 * B * rho * l3 * c23 + 0.5 * B * a * l3 * s23)
    return np.stack([T1, T2, T3], axis=-1)
