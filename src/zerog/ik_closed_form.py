"""Closed-form inverse kinematics of two 6R structures, recognised from the D-H table.

Both solvers work in *standard* D-H (a modified-D-H arm is converted with
:meth:`zerog.Arm.to_standard`, which moves its first (a, alpha) into the base)
and return the up-to-8 joint-angle branches of a chain pose
``T = A1(θ1)·…·A6(θ6)`` (base and tool removed), with
``A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``. The structure is read from the
table, not from the arm's name, so any arm of the same geometry gets it:

``"parallel"`` (Universal Robots type): a1 = a4 = a5 = 0, α1, α4, α5 = ±90°,
    α2 = α3 = 0 (joints 2, 3, 4 parallel), a2, a3 ≠ 0. Derivation (our own, in
    these frames; the same steps as Hawkins 2013, "Analytic inverse kinematics
    for the Universal Robots UR-5/UR-10 arms"):

    1. The wrist point o5 = p6 − d6·z5 − a6·x6 is known from the target. Its
       offset along z1 (which is ∥ z2 ∥ z3 and ⊥ z0) is the constant
       D = d2 + d3 + d4, while z1 = Rz(θ1)·(0, −sin α1, 0): so
       sin(θ1 − ψ)·r·σ1 = D with (r, ψ) the polar form of o5's (x, y). Two θ1;
       none if r < |D| (then no pose of the arm puts o5 there: unreachable).
    2. z1·z5 = κ·cos θ5 (κ = ±1, read off the table), since joints 2–4 turn
       about z1: two θ5.
    3. z1 seen in frame 6, turned by Rx(α6), is Rz(−θ6) applied to z1 seen in
       frame 5 (which depends on θ5 only): θ6 (free when sin θ5 = 0).
    4. A2·A3·A4 = A1⁻¹·T·A6⁻¹·A5⁻¹ is planar: its origin is
       (a2·c2 + a3·c23, a2·s2 + a3·s23, D), so θ3 = ±acos(law of cosines), θ2
       follows, and θ4 = θ234 − θ2 − θ3 from its rotation Rz(θ234)·Rx(α4).

``"spherical"`` (Pieper; PUMA 560 type): the last three axes meet in one point
    (a4 = a5 = d5 = 0, sin α4, sin α5 ≠ 0) and the first two intersect
    (a1 = 0, sin α1 ≠ 0). The wrist centre o4 = o5 = p6 − d6·z5 − a6·x6 is at
    A1·A2·A3·(0, 0, d4). Writing g(θ3) = Tz(d2)·Tx(a2)·Rx(α2)·A3(θ3)·(0, 0, d4)
    (frame 1, before θ2's turn):

    1. |o4 − (0, 0, d1)|² = |g(θ3)|² = K + A·cos θ3 + B·sin θ3 (a1 = 0, and
       the turns about z0 and z1 keep lengths from points on them): two θ3;
       none when the cosine would exceed 1 (unreachable for this θ3 family).
    2. The height of o4 along z0, d1 + cos α1·g_z + sin α1·(s2·g_x + c2·g_y),
       gives two θ2.
    3. θ1 turns (X, Y) = (c2·g_x − s2·g_y, cos α1·(s2·g_x + c2·g_y) − sin α1·g_z)
       onto o4's (x, y).
    4. The wrist: N = R03ᵀ·R06·Rx(α6)ᵀ = Rz(θ4)·Rx(α4)·Rz(θ5)·Rx(α5)·Rz(θ6);
       N_zz = cos α4·cos α5 − sin α4·sin α5·cos θ5 gives two θ5, θ4 turns
       (sin α5·s5, −cos α4·sin α5·c5 − sin α4·cos α5) onto (N_xz, N_yz), and θ6
       is the angle of the remaining Rz.

The constants K, A, B, κ, … are evaluated from the link transforms
themselves rather than from expanded formulas. Each branch is then checked by
the caller against the forward kinematics; this module only proposes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["structure", "branches", "Branches"]

_ANG = 1e-9  # rad: an angle counts as 0 or ±90° within this
_LEN = 1e-12  # m: a length counts as zero below this


def _is(angle: float, value: float) -> bool:
    return abs(math.remainder(angle - value, 2 * math.pi)) < _ANG


def structure(dh: np.ndarray) -> str | None:
    """``"parallel"``, ``"spherical"`` or None for a standard-D-H table (n, 4) of (a, alpha, d, theta) rows.

    Only all-revolute 6-joint arms are passed here; the caller checks that.
    """
    if dh.shape != (6, 4):
        return None
    a, al, d = dh[:, 0], dh[:, 1], dh[:, 2]
    right = [(_is(x, math.pi / 2) or _is(x, -math.pi / 2)) for x in al]
    if (abs(a[0]) < _LEN and right[0] and _is(al[1], 0.0) and _is(al[2], 0.0) and abs(a[3]) < _LEN
            and right[3] and abs(a[4]) < _LEN and right[4] and abs(a[1]) > _LEN and abs(a[2]) > _LEN):
        return "parallel"
    if (abs(a[0]) < _LEN and abs(math.sin(al[0])) > 1e-6 and abs(a[3]) < _LEN and abs(a[4]) < _LEN
            and abs(d[4]) < _LEN and abs(math.sin(al[3])) > 1e-6 and abs(math.sin(al[4])) > 1e-6):
        c = _pieper_constants(dh)
        if math.hypot(c["A"], c["B"]) > 1e-9 * max(1.0, abs(c["K"])):
            return "spherical"
    return None


def _A(theta, a: float, alpha: float, d: float) -> np.ndarray:
    """Standard D-H transform Rz(θ)·Tz(d)·Tx(a)·Rx(α), (..., 4, 4) for θ of shape (...)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4)."""
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = R
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


class Branches:
    """The 8 branches of a closed form for B chain poses.

    Attributes
    ----------
    theta : (B, 8, 6) array, rad — D-H angles θ (not yet minus the offsets); NaN where the branch does not exist
    exists : (B, 8) bool — the branch's square roots were real (within rounding)
    impossible : (B, 8) bool — the branch provably has no solution (a cosine beyond 1 by more than rounding)
    free : (B,) bool — some angle was undetermined (a singular target): the branches then sample a
        continuum, so their failure proves nothing
    """

    def __init__(self, theta, exists, impossible, free):
        self.theta, self.exists, self.impossible, self.free = theta, exists, impossible, free


def _two_acos(c: np.ndarray, slack: float):
    """(±acos c) for c clipped to [-1, 1]; exists where |c| ≤ 1 + slack, impossible beyond 1 + 1e3·slack."""
    exists = np.abs(c) <= 1.0 + slack
    impossible = np.abs(c) > 1.0 + 1e3 * slack
    ang = np.arccos(np.clip(c, -1.0, 1.0))
    return ang, exists, impossible


def _wrist_point(T: np.ndarray, dh: np.ndarray) -> np.ndarray:
    """o5 = p6 − d6·z5 − a6·x6 (B, 3); z5 = R6·(0, sin α6, cos α6)."""
    a6, al6, d6 = dh[5, 0], dh[5, 1], dh[5, 2]
    R = T[..., :3, :3]
    z5 = R @ np.array([0.0, math.sin(al6), math.cos(al6)])
    return T[..., :3, 3] - d6 * z5 - a6 * R[..., :, 0]


def branches(kind: str, dh: np.ndarray, T: np.ndarray, ref: np.ndarray) -> Branches:
    """All branches of structure ``kind`` for chain poses T (B, 4, 4) of a standard-D-H table ``dh``.

    ``ref`` (B, 6) holds D-H angles to use for an angle a singular target leaves free.
    """
    if kind == "parallel":
        return _parallel(dh, T, ref)
    return _spherical(dh, T, ref)


def _scale(dh: np.ndarray) -> float:
    return float(np.abs(dh[:, 0]).sum() + np.abs(dh[:, 2]).sum()) or 1.0


def _parallel(dh: np.ndarray, T: np.ndarray, ref: np.ndarray) -> Branches:
    B = T.shape[0]
    a, al, d = dh[:, 0], dh[:, 1], dh[:, 2]
    L = _scale(dh)
    eps = 1e-12
    theta = np.full((B, 8, 6), np.nan)
    exists = np.ones((B, 8), dtype=bool)
    impossible = np.zeros((B, 8), dtype=bool)
    free = np.zeros(B, dtype=bool)
    o5 = _wrist_point(T, dh)
    # constants of the table, from the transforms at zero angles
    s1 = math.sin(al[0])  # z1 = Rz(θ1)·(0, −s1, 0)
    M25 = _A(0.0, a[1], al[1], d[1]) @ _A(0.0, a[2], al[2], d[2]) @ _A(0.0, a[3], al[3], d[3])
    D = float((M25 @ _A(0.0, a[4], al[4], d[4]))[2, 3])  # o5's offset along z1 (the same for all θ2..θ5)
    # kappa: z1·z5 = kappa·cos θ5 + lam
    zz0 = float((M25 @ _A(0.0, a[4], al[4], d[4]))[2, 2])
    zzpi = float((M25 @ _A(math.pi, a[4], al[4], d[4]))[2, 2])
    kappa, lam = (zz0 - zzpi) / 2.0, (zz0 + zzpi) / 2.0
    # step 1: θ1
    r = np.hypot(o5[:, 0], o5[:, 1])
    psi = np.arctan2(o5[:, 1], o5[:, 0])
    # z1 = Rz(θ1)(0, −s1, 0) = (s1·sin θ1, −s1·cos θ1, 0); z1·o5 = s1·r·sin(θ1 − ψ) = D
    sarg = D / (s1 * np.where(r > 0, r, 1.0))
    sarg = np.where(r > 0, sarg, np.inf if abs(D) > 0 else 0.0)
    ex1 = np.abs(sarg) <= 1.0 + eps
    imp1 = np.abs(sarg) > 1.0 + 1e3 * eps
    free |= (r < 1e-9 * L) & (abs(D) < 1e-9 * L)  # wrist point on z0 and D = 0: θ1 free
    asn = np.arcsin(np.clip(sarg, -1.0, 1.0))
    th1 = np.stack([psi + asn, psi + math.pi - asn], axis=1)  # (B, 2)
    th1 = np.where(free[:, None], ref[:, :1], th1)
    A1 = _A(th1, a[0], al[0], d[0])  # (B, 2, 4, 4)
    z1 = A1[..., :3, 2]
    R6 = T[:, None, :3, :3]
    z5 = R6 @ np.array([0.0, math.sin(al[5]), math.cos(al[5])])  # (B, 1, 3)
    c5 = (np.einsum("bki,bki->bk", z1, np.broadcast_to(z5, z1.shape)) - lam) / kappa
    ang5, ex5, imp5 = _two_acos(c5, eps)
    th5 = np.stack([ang5, -ang5], axis=2)  # (B, 2[θ1], 2[θ5])
    # step 3: θ6 from z1 seen in frames 5 and 6
    A5 = _A(th5, a[4], al[4], d[4])  # (B, 2, 2, 4, 4)
    R15 = (M25[:3, :3] @ A5[..., :3, :3])  # rotation frame 1 -> 5 at θ2..θ4 = 0
    z1_in5 = R15[..., 2, :]  # (R15ᵀ e_z)
    Rx6 = np.array([[1, 0, 0], [0, math.cos(al[5]), -math.sin(al[5])], [0, math.sin(al[5]), math.cos(al[5])]])
    z1_in6 = np.einsum("bij,bki->bkj", T[:, :3, :3], z1)  # R06ᵀ z1, (B, 2, 3)
    v6 = np.einsum("ij,bkj->bki", Rx6, z1_in6)[:, :, None, :]  # (B, 2, 1, 3)
    sing5 = np.hypot(z1_in5[..., 0], z1_in5[..., 1]) < 1e-9
    th6 = np.arctan2(z1_in5[..., 1], z1_in5[..., 0]) - np.arctan2(v6[..., 1], v6[..., 0])
    th6 = np.where(sing5, ref[:, None, None, 5], th6)
    free |= np.any(sing5 & ex5[..., None] & ex1[:, None, None], axis=(1, 2))
    # step 4: planar part
    A6 = _A(th6, a[5], al[5], d[5])
    T14 = _inv(A1)[:, :, None] @ T[:, None, None] @ _inv(A6) @ _inv(A5)  # (B, 2, 2, 4, 4)
    x, y = T14[..., 0, 3], T14[..., 1, 3]
    c3 = (x * x + y * y - a[1] ** 2 - a[2] ** 2) / (2.0 * a[1] * a[2])
    ang3, ex3, imp3 = _two_acos(c3, 1e-9)
    th3 = np.stack([ang3, -ang3], axis=3)  # (B, 2, 2, 2)
    th2 = np.arctan2(y, x)[..., None] - np.arctan2(a[2] * np.sin(th3), a[1] + a[2] * np.cos(th3))
    th234 = np.arctan2(T14[..., 1, 0], T14[..., 0, 0])[..., None]
    th4 = th234 - th2 - th3
    shp = (B, 2, 2, 2)
    full = np.stack([np.broadcast_to(th1[:, :, None, None], shp), th2, th3, th4,
                     np.broadcast_to(th5[..., None], shp), np.broadcast_to(th6[..., None], shp)], axis=-1)
    theta = full.reshape(B, 8, 6)
    exists = (np.broadcast_to(ex1[:, None, None, None], shp) & np.broadcast_to(ex5[:, :, None, None], shp)
              & np.broadcast_to(ex3[..., None], shp)).reshape(B, 8)
    impossible = (np.broadcast_to(imp1[:, None, None, None], shp) | np.broadcast_to(imp3[..., None], shp)).reshape(B, 8)
    theta = np.where(exists[..., None], theta, np.nan)
    return Branches(theta, exists, impossible, free)


def _pieper_constants(dh: np.ndarray) -> dict:
    a, al, d = dh[:, 0], dh[:, 1], dh[:, 2]
    pre = _A(0.0, a[1], al[1], d[1])  # Tz(d2)Tx(a2)Rx(α2): A2 at θ2 = 0
    w4 = np.array([0.0, 0.0, d[3], 1.0])

    def g(t3):
        return (pre @ _A(t3, a[2], al[2], d[2]) @ w4)[:3]

    f0, fpi, fh = (float(g(t) @ g(t)) for t in (0.0, math.pi, math.pi / 2))
    K = (f0 + fpi) / 2.0
    return {"K": K, "A": (f0 - fpi) / 2.0, "B": fh - K, "pre": pre, "w4": w4}


def _spherical(dh: np.ndarray, T: np.ndarray, ref: np.ndarray) -> Branches:
    B = T.shape[0]
    a, al, d = dh[:, 0], dh[:, 1], dh[:, 2]
    L = _scale(dh)
    c = _pieper_constants(dh)
    K, Ac, Bs = c["K"], c["A"], c["B"]
    free = np.zeros(B, dtype=bool)
    pw = _wrist_point(T, dh)  # (B, 3) wrist centre
    rel = pw - np.array([0.0, 0.0, d[0]])
    r2 = np.einsum("bi,bi->b", rel, rel)
    rho, phi = math.hypot(Ac, Bs), math.atan2(Bs, Ac)
    cc = (r2 - K) / rho
    eps = 1e-12 * max(1.0, (L * L) / rho)
    ang3, ex3, imp3 = _two_acos(cc, eps)
    th3 = phi + np.stack([ang3, -ang3], axis=1)  # (B, 2)
    g = (c["pre"] @ _A(th3, a[2], al[2], d[2]) @ c["w4"])[..., :3]  # (B, 2, 3)
    gx, gy, gz = g[..., 0], g[..., 1], g[..., 2]
    sa1, ca1 = math.sin(al[0]), math.cos(al[0])
    h = (pw[:, 2, None] - d[0] - ca1 * gz) / sa1
    rho2 = np.hypot(gx, gy)
    sing2 = rho2 < 1e-9 * L
    sarg = h / np.where(sing2, 1.0, rho2)
    ex2 = (np.abs(sarg) <= 1.0 + 1e-9) | sing2
    imp2 = (np.abs(sarg) > 1.0 + 1e-6) & ~sing2
    beta = np.arctan2(gy, gx)
    asn = np.arcsin(np.clip(sarg, -1.0, 1.0))
    th2 = np.stack([asn - beta, math.pi - asn - beta], axis=2)  # (B, 2, 2)
    th2 = np.where(sing2[..., None], ref[:, None, None, 1], th2)
    s2, c2 = np.sin(th2), np.cos(th2)
    gx_, gy_, gz_ = gx[..., None], gy[..., None], gz[..., None]
    X = c2 * gx_ - s2 * gy_
    Y = ca1 * (s2 * gx_ + c2 * gy_) - sa1 * gz_
    sing1 = np.hypot(X, Y) < 1e-9 * L
    th1 = np.arctan2(pw[:, 1], pw[:, 0])[:, None, None] - np.arctan2(Y, X)
    th1 = np.where(sing1, ref[:, None, None, 0], th1)
    free |= np.any((sing1 | sing2[..., None]) & ex2[..., None] & ex3[:, None, None], axis=(1, 2))
    th3b = np.broadcast_to(th3[:, :, None], th2.shape)
    R03 = (_A(th1, a[0], al[0], d[0]) @ _A(th2, a[1], al[1], d[1]) @ _A(th3b, a[2], al[2], d[2]))[..., :3, :3]
    Rx6 = np.array([[1, 0, 0], [0, math.cos(al[5]), -math.sin(al[5])], [0, math.sin(al[5]), math.cos(al[5])]])
    N = np.swapaxes(R03, -1, -2) @ T[:, None, None, :3, :3] @ Rx6.T  # (B, 2, 2, 3, 3)
    sa4, ca4, sa5, ca5 = math.sin(al[3]), math.cos(al[3]), math.sin(al[4]), math.cos(al[4])
    c5 = (ca4 * ca5 - N[..., 2, 2]) / (sa4 * sa5)
    ang5, ex5, _ = _two_acos(c5, 1e-9)
    th5 = np.stack([ang5, -ang5], axis=-1)  # (B, 2, 2, 2)
    pa = sa5 * np.sin(th5)
    pb = -ca4 * sa5 * np.cos(th5) - sa4 * ca5
    sing4 = np.hypot(pa, pb) < 1e-9
    th4 = np.arctan2(N[..., 1, 2], N[..., 0, 2])[..., None] - np.arctan2(pb, pa)
    th4 = np.where(sing4, ref[:, None, None, None, 3], th4)
    free |= np.any(sing4 & ex5[..., None], axis=(1, 2, 3))
    # θ6: the rest, (Rz(θ4)·Rx(α4)·Rz(θ5)·Rx(α5))ᵀ·N = Rz(θ6)
    R4 = _A(th4, 0.0, al[3], 0.0)[..., :3, :3]
    R5 = _A(th5, 0.0, al[4], 0.0)[..., :3, :3]
    M = np.swapaxes(R4 @ R5, -1, -2) @ N[..., None, :, :]
    th6 = np.arctan2(M[..., 1, 0], M[..., 0, 0])
    shp = (B, 2, 2, 2)
    full = np.stack([np.broadcast_to(th1[..., None], shp), np.broadcast_to(th2[..., None], shp),
                     np.broadcast_to(th3[:, :, None, None], shp), th4, th5, th6], axis=-1)
    theta = full.reshape(B, 8, 6)
    exists = (np.broadcast_to(ex3[:, None, None, None], shp) & np.broadcast_to(ex2[:, :, None, None], shp)
              & ex5[..., None]).reshape(B, 8)
    impossible = (np.broadcast_to(imp3[:, None, None, None], shp)
                  | np.broadcast_to(imp2[:, :, None, None], shp)).reshape(B, 8)
    theta = np.where(exists[..., None], theta, np.nan)
    return Branches(theta, exists, impossible, free)
