"""Compiled arithmetic of the MuJoCo rig twin's control callback (:func:`zerog.crosscheck.mujoco_rig.run_rig`).

The Python callback calls MuJoCo's own functions (site Jacobians and their rates, the actuation and
smooth acceleration, M⁻¹) from Python and everything it computes between them here, in one numba call
each, the same operations in the same order as the NumPy code they replace, so a run's figures stay
those of the plain-Python callback (tests/test_mujoco_rig_fast.py). The compiled callback MuJoCo calls
itself (:mod:`zerog.crosscheck._mujoco_rig_native`, the default) runs these same kernels, MuJoCo's
functions called directly between them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics.kernels import rnea_batch

__all__ = ["control_step", "row_bias", "hold_solve"]


@njit(cache=True)
def control_step(qpos, qvel, arm_qpos, arm_dof, qr, qdr, qddr, kp, kd, Q, QD, V, TAU, dh, trig, rev, modified, base,
                 mass, com, inertia, vmass, vpoint, lift, lpoint, gacc, no_ext, coulomb, has_coulomb, eps_c,
                 sampled, held_psi, held_r, site_xpos, point_sites, pivot, psi_offset, servo_par, servo_qpos,
                 servo_dof, limited, servo_act, servo_inertia, tau_v, ctrl, qfrc_applied, r_cmd):
    """τ = M_c(q)·v + h_c(q, q̇) (one Newton–Euler pass), the applied joint forces, the servo commands and
    the servo actuators' controls; returns ψ_cmd and writes r_cmd (m,) and TAU[0] (n,).

    servo_par (1 + m, 4): ω, ζ, v_max, a_max of the boom and each carriage's servo."""
    n = arm_qpos.shape[0]
    for j in range(n):
        Q[0, j] = qpos[arm_qpos[j]]
        QD[0, j] = qvel[arm_dof[j]]
    for j in range(n):
        V[0, j] = qddr[j] + kd[j] * (qdr[j] - QD[0, j]) + kp[j] * (qr[j] - Q[0, j])
    rnea_batch(Q, QD, V, dh, trig, rev, modified, base, mass, com, inertia, vmass, vpoint, lift, lpoint, gacc, True,
               no_ext, no_ext, no_ext, False, TAU)
    for k in range(qfrc_applied.shape[0]):
        qfrc_applied[k] = 0.0
    for j in range(n):
        if has_coulomb:
            qfrc_applied[arm_dof[j]] = TAU[0, j] - coulomb[j] * np.tanh(QD[0, j] / eps_c)
        else:
            qfrc_applied[arm_dof[j]] = TAU[0, j]
    m = r_cmd.shape[0]
    if sampled:
        psi_cmd = held_psi
        for i in range(m):
            r_cmd[i] = held_r[i]
    else:
        psi_cmd = Q[0, 0] + psi_offset
        e0, e1 = math.cos(psi_cmd), math.sin(psi_cmd)
        for i in range(m):
            s = point_sites[i]
            r_cmd[i] = (site_xpos[s, 0] - pivot[0]) * e0 + (site_xpos[s, 1] - pivot[1]) * e1
    for k in range(1 + m):
        c = psi_cmd if k == 0 else r_cmd[k - 1]
        if limited[k]:
            w, z, vmax, amax = servo_par[k, 0], servo_par[k, 1], servo_par[k, 2], servo_par[k, 3]
            x, xd = qpos[servo_qpos[k]], qvel[servo_dof[k]]
            a = min(max(w * w * (c - x) - 2.0 * z * w * xd, -amax), amax)
            a = min(max(a, (-vmax - xd) / tau_v), (vmax - xd) / tau_v)
            ctrl[servo_act[k]] = servo_inertia[k] * a
        else:
            ctrl[servo_act[k]] = c
    return psi_cmd


@njit(cache=True)
def row_bias(jac, qvel, xpos, pt_sites, car_sites, curved, ddpoly, ten_length, ten_velocity, b_tendons, b_len0, out):
    """(nb,) J̇·q̇ of each beam's equality row (see run_rig's row_bias) from the site Jacobians jac (4·nb, 3, nv):
    per beam [J_p, J̇_p, J_c, J̇_c]."""
    nb = pt_sites.shape[0]
    nv = qvel.shape[0]
    v = np.empty((4, 3))
    for b in range(nb):
        for r in range(4):
            for c in range(3):
                s = 0.0
                for k in range(nv):
                    s += jac[4 * b + r, c, k] * qvel[k]
                v[r, c] = s
        d0 = xpos[car_sites[b], 0] - xpos[pt_sites[b], 0]
        d1 = xpos[car_sites[b], 1] - xpos[pt_sites[b], 1]
        d2 = xpos[car_sites[b], 2] - xpos[pt_sites[b], 2]
        L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / L, d1 / L, d2 / L
        e0, e1, e2 = v[2, 0] - v[0, 0], v[2, 1] - v[0, 1], v[2, 2] - v[0, 2]
        Ld = u0 * e0 + u1 * e1 + u2 * e2
        o = u0 * (v[3, 0] - v[1, 0]) + u1 * (v[3, 1] - v[1, 1]) + u2 * (v[3, 2] - v[1, 2])
        o += (e0 * e0 + e1 * e1 + e2 * e2 - Ld * Ld) / L
        if curved:
            x = ten_length[b_tendons[b]] - b_len0[b]
            o -= (ddpoly[b, 0] + x * (ddpoly[b, 1] + ddpoly[b, 2] * x)) * ten_velocity[b_tendons[b]] ** 2
        out[b] = o


@njit(cache=True)
def hold_solve(J, X, aref, rows, bias, qacc_smooth, efc_R):
    """Set aref[rows] so that MuJoCo's soft solution of the cable rows is the hard one (run_rig's hold_cables):
    J (nb, nv) the rows, X = M⁻¹·Jᵀ row by row (nb, nv)."""
    nb, nv = J.shape
    a_star = np.empty(nb)
    r = np.empty(nb)
    A = np.empty((nb, nb))
    for i in range(nb):
        a_star[i] = aref[rows[i]] - bias[i]
        s = 0.0
        for k in range(nv):
            s += J[i, k] * qacc_smooth[k]
        r[i] = a_star[i] - s
        for j in range(nb):
            s = 0.0
            for k in range(nv):
                s += J[i, k] * X[j, k]
            A[i, j] = s
    f = np.empty(nb)
    if nb == 1:
        f[0] = r[0] / A[0, 0]
    elif nb == 2:
        a00, a01, a11 = A[0, 0], A[0, 1], A[1, 1]
        det = a00 * a11 - a01 * a01
        f[0] = (a11 * r[0] - a01 * r[1]) / det
        f[1] = (a00 * r[1] - a01 * r[0]) / det
    else:
        f[:] = np.linalg.solve(A, r)
    for i in range(nb):
        aref[rows[i]] = a_star[i] + efc_R[rows[i]] * f[i]
