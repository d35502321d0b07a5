"""Pinocchio reference of an arm on a free-floating spacecraft, written for the tests from the D-H definitions.

The root is a ``JointModelFreeFlyer`` at the spacecraft's body frame, carrying the spacecraft's inertia (mass,
centre of mass, inertia about it, body axes). Each D-H joint is a Pinocchio joint about (or along) z of its own
frame: standard D-H, joint k's frame is D-H frame k−1 and link k's frame sits at Rz(θ_k)·Tz(d_k)·Tx(a_k)·Rx(α_k)
in it; modified D-H, joint k's frame is frame k−1 · Rx(α_k)·Tx(a_k) and link k's frame sits at Rz(θ_k)·Tz(d_k).
The arm's frame 0 is at the spacecraft's mount. The tool frame is an operational frame.

Pinocchio's free-flyer coordinates: q = (x, y, z, qx, qy, qz, qw, q…) (scalar last), v = (v_o, ω) both in
**body** axes, a their time derivatives in body axes, τ[:6] = (F, N_o) body axes. zerog's are
(v_o world, ω body); the conversions are below.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def _se3(T):
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _rz_tz(theta, d):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, d], [0, 0, 0, 1.0]])


def _tx_rx(a, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0, a], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def build(arm, sc):
    """(model, tool frame id)."""
    model = pin.Model()
    model.gravity = pin.Motion(np.zeros(6))
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(root, pin.Inertia(sc.mass, np.array(sc.com), np.array(sc.inertia)), pin.SE3.Identity())
    parent, prev = root, np.array(sc.mount)
    for k, lk in enumerate(arm.links):
        jm = pin.JointModelRZ() if lk.revolute else pin.JointModelPZ()
        if arm.convention == "standard":
            placement, body = prev, _rz_tz(lk.theta, lk.d) @ _tx_rx(lk.a, lk.alpha)
        else:
            placement, body = prev @ _tx_rx(lk.a, lk.alpha), _rz_tz(lk.theta, lk.d)
        jid = model.addJoint(parent, jm, _se3(placement), f"q{k + 1}")
        model.appendBodyToJoint(jid, pin.Inertia(lk.mass, np.array(lk.com), np.array(lk.inertia)), _se3(body))
        parent, prev = jid, body
    fid = model.addFrame(pin.Frame("tool", parent, 0, _se3(prev @ np.array(arm.tool)), pin.FrameType.OP_FRAME))
    return model, fid


def rotation(pose):
    w, x, y, z = pose[3:7]
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def to_pin(pose, twist, q, qd=None, acc=None, qdd=None):
    """(q_pin, v_pin, a_pin) from zerog's (pose, twist, q, q̇, base_acc, q̈), one sample."""
    R = rotation(pose)
    qp = np.concatenate([pose[:3], pose[4:7], pose[3:4], q])
    if qd is None:
        return qp, None, None
    vl = R.T @ twist[:3]
    vp = np.concatenate([vl, twist[3:], qd])
    if acc is None:
        return qp, vp, None
    al = R.T @ acc[:3] - np.cross(twist[3:], vl)
    return qp, vp, np.concatenate([al, acc[3:], qdd])


def from_pin_acc(pose, twist, a_pin):
    """zerog's (base_acc, q̈) from Pinocchio's acceleration (body axes)."""
    R = rotation(pose)
    vl = R.T @ twist[:3]
    aw = R @ (a_pin[:3] + np.cross(twist[3:], vl))
    return np.concatenate([aw, a_pin[3:6]]), a_pin[6:]


def force_to_zerog(pose, tau_pin):
    """(F world, N_o body, τ) from Pinocchio's (F body, N_o body, τ)."""
    R = rotation(pose)
    return np.concatenate([R @ tau_pin[:3], tau_pin[3:]])


def state_derivative(model, data, x, u, n):
    """d/dt of zerog's state x = (p, quat w-first, q, v_o world, ω body, q̇) under u = (F world, N_o body, τ),
    with Pinocchio's ABA."""
    pose, q, tw, qd = x[:7], x[7:7 + n], x[7 + n:13 + n], x[13 + n:]
    qp, vp, _ = to_pin(pose, tw, q, qd)
    R = rotation(pose)
    up = np.concatenate([R.T @ u[:3], u[3:]])
    a = pin.aba(model, data, qp, vp, up)
    acc, qdd = from_pin_acc(pose, tw, a)
    w, qx, qy, qz = pose[3:7]
    o = tw[3:]
    dquat = 0.5 * np.array([-qx * o[0] - qy * o[1] - qz * o[2], w * o[0] + qy * o[2] - qz * o[1],
                            w * o[1] + qz * o[0] - qx * o[2], w * o[2] + qx * o[1] - qy * o[0]])
    return np.concatenate([tw[:3], dquat, qd, acc, qdd])


def rk4(model, x0, U, dt, n):
    """Classical RK4 with U[i] held over step i and the quaternion renormalised after each step."""
    data = model.createData()
    X = np.empty((U.shape[0] + 1, x0.size))
    X[0] = x0
    for i in range(U.shape[0]):
        x = X[i]
        k1 = state_derivative(model, data, x, U[i], n)
        k2 = state_derivative(model, data, x + 0.5 * dt * k1, U[i], n)
        k3 = state_derivative(model, data, x + 0.5 * dt * k2, U[i], n)
        k4 = state_derivative(model, data, x + dt * k3, U[i], n)
        xn = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        xn[3:7] /= np.linalg.norm(xn[3:7])
        X[i + 1] = xn
    return X
