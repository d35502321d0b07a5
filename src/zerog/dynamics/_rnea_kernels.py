"""Numba kernels of the recursive Newton–Euler algorithm (see :mod:`zerog.dynamics.rnea`).

Kept apart so that importing zerog does not import numba: the kernels load
(and JIT-compile, or read numba's on-disk cache) on the first dynamics call.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def frame_kinematics(Q, b, dh, trig, rev, modified, base, R, P, Z, O):
    """Frames R (n+1, 3, 3), P (n+1, 3) and joint axes Z, O (n, 3) at sample Q[b], world axes."""
    n = Q.shape[1]
    for i in range(3):
        P[0, i] = base[i, 3]
        for j in range(3):
            R[0, i, j] = base[i, j]
    for k in range(n):
        a, d, th = dh[k, 0], dh[k, 2], dh[k, 3]
        if rev[k]:
            th += Q[b, k]
        else:
            d += Q[b, k]
        ct, st = math.cos(th), math.sin(th)
        ca, sa = trig[k, 0], trig[k, 1]
        if modified:
            A00, A01, A02 = ct, -st, 0.0
            A10, A11, A12 = st * ca, ct * ca, -sa
            A20, A21, A22 = st * sa, ct * sa, ca
            p0, p1, p2 = a, -sa * d, ca * d
        else:
            A00, A01, A02 = ct, -st * ca, st * sa
            A10, A11, A12 = st, ct * ca, -ct * sa
            A20, A21, A22 = 0.0, sa, ca
            p0, p1, p2 = a * ct, a * st, d
        for i in range(3):
            r0, r1, r2 = R[k, i, 0], R[k, i, 1], R[k, i, 2]
            P[k + 1, i] = P[k, i] + r0 * p0 + r1 * p1 + r2 * p2
            R[k + 1, i, 0] = r0 * A00 + r1 * A10 + r2 * A20
            R[k + 1, i, 1] = r0 * A01 + r1 * A11 + r2 * A21
            R[k + 1, i, 2] = r0 * A02 + r1 * A12 + r2 * A22
    for k in range(n):
        f = k + 1 if modified else k
        for i in range(3):
            Z[k, i] = R[f, i, 2]
            O[k, i] = P[f, i]


_kin = frame_kinematics  # the earlier private name (zerog.dynamics.rnea.frame_kinematics imports it)


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _world(R, P, k, x0, x1, x2):
    """Point (x0, x1, x2) of link k's frame (index k+1) in world coordinates, as a tuple."""
    return (R[k + 1, 0, 0] * x0 + R[k + 1, 0, 1] * x1 + R[k + 1, 0, 2] * x2 + P[k + 1, 0],
            R[k + 1, 1, 0] * x0 + R[k + 1, 1, 1] * x1 + R[k + 1, 1, 2] * x2 + P[k + 1, 1],
            R[k + 1, 2, 0] * x0 + R[k + 1, 2, 1] * x1 + R[k + 1, 2, 2] * x2 + P[k + 1, 2])


@njit(cache=True, inline="always")
def _recursion(QD, bd, QDD, ba, gacc, use_lift, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint,
               EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, TAU, tb):
    """One Newton–Euler pass at the kinematics (R, P, Z, O) with q̇ = QD[bd], q̈ = QDD[ba]; writes TAU[tb].
    The base is at rest, accelerating upward at ``gacc`` (gravity)."""
    recursion_from(QD, bd, QDD, ba, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, gacc), use_lift, rev, R, P, Z, O, mass,
                   com, inertia, vmass, vpoint, lift, lpoint, EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, TAU, tb)


@njit(cache=True, inline="always")
def recursion_from(QD, bd, QDD, ba, base, use_lift, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint,
                   EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, TAU, tb):
    """The Newton–Euler pass of :func:`_recursion` from a moving base, for the free-floating kernels too.

    ``base`` = (ω (3), ω̇ (3), a (3)): the base's angular velocity, its angular acceleration and the
    acceleration of its point at the axes' origin, all in the axes of R, P, Z, O (one tuple, so that a call stays
    under CPython's 30 positional arguments, beyond which it is compiled as a ``*args`` call that numba cannot
    inline). Writes TAU[tb] and returns (f (3), N (3)): the force and the moment about that origin that the base
    exerts on the arm.
    """
    n = QD.shape[1]
    w0, w1, w2, l0, l1, l2, a0, a1, a2 = base
    # forward
    p0, p1, p2 = 0.0, 0.0, 0.0
    for k in range(n):
        z0, z1, z2 = Z[k, 0], Z[k, 1], Z[k, 2]
        r0, r1, r2 = O[k, 0] - p0, O[k, 1] - p1, O[k, 2] - p2
        c0, c1, c2 = _cross(l0, l1, l2, r0, r1, r2)
        u0, u1, u2 = _cross(w0, w1, w2, r0, r1, r2)
        e0, e1, e2 = _cross(w0, w1, w2, u0, u1, u2)
        a0, a1, a2 = a0 + c0 + e0, a1 + c1 + e1, a2 + c2 + e2
        qv, qa = QD[bd, k], QDD[ba, k]
        x0, x1, x2 = _cross(w0, w1, w2, z0 * qv, z1 * qv, z2 * qv)
        if rev[k]:
            w0, w1, w2 = w0 + z0 * qv, w1 + z1 * qv, w2 + z2 * qv
            l0, l1, l2 = l0 + z0 * qa + x0, l1 + z1 * qa + x1, l2 + z2 * qa + x2
        else:
            a0, a1, a2 = a0 + z0 * qa + 2.0 * x0, a1 + z1 * qa + 2.0 * x1, a2 + z2 * qa + 2.0 * x2
        W[k, 0], W[k, 1], W[k, 2] = w0, w1, w2
        AL[k, 0], AL[k, 1], AL[k, 2] = l0, l1, l2
        AO[k, 0], AO[k, 1], AO[k, 2] = a0, a1, a2
        p0, p1, p2 = O[k, 0], O[k, 1], O[k, 2]
    # backward
    f0 = f1 = f2 = 0.0
    N0 = N1 = N2 = 0.0
    for k in range(n - 1, -1, -1):
        o0, o1, o2 = O[k, 0], O[k, 1], O[k, 2]
        w0, w1, w2 = W[k, 0], W[k, 1], W[k, 2]
        l0, l1, l2 = AL[k, 0], AL[k, 1], AL[k, 2]
        if k < n - 1:  # shift the child's moment from o_(k+1) to o_k
            s0, s1, s2 = _cross(O[k + 1, 0] - o0, O[k + 1, 1] - o1, O[k + 1, 2] - o2, f0, f1, f2)
            N0, N1, N2 = N0 + s0, N1 + s1, N2 + s2
        # centre of mass
        cx, cy, cz = _world(R, P, k, com[k, 0], com[k, 1], com[k, 2])
        r0, r1, r2 = cx - o0, cy - o1, cz - o2
        c0, c1, c2 = _cross(l0, l1, l2, r0, r1, r2)
        u0, u1, u2 = _cross(w0, w1, w2, r0, r1, r2)
        e0, e1, e2 = _cross(w0, w1, w2, u0, u1, u2)
        m = mass[k]
        F0, F1, F2 = m * (AO[k, 0] + c0 + e0), m * (AO[k, 1] + c1 + e1), m * (AO[k, 2] + c2 + e2)
        t0, t1, t2 = _cross(r0, r1, r2, F0, F1, F2)
        # inertia in world axes: Iw = R I Rᵀ; I·α and ω × I·ω
        # body-frame vectors
        wb0 = R[k + 1, 0, 0] * w0 + R[k + 1, 1, 0] * w1 + R[k + 1, 2, 0] * w2
        wb1 = R[k + 1, 0, 1] * w0 + R[k + 1, 1, 1] * w1 + R[k + 1, 2, 1] * w2
        wb2 = R[k + 1, 0, 2] * w0 + R[k + 1, 1, 2] * w1 + R[k + 1, 2, 2] * w2
        lb0 = R[k + 1, 0, 0] * l0 + R[k + 1, 1, 0] * l1 + R[k + 1, 2, 0] * l2
        lb1 = R[k + 1, 0, 1] * l0 + R[k + 1, 1, 1] * l1 + R[k + 1, 2, 1] * l2
        lb2 = R[k + 1, 0, 2] * l0 + R[k + 1, 1, 2] * l1 + R[k + 1, 2, 2] * l2
        h0 = inertia[k, 0, 0] * wb0 + inertia[k, 0, 1] * wb1 + inertia[k, 0, 2] * wb2
        h1 = inertia[k, 1, 0] * wb0 + inertia[k, 1, 1] * wb1 + inertia[k, 1, 2] * wb2
        h2 = inertia[k, 2, 0] * wb0 + inertia[k, 2, 1] * wb1 + inertia[k, 2, 2] * wb2
        g0, g1, g2 = _cross(wb0, wb1, wb2, h0, h1, h2)
        b0 = inertia[k, 0, 0] * lb0 + inertia[k, 0, 1] * lb1 + inertia[k, 0, 2] * lb2 + g0
        b1 = inertia[k, 1, 0] * lb0 + inertia[k, 1, 1] * lb1 + inertia[k, 1, 2] * lb2 + g1
        b2 = inertia[k, 2, 0] * lb0 + inertia[k, 2, 1] * lb1 + inertia[k, 2, 2] * lb2 + g2
        t0 += R[k + 1, 0, 0] * b0 + R[k + 1, 0, 1] * b1 + R[k + 1, 0, 2] * b2
        t1 += R[k + 1, 1, 0] * b0 + R[k + 1, 1, 1] * b1 + R[k + 1, 1, 2] * b2
        t2 += R[k + 1, 2, 0] * b0 + R[k + 1, 2, 1] * b1 + R[k + 1, 2, 2] * b2
        f0, f1, f2 = f0 + F0, f1 + F1, f2 + F2
        N0, N1, N2 = N0 + t0, N1 + t1, N2 + t2
        if vmass[k] != 0.0:
            vx, vy, vz = _world(R, P, k, vpoint[k, 0], vpoint[k, 1], vpoint[k, 2])
            r0, r1, r2 = vx - o0, vy - o1, vz - o2
            c0, c1, c2 = _cross(l0, l1, l2, r0, r1, r2)
            u0, u1, u2 = _cross(w0, w1, w2, r0, r1, r2)
            e0, e1, e2 = _cross(w0, w1, w2, u0, u1, u2)
            Fz = vmass[k] * (AO[k, 2] + c2 + e2)
            f2 += Fz
            N0 += r1 * Fz
            N1 -= r0 * Fz
        if use_lift and lift[k] != 0.0:
            px, py, pz = _world(R, P, k, lpoint[k, 0], lpoint[k, 1], lpoint[k, 2])
            Fz = lift[k]
            f2 -= Fz
            N0 -= (py - o1) * Fz
            N1 += (px - o0) * Fz
        if has_ext:
            ex, ey, ez = _world(R, P, k, EXTP[eb, k, 0], EXTP[eb, k, 1], EXTP[eb, k, 2])
            fe0, fe1, fe2 = EXTF[eb, k, 0], EXTF[eb, k, 1], EXTF[eb, k, 2]
            s0, s1, s2 = _cross(ex - o0, ey - o1, ez - o2, fe0, fe1, fe2)
            f0, f1, f2 = f0 - fe0, f1 - fe1, f2 - fe2
            N0, N1, N2 = N0 - s0 - EXTM[eb, k, 0], N1 - s1 - EXTM[eb, k, 1], N2 - s2 - EXTM[eb, k, 2]
        if rev[k]:
            TAU[tb, k] = Z[k, 0] * N0 + Z[k, 1] * N1 + Z[k, 2] * N2
        else:
            TAU[tb, k] = Z[k, 0] * f0 + Z[k, 1] * f1 + Z[k, 2] * f2
    # from joint 1's point O[0] to the origin
    s0, s1, s2 = _cross(O[0, 0], O[0, 1], O[0, 2], f0, f1, f2)
    return f0, f1, f2, N0 + s0, N1 + s1, N2 + s2


@njit(cache=True)
def _workspace(n):
    """Per-call scratch arrays: frames R, P; axes Z, O; ω, α and a_o per link."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)))


@njit(cache=True)
def _mass_into(M, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint, W, AL, AO):
    """M (n, n) at the kinematics (R, P, Z, O): column j is τ for q̈ = e_j, q̇ = 0, no gravity; symmetrised."""
    n = M.shape[0]
    zero = np.zeros((1, n))
    E = np.eye(n)
    col = np.empty((1, n))
    dummy = np.zeros((1, n, 3))
    for j in range(n):
        _recursion(zero, 0, E, j, 0.0, False, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint,
                   dummy, dummy, dummy, 0, False, W, AL, AO, col, 0)
        for i in range(n):
            M[i, j] = col[0, i]
    for i in range(n):  # symmetrise against round-off
        for j in range(i + 1, n):
            s = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = s
            M[j, i] = s


@njit(cache=True)
def _rnea_batch(Q, QD, QDD, dh, trig, rev, modified, base, mass, com, inertia, vmass, vpoint, lift, lpoint,
                gacc, use_lift, EXTF, EXTP, EXTM, has_ext, out):
    B, n = Q.shape
    R, P, Z, O, W, AL, AO = _workspace(n)
    for b in range(B):
        frame_kinematics(Q, b, dh, trig, rev, modified, base, R, P, Z, O)
        eb = b if has_ext else 0
        _recursion(QD, b, QDD, b, gacc, use_lift, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint,
                   EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, out, b)


@njit(cache=True)
def _mass_batch(Q, dh, trig, rev, modified, base, mass, com, inertia, vmass, vpoint, lift, lpoint, out):
    B, n = Q.shape
    R, P, Z, O, W, AL, AO = _workspace(n)
    for b in range(B):
        frame_kinematics(Q, b, dh, trig, rev, modified, base, R, P, Z, O)
        _mass_into(out[b], rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint, W, AL, AO)


@njit(cache=True)
def _forward_batch(Q, QD, TAU, dh, trig, rev, modified, base, mass, com, inertia, vmass, vpoint, lift, lpoint,
                   gacc, EXTF, EXTP, EXTM, has_ext, out, pivot):
    """q̈ = M⁻¹(τ − h) by Cholesky; pivot[b] gets min/max Cholesky pivot (0 if not positive definite)."""
    B, n = Q.shape
    R, P, Z, O, W, AL, AO = _workspace(n)
    zero = np.zeros((1, n))
    H = np.empty((1, n))
    M = np.empty((n, n))
    L = np.zeros((n, n))
    y = np.empty(n)
    for b in range(B):
        frame_kinematics(Q, b, dh, trig, rev, modified, base, R, P, Z, O)
        _mass_into(M, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint, W, AL, AO)
        eb = b if has_ext else 0
        _recursion(QD, b, zero, 0, gacc, True, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift, lpoint,
                   EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, H, 0)
        # Cholesky of the symmetric part
        dmin, dmax = np.inf, 0.0
        ok = True
        for j in range(n):
            s = M[j, j]
            for m in range(j):
                s -= L[j, m] * L[j, m]
            if not s > 0.0:
                ok = False
                break
            L[j, j] = math.sqrt(s)
            dmin = min(dmin, L[j, j])
            dmax = max(dmax, L[j, j])
            for i in range(j + 1, n):
                s = M[i, j]
                for m in range(j):
                    s -= L[i, m] * L[j, m]
                L[i, j] = s / L[j, j]
        if not ok:
            pivot[b] = 0.0
            for i in range(n):
                out[b, i] = np.nan
            continue
        pivot[b] = dmin / dmax
        for i in range(n):
            s = TAU[b, i] - H[0, i]
            for m in range(i):
                s -= L[i, m] * y[m]
            y[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = y[i]
            for m in range(i + 1, n):
                s -= L[m, i] * out[b, m]
            out[b, i] = s / L[i, i]


