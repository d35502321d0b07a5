"""MuJoCo model of an arm on a free-floating spacecraft (a free joint at the root), built with ``MjSpec``.

The spacecraft is one body under the world with a ``free`` joint at its frame's origin; its mass, centre
of mass and full inertia tensor are the :class:`~zerog.spacecraft.Spacecraft`'s. The arm's bodies hang from
it as in :func:`zerog.crosscheck.mujoco.add_arm`, with the arm's frame 0 at the spacecraft's ``mount``.
Zero gravity, no geoms (no contacts), RK4 integrator.

MuJoCo's free-joint coordinates are zerog's floating-base conventions (:mod:`zerog.spacecraft`):
``qpos = (x, y, z, qw, qx, qy, qz, q…)`` (scalar-first quaternion, body → world),
``qvel = (v_o world, ω body, q̇…)``, ``qacc`` their derivatives, and ``qfrc`` = (F world, N_o body, τ…).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..arm import Arm
from .mujoco import _inertia_for_mujoco, add_arm

__all__ = ["build_floating", "floating_inverse", "floating_mass_matrix", "floating_forward"]


def build_floating(arm: Arm, sc, *, timestep: float = 1e-3):
    """The compiled ``mujoco.MjModel`` of ``arm`` on the spacecraft ``sc``."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = (arm.name or "arm") + "-floating"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, 0.0]
    body = spec.worldbody.add_body(name="spacecraft")
    body.add_freejoint(name="base")
    body.explicitinertial = True
    body.mass = sc.mass
    body.ipos = list(sc.com)
    body.fullinertia = _inertia_for_mujoco(np.array(sc.inertia), "spacecraft")
    add_arm(spec, replace(arm, base=sc.mount), parent=body)
    return spec.compile()


def floating_inverse(model, qpos, qvel, qacc) -> np.ndarray:
    """``qfrc_inverse`` (K, 6 + n) of ``mj_inverse`` at each row of (qpos (K, 7+n), qvel, qacc (K, 6+n))."""
    import mujoco

    d = mujoco.MjData(model)
    qpos, qvel, qacc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (qpos, qvel, qacc))
    out = np.empty(qvel.shape)
    for i in range(qpos.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
        mujoco.mj_inverse(model, d)
        out[i] = d.qfrc_inverse
    return out


def floating_mass_matrix(model, qpos) -> np.ndarray:
    """The dense joint-space inertia (K, nv, nv) of ``mj_fullM`` at each row of qpos."""
    import mujoco

    d = mujoco.MjData(model)
    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    out = np.empty((qpos.shape[0], model.nv, model.nv))
    for i in range(qpos.shape[0]):
        d.qpos[:] = qpos[i]
        mujoco.mj_forward(model, d)
        mujoco.mj_fullM(model, d, out[i])
    return out


def floating_forward(model, qpos0, qvel0, qfrc) -> tuple[np.ndarray, np.ndarray]:
    """``mj_step`` (the model's integrator) under a generalized force qfrc (K, nv) held over each step.

    Returns qpos (K+1, nq) and qvel (K+1, nv)."""
    import mujoco

    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    K = qfrc.shape[0]
    qs = np.empty((K + 1, model.nq))
    vs = np.empty((K + 1, model.nv))
    qs[0], vs[0] = d.qpos, d.qvel
    for i in range(K):
        d.qfrc_applied[:] = qfrc[i]
        mujoco.mj_step(model, d)
        qs[i + 1], vs[i + 1] = d.qpos, d.qvel
    return qs, vs


