"""The suspension rig in MuJoCo: the independent check of :func:`zerog.rig.simulate_rig`.

One ``MjSpec`` holds the arm and the whole rig of :mod:`zerog.rig`, and MuJoCo
integrates it; none of zerog's rig dynamics (cable tension, L̈, the coupled
q̈ solve, servo integration) is used. What the two runs share is the
*experiment*, not the physics: the joint controller of ``simulate_rig``
(τ = M_c(q)·(q̈_ref + Kd·ė + Kp·e) + h_c(q, q̇), the ideal-rig model, one
Newton–Euler pass with q̈ = v, since RNEA is linear in q̈), the servo command
law (ψ_cmd = q1 + ψ0; r_cmd = p_xy·e(ψ_cmd), here from MuJoCo's own site
positions of the points) and the start set-up (track offsets y_k from the start
posture). Both are evaluated from MuJoCo's state at every RK4 stage, by a
control callback: by default one compiled function MuJoCo calls itself
(:mod:`zerog.crosscheck._mujoco_rig_native`, installed as ``mjcb_control``; no
Python at any stage), else a Python callback (``mujoco.set_mjcb_control``)
calling the same numba kernels, or plain NumPy; all three give the same run to
rounding (tests/test_mujoco_rig_fast.py, tests/test_mujoco_figures_kept.py).

The model
---------
- Arm: bodies and joints as :func:`zerog.crosscheck.mujoco.build` makes them,
  gravity (0, 0, −g), viscous joint friction as MuJoCo joint damping. A hook
  (``Suspension.hook_mass``) is a point mass welded at its suspension point.
- Boom: a body on the world on joint 1's axis at the base's height (the base
  may stand anywhere and be turned about the vertical: :class:`zerog.rig.geometry.RigGeometry`),
  hinge about world z (gravity does nothing to it), inertia :data:`BOOM_INERTIA`;
  each carriage a body on the boom at (0, y_k, H), a slide along the boom's x,
  mass :data:`CARRIAGE_MASS`.
- Servos: a position actuator on each of those joints with kp = I·ω²,
  kv = 2·I·ζ·ω, I the joint's diagonal of MuJoCo's mass matrix at the start, so
  that ẍ = ω²·(x_cmd − x) − 2ζω·ẋ + (cable load + boom/carriage coupling)/I.
  zerog's servo has no load term (it is "stiff enough to reject the cable
  loads"); to represent that, every servo joint carries the reflected inertia
  of its drive as armature, ``drive_inertia`` (default :data:`DRIVE_INERTIA`
  = 10⁶ kg·m² or kg), and the load term falls as 1/I. Measured on the lagging
  run below: the cable-angle, boom and carriage differences drop exactly 10×
  per 10× drive inertia (10⁴ → 10⁵ → 10⁶ → 10⁷: Δangle 9.0e-8, 9.0e-9,
  9.0e-10, 9.0e-11 rad). ``Servo.a_max`` is the actuator's force range ±I·a_max,
  which is zerog's clip exactly. A servo with a speed limit ``Servo.v_max``
  (zerog's 1 ms relaxation, a state-dependent clip no MuJoCo actuator gain/bias
  expresses) is instead a motor on the same drive, commanded at every RK4 stage
  with I·ẍ of the servo law written out here (second-order loop, ±a_max clip,
  speed clip) from MuJoCo's own state; the remaining difference is again the
  load term /I. ``Rig(ideal=True)`` is refused (carriages moving with the
  points cannot be a servo: use a fast real one).
- Measurement: continuous, the command law on MuJoCo's own site positions at
  every stage; sampled (``Measurement.rate_hz``), the run steps to land exactly
  on every sample instant t_i and every measurement instant t_i − latency,
  reads MuJoCo's joint angles there, adds the same noise draws as zerog
  (:func:`zerog.rig.sim.measurement_schedule`), computes the command with
  MuJoCo's kinematics of the points (a scratch state) and holds it until t_(i+1).
- Joint friction: viscous as joint damping; Coulomb as zerog's smoothed law
  −τc·tanh(q̇/ε) (ε = ``zerog.arm.COULOMB_SMOOTHING``), written out and
  applied at every stage (MuJoCo's own frictionloss is a different law).
- Cable k: a spatial tendon from a site at the point to a site at the
  carriage; its pay-out is the change of |c − p| alone (zerog's assumption:
  reeving such that carriage travel does not reel cable, as on a gantry crane).
  - :class:`~zerog.rig.ConstantForce`: a tendon motor pulling with T (no
    constraint, exact).
  - :class:`~zerog.rig.BalanceBeam`, ``beam="drum"`` (default): cable and
    counterweight on sectors of radius a and b about the pivot, so the
    counterweight (a body on a vertical slide, gravity acting) rises by b·φ; φ
    is a fixed tendon (slide/b), the cable an equality L − L_start = a·φ, and
    the beam's own inertia J is armature J/b² on the slide. This is exactly
    zerog's T = T_s + M_r·L̈ at every beam angle.
  - ``beam="lever"``: a straight steelyard, the beam a body on a hinge with the
    counterweight rigid at −b and the cable hanging from +a; both forces stay
    vertical, so L − L_start = a·sin φ (to third order; error a·φ⁵/120) and the
    static tension is still T_s, but the reflected inertia is
    M_r/cos²φ: T = T_s + M_r·[s̈/(1 − (s/a)²) + s·ṡ²/(a²·(1 − (s/a)²)²)],
    s = L − L_start. zerog's model is its small-angle limit (a finding: 6.6e-5 N
    and 6.7e-4 of peak τ after 3 s of the paper's motion, φ ≈ 0.045 rad).
- A beam cable held hard: MuJoCo's equality constraints are soft (a spring of
  time constant ≥ 2·dt in series, impedance d < 1), and its constraint
  acceleration is J·q̈ without J̇·q̇ (here the cable's |ḋ⊥|²/L and the points'
  centripetal accelerations). Both made the cable a spring: errors of 1e-5 to
  5e-4 of a joint's peak torque that did not move with the step (measured
  before this change: 3.2e-6 on the shipped paper-rig, 4.5e-5 on a fast
  rig, 6e-4 on a 4-joint arm). At every RK4 stage the run therefore sets the
  rows' reference acceleration (``efc_aref``, after MuJoCo computed it and
  before it solves) to a_ref = a* + R·A⁻¹(a* − a₀), with a* = MuJoCo's own
  a_ref less the row's J̇·q̇ (from ``mj_jacSite``/``mj_jacDot``), A = J·M⁻¹·Jᵀ
  (``mj_solveM``) and a₀ = J·q̈_smooth (``mj_fwdActuation`` and
  ``mj_fwdAcceleration`` on MuJoCo's own forces): MuJoCo's soft solution
  (A + R)·f = a_ref − a₀ is then the hard one, A·f = a* − a₀. The violation
  left is RK4's (≤ 1e-13 m), held by MuJoCo's own Baumgarte terms with
  :data:`CABLE_SOLREF` = (20 ms, 1) and :data:`CABLE_SOLIMP` (d = 0.9999).
  ``run_rig(hard=False)`` keeps MuJoCo's soft cable (with the start preload of
  the earlier model: r = −(R·f + B·v)/(K·I), three fixed-point passes).
- Breakpoints of the motion: a step never straddles an instant where q̈_ref
  jumps (a trapezoid's blend ends, :func:`zerog.rig.sim.motion_breakpoints`);
  the run stops there as at a sample instant, and each step's reference comes
  from inside its segment (:func:`zerog.rig.sim.piece_reference`), as in
  ``simulate_rig``. Without that, RK4 across a jump of q̈_ref is first order:
  4.2e-3 of peak on a user's 4-joint arm on a trapezoid.
- Integration: RK4 (``opt.integrator``) at ``timestep`` (default 0.5 ms,
  shortened to land on each output time, sample and measurement instant and
  breakpoint); no geoms, so no contacts.

Agreement and its tolerance
---------------------------
Reference: ``simulate_rig(rtol=1e-12, atol=1e-12)``; its default (1e-10)
differs from it by ≤ 8.9e-9 of peak on the shipped paper-rig and by ≤ 7.6e-7
on a family of fast 2 s rigs (the largest at a servo speed-limit kink).
Measured with MuJoCo 4.2 (0.5 ms RK4, drive inertia 1e6), relative to each
joint's own peak:

- the shipped paper-rig (20 s, 2001 samples; sampled, noisy, speed-limited):
  see :data:`TOLERANCE_BASIS`;
- a seeded family of 20 rigs (``tests/test_rig_family.py``: δ ±3 %, hooks,
  reflected masses 0.3–2·m, constant-force and beam unloaders, 0.5–5 Hz
  servos that saturate in acceleration and speed, continuous or 20–100 Hz
  measurement with latency and noise, 0.6 s fast motions): see
  :data:`TOLERANCE_BASIS`;
- a user's 4- and 5-joint arm on the paper-rig's servos with trapezoidal,
  quintic and minimum-jerk motions: passes (judged by :func:`torque_scale`).

What remains, each measured by changing one setting: the servo drives'
finite inertia (a cable load moves a servo by load/I; 100× the inertia takes
τ1 of the lagging rig from 1.8e-7 to 2e-9 of peak, but at 1e8 the Newton
solver's tension is noisy at 1e-7 N on an arm at rest, so 1e6 stays); RK4 at
a servo's speed-limit or acceleration kink (first order there: 1.2e-6 at a
1 ms step, 6.9e-7 at 0.5 ms on the worst rig of the first family drawn).

*Lagging rig* (``Rig.paper`` with 1 Hz, ζ = 0.7 servos, 3 s of the paper's
motion), *straight lever* (``beam="lever"``, the reflected inertia M_r/cos²φ:
6.6e-5 N and 6.7e-4 of peak τ after 3 s) and *near-ideal rig*: see
``tests/test_mujoco_rig.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import COULOMB_SMOOTHING, Arm
from ..dynamics.rnea import pack, rnea_batch_kernel
from ..errors import NativeCallbackRefused
from ..fields import loads
from ..kinematics import as_joint_array
from ..rig.geometry import RigGeometry
from ..rig.parts import BalanceBeam, ConstantForce, Rig
from ..rig.sim import PIECE_MARGIN, SPEED_LIMIT_TAU, measurement_schedule, motion_breakpoints
from .mujoco import POINT_INERTIA, CrosscheckError, add_arm
from .rig_tolerance import TOLERANCE_BASIS, TOLERANCES, torque_scale  # the check's stated agreement (re-exported)
from . import _mujoco_rig_kernels as kern

__all__ = ["MujocoRig", "build_rig", "run_rig", "check_rig", "torque_scale", "TOLERANCES", "TOLERANCE_BASIS", "DRIVE_INERTIA", "BOOM_INERTIA", "CARRIAGE_MASS",
           "CABLE_SOLREF", "CABLE_SOLIMP"]

#: Reflected inertia of each servo drive (kg·m² on the boom hinge, kg on a carriage slide), as joint armature.
DRIVE_INERTIA = 1.0e6
#: The boom's own inertia about its vertical axis, kg·m².
BOOM_INERTIA = 10.0
#: Each carriage's own mass, kg.
CARRIAGE_MASS = 1.0
#: MuJoCo constraint parameters of a balance-beam cable (time constant s, damping ratio): held hard (run_rig), only
#: the stabilisation of RK4's drift (≤ 1e-13 m) acts through them; with hard=False they are the cable's softness.
CABLE_SOLREF = (0.02, 1.0)
#: Impedance of the cable equality: d = 0.9999 flat, the stiffest MuJoCo allows (its default is 0.9–0.95).
CABLE_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass(frozen=True, eq=False)
class MujocoRig:
    """A compiled MuJoCo model of an arm on its rig, with the indices and start state a run needs."""

    model: object  # mujoco.MjModel
    spec: object  # mujoco.MjSpec
    arm: Arm
    rig: Rig
    g: float
    geometry: RigGeometry  # zerog's servo-command law and carriage tracks (the same as simulate_rig's)
    control_loads: object  # zerog.dynamics.rnea.Packed: the joint controller's model, the rig's ideal field
    q0: np.ndarray  # (n,) start posture the rig was set up for
    arm_qpos: np.ndarray  # (n,) qpos addresses of the arm's joints
    arm_dof: np.ndarray  # (n,) dof addresses
    boom_qpos: int
    boom_dof: int
    carriage_qpos: np.ndarray  # (m,)
    carriage_dof: np.ndarray
    boom_actuator: int
    carriage_actuators: np.ndarray  # (m,)
    cable_tendons: np.ndarray  # (m,) spatial tendon ids, point → carriage
    point_sites: np.ndarray  # (m,)
    carriage_sites: np.ndarray  # (m,)
    cable_actuators: np.ndarray  # (m,) tendon actuator id of a ConstantForce, −1 for a beam
    constant_tension: np.ndarray  # (m,) N of a ConstantForce, nan for a beam
    beam_equalities: np.ndarray  # (m,) equality id of a BalanceBeam, −1 otherwise
    beam_dof: np.ndarray  # (m,) dof of the beam (lever hinge or counterweight slide), −1 for none
    beam_tendons: np.ndarray  # (m,) fixed tendon measuring the beam angle φ, −1 for none
    beam_coef: np.ndarray  # (m,) dφ/d(beam dof): 1 (lever hinge) or 1/b (drum: counterweight slide)
    cable_arms: np.ndarray  # (m,) a of a BalanceBeam, nan otherwise
    cable_zero: np.ndarray  # (m,) the cable equality's offset that makes it exact at the start length
    beam: str  # 'drum' or 'lever'
    servo_inertia: np.ndarray  # (1 + m,) mass-matrix diagonal the servo gains were set with (boom, carriages)
    lateral: np.ndarray  # (m,) carriage track offsets, m


def check_rig(arm: Arm, rig: Rig) -> None:
    """Raise CrosscheckError (or RigError) unless the MuJoCo rig can model ``arm`` on ``rig`` identically.

    Refused: ``Rig(ideal=True)`` (carriages moving with the points are no servo). Everything else of a
    realistic rig is modelled: sampled measurement with latency and noise, servo speed and acceleration
    limits, viscous and Coulomb joint friction, a base moved and turned about the vertical (see the module
    docstring for how, and what remains different).
    """
    rig.check(arm)
    if rig.ideal:
        raise CrosscheckError("Rig(ideal=True) moves the carriages with the points, which no servo in MuJoCo can do; "
                              "cross-check a fast real servo instead (e.g. Servo(bandwidth_hz=20))")


def build_rig(arm: Arm, rig: Rig, *, g: float, q0, timestep: float = 5e-4,
              drive_inertia: float = DRIVE_INERTIA, beam: str = "drum", solref=CABLE_SOLREF,
              solimp=CABLE_SOLIMP) -> MujocoRig:
    """Build and compile the arm on ``rig`` in MuJoCo with ``MjSpec``, set up for the start posture ``q0``.

    ``q0`` fixes what zerog fixes at the start of a run: each carriage track's
    lateral offset (unless the suspension gives one) and each balance beam's
    zero (beam level at the start cable length).

    Parameters
    ----------
    g : gravity, m/s² (no default: the scenario field's g)
    q0 : (n,) start posture, rad/m
    timestep : the RK4 step, s (a run may shorten it to land on its output times)
    drive_inertia : armature of each servo axis (kg·m² boom, kg carriage); see the module docstring
    solref, solimp : MuJoCo soft-constraint parameters of the balance-beam cables
    """
    import mujoco

    check_rig(arm, rig)
    if beam not in ("drum", "lever"):
        raise CrosscheckError(f"beam = {beam!r}; expected 'drum' (zerog's balance beam) or 'lever' (a straight steelyard)")
    if not (isinstance(g, (int, float)) and math.isfinite(g) and g > 0):
        raise CrosscheckError(f"g = {g!r}; expected a finite number > 0 in m/s² (the rig carries weight)")
    g = float(g)
    q0 = as_joint_array(arm, q0, "q0").astype(float)
    geo = RigGeometry(arm, rig, q0)
    psi0, r0 = geo.commands(q0)
    lateral = geo.lateral
    H = rig.boom_height
    m_c = len(rig.suspensions)

    spec = mujoco.MjSpec()
    spec.modelname = f"{arm.name or 'arm'}-rig"
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -g]
    spec.option.tolerance = 1e-14
    links = add_arm(spec, arm, joint_damping=True)

    # suspension points (and hooks: comoving point masses welded at the point)
    for i, (s, p) in enumerate(zip(rig.suspensions, geo.points)):
        holder = links[s.link]
        if s.hook_mass > 0:
            hook = holder.add_body(name=f"hook{i}", pos=p)
            hook.explicitinertial = True
            hook.mass = s.hook_mass
            hook.ipos = [0.0, 0.0, 0.0]
            hook.fullinertia = [POINT_INERTIA] * 3 + [0.0] * 3
            hook.add_site(name=f"point{i}", pos=[0.0, 0.0, 0.0])
        else:
            holder.add_site(name=f"point{i}", pos=p)

    # boom on the world on joint 1's axis at the base's height, turning about z; carriages on it
    boom = spec.worldbody.add_body(name="boom", pos=[float(geo.pivot[0]), float(geo.pivot[1]), geo.top - H])
    boom.explicitinertial = True
    boom.mass = 10.0
    boom.ipos = [0.0, 0.0, 0.0]
    boom.fullinertia = [0.6 * BOOM_INERTIA, 0.6 * BOOM_INERTIA, BOOM_INERTIA, 0.0, 0.0, 0.0]
    boom.add_joint(name="boom", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0], armature=drive_inertia)
    for i in range(m_c):
        car = boom.add_body(name=f"carriage{i}", pos=[0.0, float(lateral[i]), H])
        car.explicitinertial = True
        car.mass = CARRIAGE_MASS
        car.ipos = [0.0, 0.0, 0.0]
        car.fullinertia = [1e-3, 1e-3, 1e-3, 0.0, 0.0, 0.0]
        car.add_joint(name=f"carriage{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0],
                      armature=drive_inertia)
        car.add_site(name=f"pulley{i}", pos=[0.0, 0.0, 0.0])

    # cables and unloaders
    for i, s in enumerate(rig.suspensions):
        ten = spec.add_tendon(name=f"cable{i}")
        ten.wrap_site(f"point{i}")
        ten.wrap_site(f"pulley{i}")
        u = s.unloader
        if isinstance(u, ConstantForce):
            act = spec.add_actuator(name=f"unloader{i}", target=f"cable{i}", trntype=mujoco.mjtTrn.mjTRN_TENDON)
            act.set_to_motor()
        else:
            a, b = u.cable_arm, u.weight_arm
            if beam == "drum":
                # the ideal balance beam: cable and counterweight on sectors of radius a and b about the pivot, so
                # the counterweight moves vertically by b·φ; the beam's own inertia J rides as armature J/b² on it
                cw = spec.worldbody.add_body(name=f"counterweight{i}", pos=[-3.0, 1.0 * i, H])
                cw.add_joint(name=f"beam{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                             armature=u.beam_inertia / b**2)
                coef, poly = 1.0 / b, [0.0, a, 0.0, 0.0, 0.0]  # φ = z/b; L − L_start = a·φ
            else:
                # a straight lever (steelyard): counterweight rigid at −b, cable hanging from +a; both forces stay
                # vertical, so L − L_start = a·sin φ, here to third order (its error a·φ⁵/120)
                bm = spec.worldbody.add_body(name=f"lever{i}", pos=[-3.0, 1.0 * i, H])
                bm.explicitinertial = True
                bm.mass = 1.0  # balanced about the pivot: the mass does nothing
                bm.ipos = [0.0, 0.0, 0.0]
                J = u.beam_inertia if u.beam_inertia > 0 else POINT_INERTIA
                bm.fullinertia = [J, J, J, 0.0, 0.0, 0.0]
                bm.add_joint(name=f"beam{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
                cw = bm.add_body(name=f"counterweight{i}", pos=[-b, 0.0, 0.0])
                coef, poly = 1.0, [0.0, a, 0.0, -a / 6.0, 0.0]
            cw.explicitinertial = True
            cw.mass = u.counterweight
            cw.ipos = [0.0, 0.0, 0.0]
            cw.fullinertia = [POINT_INERTIA] * 3 + [0.0] * 3
            ft = spec.add_tendon(name=f"beamangle{i}")  # the beam angle φ, rad
            ft.wrap_joint(f"beam{i}", coef)
            eq = spec.add_equality(name=f"beam{i}", type=mujoco.mjtEq.mjEQ_TENDON, objtype=mujoco.mjtObj.mjOBJ_TENDON,
                                   name1=f"cable{i}", name2=f"beamangle{i}")
            eq.data[:5] = poly
            eq.solref = list(solref)
            eq.solimp = list(solimp)

    # servo actuators (gains set below from the compiled mass matrix): a position actuator with its force range
    # (MuJoCo's own terms) when the servo has no speed limit, else a motor driven by the servo law (see above)
    for name, servo in zip(["boom"] + [f"carriage{i}" for i in range(m_c)], [rig.rotation] + [rig.linear] * m_c):
        act = spec.add_actuator(name=f"servo_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if math.isfinite(servo.v_max):
            act.set_to_motor()
        else:
            act.set_to_position(kp=1.0, kv=0.0)

    model = spec.compile()
    ids = lambda kind, name: mujoco.mj_name2id(model, kind, name)  # noqa: E731
    J_, A_, T_, S_, E_ = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_TENDON,
                          mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_EQUALITY)
    arm_j = [ids(J_, f"q{k + 1}") for k in range(arm.n)]
    boom_j = ids(J_, "boom")
    car_j = [ids(J_, f"carriage{i}") for i in range(m_c)]
    beam_j = [ids(J_, f"beam{i}") for i in range(m_c)]
    qadr = lambda j: int(model.jnt_qposadr[j]) if j >= 0 else -1  # noqa: E731
    vadr = lambda j: int(model.jnt_dofadr[j]) if j >= 0 else -1  # noqa: E731
    cable_t = np.array([ids(T_, f"cable{i}") for i in range(m_c)])
    cable_act = np.array([ids(A_, f"unloader{i}") for i in range(m_c)])
    eqs = np.array([ids(E_, f"beam{i}") for i in range(m_c)])
    servo_act = [ids(A_, "servo_boom")] + [ids(A_, f"servo_carriage{i}") for i in range(m_c)]

    # start state: zero each beam at the start cable length, gains from the mass matrix there
    d = mujoco.MjData(model)
    d.qpos[[qadr(j) for j in arm_j]] = q0
    d.qpos[qadr(boom_j)] = psi0
    d.qpos[[qadr(j) for j in car_j]] = r0
    mujoco.mj_forward(model, d)
    zero = np.full(m_c, math.nan)
    for i in range(m_c):
        if eqs[i] >= 0:
            zero[i] = model.eq_data[eqs[i], 0] = d.ten_length[cable_t[i]] - model.tendon_length0[cable_t[i]]
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    servo_dof = [vadr(boom_j)] + [vadr(j) for j in car_j]
    inertia = np.array([M[v, v] for v in servo_dof])
    for act, I, servo in zip(servo_act, inertia, [rig.rotation] + [rig.linear] * m_c):
        if math.isfinite(servo.v_max):
            continue  # a motor: the callback applies I·ẍ of the servo law
        w, z = servo.omega, servo.damping
        kp, kv = I * w * w, 2.0 * I * z * w
        model.actuator_gainprm[act, 0] = kp
        model.actuator_biasprm[act, :3] = [0.0, -kp, -kv]
        if math.isfinite(servo.a_max):  # clip(ω²e − 2ζωẋ, ±a_max) is a force limit of ±I·a_max
            model.actuator_forcelimited[act] = 1
            model.actuator_forcerange[act] = [-I * servo.a_max, I * servo.a_max]

    const = np.array([s.unloader.force if isinstance(s.unloader, ConstantForce) else math.nan
                      for s in rig.suspensions])
    arms_a = np.array([s.unloader.cable_arm if isinstance(s.unloader, BalanceBeam) else math.nan
                       for s in rig.suspensions])
    return MujocoRig(
        model=model, spec=spec, arm=arm, rig=rig, g=g, geometry=geo,
        control_loads=pack(arm, loads(arm, rig.field(arm, g))), q0=q0,
        arm_qpos=np.array([qadr(j) for j in arm_j]), arm_dof=np.array([vadr(j) for j in arm_j]),
        boom_qpos=qadr(boom_j), boom_dof=vadr(boom_j),
        carriage_qpos=np.array([qadr(j) for j in car_j]), carriage_dof=np.array([vadr(j) for j in car_j]),
        boom_actuator=servo_act[0], carriage_actuators=np.array(servo_act[1:]),
        cable_tendons=cable_t, point_sites=np.array([ids(S_, f"point{i}") for i in range(m_c)]),
        carriage_sites=np.array([ids(S_, f"pulley{i}") for i in range(m_c)]),
        cable_actuators=cable_act, constant_tension=const, beam_equalities=eqs,
        beam_dof=np.array([vadr(j) for j in beam_j]),
        beam_tendons=np.array([ids(T_, f"beamangle{i}") for i in range(m_c)]),
        beam_coef=np.array([math.nan if not isinstance(s.unloader, BalanceBeam) else
                            (1.0 if beam == "lever" else 1.0 / s.unloader.weight_arm) for s in rig.suspensions]),
        cable_arms=arms_a, cable_zero=zero, beam=beam, servo_inertia=inertia, lateral=lateral,
    )


def _rows(d, eq_ids) -> np.ndarray:
    """The constraint rows of equalities ``eq_ids`` in the current ``d``."""
    import mujoco

    n = d.nefc
    types, ids = d.efc_type[:n], d.efc_id[:n]
    eq = np.flatnonzero(types == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
    rows = np.full(len(eq_ids), -1)
    for k, e in enumerate(eq_ids):
        hit = eq[ids[eq] == e]
        if hit.size:
            rows[k] = hit[0]
    if np.any(rows < 0):
        raise CrosscheckError("a balance-beam cable's equality constraint is missing from MuJoCo's constraint rows")
    return rows


def _dense_rows(model, d, rows) -> np.ndarray:
    """(len(rows), nv) dense rows of MuJoCo's constraint Jacobian efc_J (stored dense or sparse)."""
    import mujoco

    nv = model.nv
    if not mujoco.mj_isSparse(model):
        return np.asarray(d.efc_J).reshape(-1, nv)[rows].copy()
    J = np.zeros((len(rows), nv))
    for k, r in enumerate(rows):
        a, n = d.efc_J_rowadr[r], d.efc_J_rownnz[r]
        J[k, d.efc_J_colind[a:a + n]] = d.efc_J[a:a + n]
    return J


def _piece_references(trajectory, segments):
    """The reference (q, q̇, q̈) at the RK4 stage times ta + k·h/2 (k = 0 … 2·steps) of every segment
    (ta, tb, steps, h), each point as :func:`zerog.rig.sim.piece_reference` gives it for its own segment (the
    profile at the time clamped PIECE_MARGIN inside the segment, carried to it by its Taylor series), in one
    evaluation of the profile; and each segment's first row. Elementwise the same arithmetic as
    piece_reference, so the same numbers."""
    tg = [ta + 0.5 * h * np.arange(2 * steps + 1) for ta, tb, steps, h in segments]
    sizes = np.array([x.size for x in tg], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    tt = np.concatenate(tg) if tg else np.zeros(0)
    ta = np.repeat([s[0] for s in segments], sizes)
    tb = np.repeat([s[1] for s in segments], sizes)
    eps = np.minimum(PIECE_MARGIN, 0.25 * (tb - ta))
    tc = np.clip(tt, ta + eps, tb - eps)
    q, qd, qdd = trajectory(tc)
    dt = (tt - tc)[..., None]
    return (q + dt * (qd + 0.5 * dt * qdd), qd + dt * qdd, np.ascontiguousarray(qdd)), [int(x) for x in start]


def run_rig(arm: Arm, rig: Rig, trajectory, t, *, g: float, kp=400.0, kd=40.0, timestep: float = 5e-4,
            mj: MujocoRig | None = None, hard: bool = True, compiled: bool = True, native: bool = True,
            **build_kw) -> dict:
    """Run ``arm`` on ``rig`` along ``trajectory`` in MuJoCo (RK4), sampled at times ``t``.

    The joint controller (computed torque + PD with the ideal-rig model, gains
    ``kp``, ``kd``) and the servo commands are those of
    :func:`zerog.rig.simulate_rig`, evaluated from MuJoCo's own state at every
    RK4 stage. ``mj``: a model from :func:`build_rig` for this ``trajectory``'s
    start (built here otherwise, with ``build_kw``). ``hard``: hold the beam
    cables as hard constraints (the default; see the module docstring), or
    leave them to MuJoCo's soft solution (False). ``compiled``: the callback's arithmetic in numba
    (:mod:`zerog.crosscheck._mujoco_rig_kernels`: the same operations, one call each for the controller, the
    cables' J̇·q̇ and their hard hold), or all of it in NumPy (False, the reference the tests compare with).
    ``native`` (with ``compiled``): the whole callback as one compiled function MuJoCo calls itself, no Python at
    any stage (:mod:`zerog.crosscheck._mujoco_rig_native`: the same kernels on the same numbers, so the same
    run), where it applies; else, or with False, the Python callback calling those kernels.

    Returns
    -------
    dict of arrays (K samples, n joints, m cables): ``t`` (K,), ``q``, ``qd``,
    ``tau`` (K, n) the controller's joint torques, ``boom``, ``boom_cmd`` (K,)
    rad, ``carriage``, ``carriage_cmd`` (K, m) m, ``tension`` (K, m) N,
    ``cable_angle`` (K, m) rad from vertical (from the site positions),
    ``cable_length``, ``offset`` (K, m) m (horizontal carriage − point),
    ``beam`` (K, m) rad (nan for a constant-force unloader); ``callback`` (str): the control callback that
    ran, ``"compiled"`` (native), ``"python"`` (Python calling the numba kernels) or ``"numpy"``.
    """
    import mujoco

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise CrosscheckError("t: expected at least two strictly increasing output times in s")
    n, m_c = arm.n, len(rig.suspensions)
    q0, qd0, _ = trajectory(t[0])
    q0 = as_joint_array(arm, q0, "q0").astype(float)
    qd0 = np.broadcast_to(np.asarray(qd0, dtype=float), (n,))
    if mj is None:
        mj = build_rig(arm, rig, g=g, q0=q0, timestep=timestep, **build_kw)
    elif build_kw:
        raise CrosscheckError(f"run_rig(mj=...) takes no build options; got {sorted(build_kw)}")
    elif mj.arm is not arm or mj.rig is not rig or mj.g != g or not np.allclose(mj.q0, q0, rtol=0, atol=1e-12):
        raise CrosscheckError("run_rig(mj=...): the model was built for another arm, rig, g or start posture")
    model, geo = mj.model, mj.geometry
    kp = np.broadcast_to(np.asarray(kp, dtype=float), (n,))
    kd = np.broadcast_to(np.asarray(kd, dtype=float), (n,))
    ctrl_loads = mj.control_loads
    psi_offset = geo.psi_offset
    beams = mj.beam_equalities >= 0
    const = ~beams

    d = mujoco.MjData(model)
    d.time = t[0]
    psi0, r0 = geo.commands(q0)
    d.qpos[mj.arm_qpos] = q0
    d.qpos[mj.boom_qpos] = psi0
    d.qpos[mj.carriage_qpos] = r0
    d.qvel[mj.arm_dof] = qd0
    model.eq_data[mj.beam_equalities[beams], 0] = mj.cable_zero[beams]
    mujoco.mj_forward(model, d)
    for i in np.flatnonzero(beams):  # start each beam moving with its cable (a consistent constraint velocity)
        d.qvel[mj.beam_dof[i]] = d.ten_velocity[mj.cable_tendons[i]] / (mj.cable_arms[i] * mj.beam_coef[i])

    grid = {"t0": t[0], "half": 1.0, "ref": trajectory(np.array([t[0]]))}

    def reference(tt):
        # the RK4 stages fall on a half-step grid: the reference there is evaluated once per stepped segment
        x = (tt - grid["t0"]) / grid["half"]
        j = int(round(x))
        if abs(x - j) < 1e-6 and 0 <= j < grid["ref"][0].shape[0]:
            return grid["ref"][0][j], grid["ref"][1][j], grid["ref"][2][j]
        return trajectory(tt)

    servos = [rig.rotation] + [rig.linear] * m_c
    servo_act = np.array([mj.boom_actuator, *mj.carriage_actuators])
    servo_qpos = np.array([mj.boom_qpos, *mj.carriage_qpos])
    servo_dof = np.array([mj.boom_dof, *mj.carriage_dof])
    limited = np.array([math.isfinite(sv.v_max) for sv in servos])
    coulomb = np.array([lk.coulomb for lk in arm.links], dtype=float)
    sampled = rig.measurement.rate_hz is not None
    held: dict = {}
    scratch = mujoco.MjData(model)

    def servo_force(k, x, xd, cmd):
        """The servo law (zerog.rig.Servo, written out): I·clip(clip(ω²(x_cmd − x) − 2ζωẋ, ±a_max),
        (±v_max − ẋ)/τ_v), I the drive's inertia the gains were set with."""
        sv = servos[k]
        w, z = sv.omega, sv.damping
        a = min(max(w * w * (cmd - x) - 2.0 * z * w * xd, -sv.a_max), sv.a_max)
        a = min(max(a, (-sv.v_max - xd) / SPEED_LIMIT_TAU), (sv.v_max - xd) / SPEED_LIMIT_TAU)
        return mj.servo_inertia[k] * a

    def commands_of(q_meas):
        """zerog's command law on a measured posture, with MuJoCo's kinematics of the points (a scratch state)."""
        scratch.qpos[mj.arm_qpos] = q_meas
        mujoco.mj_kinematics(model, scratch)
        psi_cmd = q_meas[0] + psi_offset
        e = np.array([math.cos(psi_cmd), math.sin(psi_cmd)])
        return psi_cmd, (scratch.site_xpos[mj.point_sites, :2] - geo.pivot) @ e

    last: dict = {}
    failures: list = []

    pk = ctrl_loads
    Q, QD, V, TAU = (np.zeros((1, n)) for _ in range(4))
    no_ext = np.zeros((1, n, 3))
    has_coulomb = bool(np.any(coulomb))
    any_const = bool(np.any(const))

    def control_torque(q, qd, v):
        """τ = M_c(q)·v + h_c(q, q̇) of simulate_rig, as one Newton–Euler pass (it is linear in q̈)."""
        Q[0], QD[0], V[0] = q, qd, v
        rnea_batch_kernel(Q, QD, V, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia,
                          pk.vmass, pk.vpoint, pk.lift, pk.lpoint, pk.g, True, no_ext, no_ext, no_ext, False, TAU)
        return TAU[0].copy()

    eq_ids = mj.beam_equalities[beams]
    any_beam = bool(np.any(beams))
    jac = np.zeros((4, 3, model.nv))  # scratch: J and J̇ of the point and carriage sites

    pt_sites = [int(x) for x in mj.point_sites[beams]]
    car_sites = [int(x) for x in mj.carriage_sites[beams]]
    pt_bodies = [int(model.site_bodyid[x]) for x in pt_sites]
    car_bodies = [int(model.site_bodyid[x]) for x in car_sites]
    b_tendons = mj.beam_tendons[beams]
    b_len0 = model.tendon_length0[b_tendons]
    poly = model.eq_data[eq_ids, :5].copy()  # c0..c4 of L − L_0 = poly(θ − θ_0); c0 moves, c2..c4 do not
    nb = len(pt_sites)
    jac = np.zeros((4 * max(nb, 1), 3, model.nv))  # scratch: J and J̇ of the point and carriage sites

    calls = [(mujoco.mj_jacSite, jac[4 * k], None, pt_sites[k], jac[4 * k + 1], pt_sites[k], pt_bodies[k],
              jac[4 * k + 2], car_sites[k], jac[4 * k + 3], car_sites[k], car_bodies[k]) for k in range(nb)]
    pt_arr, car_arr = np.array(pt_sites, dtype=int), np.array(car_sites, dtype=int)
    jac_used = jac[:4 * nb]
    ddpoly_c = np.column_stack([2.0 * poly[:, 2], 6.0 * poly[:, 3], 12.0 * poly[:, 4]]) if nb else np.zeros((0, 3))
    curved = bool(np.any(ddpoly_c))

    if compiled:
        pt_i, car_i = np.array(pt_sites, dtype=np.int64), np.array(car_sites, dtype=np.int64)
        bt_i = np.asarray(b_tendons, dtype=np.int64)
        bias_out = np.empty(nb)
        jac_list = [(js, Jp, sp, Jdp, bp, Jc, sc, Jdc, bc) for js, Jp, _, sp, Jdp, _sp, bp, Jc, sc, Jdc, _sc, bc in calls]
        jacDot = mujoco.mj_jacDot

    def row_bias_fast(data):
        xpos = data.site_xpos
        for js, Jp, sp, Jdp, bp, Jc, sc, Jdc, bc in jac_list:
            js(model, data, Jp, None, sp)
            jacDot(model, data, Jdp, None, xpos[sp], bp)
            js(model, data, Jc, None, sc)
            jacDot(model, data, Jdc, None, xpos[sc], bc)
        kern.row_bias(jac_used, data.qvel, xpos, pt_i, car_i, curved, ddpoly_c, data.ten_length, data.ten_velocity,
                      bt_i, b_len0, bias_out)
        return bias_out

    def row_bias(data):
        """(nb,) J̇·q̇ of each beam's equality row L − L_0 − poly(θ − θ_0), from MuJoCo's site Jacobians and their
        time derivatives (mj_jacDot): u·(J̇_c − J̇_p)·q̇ + |ḋ⊥|²/L − poly''(θ − θ_0)·θ̇² (θ the beam angle, a fixed
        tendon, linear in its joint)."""
        xpos = data.site_xpos
        for js, Jp, _, sp, Jdp, _sp, bp, Jc, sc, Jdc, _sc, bc in calls:
            js(model, data, Jp, None, sp)
            mujoco.mj_jacDot(model, data, Jdp, None, xpos[sp], bp)
            js(model, data, Jc, None, sc)
            mujoco.mj_jacDot(model, data, Jdc, None, xpos[sc], bc)
        v = (jac_used @ data.qvel).reshape(nb, 4, 3)  # (nb, [ṗ, J̇_p·q̇, ċ, J̇_c·q̇], 3)
        dvec = xpos[car_arr] - xpos[pt_arr]
        L = np.sqrt((dvec * dvec).sum(1))
        u = dvec / L[:, None]
        dd = v[:, 2] - v[:, 0]
        Ld = (u * dd).sum(1)
        out = (u * (v[:, 3] - v[:, 1])).sum(1) + ((dd * dd).sum(1) - Ld * Ld) / L
        if curved:
            x = data.ten_length[b_tendons] - b_len0
            out -= (ddpoly_c[:, 0] + x * (ddpoly_c[:, 1] + ddpoly_c[:, 2] * x)) * data.ten_velocity[b_tendons] ** 2
        return out

    eq_type = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    sparse = bool(mujoco.mj_isSparse(model))
    first = np.arange(nb)
    eq_list = [int(e) for e in eq_ids]

    def hold_cables(data):
        """Make MuJoCo's soft cable equalities hard: set their reference accelerations so that the soft solution
        (A + R)·f = a_ref − a_0 is the hard one, A·f = a* − a_0, with a* = MuJoCo's own stabilisation of the
        violation less the row's J̇·q̇ (which MuJoCo's constraint acceleration J·q̈ omits). A = J·M⁻¹·Jᵀ and the
        unconstrained a_0 = J·q̈_smooth come from MuJoCo's own M, J and forces at this stage."""
        # equality rows come first in MuJoCo's constraint list; anything else is looked up
        ids, types = data.efc_id, data.efc_type
        rows = (first if data.nefc >= nb and all(ids[k] == eq_list[k] and types[k] == eq_type for k in range(nb))
                else _rows(data, eq_ids))
        mujoco.mj_fwdActuation(model, data)
        mujoco.mj_fwdAcceleration(model, data)
        J = _dense_rows(model, data, rows) if sparse else data.efc_J[:data.nefc * model.nv].reshape(-1, model.nv)[rows]
        X = np.empty_like(J)
        mujoco.mj_solveM(model, data, X, J)
        aref = data.efc_aref
        if compiled:
            kern.hold_solve(J, X, aref, np.asarray(rows, dtype=np.int64), row_bias_fast(data), data.qacc_smooth,
                            data.efc_R)
            return
        a_star = aref[rows] - row_bias(data)
        r = a_star - J @ data.qacc_smooth
        A = J @ X.T
        if nb == 1:
            f = r / A[0, 0]
        elif nb == 2:  # Cramer's rule: A is 2×2 symmetric positive definite (two cables)
            a00, a01, a11 = A[0, 0], A[0, 1], A[1, 1]
            det = a00 * a11 - a01 * a01
            f = np.array([a11 * r[0] - a01 * r[1], a00 * r[1] - a01 * r[0]]) / det
        else:
            f = np.linalg.solve(A, r)
        aref[rows] = a_star + data.efc_R[rows] * f

    if compiled:
        servo_par = np.array([[sv.omega, sv.damping, sv.v_max, sv.a_max] for sv in servos], dtype=float)
        arm_qpos_i, arm_dof_i = np.asarray(mj.arm_qpos, dtype=np.int64), np.asarray(mj.arm_dof, dtype=np.int64)
        point_sites_i = np.asarray(mj.point_sites, dtype=np.int64)
        sq_i, sd_i, sa_i = (np.asarray(x, dtype=np.int64) for x in (servo_qpos, servo_dof, servo_act))
        kp_c, kd_c = np.ascontiguousarray(kp, dtype=float), np.ascontiguousarray(kd, dtype=float)
        sinert = np.ascontiguousarray(mj.servo_inertia, dtype=float)
        pivot = np.ascontiguousarray(geo.pivot, dtype=float)
        r_zero = np.zeros(m_c)
        cable_act_const = mj.cable_actuators[const]
        tension_const = -mj.constant_tension[const]

    def control_fast(_model, data):
        try:
            qr, qdr, qddr = reference(data.time)
            r_cmd = np.empty(m_c)
            hr = held["r"] if sampled else r_zero
            psi_cmd = kern.control_step(
                data.qpos, data.qvel, arm_qpos_i, arm_dof_i, qr, qdr, qddr, kp_c, kd_c, Q, QD, V, TAU, pk.dh, pk.trig,
                pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia, pk.vmass, pk.vpoint, pk.lift, pk.lpoint,
                pk.g, no_ext, coulomb, has_coulomb, COULOMB_SMOOTHING, sampled, held["psi"] if sampled else 0.0, hr,
                data.site_xpos, point_sites_i, pivot, psi_offset, servo_par, sq_i, sd_i, limited, sa_i, sinert,
                SPEED_LIMIT_TAU, data.ctrl, data.qfrc_applied, r_cmd)
            if any_const:
                data.ctrl[cable_act_const] = tension_const
            if hard and any_beam:
                hold_cables(data)
            last.update(tau=TAU[0].copy(), psi_cmd=psi_cmd, r_cmd=r_cmd)
        except BaseException as exc:  # noqa: BLE001 — re-raised after the step, outside MuJoCo
            failures.append(exc)
            data.qfrc_applied[:] = math.nan

    def control(_model, data):
        try:
            q = data.qpos[mj.arm_qpos]
            qd = data.qvel[mj.arm_dof]
            qr, qdr, qddr = reference(data.time)
            tau = control_torque(q, qd, qddr + kd * (qdr - qd) + kp * (qr - q))
            data.qfrc_applied[:] = 0.0
            # Coulomb friction, zerog's smoothed law written out: −τc·tanh(q̇/ε) (viscous: MuJoCo joint damping)
            data.qfrc_applied[mj.arm_dof] = (tau - coulomb * np.tanh(qd / COULOMB_SMOOTHING)) if has_coulomb else tau
            q = q.copy()
            if sampled:  # the command of the current sample, held (zero-order hold)
                psi_cmd, r_cmd = held["psi"], held["r"]
            else:  # zerog's command law (RigGeometry.commands), on MuJoCo's own kinematics of the points
                psi_cmd = q[0] + psi_offset
                r_cmd = (data.site_xpos[mj.point_sites, :2] - geo.pivot) @ np.array([math.cos(psi_cmd),
                                                                                      math.sin(psi_cmd)])
            for k in range(1 + m_c):
                c = psi_cmd if k == 0 else r_cmd[k - 1]
                data.ctrl[servo_act[k]] = (servo_force(k, data.qpos[servo_qpos[k]], data.qvel[servo_dof[k]], c)
                                           if limited[k] else c)
            if any_const:
                data.ctrl[mj.cable_actuators[const]] = -mj.constant_tension[const]  # a tendon actuator pulls with −ctrl
            if hard and any_beam:
                hold_cables(data)
            last.update(tau=tau, psi_cmd=psi_cmd, r_cmd=r_cmd)
        except BaseException as exc:  # noqa: BLE001 — re-raised after the step, outside MuJoCo
            failures.append(exc)
            data.qfrc_applied[:] = math.nan

    K = t.size
    out = {key: np.empty((K, n)) for key in ("q", "qd", "tau")}
    out.update({key: np.empty(K) for key in ("boom", "boom_cmd")})
    out.update({key: np.empty((K, m_c)) for key in ("carriage", "carriage_cmd", "tension", "cable_angle",
                                                      "cable_length", "offset", "beam")})
    out["cable_stretch"] = np.zeros((K, m_c))

    # what each output sample reads of MuJoCo's state, kept raw; the cable geometry and tensions are derived
    # from it after the run (the same elementwise arithmetic, in one pass)
    raw = {"car": np.empty((K, m_c, 3)), "pt": np.empty((K, m_c, 3)), "act": np.empty((K, int(np.sum(const)))),
           "force": np.empty((K, nb)), "pos": np.empty((K, nb)), "beam": np.empty((K, m_c))}
    car_sites, pt_sites_all = np.asarray(mj.carriage_sites), np.asarray(mj.point_sites)
    const_act_ids = mj.cable_actuators[const]
    beam_eqs = mj.beam_equalities[beams]
    beam_ten = np.maximum(mj.beam_tendons, 0)
    eq_arr = np.asarray(eq_list, dtype=np.int64)

    def record(k):
        mujoco.mj_forward(model, d)
        if failures:
            raise failures[0]
        if nat is not None:
            nat_check()
            out["tau"][k] = nat.array("tau_out")
            out["boom_cmd"][k] = nat.get_f("psi_cmd")
            out["carriage_cmd"][k] = nat.array("r_cmd")
        else:
            out["tau"][k] = last["tau"]
            out["boom_cmd"][k] = last["psi_cmd"]
            out["carriage_cmd"][k] = last["r_cmd"]
        qpos = d.qpos
        out["q"][k] = qpos[mj.arm_qpos]
        out["qd"][k] = d.qvel[mj.arm_dof]
        out["boom"][k] = qpos[mj.boom_qpos]
        out["carriage"][k] = qpos[mj.carriage_qpos]
        xpos = d.site_xpos
        raw["car"][k] = xpos[car_sites]
        raw["pt"][k] = xpos[pt_sites_all]
        if const_act_ids.size:
            raw["act"][k] = d.actuator_force[const_act_ids]
        if nb:
            ids, types_ = d.efc_id, d.efc_type
            rows = (first if d.nefc >= nb and np.array_equal(ids[:nb], eq_arr) and np.all(types_[:nb] == eq_type)
                    else _rows(d, beam_eqs))
            raw["force"][k] = d.efc_force[rows]
            raw["pos"][k] = d.efc_pos[rows]
        raw["beam"][k] = d.ten_length[beam_ten]

    def finish_records():
        vec = raw["car"] - raw["pt"]
        L = np.linalg.norm(vec, axis=2)
        out["cable_length"][:] = L
        out["cable_angle"][:] = np.arccos(np.clip(vec[..., 2] / L, -1.0, 1.0))
        out["offset"][:] = np.linalg.norm(vec[..., :2], axis=2)
        T = np.empty((K, m_c))
        if np.any(const):
            T[:, const] = -raw["act"]
        if np.any(beams):
            T[:, beams] = -raw["force"]  # row dL − a·dφ: force −T on the cable
            out["cable_stretch"][:, beams] = raw["pos"] - (model.eq_data[beam_eqs, 0] - mj.cable_zero[beams])
        out["tension"][:] = T
        out["beam"][:] = np.where(beams, raw["beam"], math.nan)

    # the instants MuJoCo must land on: output times, and with a sampled measurement each sample instant and
    # each measurement instant (sample − latency); events at one instant: measure, then command, then output
    events: list = [(float(tk), 2, k) for k, tk in enumerate(t)]
    if sampled:
        instants, noise = measurement_schedule(rig, n, t[0], t[-1])
        lat = rig.measurement.latency_s
        events += [(float(ti), 1, i) for i, ti in enumerate(instants)]
        events += [(float(ti - lat), 0, i) for i, ti in enumerate(instants) if ti - lat > t[0] + 1e-12]
        measured = {}
    # and each breakpoint of the reference motion (a step never straddles a jump of q̈_ref; kind 3: only a stop)
    events += [(float(tb), 3, i) for i, tb in enumerate(motion_breakpoints(trajectory, t[0], t[-1]))]
    events.sort()
    stops: list = []  # (time, [(kind, index), ...]) with instants closer than 1e-9 s merged
    for tt, kind, idx in events:
        if stops and tt - stops[-1][0] < 1e-9:
            stops[-1][1].append((kind, idx))
        else:
            stops.append((tt, [(kind, idx)]))

    eqs = mj.beam_equalities[beams]

    # every stepped segment between two stops: its steps and the reference at its RK4 stage times, all in one
    # evaluation of the profile (each point as zerog.rig.sim.piece_reference gives it, from inside the segment)
    segments = []
    h0 = float(model.opt.timestep)
    for (ta, _), (tb, _) in zip(stops[:-1], stops[1:]):
        steps = max(1, math.ceil((tb - ta) / h0 - 1e-9))
        segments.append((ta, tb, steps, (tb - ta) / steps))
    ref_all, seg_start = _piece_references(trajectory, segments)
    out_ref = trajectory(t)  # the output samples' reference, as zerog records it

    def recentre():
        mujoco.mj_forward(model, d)
        rows = _rows(d, eqs)
        kk, bb, ii = d.efc_KBIP[rows, 0], d.efc_KBIP[rows, 1], d.efc_KBIP[rows, 2]
        r = -(d.efc_R[rows] * d.efc_force[rows] + bb * d.efc_vel[rows]) / (kk * ii)
        model.eq_data[eqs, 0] -= r - d.efc_pos[rows]

    def at_stop(todo):
        for kind, idx in sorted(todo):
            if kind == 0:
                measured[idx] = d.qpos[mj.arm_qpos].copy()
            elif kind == 1:
                ti = instants[idx]
                q_raw = measured.pop(idx) if ti - lat > t[0] + 1e-12 else q0
                set_held(*commands_of(q_raw + noise[idx]))
            elif kind == 2:
                # the output sample: the reference as the profile gives it at this instant (as zerog records it)
                set_grid(t[idx], 1.0, out_ref, idx, 1)
                record(idx)

    nat = None
    if compiled and native:
        from . import _mujoco_rig_native as native_cb  # lazy: llvmlite and the cfunc's compile, only when it runs

        offsets = native_cb.struct_offsets(d) if native_cb.applies(model, d, nb) else None
        if offsets is not None:
            nat = native_cb.Context(
                n=n, m=m_c, nb=nb, nv=model.nv, nq=model.nq, nu=model.nu, nsite=model.nsite, ntendon=model.ntendon,
                nconst=int(np.count_nonzero(const)), off_time=offsets["time"],
                **{f"off_{k}": offsets.get(k, 0) for k in ("efc_type", "efc_id", "efc_J", "efc_R", "efc_aref")},
                qpos=d.qpos, qvel=d.qvel, ctrl=d.ctrl, qfrc_applied=d.qfrc_applied, site_xpos=d.site_xpos,
                ten_length=d.ten_length, ten_velocity=d.ten_velocity, qacc_smooth=d.qacc_smooth,
                arm_qpos=arm_qpos_i, arm_dof=arm_dof_i, kp=kp_c, kd=kd_c, Q=Q, QD=QD, V=V, TAU=TAU, dh=pk.dh,
                trig=pk.trig, rev=pk.rev, base=pk.base, mass=pk.mass, com=pk.com, inertia=pk.inertia,
                vmass=pk.vmass, vpoint=pk.vpoint, lift=pk.lift, lpoint=pk.lpoint, no_ext=no_ext, coulomb=coulomb,
                held_r=np.zeros(m_c), point_sites=point_sites_i, pivot=pivot, servo_par=servo_par,
                servo_qpos=sq_i, servo_dof=sd_i, limited=limited.astype(np.uint8), servo_act=sa_i,
                servo_inertia=sinert, r_cmd=np.zeros(m_c), const_act=np.asarray(cable_act_const, dtype=np.int64),
                const_tension=np.ascontiguousarray(tension_const, dtype=float), pt_sites=pt_i, car_sites=car_i,
                pt_bodies=np.array(pt_bodies, dtype=np.int64), car_bodies=np.array(car_bodies, dtype=np.int64),
                jac=jac, b_tendons=bt_i, b_len0=np.ascontiguousarray(b_len0, dtype=float),
                ddpoly=np.ascontiguousarray(ddpoly_c, dtype=float), eq_ids=np.asarray(eq_ids, dtype=np.int64),
                rows=np.arange(nb, dtype=np.int64), bias=np.zeros(nb), J=np.zeros((nb, model.nv)),
                X=np.zeros((nb, model.nv)), tau_out=np.zeros(n), modified=int(pk.modified),
                has_coulomb=int(has_coulomb), sampled=int(sampled), hold=int(hard and any_beam), curved=int(curved),
                eq_type=eq_type)
            for name, value in (("gacc", pk.g), ("eps_c", COULOMB_SMOOTHING), ("psi_offset", psi_offset),
                                ("tau_v", SPEED_LIMIT_TAU)):
                nat.set_f(name, value)

    def set_grid(t0, half, ref, start, size):
        if nat is not None:
            nat.set_grid(t0, half, start, size, ref)
        else:
            grid.update(t0=t0, half=half, ref=tuple(a[start:start + size] for a in ref))

    def set_held(psi, r):
        held["psi"], held["r"] = psi, r
        if nat is not None:
            nat.set_f("held_psi", psi)
            nat.array("held_r")[:] = r

    def nat_check():
        if nat.get_f("status") != 0.0:
            raise NativeCallbackRefused(f"the compiled callback stopped with status {nat.get_f('status'):g}")

    if nat is not None:
        set_grid(t[0], 1.0, out_ref, 0, 1)
        installed = native_cb.install(nat)
    else:
        mujoco.set_mjcb_control(control_fast if compiled else control)
    try:
        if nat is not None:
            installed.__enter__()
        if sampled:  # the first command, before anything is evaluated
            set_held(*commands_of(q0 + noise[0]))
        if np.any(beams):
            # start each cable stretched by its load: MuJoCo's soft constraint gives a1 = a_ref − R·f (a1: the
            # constraint's acceleration), so a1 = 0 (an inextensible cable) needs the violation
            # r = −(R·f + B·v)/(K·I) (a_ref = −B·v − K·I·r); three fixed-point passes converge to round-off
            for _ in range(0 if hard else 3):
                recentre()
        at_stop(stops[0][1])
        for (ta, tb, steps, h), (_, todo), start in zip(segments, stops[1:], seg_start):
            model.opt.timestep = h
            # the reference at the stage times, from inside the segment at its ends (zerog.rig.sim.piece_reference:
            # a profile gives, at a breakpoint, the next segment's value)
            set_grid(d.time, 0.5 * h, ref_all, start, 2 * steps + 1)
            mujoco.mj_step(model, d, nstep=steps)
            if nat is not None:
                nat_check()
            d.time = tb  # land exactly on the instant (the steps sum to it up to rounding)
            if failures:
                raise failures[0]
            if not np.all(np.isfinite(d.qpos)):
                raise CrosscheckError(f"the MuJoCo rig run diverged before t = {tb:.6g} s")
            at_stop(todo)
    except NativeCallbackRefused:
        refused = True
    else:
        refused = False
    finally:
        if nat is not None:
            installed.__exit__()
        mujoco.set_mjcb_control(None)
        model.opt.timestep = h0
    if refused:  # the same run with the Python callback
        return run_rig(arm, rig, trajectory, t, g=g, kp=kp, kd=kd, timestep=timestep, mj=mj, hard=hard,
                       compiled=compiled, native=False)
    finish_records()
    out["t"] = t.copy()
    out["callback"] = "compiled" if nat is not None else ("python" if compiled else "numpy")
    return out
