"""Numba kernels of the batched arm + rig integrator (see :mod:`zerog.study.batched` for the model):
the right-hand side on the generic Newton–Euler kernels, and ``record``, which evaluates everything at the
output samples with it (the integration itself runs on the arm's generated kernels,
:mod:`zerog.study._compiled_rig`).

Array layout, B scenarios, n joints, m cables:

- ``dh (B, n, 4)``, ``trig (B, n, 2)``, ``base (B, 4, 4)``: the arm of each scenario;
- loads, index 0 the plant (arm + comoving hooks), 1 the controller's model, 2 the bare arm in orbit:
  ``mass (B, 3, n)``, ``com (B, 3, n, 3)``, ``inertia (B, 3, n, 3, 3)``, ``vmass (B, 3, n)``,
  ``vpoint (B, 3, n, 3)``, ``lift (B, 3, n)``, ``lpoint (B, 3, n, 3)``;
- ``geo (B, 6)``: g, boom top height, pivot x, pivot y, ψ0, ideal (1.0 or 0.0);
- ``servo (B, 8)``: rotation ω, ζ, v_max, a_max; linear ω, ζ, v_max, a_max (inf: none);
- ``sus (B, m, 6)``: suspension point in its link's frame (3), static tension T_s, reflected mass M_r,
  lateral offset y of the carriage track;
- ``gains (B, n, 4)``: kp, kd, viscous b, Coulomb τc;
- state y = (q, q̇, ψ, ψ̇, r, ṙ), ``ny = 2n + 2 + 2m``.
"""

import math

import numpy as np
from numba import njit

from ..dynamics.kernels import frames_into, recursion
from ..rig.geometry import points_into

TAU_V = 1e-3  # s, as zerog.rig.sim
EPS_C = 1e-3  # rad/s, Coulomb smoothing, as zerog.arm.COULOMB_SMOOTHING


@njit(cache=True)
def servo_accel(w, z, vmax, amax, x, xd, cmd):
    a = w * w * (cmd - x) - 2.0 * z * w * xd
    if a > amax:
        a = amax
    elif a < -amax:
        a = -amax
    if vmax < math.inf:
        lo, hi = (-vmax - xd) / TAU_V, (vmax - xd) / TAU_V
        if a < lo:
            a = lo
        elif a > hi:
            a = hi
    return a


@njit(cache=True)
def make_ws(n, m):
    """Scratch arrays of one scenario's right-hand side."""
    return (np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3)),  # R Pf Z O
            np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),  # W AL VO AO
            np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)), np.zeros((m, 3, n)),  # P V A J
            np.empty((1, n)), np.empty((1, n)), np.empty((1, n)), np.empty((1, n)),  # Qs QDs QDDs TAU
            np.empty((n, n)), np.empty(n), np.zeros((1, n, 3)), np.eye(n), np.zeros((1, n)),  # M rhs ext E zero
            np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3)),  # c cd cdd0 u
            np.empty(m), np.empty(m), np.empty((m, n)), np.empty((m, n)), np.empty(m))  # L T0 Ju uCJ T


@njit(cache=True)
def rhs(b, t, y, qr, qdr, qddr, cmd_psi, cmd_r, continuous, dh, trig, rev, modified, base, links, mass, com,
        inertia, vmass, vpoint, lift, lpoint, geo, servo, sus, gains, ws, dy, out_tau, out_tauf):
    """ẏ of scenario b at (t, y); commands cmd_psi, cmd_r (m,) unless ``continuous``. Writes dy, τ, τ_f."""
    n = dh.shape[1]
    m = links.shape[0]
    (R, Pf, Z, O, W, AL, VO, AO, P, V, A, J, Qs, QDs, QDDs, TAU, M, rv, ext, E, zero,
     c, cd, cdd0, u, L, T0, Ju, uCJ, T) = ws
    g, top, pvx, pvy, psi0, ideal = geo[b, 0], geo[b, 1], geo[b, 2], geo[b, 3], geo[b, 4], geo[b, 5] > 0.5
    for j in range(n):
        Qs[0, j] = y[j]
        QDs[0, j] = y[n + j]
    qd = y[n:2 * n]
    points_into(Qs, qd, dh[b], trig[b], rev, modified, base[b], links, sus[b], R, Pf, Z, O, W, AL, VO, AO, P, V, A, J)
    psi, psid = y[2 * n], y[2 * n + 1]
    if continuous:
        cpsi = y[0] + psi0
        ce, cf = math.cos(cpsi), math.sin(cpsi)
        for i in range(m):
            cmd_r[i] = (P[i, 0] - pvx) * ce + (P[i, 1] - pvy) * cf
        cmd_psi_v = cpsi
    else:
        cmd_psi_v = cmd_psi
    psidd = servo_accel(servo[b, 0], servo[b, 1], servo[b, 2], servo[b, 3], psi, psid, cmd_psi_v)
    dy[2 * n] = psid
    dy[2 * n + 1] = psidd
    ce, se = math.cos(psi), math.sin(psi)
    for i in range(m):
        r = y[2 * n + 2 + i]
        rd = y[2 * n + 2 + m + i]
        rdd = servo_accel(servo[b, 4], servo[b, 5], servo[b, 6], servo[b, 7], r, rd, cmd_r[i])
        dy[2 * n + 2 + i] = rd
        dy[2 * n + 2 + m + i] = rdd
        if ideal:
            c[i, 0], c[i, 1], c[i, 2] = P[i, 0], P[i, 1], top
            cd[i, 0], cd[i, 1], cd[i, 2] = V[i, 0], V[i, 1], 0.0
            cdd0[i, 0], cdd0[i, 1], cdd0[i, 2] = A[i, 0], A[i, 1], 0.0
        else:
            yl = sus[b, i, 5]
            # e = (ce, se, 0), f = (-se, ce, 0): along and across the boom
            c[i, 0] = r * ce - yl * se + pvx
            c[i, 1] = r * se + yl * ce + pvy
            c[i, 2] = top
            va, vf = rd - yl * psid, r * psid  # along e, along f
            cd[i, 0], cd[i, 1], cd[i, 2] = va * ce - vf * se, va * se + vf * ce, 0.0
            aa = rdd - r * psid * psid - yl * psidd
            af = 2.0 * rd * psid + r * psidd - yl * psid * psid
            cdd0[i, 0], cdd0[i, 1], cdd0[i, 2] = aa * ce - af * se, aa * se + af * ce, 0.0
    for i in range(m):
        d0, d1, d2 = c[i, 0] - P[i, 0], c[i, 1] - P[i, 1], c[i, 2] - P[i, 2]
        Li = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        L[i] = Li
        u[i, 0], u[i, 1], u[i, 2] = d0 / Li, d1 / Li, d2 / Li
        e0, e1, e2 = cd[i, 0] - V[i, 0], cd[i, 1] - V[i, 1], cd[i, 2] - V[i, 2]
        Ld = u[i, 0] * e0 + u[i, 1] * e1 + u[i, 2] * e2
        vp2 = e0 * e0 + e1 * e1 + e2 * e2 - Ld * Ld
        ua = (u[i, 0] * (cdd0[i, 0] - A[i, 0]) + u[i, 1] * (cdd0[i, 1] - A[i, 1]) + u[i, 2] * (cdd0[i, 2] - A[i, 2]))
        T0[i] = sus[b, i, 3] + sus[b, i, 4] * (ua + vp2 / Li)
        for j in range(n):
            Ju[i, j] = J[i, 0, j] * u[i, 0] + J[i, 1, j] * u[i, 1] + J[i, 2, j] * u[i, 2]
            uCJ[i, j] = -u[i, 2] * J[i, 2, j] if ideal else -Ju[i, j]
    # controller: τ = M_c(q)·v + h_c(q, q̇), v = q̈_ref + Kd·ė + Kp·e (one Newton–Euler pass with q̈ = v)
    for j in range(n):
        QDDs[0, j] = qddr[j] + gains[b, j, 1] * (qdr[j] - qd[j]) + gains[b, j, 0] * (qr[j] - y[j])
    recursion(QDs, 0, QDDs, 0, g, True, rev, R, Pf, Z, O, mass[b, 1], com[b, 1], inertia[b, 1], vmass[b, 1],
              vpoint[b, 1], lift[b, 1], lpoint[b, 1], ext, ext, ext, 0, False, W, AL, AO, TAU, 0)
    for j in range(n):
        out_tau[j] = TAU[0, j]
        out_tauf[j] = gains[b, j, 2] * qd[j] + gains[b, j, 3] * math.tanh(qd[j] / EPS_C)
    # plant: h_p (gravity, no lift) and M_p
    recursion(QDs, 0, zero, 0, g, False, rev, R, Pf, Z, O, mass[b, 0], com[b, 0], inertia[b, 0], vmass[b, 0],
              vpoint[b, 0], lift[b, 0], lpoint[b, 0], ext, ext, ext, 0, False, W, AL, AO, TAU, 0)
    for j in range(n):
        s = out_tau[j] - out_tauf[j] - TAU[0, j]
        for i in range(m):
            s += Ju[i, j] * T0[i]
        rv[j] = s
    for j in range(n):
        recursion(zero, 0, E, j, 0.0, False, rev, R, Pf, Z, O, mass[b, 0], com[b, 0], inertia[b, 0], vmass[b, 0],
                  vpoint[b, 0], lift[b, 0], lpoint[b, 0], ext, ext, ext, 0, False, W, AL, AO, TAU, 0)
        for i in range(n):
            M[i, j] = TAU[0, i]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = s
            M[j, i] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(m):
                s += sus[b, k, 4] * Ju[k, i] * uCJ[k, j]
            M[i, j] -= s
    # solve M·q̈ = rv (Gaussian elimination, partial pivoting), q̈ into dy[n:2n]
    for col in range(n):
        piv = col
        for i in range(col + 1, n):
            if abs(M[i, col]) > abs(M[piv, col]):
                piv = i
        if piv != col:
            for j in range(n):
                M[col, j], M[piv, j] = M[piv, j], M[col, j]
            rv[col], rv[piv] = rv[piv], rv[col]
        for i in range(col + 1, n):
            f = M[i, col] / M[col, col]
            for j in range(col, n):
                M[i, j] -= f * M[col, j]
            rv[i] -= f * rv[col]
    for i in range(n - 1, -1, -1):
        s = rv[i]
        for j in range(i + 1, n):
            s -= M[i, j] * dy[n + j]
        dy[n + i] = s / M[i, i]
    for j in range(n):
        dy[j] = y[n + j]
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += uCJ[i, j] * dy[n + j]
        T[i] = T0[i] + sus[b, i, 4] * s


@njit(cache=True)
def record(Y, CMD, sampled, qr_o, qdr_o, qddr_o, traj_of, dh, trig, rev, modified, base, links, mass, com, inertia,
           vmass, vpoint, lift, lpoint, geo, servo, sus, gains, QDD, TAU, TAUF, TORB, PARTS, TEN, UZ, ACC):
    """Everything at the output samples from the same right-hand side: q̈, τ, τ_f, τ_orbit, budget parts
    (B, K, 5, n: residual gravity, added inertia, cable angle, friction, remainder), tensions, u_z, and the
    servo accelerations ACC (B, K, 1 + m)."""
    B, K, ny = Y.shape
    n = dh.shape[1]
    m = links.shape[0]
    ws = make_ws(n, m)
    dy = np.empty(ny)
    tau = np.empty(n)
    tauf = np.empty(n)
    cr = np.empty(m)
    out = np.empty((1, n))
    for b in range(B):
        tr = traj_of[b]
        cont = not sampled[b]
        for k in range(K):
            y = Y[b, k]
            if not np.isfinite(y[0]):
                continue
            for i in range(m):
                cr[i] = CMD[b, k, 1 + i]
            rhs(b, 0.0, y, qr_o[tr, k], qdr_o[tr, k], qddr_o[tr, k], CMD[b, k, 0], cr, cont, dh, trig, rev,
                modified, base, links, mass, com, inertia, vmass, vpoint, lift, lpoint, geo, servo, sus, gains, ws,
                dy, tau, tauf)
            (R, Pf, Z, O, W, AL, VO, AO, P, V, A, J, Qs, QDs, QDDs, TAUw, M, rv, ext, E, zero,
             c, cd, cdd0, u, L, T0, Ju, uCJ, T) = ws
            g = geo[b, 0]
            for j in range(n):
                QDD[b, k, j] = dy[n + j]
                TAU[b, k, j] = tau[j]
                TAUF[b, k, j] = tauf[j]
                QDDs[0, j] = dy[n + j]
            ACC[b, k, 0] = dy[2 * n + 1]
            for i in range(m):
                ACC[b, k, 1 + i] = dy[2 * n + 2 + m + i]
                TEN[b, k, i] = T[i]
                UZ[b, k, i] = u[i, 2]
            # budget: G_plant, [M q̈ + h]_plant without gravity, the bare arm's, the orbit reference
            recursion(zero, 0, zero, 0, g, False, rev, R, Pf, Z, O, mass[b, 0], com[b, 0], inertia[b, 0],
                      vmass[b, 0], vpoint[b, 0], lift[b, 0], lpoint[b, 0], ext, ext, ext, 0, False, W, AL, AO, out, 0)
            for j in range(n):
                s = out[0, j]
                for i in range(m):
                    s -= sus[b, i, 3] * J[i, 2, j]
                PARTS[b, k, 0, j] = s
            recursion(QDs, 0, QDDs, 0, 0.0, False, rev, R, Pf, Z, O, mass[b, 0], com[b, 0], inertia[b, 0],
                      vmass[b, 0], vpoint[b, 0], lift[b, 0], lpoint[b, 0], ext, ext, ext, 0, False, W, AL, AO, out, 0)
            for j in range(n):
                PARTS[b, k, 1, j] = out[0, j]
            recursion(QDs, 0, QDDs, 0, 0.0, True, rev, R, Pf, Z, O, mass[b, 2], com[b, 2], inertia[b, 2],
                      vmass[b, 2], vpoint[b, 2], lift[b, 2], lpoint[b, 2], ext, ext, ext, 0, False, W, AL, AO, out, 0)
            for j in range(n):
                bare = out[0, j]
                s = PARTS[b, k, 1, j] - bare
                c_ = 0.0
                for i in range(m):
                    s -= (T[i] - sus[b, i, 3]) * Ju[i, j]
                    c_ -= sus[b, i, 3] * (Ju[i, j] - J[i, 2, j])
                PARTS[b, k, 1, j] = s
                PARTS[b, k, 2, j] = c_
                PARTS[b, k, 3, j] = tauf[j]
                PARTS[b, k, 4, j] = bare  # less τ_orbit, below
            for j in range(n):
                Qs[0, j] = qr_o[tr, k, j]
                QDs[0, j] = qdr_o[tr, k, j]
                QDDs[0, j] = qddr_o[tr, k, j]
            frames_into(Qs, 0, dh[b], trig[b], rev, modified, base[b], R, Pf, Z, O)
            recursion(QDs, 0, QDDs, 0, 0.0, True, rev, R, Pf, Z, O, mass[b, 2], com[b, 2], inertia[b, 2],
                      vmass[b, 2], vpoint[b, 2], lift[b, 2], lpoint[b, 2], ext, ext, ext, 0, False, W, AL, AO, out, 0)
            for j in range(n):
                TORB[b, k, j] = out[0, j]
                PARTS[b, k, 4, j] -= out[0, j]
