"""MuJoCo as the independent multibody engine (the role ADAMS plays in the paper).

The model is built from the same :class:`~zerog.Arm` and field with MuJoCo's
``MjSpec`` API — not from an XML template — so that nothing of zerog's
dynamics is reused:

- one body per link, its frame the link's D-H frame at q = 0; a hinge (or
  slide) joint along the D-H joint axis, expressed in the child body's frame
  (standard D-H: the parent's z through the parent's origin; modified D-H:
  the body's own z through its origin);
- each body's mass, centre of mass and full inertia tensor as given (MuJoCo
  requires a positive-definite inertia: a point mass gets 1e-12·𝟙 kg·m², a
  massless link 1e-12 kg — see :data:`POINT_INERTIA`);
- for an offload field, one extra body per suspended link, welded to it at the
  suspension point, carrying the device's added mass M_k (comoving model), and
  the unloading force (1 + δ)(m_k + M_k)·g applied there through
  ``xfrc_applied`` (at that body's centre of mass, so with no moment); where
  MuJoCo holds a stand-in mass instead of a zero m_k or M_k (1e-12 kg, below),
  the force carries the stand-in too, so that its weight is not left over as
  a load the model does not have (about 1e-12 kg · g · reach ≈ 1e-11 N·m, all
  there was of MuJoCo's torque on a hold offloaded exactly);
- the field's numbers (δ, g, M_k, the suspended links and their points) are
  read from the field's own attributes and the force is written out here
  (:func:`unloading_forces`), not taken from :func:`zerog.fields.loads`, which
  the model uses: an error there shows up as a cross-check failure;
- gravity in ``opt.gravity``; no geoms, so no contacts; no joint damping,
  armature or friction.

Torques come from ``mj_inverse``: MuJoCo's ``qfrc_inverse`` is the total
generalised force needed, of which the joints supply all but the part the
unloading forces supply (``mj_applyFT``). Motion comes from ``mj_step`` with
the RK4 integrator under given joint torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..errors import CrosscheckError
from ..fields import Field, Offload, Orbit, loads

__all__ = ["MujocoArm", "add_arm", "build", "inverse", "forward", "unloading_forces", "POINT_INERTIA", "CrosscheckError"]

#: Smallest principal moment (kg·m²) and mass (kg) given to bodies MuJoCo would
#: otherwise refuse (point masses, massless links). Their effect on the joint
#: torques is of order 1e-12 × the joint acceleration.
POINT_INERTIA = 1e-12


@dataclass(frozen=True, eq=False)
class MujocoArm:
    """A compiled MuJoCo model of an arm in a field, with what is needed to apply the field."""

    model: object  # mujoco.MjModel
    spec: object  # mujoco.MjSpec
    arm: Arm
    lift_bodies: tuple[int, ...]  # body ids carrying an unloading force
    lift_forces: tuple[float, ...]  # N, upward


def _quat(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _dh_matrix(convention: str, a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    if convention == "standard":
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])


def _inertia_for_mujoco(I: np.ndarray, what: str, hint: str = "") -> list[float]:
    I = 0.5 * (I + I.T)
    ev = np.linalg.eigvalsh(I)
    if np.all(ev <= 0.0):
        I = I + POINT_INERTIA * np.eye(3)
    elif ev[0] <= POINT_INERTIA:
        raise CrosscheckError(
            f"{what}: inertia {np.round(I, 12).tolist()} is singular but not zero; MuJoCo needs a positive-definite "
            f"inertia (give every principal moment a value > 0{hint})"
        )
    ev = np.linalg.eigvalsh(I)
    for k in range(3):
        if ev[k] > ev.sum() - ev[k] + 1e-12 * ev.max():
            raise CrosscheckError(
                f"{what}: its inertia breaks the triangle inequality (principal moments {ev.round(9).tolist()} kg·m²), "
                f"which MuJoCo refuses; cross-check a physically consistent variant of the arm{hint}"
            )
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def add_arm(spec, arm: Arm, *, joint_damping: bool = False, parent=None) -> list:
    """Add the arm's bodies and joints to ``spec`` under a fixed ``base`` body; return the link bodies.

    ``joint_damping`` turns each link's viscous friction into MuJoCo joint damping. ``parent``: the body the
    arm's ``base`` body (at ``arm.base`` in it) hangs from; the world body if None.
    """
    import mujoco

    base = np.array(arm.base)
    parent = (spec.worldbody if parent is None else parent).add_body(name="base", pos=base[:3, 3],
                                                                     quat=_quat(base[:3, :3]))
    bodies = []
    for k, lk in enumerate(arm.links):
        A0 = _dh_matrix(arm.convention, lk.a, lk.alpha, lk.d, lk.theta)
        body = parent.add_body(name=f"link{k + 1}", pos=A0[:3, 3], quat=_quat(A0[:3, :3]))
        body.explicitinertial = True
        body.mass = lk.mass if lk.mass > 0 else POINT_INERTIA
        body.ipos = list(lk.com)
        # a catalogue-specific hint only for the catalogue's own arm
        hint = "; for the PUMA 560: zerog.puma560(as_published=False)" if arm.name == "puma560" else ""
        body.fullinertia = _inertia_for_mujoco(np.array(lk.inertia), f"link {k + 1} ({lk.name!r})", hint)
        if arm.convention == "standard":  # parent z through the parent's origin, in this body's frame
            Rt = A0[:3, :3].T
            axis, pos = Rt @ np.array([0.0, 0.0, 1.0]), -Rt @ A0[:3, 3]
        else:
            axis, pos = np.array([0.0, 0.0, 1.0]), np.zeros(3)
        jtype = mujoco.mjtJoint.mjJNT_HINGE if lk.revolute else mujoco.mjtJoint.mjJNT_SLIDE
        body.add_joint(name=f"q{k + 1}", type=jtype, axis=axis, pos=pos,
                       damping=float(lk.viscous) if joint_damping else 0.0)
        bodies.append(body)
        parent = body
    return bodies


def unloading_forces(arm: Arm, field: Field) -> list[tuple[int, tuple[float, float, float], float, float]]:
    """Each suspended link's unloading device, from the field's own parameters.

    Returns one ``(k, point, M_k, F_k)`` per suspended link k (0-based): the
    suspension point in link frame k (m; the link's centre of mass unless the
    field gives one), the device's added mass M_k (kg) and the cable's upward
    force F_k = (1 + δ_k)·(m_k + M_k)·g (N), m_k the link's own mass, δ_k the
    field's δ (one for every link, or the link's own where the field gives one
    per link). Written out from the paper's definition of the compound field, independently of
    :func:`zerog.fields.loads`. Empty for :class:`~zerog.Orbit` and
    :class:`~zerog.Ground`.
    """
    if not isinstance(field, Offload):
        return []
    g = field.g
    suspended = range(arm.n) if field.suspended is None else field.suspended
    out = []
    for k in sorted(suspended):
        delta = _delta(field, k)
        m_k = arm.links[k].mass
        M_k = field.added_mass[k]
        given = None if field.points is None else field.points[k]
        point = tuple(float(c) for c in (arm.links[k].com if given is None else given))
        out.append((k, point, float(M_k), (1.0 + delta) * (m_k + M_k) * g))
    return out


def _delta(field: Offload, k: int) -> float:
    """The field's δ of link k (0-based): one for every link, or the link's own (a rig's beams set one by one)."""
    return field.unloading_error[k] if isinstance(field.unloading_error, tuple) else field.unloading_error


def build(arm: Arm, field: Field, *, timestep: float = 1e-3) -> MujocoArm:
    """Build and compile the MuJoCo model of ``arm`` in ``field`` with ``MjSpec``.

    Raises
    ------
    CrosscheckError
        For an inertia MuJoCo refuses, the 'vertical' added-mass model or a
        balance beam's reflected mass (a vertical-only inertia has no rigid-body
        equivalent in MuJoCo; the rig model cross-checks it).
    """
    import mujoco

    # Only to validate the field against the arm (same messages as the model); none of its numbers is used here.
    loads(arm, field)
    devices = unloading_forces(arm, field)
    if isinstance(field, Offload) and ((field.added_mass_model == "vertical" and any(M > 0 for _, _, M, _ in devices))
                                       or any(R > 0 for R in (field.reflected_mass or ()))):
        raise CrosscheckError(
            "the MuJoCo cross-check supports added masses that move with their link ('comoving') only; a vertical-only "
            "inertia (the 'vertical' model, or a balance beam's reflected mass in a rig's field) has no rigid-body "
            "equivalent: it is cross-checked with the rig (zerog.crosscheck.mujoco_rig)"
        )
    spec = mujoco.MjSpec()
    spec.modelname = arm.name or "arm"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    g = 0.0 if isinstance(field, Orbit) else field.g
    spec.option.gravity = [0.0, 0.0, -g]

    bodies = add_arm(spec, arm)
    device_bodies = []
    for k, point, M, F in devices:
        dev = bodies[k].add_body(name=f"device{k + 1}", pos=list(point))
        dev.explicitinertial = True
        dev.mass = M if M > 0 else POINT_INERTIA
        dev.ipos = [0.0, 0.0, 0.0]
        dev.fullinertia = [POINT_INERTIA] * 3 + [0.0] * 3
        if dev.mass != M or bodies[k].mass != arm.links[k].mass:  # a stand-in mass hangs on the cable: it carries it
            F = (1.0 + _delta(field, k)) * (bodies[k].mass + dev.mass) * field.g
        device_bodies.append((f"device{k + 1}", F))
    model = spec.compile()
    ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name, _ in device_bodies)
    return MujocoArm(model, spec, arm, ids, tuple(f for _, f in device_bodies))


def _apply_lifts(mj: MujocoArm, data) -> None:
    data.xfrc_applied[:] = 0.0
    for b, F in zip(mj.lift_bodies, mj.lift_forces):
        data.xfrc_applied[b, 2] = F


def inverse(mj: MujocoArm, q, qd, qdd) -> np.ndarray:
    """Joint torques (..., n) by ``mj_inverse``, one sample at a time (MuJoCo's own loop)."""
    import mujoco

    m = mj.model
    d = mujoco.MjData(m)
    q, qd, qdd = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (q, qd, qdd)))
    batch = q.shape[:-1]
    Q, QD, QDD = (x.reshape(-1, m.nv) for x in (q, qd, qdd))
    out = np.empty_like(Q)
    lift_q = np.zeros(m.nv)
    for i in range(Q.shape[0]):
        d.qpos[:] = Q[i]
        d.qvel[:] = QD[i]
        d.qacc[:] = QDD[i]
        mujoco.mj_inverse(m, d)
        tau = d.qfrc_inverse.copy()
        if mj.lift_bodies:
            lift_q[:] = 0.0
            for b, F in zip(mj.lift_bodies, mj.lift_forces):
                mujoco.mj_applyFT(m, d, np.array([0.0, 0.0, F]), np.zeros(3), d.xipos[b].copy(), b, lift_q)
            tau -= lift_q
        out[i] = tau
    return out.reshape(batch + (m.nv,))


def forward(mj: MujocoArm, q0, qd0, tau_at, t_end: float, *, timestep: float | None = None):
    """Integrate with ``mj_step`` (RK4) under joint torques given as a function of time.

    ``tau_at(times) -> (K, n)`` (or ``(n,)`` for a constant torque) is called **once**, with every
    time a Runge–Kutta stage will ask for: the step's start, its middle and its end, ``k·h/2`` for
    k = 0 … 2·steps (s from the start). MuJoCo's control callback, which runs inside each stage's
    ``mj_forward`` with the stage's time, then only copies that stage's row into ``qfrc_applied``:
    the torque varies within a step as before, and no model is evaluated inside MuJoCo's loop.
    Returns (t, q, qd) with shapes (K,), (K, n), (K, n).
    """
    import mujoco

    m = mj.model
    if timestep is not None:
        m.opt.timestep = timestep
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.qvel[:] = qd0
    _apply_lifts(mj, d)
    steps = int(round(t_end / m.opt.timestep))
    half = 0.5 * m.opt.timestep
    stage_t = np.arange(2 * steps + 1) * half
    table = np.ascontiguousarray(np.broadcast_to(np.asarray(tau_at(stage_t), dtype=float), (stage_t.size, m.nv)))
    last = stage_t.size - 1

    def control(model, data):
        data.qfrc_applied[:] = table[min(int(data.time / half + 0.5), last)]

    ts = np.empty(steps + 1)
    qs = np.empty((steps + 1, m.nv))
    vs = np.empty((steps + 1, m.nv))
    ts[0], qs[0], vs[0] = 0.0, d.qpos, d.qvel
    mujoco.set_mjcb_control(control)
    try:
        for i in range(steps):
            mujoco.mj_step(m, d)
            ts[i + 1], qs[i + 1], vs[i + 1] = d.time, d.qpos, d.qvel
    finally:
        mujoco.set_mjcb_control(None)
    return ts, qs, vs
