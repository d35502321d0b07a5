"""Numba kernel of the recursive Newton–Euler algorithm in link coordinates, a block of samples at a time.

The same recursion as :mod:`zerog.dynamics._rnea_kernels` (world axes, one
sample at a time), written the other way round for speed: every vector is
kept in the coordinates of its own link, so going from one link to the next
is two elementary rotations (the twist about x, the joint angle about z:
8 products per vector instead of a full 3×3 rotation), and the joint torque
is a single component. The samples are the innermost loop: each step of the
recursion is one loop over a block of :data:`NB` samples whose buffer slots
sit at constant offsets, so LLVM vectorises it; the joint-dependent choices
(revolute or prismatic, which loads a link carries) are made once per joint,
outside those loops.

Frames. For joint k let J_k be its joint frame (z along the axis) and A_k = J_k·Rz(θ_k)·Tz(d_k)
the frame after the joint's motion. Both D-H conventions are the chain

    A_k = A_(k−1) · Rx(α'_k) · Tx(a'_k) · Rz(θ_k) · Tz(d_k)

with (a'_k, α'_k) = (a_(k−1), α_(k−1)) under the standard convention and (a_k, α_k)
under the modified one; A_(−1) is the base frame for the modified convention
and, for the standard one, the base frame with (a'_0, α'_0) = (0, 0). Link k's
own frame is A_k·Tx(a_k)·Rx(α_k) (standard) or A_k (modified): :func:`pack_links`
re-expresses the link's centre of mass, inertia and load points in A_k once,
outside the kernel. The origin of A_k, on joint k's axis, is at
p_k = (a'_k, −sin α'_k·d_k, cos α'_k·d_k) in A_(k−1).

Forward pass (ω, α: angular velocity and acceleration; a: acceleration of the
frame's origin; e: the world's vertical; all in A_k coordinates, gravity as
the base accelerating at +g·ẑ_world):

    a ← a + α × p_k + ω × (ω × p_k), then ω, α, a, e ← Rz(θ_k)ᵀ Rx(α'_k)ᵀ (·)
    revolute:  ω ← ω + q̇_k ẑ,  α ← α + q̈_k ẑ + ω_before × q̇_k ẑ
    prismatic: a ← a + q̈_k ẑ + 2 ω × q̇_k ẑ

Backward pass (force f and moment N about A_k's origin that link k−1 exerts
on links k..n−1, in A_k): link k's own m·a_c, c × m·a_c + I α + ω × I ω, the
vertical-only added mass' M·(a_v·e)·e at v and the lift −L·e at its point,
plus the child's (f, N) rotated by Rx(α'_(k+1))·Rz(θ_(k+1)) and moved to A_k's
origin by p_(k+1) × f. τ_k is N_z (revolute) or f_z (prismatic).
"""

import math

import numpy as np
from numba import njit

from ._sincos import _sincos

#: Samples per block (of 16, 32, 64 and 128 measured on the paper arm and the PUMA 560, 16 was 2× slower and
#: the others equal within the machine's noise).
NB = 32
#: Beyond this |angle| (rad) a block uses math.sin / math.cos (the polynomial kernel's range).
_BIG = 1.0e5
_MAX = 1.7976931348623157e308  # the largest double: |x| <= _MAX is False for NaN and ±inf

# Fields of a slot, each NB samples long (offsets in units of NB): the state after joint k.
_W, _L, _A, _E, _S, _C, _D, _F, _N, _QD, _QDD = 0, 3, 6, 9, 12, 13, 14, 15, 18, 21, 22
_SL = 23 * NB  # slot length


def pack_links(pk):
    """Per-joint constants for :func:`rnea_blocked` from a :class:`zerog.dynamics.rnea.Packed`.

    Returns (joint, link, rb): ``joint`` (n, 6) = a', cos α', sin α', θ₀, d₀, revolute (1.0 | 0.0);
    ``link`` (n, 21) = m, c (3), I (9, row-major), vertical mass, its point (3), lift, its point (3),
    all in frame A_k; ``rb`` (3, 3) the base rotation.
    """
    dh, trig, n = pk.dh, pk.trig, pk.dh.shape[0]
    joint = np.zeros((n, 6))
    link = np.zeros((n, 21))
    for k in range(n):
        if pk.modified:
            a_, ca, sa = dh[k, 0], trig[k, 0], trig[k, 1]
        elif k == 0:
            a_, ca, sa = 0.0, 1.0, 0.0
        else:
            a_, ca, sa = dh[k - 1, 0], trig[k - 1, 0], trig[k - 1, 1]
        joint[k] = a_, ca, sa, dh[k, 3], dh[k, 2], 1.0 if pk.rev[k] else 0.0
        if pk.modified:  # link frame k is A_k
            rot, off = np.eye(3), np.zeros(3)
        else:  # link frame k is A_k·Tx(a_k)·Rx(α_k)
            c, s = trig[k, 0], trig[k, 1]
            rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
            off = np.array([dh[k, 0], 0.0, 0.0])
        link[k, 0] = pk.mass[k]
        link[k, 1:4] = rot @ pk.com[k] + off
        link[k, 4:13] = (rot @ pk.inertia[k] @ rot.T).ravel()
        link[k, 13] = pk.vmass[k]
        link[k, 14:17] = rot @ pk.vpoint[k] + off
        link[k, 17] = pk.lift[k]
        link[k, 18:21] = rot @ pk.lpoint[k] + off
    return np.ascontiguousarray(joint), np.ascontiguousarray(link), np.ascontiguousarray(pk.base[:3, :3])


@njit(cache=True, inline="always")
def _nonfinite(x):
    """1 if x is NaN or ±inf, else 0."""
    return 0 if abs(x) <= _MAX else 1


@njit(cache=True, inline="always")
def _point_acc(a0, a1, a2, w0, w1, w2, l0, l1, l2, p0, p1, p2):
    """Acceleration a + α × p + ω × (ω × p) of the body point at offset p from a point accelerating at a."""
    x0 = w1 * p2 - w2 * p1
    x1 = w2 * p0 - w0 * p2
    x2 = w0 * p1 - w1 * p0
    return (a0 + (l1 * p2 - l2 * p1) + (w1 * x2 - w2 * x1),
            a1 + (l2 * p0 - l0 * p2) + (w2 * x0 - w0 * x2),
            a2 + (l0 * p1 - l1 * p0) + (w0 * x1 - w1 * x0))


@njit(cache=True, inline="always")
def _rot_in(v0, v1, v2, ca, sa, c, s):
    """Rz(θ)ᵀ·Rx(α)ᵀ·v: a parent-frame vector in the child frame."""
    u1 = ca * v1 + sa * v2
    return c * v0 + s * u1, c * u1 - s * v0, ca * v2 - sa * v1


@njit(cache=True, inline="always")
def _rot_out(v0, v1, v2, ca, sa, c, s):
    """Rx(α)·Rz(θ)·v: a child-frame vector in the parent frame."""
    u1 = s * v0 + c * v1
    return c * v0 - s * v1, ca * u1 - sa * v2, sa * u1 + ca * v2


@njit(cache=True, inline="always")
def _own(V, j, m, c0_, c1_, c2_, I00, I01, I02, I10, I11, I12, I20, I21, I22):
    """Link k's own m·a_c and moment about its origin c × m·a_c + I·α + ω × I·ω (slot V at sample j)."""
    w0, w1, w2 = V[_W * NB + j], V[(_W + 1) * NB + j], V[(_W + 2) * NB + j]
    l0, l1, l2 = V[_L * NB + j], V[(_L + 1) * NB + j], V[(_L + 2) * NB + j]
    y0, y1, y2 = _point_acc(V[_A * NB + j], V[(_A + 1) * NB + j], V[(_A + 2) * NB + j],
                            w0, w1, w2, l0, l1, l2, c0_, c1_, c2_)
    F0, F1, F2 = m * y0, m * y1, m * y2
    h0 = I00 * w0 + I01 * w1 + I02 * w2
    h1 = I10 * w0 + I11 * w1 + I12 * w2
    h2 = I20 * w0 + I21 * w1 + I22 * w2
    return (F0, F1, F2,
            (c1_ * F2 - c2_ * F1) + (I00 * l0 + I01 * l1 + I02 * l2) + (w1 * h2 - w2 * h1),
            (c2_ * F0 - c0_ * F2) + (I10 * l0 + I11 * l1 + I12 * l2) + (w2 * h0 - w0 * h2),
            (c0_ * F1 - c1_ * F0) + (I20 * l0 + I21 * l1 + I22 * l2) + (w0 * h1 - w1 * h0))


@njit(cache=True, fastmath={"contract"})
def _block(Q, QD, QDD, OUT, joint, link, use_lift, need_e, BUF):
    """τ of NB samples (rows of Q, QD, QDD) into OUT, and how many inputs and torques were NaN or ±inf; slot 0
    of BUF holds the base's state."""
    n = joint.shape[0]
    bad = 0
    # forward
    for k in range(n):
        a_, ca, sa, th0, d0, rv = joint[k, 0], joint[k, 1], joint[k, 2], joint[k, 3], joint[k, 4], joint[k, 5]
        V = BUF[k * _SL:(k + 2) * _SL]  # slot k: the parent's state; slot k+1: this joint's
        o = _SL
        if rv != 0.0:
            for j in range(NB):  # (strided reads: this loop stays scalar, so sin/cos get their own)
                q, qd, qdd = Q[j, k], QD[j, k], QDD[j, k]
                V[o + _D * NB + j] = th0 + q  # θ, in d's field until sin/cos are taken; d is filled in after
                V[o + _QD * NB + j] = qd
                V[o + _QDD * NB + j] = qdd
                bad += _nonfinite(q) + _nonfinite(qd) + _nonfinite(qdd)
            big = 0  # an integer count (a floating-point max would keep the loop scalar)
            for j in range(NB):
                th = V[o + _D * NB + j]
                s, c = _sincos(th)
                V[o + _S * NB + j] = s
                V[o + _C * NB + j] = c
                big += 0 if abs(th) <= _BIG else 1
            if big:  # huge angles (or NaN): the library's sin/cos
                for j in range(NB):
                    th = V[o + _D * NB + j]
                    V[o + _S * NB + j] = math.sin(th)
                    V[o + _C * NB + j] = math.cos(th)
            for j in range(NB):
                V[o + _D * NB + j] = d0
        else:
            s0, c0 = math.sin(th0), math.cos(th0)
            for j in range(NB):
                q, qd, qdd = Q[j, k], QD[j, k], QDD[j, k]
                V[o + _S * NB + j] = s0
                V[o + _C * NB + j] = c0
                V[o + _D * NB + j] = d0 + q
                V[o + _QD * NB + j] = qd
                V[o + _QDD * NB + j] = qdd
                bad += _nonfinite(q) + _nonfinite(qd) + _nonfinite(qdd)
        for j in range(NB):
            s = V[o + _S * NB + j]
            c = V[o + _C * NB + j]
            d = V[o + _D * NB + j]
            p0, p1, p2 = a_, -sa * d, ca * d
            w0, w1, w2 = V[_W * NB + j], V[(_W + 1) * NB + j], V[(_W + 2) * NB + j]
            l0, l1, l2 = V[_L * NB + j], V[(_L + 1) * NB + j], V[(_L + 2) * NB + j]
            b0, b1, b2 = _point_acc(V[_A * NB + j], V[(_A + 1) * NB + j], V[(_A + 2) * NB + j],
                                    w0, w1, w2, l0, l1, l2, p0, p1, p2)
            w0, w1, w2 = _rot_in(w0, w1, w2, ca, sa, c, s)
            l0, l1, l2 = _rot_in(l0, l1, l2, ca, sa, c, s)
            b0, b1, b2 = _rot_in(b0, b1, b2, ca, sa, c, s)
            qv, qa = V[o + _QD * NB + j], V[o + _QDD * NB + j]
            if rv != 0.0:
                l0 += w1 * qv
                l1 -= w0 * qv
                l2 += qa
                w2 += qv
            else:
                b0 += 2.0 * w1 * qv
                b1 -= 2.0 * w0 * qv
                b2 += qa
            V[o + _W * NB + j], V[o + (_W + 1) * NB + j], V[o + (_W + 2) * NB + j] = w0, w1, w2
            V[o + _L * NB + j], V[o + (_L + 1) * NB + j], V[o + (_L + 2) * NB + j] = l0, l1, l2
            V[o + _A * NB + j], V[o + (_A + 1) * NB + j], V[o + (_A + 2) * NB + j] = b0, b1, b2
        if need_e:  # the world's vertical, for vertical added masses and lifts
            for j in range(NB):
                e0, e1, e2 = _rot_in(V[_E * NB + j], V[(_E + 1) * NB + j], V[(_E + 2) * NB + j], ca, sa,
                                     V[o + _C * NB + j], V[o + _S * NB + j])
                V[o + _E * NB + j], V[o + (_E + 1) * NB + j], V[o + (_E + 2) * NB + j] = e0, e1, e2
    # backward
    for k in range(n - 1, -1, -1):
        V = BUF[(k + 1) * _SL:(k + 3) * _SL]  # slot k+1: link k; slot k+2: its child (if any)
        m, c0_, c1_, c2_ = link[k, 0], link[k, 1], link[k, 2], link[k, 3]
        I00, I01, I02, I10, I11, I12, I20, I21, I22 = (link[k, 4], link[k, 5], link[k, 6], link[k, 7], link[k, 8],
                                                       link[k, 9], link[k, 10], link[k, 11], link[k, 12])
        if k < n - 1:  # with the child's force and moment, into this frame and about this origin
            a_, ca, sa = joint[k + 1, 0], joint[k + 1, 1], joint[k + 1, 2]
            o = _SL
            for j in range(NB):
                F0, F1, F2, N0, N1, N2 = _own(V, j, m, c0_, c1_, c2_, I00, I01, I02, I10, I11, I12, I20, I21, I22)
                s = V[o + _S * NB + j]
                c = V[o + _C * NB + j]
                d = V[o + _D * NB + j]
                p0, p1, p2 = a_, -sa * d, ca * d
                f0, f1, f2 = _rot_out(V[o + _F * NB + j], V[o + (_F + 1) * NB + j], V[o + (_F + 2) * NB + j],
                                      ca, sa, c, s)
                n0, n1, n2 = _rot_out(V[o + _N * NB + j], V[o + (_N + 1) * NB + j], V[o + (_N + 2) * NB + j],
                                      ca, sa, c, s)
                V[_F * NB + j], V[(_F + 1) * NB + j], V[(_F + 2) * NB + j] = F0 + f0, F1 + f1, F2 + f2
                V[_N * NB + j] = N0 + n0 + (p1 * f2 - p2 * f1)
                V[(_N + 1) * NB + j] = N1 + n1 + (p2 * f0 - p0 * f2)
                V[(_N + 2) * NB + j] = N2 + n2 + (p0 * f1 - p1 * f0)
        else:
            for j in range(NB):
                F0, F1, F2, N0, N1, N2 = _own(V, j, m, c0_, c1_, c2_, I00, I01, I02, I10, I11, I12, I20, I21, I22)
                V[_F * NB + j], V[(_F + 1) * NB + j], V[(_F + 2) * NB + j] = F0, F1, F2
                V[_N * NB + j], V[(_N + 1) * NB + j], V[(_N + 2) * NB + j] = N0, N1, N2
        vm = link[k, 13]
        if vm != 0.0:  # vertical-only added mass at v: force vm·(a_v·e)·e
            v0_, v1_, v2_ = link[k, 14], link[k, 15], link[k, 16]
            for j in range(NB):
                w0, w1, w2 = V[_W * NB + j], V[(_W + 1) * NB + j], V[(_W + 2) * NB + j]
                l0, l1, l2 = V[_L * NB + j], V[(_L + 1) * NB + j], V[(_L + 2) * NB + j]
                e0, e1, e2 = V[_E * NB + j], V[(_E + 1) * NB + j], V[(_E + 2) * NB + j]
                y0, y1, y2 = _point_acc(V[_A * NB + j], V[(_A + 1) * NB + j], V[(_A + 2) * NB + j],
                                        w0, w1, w2, l0, l1, l2, v0_, v1_, v2_)
                t = vm * (y0 * e0 + y1 * e1 + y2 * e2)
                G0, G1, G2 = t * e0, t * e1, t * e2
                V[_F * NB + j] += G0
                V[(_F + 1) * NB + j] += G1
                V[(_F + 2) * NB + j] += G2
                V[_N * NB + j] += v1_ * G2 - v2_ * G1
                V[(_N + 1) * NB + j] += v2_ * G0 - v0_ * G2
                V[(_N + 2) * NB + j] += v0_ * G1 - v1_ * G0
        lf = link[k, 17]
        if use_lift and lf != 0.0:  # the unloading force −lf·e at its point
            u0_, u1_, u2_ = link[k, 18], link[k, 19], link[k, 20]
            for j in range(NB):
                G0, G1, G2 = lf * V[_E * NB + j], lf * V[(_E + 1) * NB + j], lf * V[(_E + 2) * NB + j]
                V[_F * NB + j] -= G0
                V[(_F + 1) * NB + j] -= G1
                V[(_F + 2) * NB + j] -= G2
                V[_N * NB + j] -= u1_ * G2 - u2_ * G1
                V[(_N + 1) * NB + j] -= u2_ * G0 - u0_ * G2
                V[(_N + 2) * NB + j] -= u0_ * G1 - u1_ * G0
        r = (_N + 2) * NB if joint[k, 5] != 0.0 else (_F + 2) * NB
        for j in range(NB):
            x = V[r + j]
            OUT[j, k] = x
            bad += _nonfinite(x)
    return bad


@njit(cache=True)
def rnea_blocked(Q, QD, QDD, joint, link, rb, gacc, use_lift, out):
    """τ (B, n) into ``out`` for (B, n) contiguous Q, QD, QDD; constants from :func:`pack_links`. Returns how
    many inputs and torques were NaN or ±inf, counted as they are read and written (0: all were finite; a
    NaN input need not reach the torque, e.g. q̇ of a lone prismatic joint, hence the inputs too)."""
    B, n = Q.shape
    BUF = np.zeros((n + 1) * _SL)
    for i in range(3):  # the base: at rest, accelerating upward at g; the vertical in base coordinates
        for j in range(NB):
            BUF[(_A + i) * NB + j] = rb[2, i] * gacc
            BUF[(_E + i) * NB + j] = rb[2, i]
    ne = 0  # (a count, not `need_e = need_e or ...`: that typed need_e as a literal False at one call of _block
    for k in range(n):  # and a bool at the other, and numba compiled _block twice on a first run)
        if link[k, 13] != 0.0 or (use_lift and link[k, 17] != 0.0):
            ne += 1
    need_e = ne > 0
    full = B - B % NB
    bad = 0
    for b0 in range(0, full, NB):
        bad += _block(Q[b0:b0 + NB], QD[b0:b0 + NB], QDD[b0:b0 + NB], out[b0:b0 + NB], joint, link, use_lift, need_e,
                      BUF)
    if full < B:  # the last, partial block, through zero-padded copies
        nb = B - full
        Qp, QDp, QDDp, Op = np.zeros((NB, n)), np.zeros((NB, n)), np.zeros((NB, n)), np.empty((NB, n))
        for i in range(nb):  # element loops, not slice assignments: numba compiles those's shape checks and
            for k in range(n):  # error messages (string formatting), seconds of compilation on a first run
                Qp[i, k] = Q[full + i, k]
                QDp[i, k] = QD[full + i, k]
                QDDp[i, k] = QDD[full + i, k]
        bad += _block(Qp, QDp, QDDp, Op, joint, link, use_lift, need_e, BUF)  # (zero padding counts nothing)
        for i in range(nb):
            for k in range(n):
                out[full + i, k] = Op[i, k]
    return bad
