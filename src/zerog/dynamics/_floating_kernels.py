"""Numba kernels of the free-floating spacecraft + arm (see :mod:`zerog.spacecraft` for the conventions).

Every quantity inside a kernel is expressed in the spacecraft's body axes at the sample's instant (inertial
velocities and accelerations, resolved in body axes); only the base's linear velocity, its linear acceleration
and the base force are converted to and from world axes at the edges, so the generalized coordinates are

    ν = (v_o world, ω body, q̇),   ν̇ = (a_o world, ω̇ body, q̈),   u = (F world, N_o body, τ)

with v_o, a_o the velocity and acceleration of the body frame's origin o and N_o the moment about o.
Kept apart so that importing zerog does not import numba.

Two Newton–Euler passes, each shared with the fixed-base arm rather than copied:

- inverse dynamics of many samples (:func:`inverse_blocked`): the fixed-base link-coordinate kernel on blocks
  of samples (:func:`zerog.dynamics._rnea_blocked._block`), its base slot filled per sample with the
  spacecraft's motion, the wrench on the base and the base body's own added per block;
- the mass matrix, forward dynamics and the runs (one sample at a time): the world-axes pass
  :func:`zerog.dynamics._rnea_kernels.recursion_from` from the moving base, in body axes.

Why no generated kernel here. zerog's generated kernels (:func:`zerog.dynamics.compile_dynamics`, straight-line
Newton–Euler code per arm structure) gain on the numeric recursion by specialising on what the structure fixes:
D-H entries that are 0 or ±90°, and a base at rest whose first links then move about fixed axes. A free-floating
base takes the second away: its angular velocity, angular acceleration and the acceleration of its origin are
dense per-sample inputs, so joint 1's recursion is already the general one. Measured (benchmarks/floating.py,
one core, process CPU time, 2×10⁵ random states, a shared machine): the fixed-base generated kernel 26 ns a
sample (paper arm) and 78 ns (7 joints) against the fixed-base blocked RNEA's 48 and 116 ns, and the
free-floating blocked kernel here 88 and 157 ns, i.e. 1.8× and 1.35× the fixed-base RNEA (target ≤ 2×) and
about 20× and 14× faster than Pinocchio's free-flyer ``rnea`` called per sample from Python. The blocked
kernel meets the issue's target with no per-structure build (5.7–6.1 s for those two arms' generated modules);
a generated free-floating kernel could at best approach the fixed-base ratio (1.5–1.8×) on the arm part.
"""

import math

import numpy as np
from numba import njit

from ._rnea_blocked import _A, _C, _D, _F, _L, _N, _S, _SL, _W, NB, _block, _nonfinite, _point_acc, _rot_out
from ._rnea_kernels import _cross, _world, frame_kinematics, recursion_from


@njit(cache=True, inline="always")
def quat_matrix(qw, qx, qy, qz, Rb):
    """Rb (3, 3) ← rotation of the unit quaternion (w, x, y, z), scalar first, body → world."""
    Rb[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    Rb[0, 1] = 2.0 * (qx * qy - qw * qz)
    Rb[0, 2] = 2.0 * (qx * qz + qw * qy)
    Rb[1, 0] = 2.0 * (qx * qy + qw * qz)
    Rb[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    Rb[1, 2] = 2.0 * (qy * qz - qw * qx)
    Rb[2, 0] = 2.0 * (qx * qz - qw * qy)
    Rb[2, 1] = 2.0 * (qy * qz + qw * qx)
    Rb[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)


@njit(cache=True, inline="always")
def _body_wrench(m, c0, c1, c2, I, w0, w1, w2, l0, l1, l2, a0, a1, a2):
    """(F (3), N (3)) a rigid body needs: mass m, centre of mass c and inertia I (3, 3) about it, angular velocity w,
    angular acceleration l and the acceleration a of the origin, all in one set of axes; N about the origin."""
    y0, y1, y2 = _point_acc(a0, a1, a2, w0, w1, w2, l0, l1, l2, c0, c1, c2)
    F0, F1, F2 = m * y0, m * y1, m * y2
    h0 = I[0, 0] * w0 + I[0, 1] * w1 + I[0, 2] * w2
    h1 = I[1, 0] * w0 + I[1, 1] * w1 + I[1, 2] * w2
    h2 = I[2, 0] * w0 + I[2, 1] * w1 + I[2, 2] * w2
    g0, g1, g2 = _cross(w0, w1, w2, h0, h1, h2)
    t0, t1, t2 = _cross(c0, c1, c2, F0, F1, F2)
    return (F0, F1, F2,
            t0 + I[0, 0] * l0 + I[0, 1] * l1 + I[0, 2] * l2 + g0,
            t1 + I[1, 0] * l0 + I[1, 1] * l1 + I[1, 2] * l2 + g1,
            t2 + I[2, 0] * l0 + I[2, 1] * l1 + I[2, 2] * l2 + g2)


@njit(cache=True, inline="always")
def _pass(QD, bd, QDD, ba, base, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, TAU, tb, WR, bm, bc, bI, ZX):
    """One Newton–Euler pass of base + arm, body axes (the fixed-base pass of
    :func:`zerog.dynamics._rnea_kernels.recursion_from`, from the moving base, plus the base body).

    base = (ω (3), ω̇ (3), a_o (3)): the base's angular velocity, angular acceleration and the acceleration of its
    origin, body axes.
    Writes the joint forces TAU[tb] and the wrench WR (6,) the base needs from outside: force (body axes) and
    moment about the base origin (body axes). bm, bc, bI: base mass, centre of mass (body frame), inertia about it.
    ZX (1, n, 3): zeros (no added masses, lifts or external wrenches on the arm).
    """
    Z0 = ZX[0]
    z0 = Z0[:, 0]
    f0, f1, f2, N0, N1, N2 = recursion_from(QD, bd, QDD, ba, base, False, rev, R, P, Z, O, mass, com, inertia, z0, Z0,
                                            z0, Z0, ZX, ZX, ZX, 0, False, W, AL, AO, TAU, tb)
    wb0, wb1, wb2, al0, al1, al2, ao0, ao1, ao2 = base
    F0, F1, F2, t0, t1, t2 = _body_wrench(bm, bc[0], bc[1], bc[2], bI, wb0, wb1, wb2, al0, al1, al2, ao0, ao1, ao2)
    WR[0], WR[1], WR[2] = f0 + F0, f1 + F1, f2 + F2
    WR[3], WR[4], WR[5] = N0 + t0, N1 + t1, N2 + t2


@njit(cache=True)
def workspace(n):
    """Scratch: R, P (frames in body axes), Z, O, W, AL, AO, Rb (3, 3), WR (6,), ZX (1, n, 3) zeros."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((3, 3)), np.empty(6), np.zeros((1, n, 3)))


@njit(cache=True, inline="always")
def _id_at(Rb, wb, QD, bd, QDD, ba, acc, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, TAU, tb, WR, bm, bc, bI,
           u, ZX):
    """u (6+n,) ← generalized force for base acceleration ``acc`` (6,: a_o world, ω̇ body) and q̈ = QDD[ba],
    at the kinematics already in R, P, Z, O and base rotation Rb, base angular velocity wb (body), q̇ = QD[bd]."""
    n = QD.shape[1]
    ao0 = Rb[0, 0] * acc[0] + Rb[1, 0] * acc[1] + Rb[2, 0] * acc[2]
    ao1 = Rb[0, 1] * acc[0] + Rb[1, 1] * acc[1] + Rb[2, 1] * acc[2]
    ao2 = Rb[0, 2] * acc[0] + Rb[1, 2] * acc[1] + Rb[2, 2] * acc[2]
    _pass(QD, bd, QDD, ba, (wb[0], wb[1], wb[2], acc[3], acc[4], acc[5], ao0, ao1, ao2), rev, R, P, Z, O, mass, com,
          inertia, W, AL, AO, TAU, tb, WR, bm, bc, bI, ZX)
    for i in range(3):
        u[i] = Rb[i, 0] * WR[0] + Rb[i, 1] * WR[1] + Rb[i, 2] * WR[2]
        u[3 + i] = WR[3 + i]
    for k in range(n):
        u[6 + k] = TAU[tb, k]


#: Fields of the scratch SC of :func:`_inverse_block`, each NB samples long (offsets in units of NB): the inputs
#: transposed (pose 7, twist 6, base acceleration 6), then the body → world rotation (9, row-major), the base body's
#: own wrench (6), the result (6).
_XP, _XT, _XA, _XR, _XB, _XO = 0, 7, 13, 19, 28, 34
_XN = 40
#: A quaternion's squared norm outside these bounds is not a unit one (its norm is off 1 by more than 1e-6).
_QLO, _QHI = (1.0 - 1e-6) ** 2, (1.0 + 1e-6) ** 2


@njit(cache=True, fastmath={"contract"})
def _inverse_block(POSE, TW, ACC, Q, QD, QDD, OUT, joint, link, mrot, mpos, bm, bc, bI, BUF, SC):
    """OUT (NB, 6+n) ← (F world, N_o body, τ) of NB samples, in link coordinates; returns how many inputs and
    outputs were NaN or ±inf plus how many quaternions were not unit ones (norm off 1 by > 1e-6).

    The fixed-base blocked kernel (:func:`zerog.dynamics._rnea_blocked._block`) runs the arm from a moving base:
    its slot 0 gets each sample's base state, resolved in the arm's frame 0 (ω, ω̇ and the inertial acceleration
    of frame 0's origin); what the base exerts on joint 1 (slot 1's f, N about A_0's origin, in A_0) is moved back
    to frame 0, then to the body origin in body axes, and the base body's own wrench added. The base's inputs are
    first transposed into SC (fields of NB samples, as BUF's), so that the loops over the samples vectorise.
    """
    n = joint.shape[0]
    bad = 0
    for j in range(NB):  # transpose (strided reads: a scalar loop, which also counts NaN and ±inf)
        for i in range(7):
            x = POSE[j, i]
            SC[(_XP + i) * NB + j] = x
            bad += _nonfinite(x)
        for i in range(6):
            x = TW[j, i]
            SC[(_XT + i) * NB + j] = x
            bad += _nonfinite(x)
            x = ACC[j, i]
            SC[(_XA + i) * NB + j] = x
            bad += _nonfinite(x)
    m00, m01, m02 = mrot[0, 0], mrot[0, 1], mrot[0, 2]
    m10, m11, m12 = mrot[1, 0], mrot[1, 1], mrot[1, 2]
    m20, m21, m22 = mrot[2, 0], mrot[2, 1], mrot[2, 2]
    px, py, pz = mpos[0], mpos[1], mpos[2]
    bc0, bc1, bc2 = bc[0], bc[1], bc[2]
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = (bI[0, 0], bI[0, 1], bI[0, 2], bI[1, 0], bI[1, 1], bI[1, 2],
                                                   bI[2, 0], bI[2, 1], bI[2, 2])
    unit = 0
    for j in range(NB):
        qw, qx = SC[(_XP + 3) * NB + j], SC[(_XP + 4) * NB + j]
        qy, qz = SC[(_XP + 5) * NB + j], SC[(_XP + 6) * NB + j]
        nq = qw * qw + qx * qx + qy * qy + qz * qz
        unit += 0 if _QLO <= nq <= _QHI else 1
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        w0, w1, w2 = SC[(_XT + 3) * NB + j], SC[(_XT + 4) * NB + j], SC[(_XT + 5) * NB + j]
        l0, l1, l2 = SC[(_XA + 3) * NB + j], SC[(_XA + 4) * NB + j], SC[(_XA + 5) * NB + j]
        b0, b1, b2 = SC[_XA * NB + j], SC[(_XA + 1) * NB + j], SC[(_XA + 2) * NB + j]
        a0 = r00 * b0 + r10 * b1 + r20 * b2  # a_o in body axes
        a1 = r01 * b0 + r11 * b1 + r21 * b2
        a2 = r02 * b0 + r12 * b1 + r22 * b2
        # the base body's own wrench (about o, body axes)
        y0, y1, y2 = _point_acc(a0, a1, a2, w0, w1, w2, l0, l1, l2, bc0, bc1, bc2)
        F0, F1, F2 = bm * y0, bm * y1, bm * y2
        h0 = I00 * w0 + I01 * w1 + I02 * w2
        h1 = I10 * w0 + I11 * w1 + I12 * w2
        h2 = I20 * w0 + I21 * w1 + I22 * w2
        SC[_XB * NB + j], SC[(_XB + 1) * NB + j], SC[(_XB + 2) * NB + j] = F0, F1, F2
        SC[(_XB + 3) * NB + j] = (bc1 * F2 - bc2 * F1) + (I00 * l0 + I01 * l1 + I02 * l2) + (w1 * h2 - w2 * h1)
        SC[(_XB + 4) * NB + j] = (bc2 * F0 - bc0 * F2) + (I10 * l0 + I11 * l1 + I12 * l2) + (w2 * h0 - w0 * h2)
        SC[(_XB + 5) * NB + j] = (bc0 * F1 - bc1 * F0) + (I20 * l0 + I21 * l1 + I22 * l2) + (w0 * h1 - w1 * h0)
        c0, c1, c2 = _point_acc(a0, a1, a2, w0, w1, w2, l0, l1, l2, px, py, pz)  # frame 0's origin
        BUF[_W * NB + j] = m00 * w0 + m10 * w1 + m20 * w2  # in frame 0's axes
        BUF[(_W + 1) * NB + j] = m01 * w0 + m11 * w1 + m21 * w2
        BUF[(_W + 2) * NB + j] = m02 * w0 + m12 * w1 + m22 * w2
        BUF[_L * NB + j] = m00 * l0 + m10 * l1 + m20 * l2
        BUF[(_L + 1) * NB + j] = m01 * l0 + m11 * l1 + m21 * l2
        BUF[(_L + 2) * NB + j] = m02 * l0 + m12 * l1 + m22 * l2
        BUF[_A * NB + j] = m00 * c0 + m10 * c1 + m20 * c2
        BUF[(_A + 1) * NB + j] = m01 * c0 + m11 * c1 + m21 * c2
        BUF[(_A + 2) * NB + j] = m02 * c0 + m12 * c1 + m22 * c2
        SC[_XR * NB + j], SC[(_XR + 1) * NB + j], SC[(_XR + 2) * NB + j] = r00, r01, r02
        SC[(_XR + 3) * NB + j], SC[(_XR + 4) * NB + j], SC[(_XR + 5) * NB + j] = r10, r11, r12
        SC[(_XR + 6) * NB + j], SC[(_XR + 7) * NB + j], SC[(_XR + 8) * NB + j] = r20, r21, r22
    bad += unit + _block(Q, QD, QDD, OUT[:, 6:], joint, link, False, False, BUF)
    ap, ca, sa = joint[0, 0], joint[0, 1], joint[0, 2]
    o = _SL  # slot 1: joint 1's sin, cos, d and the wrench on links 1..n about A_0's origin
    for j in range(NB):
        s, c, d = BUF[o + _S * NB + j], BUF[o + _C * NB + j], BUF[o + _D * NB + j]
        f0, f1, f2 = _rot_out(BUF[o + _F * NB + j], BUF[o + (_F + 1) * NB + j], BUF[o + (_F + 2) * NB + j],
                              ca, sa, c, s)
        n0, n1, n2 = _rot_out(BUF[o + _N * NB + j], BUF[o + (_N + 1) * NB + j], BUF[o + (_N + 2) * NB + j],
                              ca, sa, c, s)
        p0, p1, p2 = ap, -sa * d, ca * d
        n0, n1, n2 = n0 + (p1 * f2 - p2 * f1), n1 + (p2 * f0 - p0 * f2), n2 + (p0 * f1 - p1 * f0)
        g0 = m00 * f0 + m01 * f1 + m02 * f2 + SC[_XB * NB + j]  # frame 0 → body axes, + the base body
        g1 = m10 * f0 + m11 * f1 + m12 * f2 + SC[(_XB + 1) * NB + j]
        g2 = m20 * f0 + m21 * f1 + m22 * f2 + SC[(_XB + 2) * NB + j]
        h0, h1, h2 = g0 - SC[_XB * NB + j], g1 - SC[(_XB + 1) * NB + j], g2 - SC[(_XB + 2) * NB + j]
        SC[(_XO + 3) * NB + j] = m00 * n0 + m01 * n1 + m02 * n2 + (py * h2 - pz * h1) + SC[(_XB + 3) * NB + j]
        SC[(_XO + 4) * NB + j] = m10 * n0 + m11 * n1 + m12 * n2 + (pz * h0 - px * h2) + SC[(_XB + 4) * NB + j]
        SC[(_XO + 5) * NB + j] = m20 * n0 + m21 * n1 + m22 * n2 + (px * h1 - py * h0) + SC[(_XB + 5) * NB + j]
        SC[_XO * NB + j] = SC[_XR * NB + j] * g0 + SC[(_XR + 1) * NB + j] * g1 + SC[(_XR + 2) * NB + j] * g2
        SC[(_XO + 1) * NB + j] = (SC[(_XR + 3) * NB + j] * g0 + SC[(_XR + 4) * NB + j] * g1
                                  + SC[(_XR + 5) * NB + j] * g2)
        SC[(_XO + 2) * NB + j] = (SC[(_XR + 6) * NB + j] * g0 + SC[(_XR + 7) * NB + j] * g1
                                  + SC[(_XR + 8) * NB + j] * g2)
    for j in range(NB):
        for i in range(6):
            x = SC[(_XO + i) * NB + j]
            OUT[j, i] = x
            bad += _nonfinite(x)
    return bad


@njit(cache=True)
def inverse_blocked(POSE, TW, ACC, Q, QD, QDD, joint, link, mrot, mpos, bm, bc, bI, out):
    """out (B, 6+n) ← (F world, N_o body, τ) for every sample (see :func:`zerog.spacecraft.inverse_dynamics`),
    NB samples at a time; joint, link from :func:`zerog.dynamics._rnea_blocked.pack_links` of the arm,
    mrot (3, 3), mpos (3,) the mount (frame 0 in the body frame). All arrays C-contiguous (B, ·). Returns how many
    inputs and outputs were NaN or ±inf plus how many pose quaternions were not unit ones (0: all were good)."""
    B, n = Q.shape
    BUF = np.zeros((n + 1) * _SL)
    SC = np.empty(_XN * NB)
    full = B - B % NB
    bad = 0
    for b0 in range(0, full, NB):
        e = b0 + NB
        bad += _inverse_block(POSE[b0:e], TW[b0:e], ACC[b0:e], Q[b0:e], QD[b0:e], QDD[b0:e], out[b0:e], joint, link,
                              mrot, mpos, bm, bc, bI, BUF, SC)
    if full < B:  # the last, partial block, through padded copies (unit quaternions: the padding counts nothing)
        nb = B - full
        Pp, Tp, Ap = np.zeros((NB, 7)), np.zeros((NB, 6)), np.zeros((NB, 6))
        Pp[:, 3] = 1.0
        Qp, QDp, QDDp, Op = np.zeros((NB, n)), np.zeros((NB, n)), np.zeros((NB, n)), np.empty((NB, 6 + n))
        Pp[:nb], Tp[:nb], Ap[:nb] = POSE[full:], TW[full:], ACC[full:]
        Qp[:nb], QDp[:nb], QDDp[:nb] = Q[full:], QD[full:], QDD[full:]
        bad += _inverse_block(Pp, Tp, Ap, Qp, QDp, QDDp, Op, joint, link, mrot, mpos, bm, bc, bI, BUF, SC)
        out[full:] = Op[:nb]
    return bad


@njit(cache=True)
def _mass_at(Rb, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, WR, bm, bc, bI, H, zq, E, acc0, wz, TAU, u, ZX):
    """H (6+n, 6+n) ← generalized inertia at the kinematics in R, P, Z, O.

    The arm's columns by Newton–Euler passes (unit q̈, zero velocity); the base–arm rows by symmetry; the base
    block H_bb in closed form, the whole system's inertia as one rigid body seen from the body origin o:
    with M the total mass, s = Σ m·c (first moment about o) and I_o = Σ (I_c + m·(|c|²·𝟙 − c·cᵀ)) in body axes,
    T = ½·M·|v_o|² − v_oᵀ·Rb·[s]×·ω + ½·ωᵀ·I_o·ω, so H_vv = M·𝟙, H_vω = −Rb·[s]×, H_ωω = I_o.
    """
    n = zq.shape[1]
    for i in range(6):
        acc0[i] = 0.0
    for j in range(6, 6 + n):
        _id_at(Rb, wz, zq, 0, E, j - 6, acc0, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, TAU, 0, WR, bm,
               bc, bI, u, ZX)
        for i in range(6 + n):
            H[i, j] = u[i]
    for i in range(6, 6 + n):  # symmetrise the arm block against round-off
        for j in range(i + 1, 6 + n):
            s_ = 0.5 * (H[i, j] + H[j, i])
            H[i, j] = s_
            H[j, i] = s_
    for i in range(6):
        for j in range(6, 6 + n):
            H[j, i] = H[i, j]
    # composite rigid body of base + arm about the body origin, body axes
    M = bm
    s0, s1, s2 = bm * bc[0], bm * bc[1], bm * bc[2]
    I00, I01, I02, I11, I12, I22 = bI[0, 0], bI[0, 1], bI[0, 2], bI[1, 1], bI[1, 2], bI[2, 2]
    c0, c1, c2 = bc[0], bc[1], bc[2]
    cc = c0 * c0 + c1 * c1 + c2 * c2
    I00 += bm * (cc - c0 * c0)
    I11 += bm * (cc - c1 * c1)
    I22 += bm * (cc - c2 * c2)
    I01 -= bm * c0 * c1
    I02 -= bm * c0 * c2
    I12 -= bm * c1 * c2
    for k in range(n):
        m = mass[k]
        c0, c1, c2 = _world(R, P, k, com[k, 0], com[k, 1], com[k, 2])
        M += m
        s0, s1, s2 = s0 + m * c0, s1 + m * c1, s2 + m * c2
        cc = c0 * c0 + c1 * c1 + c2 * c2
        I00 += m * (cc - c0 * c0)
        I11 += m * (cc - c1 * c1)
        I22 += m * (cc - c2 * c2)
        I01 -= m * c0 * c1
        I02 -= m * c0 * c2
        I12 -= m * c1 * c2
        # R I Rᵀ of link k (frame k+1)
        for a in range(3):
            for b in range(a, 3):
                v = 0.0
                for p in range(3):
                    for q in range(3):
                        v += R[k + 1, a, p] * inertia[k, p, q] * R[k + 1, b, q]
                if a == 0 and b == 0:
                    I00 += v
                elif a == 0 and b == 1:
                    I01 += v
                elif a == 0 and b == 2:
                    I02 += v
                elif a == 1 and b == 1:
                    I11 += v
                elif a == 1 and b == 2:
                    I12 += v
                else:
                    I22 += v
    for i in range(3):
        for j in range(3):
            H[i, j] = M if i == j else 0.0
    # −Rb·[s]×, [s]× = [[0, −s2, s1], [s2, 0, −s0], [−s1, s0, 0]]
    for i in range(3):
        h0 = -(Rb[i, 1] * s2 - Rb[i, 2] * s1)
        h1 = -(-Rb[i, 0] * s2 + Rb[i, 2] * s0)
        h2 = -(Rb[i, 0] * s1 - Rb[i, 1] * s0)
        H[i, 3], H[i, 4], H[i, 5] = h0, h1, h2
        H[3, i], H[4, i], H[5, i] = h0, h1, h2
    H[3, 3], H[3, 4], H[3, 5] = I00, I01, I02
    H[4, 3], H[4, 4], H[4, 5] = I01, I11, I12
    H[5, 3], H[5, 4], H[5, 5] = I02, I12, I22


@njit(cache=True)
def mass_batch(POSE, Q, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, out):
    """out (B, 6+n, 6+n) ← the generalized inertia of every sample."""
    B, n = Q.shape
    R, P, Z, O, W, AL, AO, Rb, WR, ZX = workspace(n)
    zq = np.zeros((1, n))
    E = np.eye(n)
    acc0 = np.zeros(6)
    wz = np.zeros(3)
    TAU = np.empty((1, n))
    u = np.empty(6 + n)
    for b in range(B):
        quat_matrix(POSE[b, 3], POSE[b, 4], POSE[b, 5], POSE[b, 6], Rb)
        frame_kinematics(Q, b, dh, trig, rev, modified, mount, R, P, Z, O)
        _mass_at(Rb, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, WR, bm, bc, bI, out[b], zq, E, acc0, wz, TAU, u, ZX)


@njit(cache=True)
def _cholesky_solve(H, rhs, m0, L, y, x):
    """x ← H[m0:, m0:]⁻¹ rhs[m0:] (Cholesky); returns the min/max pivot ratio, 0 when H is not positive definite."""
    m = H.shape[0]
    dmin, dmax = np.inf, 0.0
    for j in range(m0, m):
        s = H[j, j]
        for k in range(m0, j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            for i in range(m):
                x[i] = np.nan
            return 0.0
        L[j, j] = math.sqrt(s)
        dmin = min(dmin, L[j, j])
        dmax = max(dmax, L[j, j])
        for i in range(j + 1, m):
            s = H[i, j]
            for k in range(m0, j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(m0, m):
        s = rhs[i]
        for k in range(m0, i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(m - 1, m0 - 1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    for i in range(m0):
        x[i] = 0.0
    return dmin / dmax


@njit(cache=True)
def _forward_at(pose, tw, Q, bq, QD, bd, U, bu, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc,
                bI, ws, out):
    """out (6+n,) ← ν̇ under the generalized force U[bu] (F world, N_o body, τ); returns the pivot ratio."""
    R, P, Z, O, W, AL, AO, Rb, WR, ZX, H, L, y, rhs, zq, E, acc0, wz, TAU, u = ws
    n = Q.shape[1]
    quat_matrix(pose[3], pose[4], pose[5], pose[6], Rb)
    frame_kinematics(Q, bq, dh, trig, rev, modified, mount, R, P, Z, O)
    _mass_at(Rb, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, WR, bm, bc, bI, H, zq, E, acc0, wz, TAU, u, ZX)
    for i in range(6):
        acc0[i] = 0.0
    _id_at(Rb, tw[3:6], QD, bd, zq, 0, acc0, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, TAU, 0, WR, bm, bc, bI,
           u, ZX)
    for i in range(6 + n):
        rhs[i] = U[bu, i] - u[i]
    return _cholesky_solve(H, rhs, 6 if fixed else 0, L, y, out)


@njit(cache=True)
def forward_workspace(n):
    R, P, Z, O, W, AL, AO, Rb, WR, ZX = workspace(n)
    m = 6 + n
    return (R, P, Z, O, W, AL, AO, Rb, WR, ZX, np.empty((m, m)), np.zeros((m, m)), np.empty(m), np.empty(m),
            np.zeros((1, n)), np.eye(n), np.zeros(6), np.zeros(3), np.empty((1, n)), np.empty(m))


@njit(cache=True)
def forward_batch(POSE, TW, Q, QD, U, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, out,
                  pivot):
    """out (B, 6+n) ← ν̇ of every sample; pivot (B,) the Cholesky pivot ratio (0: singular)."""
    B, n = Q.shape
    ws = forward_workspace(n)
    row = np.empty(6 + n)
    for b in range(B):
        pivot[b] = _forward_at(POSE[b], TW[b], Q, b, QD, b, U, b, fixed, dh, trig, rev, modified, mount, mass, com,
                               inertia, bm, bc, bI, ws, row)
        for i in range(6 + n):
            out[b, i] = row[i]


@njit(cache=True)
def _deriv(x, U, bu, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws, qrow, qdrow, acc,
           dx):
    """dx ← d/dt of the state x = (p (3), quaternion w,x,y,z (4), q (n), v_o world (3), ω body (3), q̇ (n))."""
    n = qrow.shape[1]
    for k in range(n):
        qrow[0, k] = x[7 + k]
        qdrow[0, k] = x[13 + n + k]
    pose = x[0:7]
    tw = x[7 + n:13 + n]
    piv = _forward_at(pose, tw, qrow, 0, qdrow, 0, U, bu, fixed, dh, trig, rev, modified, mount, mass, com, inertia,
                      bm, bc, bI, ws, acc)
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    w0, w1, w2 = tw[3], tw[4], tw[5]
    for i in range(3):
        dx[i] = tw[i]
    dx[3] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    dx[4] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    dx[5] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
    dx[6] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    for k in range(n):
        dx[7 + k] = x[13 + n + k]
    for i in range(6 + n):
        dx[7 + n + i] = acc[i]
    return piv


@njit(cache=True)
def rk4_run(x0, U, dt, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, X, minpivot):
    """Classical RK4 of the state (see :func:`_deriv`) under the generalized force U[i] held over step i
    (zero-order hold); the quaternion is renormalised after every step. X (steps+1, 13+2n) ← the states.
    minpivot[0] ← the smallest Cholesky pivot ratio met (0: a singular mass matrix)."""
    steps = U.shape[0]
    m = x0.shape[0]
    n = (m - 13) // 2
    ws = forward_workspace(n)
    qrow = np.empty((1, n))
    qdrow = np.empty((1, n))
    acc = np.empty(6 + n)
    k1, k2, k3, k4, xs = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for i in range(m):
        X[0, i] = x0[i]
    mp = np.inf
    for s in range(steps):
        x = X[s]
        mp = min(mp, _deriv(x, U, s, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws,
                            qrow, qdrow, acc, k1))
        for i in range(m):
            xs[i] = x[i] + 0.5 * dt * k1[i]
        mp = min(mp, _deriv(xs, U, s, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws,
                            qrow, qdrow, acc, k2))
        for i in range(m):
            xs[i] = x[i] + 0.5 * dt * k2[i]
        mp = min(mp, _deriv(xs, U, s, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws,
                            qrow, qdrow, acc, k3))
        for i in range(m):
            xs[i] = x[i] + dt * k3[i]
        mp = min(mp, _deriv(xs, U, s, fixed, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws,
                            qrow, qdrow, acc, k4))
        for i in range(m):
            X[s + 1, i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        nq = math.sqrt(X[s + 1, 3] ** 2 + X[s + 1, 4] ** 2 + X[s + 1, 5] ** 2 + X[s + 1, 6] ** 2)
        for i in range(3, 7):
            X[s + 1, i] /= nq
    minpivot[0] = mp


@njit(cache=True)
def _base_rate(x, t, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws, dx):
    """dx (7,) ← (v_o, q̇uat) of the base under zero momentum while the joints follow QS[t], QDS[t]."""
    R, P, Z, O, W, AL, AO, Rb, WR, ZX, H, L, y, rhs, zq, E, acc0, wz, TAU, u = ws
    n = QS.shape[1]
    quat_matrix(x[3], x[4], x[5], x[6], Rb)
    frame_kinematics(QS, t, dh, trig, rev, modified, mount, R, P, Z, O)
    _mass_at(Rb, rev, R, P, Z, O, mass, com, inertia, W, AL, AO, WR, bm, bc, bI, H, zq, E, acc0, wz, TAU, u, ZX)
    # H_bb ν_b = −H_bm q̇ ; solve the 6×6 base block with the same Cholesky on a bordered copy
    for i in range(6):
        s = 0.0
        for k in range(n):
            s -= H[i, 6 + k] * QDS[t, k]
        rhs[i] = s
    for i in range(6):
        for j in range(6):
            L[i, j] = 0.0
    piv = _chol6(H, rhs, L, y, u)
    for i in range(3):
        dx[i] = u[i]
    w0, w1, w2 = u[3], u[4], u[5]
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    dx[3] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    dx[4] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    dx[5] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
    dx[6] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    return piv


@njit(cache=True)
def _chol6(H, rhs, L, y, x):
    """x[:6] ← H[:6, :6]⁻¹ rhs[:6]; returns the pivot ratio (0: not positive definite)."""
    dmin, dmax = np.inf, 0.0
    for j in range(6):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            for i in range(6):
                x[i] = np.nan
            return 0.0
        L[j, j] = math.sqrt(s)
        dmin = min(dmin, L[j, j])
        dmax = max(dmax, L[j, j])
        for i in range(j + 1, 6):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(6):
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for k in range(i + 1, 6):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return dmin / dmax


@njit(cache=True)
def prescribed_run(x0, QS, QDS, dt, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, X, V,
                   minpivot):
    """RK4 of the base pose (p, quaternion) under zero momentum while the joints follow a prescribed motion.

    QS, QDS (2·steps+1, n): q and q̇ at every half step (RK4's stage times). X (steps+1, 7) ← base poses,
    V (steps+1, 6) ← base twists (v_o world, ω body) at the steps."""
    steps = (QS.shape[0] - 1) // 2
    n = QS.shape[1]
    ws = forward_workspace(n)
    k1, k2, k3, k4, xs = np.empty(7), np.empty(7), np.empty(7), np.empty(7), np.empty(7)
    u = ws[19]
    for i in range(7):
        X[0, i] = x0[i]
    mp = np.inf
    for s in range(steps):
        x = X[s]
        mp = min(mp, _base_rate(x, 2 * s, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI,
                                ws, k1))
        for i in range(6):
            V[s, i] = u[i]
        for i in range(7):
            xs[i] = x[i] + 0.5 * dt * k1[i]
        mp = min(mp, _base_rate(xs, 2 * s + 1, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc,
                                bI, ws, k2))
        for i in range(7):
            xs[i] = x[i] + 0.5 * dt * k2[i]
        mp = min(mp, _base_rate(xs, 2 * s + 1, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc,
                                bI, ws, k3))
        for i in range(7):
            xs[i] = x[i] + dt * k3[i]
        mp = min(mp, _base_rate(xs, 2 * s + 2, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc,
                                bI, ws, k4))
        for i in range(7):
            X[s + 1, i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        nq = math.sqrt(X[s + 1, 3] ** 2 + X[s + 1, 4] ** 2 + X[s + 1, 5] ** 2 + X[s + 1, 6] ** 2)
        for i in range(3, 7):
            X[s + 1, i] /= nq
    _base_rate(X[steps], 2 * steps, QS, QDS, dh, trig, rev, modified, mount, mass, com, inertia, bm, bc, bI, ws, k1)
    for i in range(6):
        V[steps, i] = u[i]
    minpivot[0] = mp
