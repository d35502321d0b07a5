"""Which rig the arm was really on: the rig's and the joints' parameters identified from a ground test.

Method: the inverse dynamic identification model with weighted least squares
(M. Gautier & W. Khalil, "On the identification of the inertial parameters of
robots", Proc. 27th IEEE CDC, 1988; M. Gautier, "Dynamic identification of
robots with power model", Proc. IEEE ICRA 1997 for the weighting by each
joint's error variance). The joint torques are linear in the parameters,

    τ(t) = τ_arm(q, q̇, q̈) + Y(q, q̇, q̈)·θ + ε,

so the parameters θ follow from the stacked samples by least squares. Here
τ_arm is the arm's own rigid-body torque in 1 g with its designed masses and
inertias (from :func:`zerog.dynamics.rnea.rnea`), and Y's columns are zerog's
inverse dynamics evaluated with unit parameters:

per suspension k (cable to link i at point p_k, link frame i), the rig model
of :mod:`zerog.rig.sim` in its ideal limit (carriage above the point, cable
vertical; T_k = T_s,k − M_r,k·z̈_p):

- ``net_lift`` (N) = T_s,k − m_h,k·g: the static cable force less the hook's
  weight; column: the torque of a unit upward force at p_k, −J_z,kᵀ;
- ``hook_mass`` (kg) m_h,k: hook, pulley block and cable end, moving with the
  link in every direction; column: the inertia of a unit point mass at p_k
  with no weight, J_kᵀ·p̈_k (its weight is in ``net_lift``: the two columns of
  a static test are the same);
- ``reflected_mass`` (kg) M_r,k: the unloader's inertia along the cable;
  column J_z,kᵀ·z̈_p (a vertical-only unit mass without weight);

per joint j (:func:`zerog.arm.friction_torque` and a sensor offset):

- ``viscous`` b_j (N·m·s/rad): column q̇_j;  ``coulomb`` τc_j (N·m): tanh(q̇_j/ε);
  ``offset`` o_j (N·m): 1.

Derived, per suspension: the static cable force T_s = net_lift + m_h·g, the
residual vertical force R = (m_link + m_h)·g − T_s = m_link·g − net_lift (its
designed value −δ·W) and the actual unloading error δ = −R / W, W the weight
the unloader was designed to carry ((m_link + m_h)·g as designed; for a
scenario without a rig, (m + M)·g of its field). δ and R are linear in θ, so
their intervals are exact under the model.

Estimation: the columns are scaled to unit norm; a QR factorisation with
column pivoting (scipy.linalg.qr) gives the rank with a relative tolerance
``rank_tol``; a parameter whose column is (numerically) a combination of the
others, or zero, is *not identifiable from this motion*: it is named, held at
its designed value, and reported as such, never returned as an estimate.
Then ordinary least squares gives each joint's residual variance σ_j²; the
rows of joint j are weighted by 1/σ_j and solved again (the plain estimate,
kept as ``theta_ls`` for comparison). What ``identify`` then does, in order
(each step optional, all on by default in :func:`zerog.groundtest.analyse`):

1. noisy regressor: the bias that the differentiated angles' noise puts into
   least squares is removed (bias-compensated least squares,
   :func:`regressor_noise_gram`);
2. physical bounds (BOUNDS): an estimate outside them by more than its 95 %
   half-width is held at design, worst first, refitting after each, its prior
   (its scale, :func:`parameter_scale`) carried into the others' covariance
   (consider covariance); a milder violation is solved by bounded least
   squares (scipy.optimize.lsq_linear), the bound reported as active;
3. covariance: Newey–West (HAC) sandwich over the residual's scores;
4. "identified": a parameter whose 95 % half-width exceeds REL_HALF_WIDTH of
   its scale, or that the motion only gives in combination with another rig or
   joint parameter, is reported not identified (its estimate stays in the fit
   so that the others are not biased by a design that may be wrong);
5. residual diagnostics (:class:`Diagnostics`) when the log's torque noise
   is given.

Intervals are θ ± t(0.975, N − p)·σ_θ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..arm import COULOMB_SMOOTHING, Arm
from ..errors import IdentificationError, NameLookupError
from ..fields import Ground, Loads, Offload, loads
from ..kinematics import frames, jacobian, joint_axes
from ..linalg import guarded, measured
from ..dynamics.rnea import rnea

__all__ = ["RigDesign", "Parameter", "Identification", "regressor", "identify", "JOINT_PARAMS", "SUSPENSION_PARAMS"]

SUSPENSION_PARAMS = ("net_lift", "hook_mass", "reflected_mass")
JOINT_PARAMS = ("viscous", "coulomb", "offset")
#: a link's standard inertial parameters, link frame i, inertia about the frame's origin (tensor entries)
LINK_PARAMS = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
UNITS = {"net_lift": "N", "hook_mass": "kg", "reflected_mass": "kg", "viscous": "N·m·s/rad", "coulomb": "N·m",
         "offset": "N·m", "XX": "kg·m²", "XY": "kg·m²", "XZ": "kg·m²", "YY": "kg·m²", "YZ": "kg·m²", "ZZ": "kg·m²",
         "MX": "kg·m", "MY": "kg·m", "MZ": "kg·m", "M": "kg", "rotation_lag": "s", "linear_lag": "s",
         "rotation_bandwidth_hz": "Hz", "rotation_damping": "1", "linear_bandwidth_hz": "Hz", "linear_damping": "1"}
RIG_PARAMS = ("rotation_lag", "linear_lag")
_TENSOR = {"XX": (0, 0), "XY": (0, 1), "XZ": (0, 2), "YY": (1, 1), "YZ": (1, 2), "ZZ": (2, 2)}


@dataclass(frozen=True, eq=False)
class RigDesign:
    """The rig as designed, one entry per suspension (m suspensions), SI.

    Attributes
    ----------
    links : (m,) 0-based link index of each suspension
    points : (m, 3) suspension point in its link's frame, m
    static_force : (m,) T_s, N;  hook_mass, reflected_mass : (m,) kg
    carried_weight : (m,) W, N, the weight each unloader is designed to carry (δ = T_s/W − 1 as designed)
    delta : (m,) designed unloading error
    g : m/s²
    """

    links: tuple[int, ...]
    points: np.ndarray
    static_force: np.ndarray
    hook_mass: np.ndarray
    reflected_mass: np.ndarray
    carried_weight: np.ndarray
    delta: np.ndarray
    g: float
    #: the boom, when the design comes from a rig: (pivot xy (2,), ψ0 rad, pulley height m, design lags (2,) s)
    boom: tuple | None = None
    #: the :class:`zerog.rig.Rig` the design comes from (None for a field), for the rig-in-the-loop model
    #: (:mod:`zerog.groundtest.rigmodel`)
    rig: object = None

    @classmethod
    def from_rig(cls, arm: Arm, rig, g: float) -> "RigDesign":
        """From a :class:`zerog.rig.Rig`: the compound field it realises in its ideal limit (``Rig.field``),
        and the boom's geometry and servo lags (:func:`servo_lag` of the rotation and the linear servos; 0 for an
        ideal rig)."""
        base = cls.from_field(arm, rig.field(arm, g))
        zeros = np.zeros(arm.n)
        _, o = joint_axes(arm, zeros)
        x1 = frames(arm, zeros)[1, :3, 0]
        lags = (0.0, 0.0) if rig.ideal else tuple(servo_lag(s, rig.measurement) for s in (rig.rotation, rig.linear))
        boom = (o[0, :2].copy(), math.atan2(x1[1], x1[0]), float(np.array(arm.base)[2, 3]) + rig.boom_height,
                np.array(lags))
        return replace(base, boom=boom, rig=rig)

    @classmethod
    def from_field(cls, arm: Arm, field: Offload) -> "RigDesign":
        """From a compound field (the paper's, or a rig's ``Rig.field``), per suspended link k:

        comoving added mass M → hook mass M (weighs, moves with the link); a vertical one → reflected mass M
        whose weight the unloader carries (the same torques as a weightless M and T_s less M·g); the field's
        ``reflected_mass`` R → reflected mass R (no weight). T_s = (1 + δ_k)(m + M)·g, W = (m + M)·g.
        """
        if not isinstance(field, Offload):
            raise IdentificationError(f"field {type(field).__name__}: a ground-test analysis needs a rig or an offload "
                                      f"field in the scenario")
        n = arm.n
        sus = tuple(range(n)) if field.suspended is None else tuple(field.suspended)
        g = field.g
        deltas = field.link_errors(n)
        R = field.reflected_mass or (0.0,) * n
        pts, Ts, hook, Mr, W, dl = [], [], [], [], [], []
        for k in sus:
            p = arm.links[k].com if field.points is None or field.points[k] is None else field.points[k]
            m, M, d = arm.links[k].mass, field.added_mass[k], float(deltas[k])
            pts.append(p)
            W.append((m + M) * g)
            dl.append(d)
            if field.added_mass_model == "comoving":
                hook.append(M), Mr.append(R[k]), Ts.append((1 + d) * (m + M) * g)
            else:
                hook.append(0.0), Mr.append(M + R[k]), Ts.append((1 + d) * (m + M) * g - M * g)
        return cls(sus, np.array(pts, float).reshape(-1, 3), np.array(Ts), np.array(hook), np.array(Mr), np.array(W),
                   np.array(dl), float(g))

    @classmethod
    def from_scenario(cls, sc) -> "RigDesign":
        """From a scenario: its ``[rig]`` (with the gravity of the rig's offload field), else its offload field."""
        if sc.rig is not None:
            if not isinstance(sc.field, Offload):
                raise IdentificationError(f"scenario {sc.name}: a [rig] with a {type(sc.field).__name__} field; "
                                          f"expected the rig's offload field, which states the test's gravity")
            return cls.from_rig(sc.arm, sc.rig, sc.field.g)
        return cls.from_field(sc.arm, sc.field)

    @property
    def m(self) -> int:
        return len(self.links)

    def theta(self, arm: Arm) -> dict:
        """The design as parameter values: {(k, name): value} for suspensions (k: 0-based suspension) and joints."""
        out = {}
        for k in range(self.m):
            out[("s", k, "net_lift")] = float(self.static_force[k] - self.hook_mass[k] * self.g)
            out[("s", k, "hook_mass")] = float(self.hook_mass[k])
            out[("s", k, "reflected_mass")] = float(self.reflected_mass[k])
        for j, lk in enumerate(arm.links):
            out[("j", j, "viscous")] = float(lk.viscous)
            out[("j", j, "coulomb")] = float(lk.coulomb)
            out[("j", j, "offset")] = float(lk.torque_offset)  # the scenario's design values (arm.links[].torque_offset)
            m, c = float(lk.mass), np.asarray(lk.com, float)
            I0 = np.asarray(lk.inertia, float) + m * (c @ c * np.eye(3) - np.outer(c, c))  # about the frame origin
            for name, (a, b) in _TENSOR.items():
                out[("l", j, name)] = float(I0[a, b])
            for name, v in zip(("MX", "MY", "MZ"), m * c):
                out[("l", j, name)] = float(v)
            out[("l", j, "M")] = m
        if self.boom is not None:
            out[("r", 0, "rotation_lag")], out[("r", 0, "linear_lag")] = (float(x) for x in self.boom[3])
        if self.rig is not None:
            r = self.rig
            for name, v in zip(("rotation_bandwidth_hz", "rotation_damping", "linear_bandwidth_hz", "linear_damping"),
                               (r.rotation.bandwidth_hz, r.rotation.damping, r.linear.bandwidth_hz, r.linear.damping)):
                out[("r", 0, name)] = float(v)
        return out


def label(key) -> str:
    """("s", 0, "net_lift") → "suspension 1 net_lift"; ("j", 2, "coulomb") → "joint 3 coulomb"; ("l", 0, "M") →
    "link 1 M" (1-based)."""
    kind, i, name = key
    if kind == "r":
        return f"rig {name}"
    return f"{ {'s': 'suspension', 'j': 'joint', 'l': 'link'}[kind]} {i + 1} {name}"


def _zero_loads(n: int, g: float) -> dict:
    return dict(g=g, mass=np.zeros(n), com=np.zeros((n, 3)), inertia=np.zeros((n, 3, 3)), vmass=np.zeros(n),
                vpoint=np.zeros((n, 3)), lift=np.zeros(n), lpoint=np.zeros((n, 3)))


def servo_lag(servo, measurement) -> float:
    """How far behind a ramp a servo of :mod:`zerog.rig` follows, s: 2ζ/ω of its loop, plus, with a sampled
    measurement, half a sample period (the zero-order hold) and the latency."""
    lag = 2 * servo.damping / servo.omega
    if measurement.rate_hz is not None:
        lag += 0.5 / measurement.rate_hz + measurement.latency_s
    return lag


def lag_columns(arm: Arm, design: RigDesign, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """(K, n) torque columns of the servos' lag times (rotation, linear), s, to first order.

    A servo loop that follows a ramp at speed v lags by τ·v (τ = 2ζ/ω for zerog's second-order servo), so
    the carriage sits behind the point by c − p ≈ −τ_rot·q̇1·ẑ×(p − o) − τ_lin·ṙ·e (o: the boom's pivot,
    e: along the boom at ψ = q1 + ψ0, ṙ = ṗ·e + ((p − o)·(ẑ×e))·q̇1 the carriage's commanded speed);
    the cable then pulls sideways by T_s·(c − p)/L (L = H − p_z), which the joints meet with −J_hᵀ·that:
    +(T_s/L)·J_hᵀ·(τ_rot·q̇1·ẑ×(p − o) + τ_lin·ṙ·e), linear in τ_rot and τ_lin.
    """
    pivot, psi0, top, _ = design.boom
    Fall = frames(arm, q)
    psi = q[:, 0] + psi0
    e = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    f = np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    rot = np.zeros(q.shape)
    lin = np.zeros(q.shape)
    for k, (i, pt) in enumerate(zip(design.links, design.points)):
        J = jacobian(arm, q, link=i, point=pt)[:, :3, :]  # (K, 3, n)
        F = Fall[:, i + 1]
        p = np.einsum("kij,j->ki", F[:, :3, :3], pt) + F[:, :3, 3]
        v = np.einsum("kin,kn->ki", J, qd)
        rel = p[:, :2] - pivot
        tang = np.stack([-rel[:, 1], rel[:, 0]], axis=-1) * qd[:, :1]  # q̇1·ẑ×(p − o)
        rdot = np.einsum("ki,ki->k", v[:, :2], e) + np.einsum("ki,ki->k", rel, f) * qd[:, 0]
        w = design.static_force[k] / np.maximum(top - p[:, 2], 1e-3)
        rot += w[:, None] * np.einsum("kin,ki->kn", J[:, :2, :], tang)
        lin += w[:, None] * np.einsum("kin,ki->kn", J[:, :2, :], rdot[:, None] * e)
    return rot, lin


def regressor(arm: Arm, design: RigDesign, q, qd, qdd, *, friction: bool = True, offset: bool = True,
              with_arm: bool = True, inertial: bool = False, lag: bool = True):
    """Y (K, n, p), the parameter keys (p,), and τ_arm (K, n): the arm's own torques in 1 g as designed
    (None unless ``with_arm``; zero with ``inertial``, whose columns then carry the whole rigid body).

    ``lag``: with a rig design, add the servos' lag times (:func:`lag_columns`), keys ("r", 0, rotation_lag / linear_lag).
    ``inertial``: add each link's ten standard parameters ("l", j, XX…ZZ, MX, MY, MZ, M): inertia about link frame
    j's origin, first moments, mass (Khalil & Dombre's standard parameters, in zerog's link frames), with gravity.

    q, qd, qdd : (K, n). Keys: ("s", k, name) for suspension k, ("j", j, name) for joint j (0-based).
    """
    q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
    n = arm.n
    zeros = np.zeros_like(q)
    cols, keys = [], []
    for k, (i, p) in enumerate(zip(design.links, design.points)):
        z = _zero_loads(n, design.g)
        z["lift"][i] = 1.0
        z["lpoint"][i] = p
        cols.append(rnea(arm, Loads(**z), q, zeros, zeros, gravity=False, lift=True))
        keys.append(("s", k, "net_lift"))
        z = _zero_loads(n, design.g)
        z["mass"][i] = 1.0
        z["com"][i] = p
        cols.append(rnea(arm, Loads(**z), q, qd, qdd, gravity=False, lift=False))
        keys.append(("s", k, "hook_mass"))
        z = _zero_loads(n, design.g)
        z["vmass"][i] = 1.0
        z["vpoint"][i] = p
        cols.append(rnea(arm, Loads(**z), q, qd, qdd, gravity=False, lift=False))
        keys.append(("s", k, "reflected_mass"))
    if lag and design.boom is not None:
        rot, lin = lag_columns(arm, design, q, qd)
        cols += [rot, lin]
        keys += [("r", 0, "rotation_lag"), ("r", 0, "linear_lag")]
    if inertial:
        for j in range(n):
            base_cols = {}
            for name, (a, b) in _TENSOR.items():
                z = _zero_loads(n, design.g)
                z["inertia"][j][a, b] = z["inertia"][j][b, a] = 1.0
                base_cols[name] = rnea(arm, Loads(**z), q, qd, qdd, gravity=False, lift=False)
            z = _zero_loads(n, design.g)
            z["mass"][j] = 1.0
            base_cols["M"] = rnea(arm, Loads(**z), q, qd, qdd, lift=False)
            for name, ax in (("MX", 0), ("MY", 1), ("MZ", 2)):
                # a unit mass at the unit point e: M + (its first moment) + its inertia about the origin, |e|²1 − eeᵀ
                z = _zero_loads(n, design.g)
                z["mass"][j] = 1.0
                z["com"][j][ax] = 1.0
                pt = rnea(arm, Loads(**z), q, qd, qdd, lift=False)
                others = [k for k, (a, b) in _TENSOR.items() if a == b and a != ax]
                base_cols[name] = pt - base_cols["M"] - sum(base_cols[k] for k in others)
            for name in LINK_PARAMS:
                cols.append(base_cols[name])
                keys.append(("l", j, name))
    eye = np.eye(n)
    for j in range(n):
        if friction:
            cols.append(qd[:, j, None] * eye[j])
            keys.append(("j", j, "viscous"))
            cols.append(np.tanh(qd[:, j, None] / COULOMB_SMOOTHING) * eye[j])
            keys.append(("j", j, "coulomb"))
        if offset:
            cols.append(np.broadcast_to(eye[j], q.shape).copy())
            keys.append(("j", j, "offset"))
    Y = np.stack(cols, axis=-1) if cols else np.zeros(q.shape + (0,))
    if not with_arm:
        tau_arm = None
    elif inertial:
        tau_arm = np.zeros_like(q)
    else:
        tau_arm = rnea(arm, loads(arm, Ground(g=design.g)), q, qd, qdd)
    return Y, keys, tau_arm


def _gram(Z: np.ndarray) -> np.ndarray:
    """Per joint i the Gram matrix Z[:, i]ᵀZ[:, i]: (K, n, a) → (n, a, a), a BLAS product per joint (an einsum over
    the three axes does not reach BLAS and is ~20× slower on a long log)."""
    return np.stack([Z[:, i, :].T @ Z[:, i, :] for i in range(Z.shape[1])])


def regressor_noise_gram(arm: Arm, design: RigDesign, q, keys, sigma_qd, sigma_qdd, *, inertial: bool = False,
                         theta=None):
    """(C, v): C (n, p+1, p+1) = E[ΔZᵢᵀΔZᵢ] per joint i of the noise a differentiated angle puts into [Y | y],
    y = τ − τ_arm; v (n,), given ``theta`` (else None): the variance that noise adds to joint i's residual at θ,
    Σ_j σ_q̈,j²·mean_k s_kij², s = ∂(τ_arm + Yθ)/∂q̈_j (N·m)².

    The columns and τ_arm are linear in q̈ (the rig's masses, the arm's inertia), so white angle noise through the
    smoothing differentiator (q̈ noise std σ_q̈,j per joint, q̇ noise std σ_q̇,j) gives, sample k and joint i,
    ΔZ[k, i] = Σ_j D̃[k, i, :, j]·Δq̈_kj (+ the viscous column's own Δq̇_i), D̃ = [∂Y/∂q̈_j, −∂τ_arm/∂q̈_j]; Δq̇ and
    Δq̈ of a symmetric Savitzky–Golay window are uncorrelated. Then E[ΔZᵢᵀΔZᵢ] = Σ_k Σ_j σ_q̈,j²·D̃D̃ᵀ (+ K·σ_q̇,i²
    on joint i's viscous diagonal). Subtracting it from the measured Gram matrix removes the errors-in-variables
    bias of least squares (bias-compensated least squares; T. Söderström, "Errors-in-variables methods in system
    identification", Automatica 43(6), 2007, section 5). The q noise in the position-dependent parts and the
    Coulomb column's tanh(q̇/ε) are left out (second order at the noise levels of an encoder).
    """
    q = np.asarray(q, float)
    K, n = q.shape
    zeros = np.zeros_like(q)
    # the lag columns are linear in q̇ and free of q̈: their noise part is left out here (zero rows and columns),
    # so they are not built
    lag_keys = [k for k in keys if k[0] == "r"]
    opts = dict(inertial=inertial, lag=False, friction=any(k[2] == "viscous" for k in keys),
                offset=any(k[2] == "offset" for k in keys))
    Y0, keys0, t0 = regressor(arm, design, q, zeros, zeros, **opts)
    keys0 = list(keys0)
    if lag_keys and design.boom is not None:
        at = max(i for i, k in enumerate(keys0) if k[0] == "s") + 1 if any(k[0] == "s" for k in keys0) else 0
        keys0[at:at] = lag_keys
    if tuple(keys0) != tuple(keys):
        raise IdentificationError("regressor_noise_gram: keys differ from the regressor's; expected the same options")
    live = np.array([i for i, k in enumerate(keys) if k[0] != "r"], int)
    p = len(keys)

    def full(Y):
        out = np.zeros(Y.shape[:-1] + (p,))
        out[..., live] = Y
        return out

    Y0 = full(Y0)
    C = np.zeros((n, p + 1, p + 1))
    v = None if theta is None else np.zeros(n)
    sqdd = np.asarray(sigma_qdd, float)
    for j in range(n):
        if sqdd[j] == 0.0:
            continue
        e = zeros.copy()
        e[:, j] = 1.0
        Yj, _, tj = regressor(arm, design, q, zeros, e, **opts)
        Yj = full(Yj)
        Dt = np.concatenate([Yj - Y0, -(tj - t0)[..., None]], axis=-1)  # (K, n, p+1)
        C += sqdd[j] ** 2 * _gram(Dt)
        if theta is not None:
            sens = (tj - t0) + (Yj - Y0) @ np.asarray(theta, float)
            v += sqdd[j] ** 2 * np.mean(sens**2, axis=0)
    sqd = np.asarray(sigma_qd, float)
    for i in range(n):
        if ("j", i, "viscous") in keys:
            a = keys.index(("j", i, "viscous"))
            C[i, a, a] += K * sqd[i] ** 2
    return C, v


@dataclass(frozen=True)
class Parameter:
    """One parameter: its estimate, std and 95 % interval, or why it is not identified.

    ``bound``: "" or which physical bound is active ("lower 0 kg"): the estimate sits on it (the constrained solution),
    its interval is the unconstrained one clipped to the bounds. ``far_from_design``: "" or why the identified value
    is implausibly far from the design (module constants FAR_FACTOR, FAR_DELTA). ``value_ls``: the plain weighted
    least-squares estimate of the same parameter (no noise compensation, no bounds), for comparison.
    """

    key: tuple
    unit: str
    design: float
    value: float | None
    std: float | None
    ci95: tuple[float, float] | None
    identified: bool
    reason: str = ""
    combination: tuple = ()
    bound: str = ""
    far_from_design: str = ""
    value_ls: float | None = None

    @property
    def name(self) -> str:
        return label(self.key)

    def combination_text(self) -> str:
        """What the estimate stands for when other parameters share its effect: "θ + c·θ' + …" (base parameter)."""
        if not self.combination:
            return self.name
        return self.name + "".join(f" {'+' if c >= 0 else '−'} {abs(c):.6g}·{label(k)}" for k, c in self.combination)


@dataclass(frozen=True, eq=False)
class Diagnostics:
    """The residuals against the model (per joint, (n,) arrays unless stated).

    rms : residual RMS, N·m;  implied : the noise the log implies, N·m: √(σ_τ² + mean_k Σ_l σ_q̈,l²·s_kjl²), σ_τ the
    torque's own noise (from its Savitzky–Golay smoothing residual, an upper estimate) and s = ∂(residual)/∂q̈ the
    acceleration noise's path; ratio = rms / implied;  model_error : √max(rms² − implied², 0), N·m;
    whiteness_p : p-value of the residual's autocorrelations at the 20 lags beyond the differentiator's window (where
    the noise of the smoothed q̈ no longer correlates), jointly, with Bartlett's covariance for a moving average of the
    window's order, ``lags`` those lags;  normality_p : Jarque–Bera p-value;
    explains : the model explains the data (every ratio ≤ RATIO_EXPLAINS and every whiteness_p ≥ WHITENESS_P);
    refuse : the model error is too large for an orbit prediction (on some joint ratio > RATIO_REFUSE and the model
    error > REFUSE_FRACTION of the joint's torque std);
    hac_lags : Newey–West bandwidth of the covariance, samples.
    """

    rms: np.ndarray
    implied: np.ndarray
    ratio: np.ndarray
    model_error: np.ndarray
    whiteness_p: np.ndarray
    normality_p: np.ndarray
    lags: tuple[int, int]
    explains: bool
    refuse: bool
    hac_lags: int

    def describe(self) -> dict:
        return {"residual_rms_Nm": self.rms.tolist(), "noise_implied_Nm": self.implied.tolist(),
                "rms_over_implied": self.ratio.tolist(), "model_error_Nm": self.model_error.tolist(),
                "whiteness_p": self.whiteness_p.tolist(), "whiteness_lags": list(self.lags),
                "normality_jarque_bera_p": self.normality_p.tolist(), "model_explains_data": self.explains,
                "orbit_prediction_refused": self.refuse, "hac_bandwidth_samples": self.hac_lags,
                "criteria": f"explains: rms/implied ≤ {RATIO_EXPLAINS} and whiteness p ≥ {WHITENESS_P} on every "
                            f"joint; orbit prediction refused when rms/implied > {RATIO_REFUSE} and the model error > "
                            f"{REFUSE_FRACTION:g} × the torque's std on a joint"}


@dataclass(frozen=True, eq=False)
class Identification:
    """What the test says about the rig and the joints (see the module docstring).

    Attributes
    ----------
    parameters : every parameter, identified or named as not identifiable
    theta, cov : the full parameter vector of the fit and its covariance: design values, zero rows/columns, where a
        parameter is held (rank, or an estimate outside its bounds); the fit's values where it is only reported not
        identified (too wide, or a combination); at the bound where a bound is active
    keys : parameter keys in theta's order
    sigma_tau : (n,) each joint's residual std, N·m (the measurement noise estimate)
    rank, condition : the number of parameters fitted (not held) and the condition number of their scaled regressor
    dof : N − p, degrees of freedom of the residual
    t95 : the t quantile used for the intervals
    condition_all : condition number with every rank-identifiable parameter free (before any was held at design)
    weak : the combinations the motion barely separates: per small singular value of the scaled regressor
        (condition above COND_LIMIT) the parameters it mixes, ((key, weight), ...)
    theta_ls : the plain weighted least-squares estimate (rank-identifiable set, no noise compensation, no bounds)
    diagnostics : residual diagnostics (None when not computed)
    compensated : the errors-in-variables compensation of the differentiated angles' noise was applied
    """

    parameters: tuple[Parameter, ...]
    theta: np.ndarray
    cov: np.ndarray
    keys: tuple
    sigma_tau: np.ndarray
    rank: int
    condition: float
    dof: int
    t95: float
    design: RigDesign
    rank_tol: float
    condition_all: float = math.nan
    weak: tuple = ()
    theta_ls: np.ndarray | None = None
    diagnostics: Diagnostics | None = None
    compensated: bool = False
    #: the rig-in-the-loop model (:func:`zerog.groundtest.rigmodel.refine`): a callable giving its linearised
    #: (Y, keys, τ_arm) at every sample of the analysis's differentiator; None for the least-squares regressor
    model_at: object = None
    #: its :class:`zerog.groundtest.rigmodel.Refinement` record, and the least-squares Identification it started from
    refinement: object = None
    least_squares: object = None

    def __getitem__(self, key) -> Parameter:
        for p in self.parameters:
            if p.key == key or p.name == key:
                return p
        raise NameLookupError(f"no parameter {key!r}; expected one of: {', '.join(p.key for p in self.parameters)}")

    def linear(self, c: np.ndarray) -> tuple[float, float]:
        """Value and std of the linear combination c·θ."""
        c = np.asarray(c, float)
        return float(c @ self.theta), float(math.sqrt(max(c @ self.cov @ c, 0.0)))

    def weak_text(self) -> list[str]:
        """The weak combinations as text: "0.71·suspension 1 net_lift − 0.70·suspension 1 hook_mass" (scaled units)."""
        return [" ".join(f"{'+' if w >= 0 else '−'} {abs(w):.2f}·{label(k)}" for k, w in combo).lstrip("+ ")
                for combo in self.weak]

    def suspensions(self, arm: Arm) -> list[dict]:
        """Per suspension: static force, residual force and δ, identified beside designed (with std and 95 % CI)."""
        d = self.design
        idx = {k: i for i, k in enumerate(self.keys)}
        out = []
        for k in range(d.m):
            i_lift, i_hook = idx.get(("s", k, "net_lift")), idx.get(("s", k, "hook_mass"))
            m_link = arm.links[d.links[k]].mass
            c_T = np.zeros(len(self.keys))
            c_R = np.zeros(len(self.keys))
            if i_lift is not None:
                c_T[i_lift], c_R[i_lift] = 1.0, -1.0
            if i_hook is not None:
                c_T[i_hook] = d.g
            T, sT = self.linear(c_T)
            R, sR = self.linear(c_R)
            R += m_link * d.g
            W = d.carried_weight[k]
            lift = self.parameters[i_lift] if i_lift is not None else None
            lift_ok = lift is not None and lift.identified
            why = lift.reason if lift is not None and not lift.identified else ""
            delta = _est(-R / W, sR / W, self.t95, lift_ok, why)
            if lift_ok and abs(-R / W - d.delta[k]) > FAR_DELTA:
                delta["far_from_design"] = (f"δ {100 * -R / W:.3g} % is more than {100 * FAR_DELTA:g} points from the "
                                            f"designed {100 * d.delta[k]:.3g} %")
            entry = {
                "suspension": k + 1, "link": d.links[k] + 1,
                "unloading_error": delta,
                "unloading_error_design": float(d.delta[k]),
                "residual_force_N": _est(R, sR, self.t95, lift_ok, why),
                "residual_force_design_N": float(-d.delta[k] * W),
                "static_force_N": _est(T, sT, self.t95, lift_ok and self.parameters[i_hook].identified, why),
                "static_force_design_N": float(d.static_force[k]),
                "carried_weight_N": float(W),
            }
            for name in ("hook_mass", "reflected_mass"):
                p = self.parameters[idx[("s", k, name)]]
                entry[f"{name}_kg"] = _est(p.value, p.std, self.t95, p.identified, p.reason, p.ci95)
                if p.identified and p.bound:
                    entry[f"{name}_kg"]["bound_active"] = p.bound
                entry[f"{name}_design_kg"] = p.design
            out.append(entry)
        return out


def _est(v, s, t95, ok, reason: str = "", ci=None) -> dict:
    if not ok or v is None:
        return {"identified": False, "reason": reason or "not identifiable from this motion"}
    ci = [float(v - t95 * s), float(v + t95 * s)] if ci is None else [float(ci[0]), float(ci[1])]
    return {"value": float(v), "std": float(s), "ci95": ci, "identified": True}


#: physical bounds (lower, upper) of a parameter, by name, SI; a name not listed is unbounded
BOUNDS = {"hook_mass": (0.0, math.inf), "reflected_mass": (0.0, math.inf), "rotation_lag": (0.0, math.inf),
          "linear_lag": (0.0, math.inf), "viscous": (0.0, math.inf), "coulomb": (0.0, math.inf),
          "rotation_bandwidth_hz": (0.0, math.inf), "rotation_damping": (0.0, math.inf),
          "linear_bandwidth_hz": (0.0, math.inf), "linear_damping": (0.0, math.inf)}
#: identified only if the 95 % half-width ≤ REL_HALF_WIDTH × the parameter's scale (see :func:`parameter_scale`)
REL_HALF_WIDTH = 0.5
#: far from design: a mass or lag with a design ≠ 0 identified at more than FAR_FACTOR× or less than 1/FAR_FACTOR of
#: it (or of the other sign); an unloading error more than FAR_DELTA from its design
FAR_FACTOR = 3.0
FAR_DELTA = 0.05
#: condition number of the unit-column regressor above which the motion is said not to separate some parameters
COND_LIMIT = 1e3
#: residual diagnostics: the model explains the data when the residual RMS is at most RATIO_EXPLAINS times the noise
#: the log implies and the residual is white beyond the differentiator's window (Ljung–Box p ≥ WHITENESS_P); the
#: orbit prediction is refused when the RMS is more than RATIO_REFUSE times that noise
RATIO_EXPLAINS = 1.5
RATIO_REFUSE = 3.0
#: ... and its model error is above REFUSE_FRACTION of the joint's torque std (a model error far above the noise but
#: small against the torque widens the band through the residual std instead)
REFUSE_FRACTION = 0.02
WHITENESS_P = 1e-3


def parameter_scale(key, design: float, estimate: float, rig: RigDesign, arm: Arm, tau_rms, qd_rms) -> float:
    """The scale a parameter's 95 % half-width is judged against (REL_HALF_WIDTH of it), SI.

    - net lift of suspension k: 1 % of the weight W_k it carries, so the unloading error δ must be known to ±0.5 points;
    - hook and reflected masses: max(|design|, |estimate|, 5 % of the link's mass);
    - servo lags: max(|design|, |estimate|, 10 ms);
    - viscous: max(|design|, |estimate|, 2 % of the joint's RMS torque / its RMS rate);
    - Coulomb, offset, and a link's inertial parameters: max(|design|, |estimate|, 2 % of the joint's RMS torque) (the
      inertial ones are not gated, see :func:`identify`).
    """
    kind, i, name = key
    if name == "net_lift":
        return 0.01 * float(rig.carried_weight[i])
    big = max(abs(design), abs(estimate))
    if name in ("hook_mass", "reflected_mass"):
        return max(big, 0.05 * arm.links[rig.links[i]].mass)
    if kind == "r":
        return max(big, 0.01)
    if name == "viscous":
        return max(big, 0.02 * tau_rms[i] / max(qd_rms[i], 1e-12))
    j = i if kind == "j" else 0
    return max(big, 0.02 * tau_rms[j])


def _far(key, design: float, value: float) -> str:
    if key[2] not in ("hook_mass", "reflected_mass", "rotation_lag", "linear_lag") or design == 0.0:
        return ""
    r = value / design
    if r > FAR_FACTOR or r < 1.0 / FAR_FACTOR:
        return f"{value:.4g} {UNITS[key[2]]} against a design of {design:.4g}: more than a factor {FAR_FACTOR:g} apart"
    return ""


def _newey_west(S: np.ndarray, L: int) -> np.ndarray:
    """Σ_l w_l (Γ_l + Γ_lᵀ) with Bartlett weights w_l = 1 − l/(L + 1), Γ_l = Σ_k s_k s_(k−l)ᵀ; S (K, p) the scores
    (W. K. Newey & K. D. West, Econometrica 55(3), 1987). Computed exactly as BᵀB/(L + 1), B the moving sums of
    L + 1 consecutive scores over S padded with L zeros at each end (a pair of scores l apart shares L + 1 − l of
    those windows): one (K + L)×p product instead of L."""
    K, p = S.shape
    c = np.concatenate([np.zeros((L + 1, p)), np.cumsum(S, axis=0), np.repeat(S.sum(axis=0)[None], L, axis=0)])
    B = c[L + 1:] - c[:-(L + 1)]
    return B.T @ B / (L + 1.0)


def _bandwidth(r: np.ndarray, floor: int) -> int:
    """Newey–West bandwidth: Andrews' (1991) AR(1) plug-in for the Bartlett kernel, 1.1447·(α·K)^(1/3),
    α = 4ρ²/(1 − ρ)⁴ (ρ: lag-1 autocorrelation of the residual, the largest over joints), at least ``floor``
    (the differentiator's window: the smoothed q̈'s noise correlates over it), at most K/4."""
    K = r.shape[0]
    rho = 0.0
    for j in range(r.shape[1]):
        x = r[:, j] - r[:, j].mean()
        den = float(x @ x)
        if den > 0:
            rho = max(rho, float(x[1:] @ x[:-1]) / den)
    rho = min(rho, 0.97)
    alpha = 4 * rho**2 / (1 - rho) ** 4
    L = int(math.ceil(1.1447 * (alpha * K) ** (1 / 3)))
    return int(min(max(L, floor, 1), max(K // 4, 1)))


@guarded("identification (zerog.groundtest.identify)")
def identify(arm: Arm, design: RigDesign, q, qd, qdd, tau, *, friction: bool = True, offset: bool = True,
             rank_tol: float = 1e-6, weighted: bool = True, model=None, inertial: bool = False,
             regressor_noise=None, gate: bool = True, bounded: bool = True, hac: bool = True,
             window: int = 1, torque_noise=None, noise_gram=None) -> Identification:
    """Identify the rig's and the joints' parameters from K samples of (q, q̇, q̈, τ), each (K, n), SI.

    ``model``: the (Y, keys, τ_arm) of :func:`regressor` for these samples, when already computed.
    ``regressor_noise``: (σ_q̇ (n,) rad/s, σ_q̈ (n,) rad/s²), the noise of the differentiated angles: the
    errors-in-variables bias it puts into least squares is removed (:func:`regressor_noise_gram`; needs q).
    ``gate``: hold at design, as not identifiable, every parameter whose estimate leaves its physical bounds by more
    than its 95 % half-width, or whose half-width exceeds REL_HALF_WIDTH of its scale (:func:`parameter_scale`),
    one at a time, worst first, refitting after each (the links' inertial parameters are not gated).
    ``bounded``: the final estimate is the bounded least-squares solution (scipy.optimize.lsq_linear) within
    BOUNDS; a bound it rests on is reported in ``Parameter.bound``.
    ``hac``: the covariance is the Newey–West (HAC) sandwich over the residual's scores, bandwidth
    :func:`_bandwidth` with ``window`` (the differentiator's window, samples) as its floor; otherwise s²(YᵀWY)⁻¹.
    ``torque_noise``: (n,) the torque noise std the log implies, N·m, for the residual diagnostics (None: skipped).
    ``noise_gram``: (n, p+1, p+1) the noise Gram matrix itself, for a ``model`` that :func:`regressor_noise_gram`
    cannot rebuild (the rig-in-the-loop model of :mod:`zerog.groundtest.rigmodel`); instead of ``regressor_noise``.
    Raises IdentificationError when there are fewer samples than parameters or no parameter is identifiable.
    """
    from scipy.linalg import qr
    from scipy.stats import t as student_t

    tau = measured("tau", tau, unit="N·m (N)")
    if model is None:
        q, qd, qdd = (measured(nm, v, unit=u) for nm, v, u in (("q", q, "rad (m)"), ("q̇", qd, "rad/s (m/s)"),
                                                                ("q̈", qdd, "rad/s² (m/s²)")))
        model = regressor(arm, design, q, qd, qdd, friction=friction, offset=offset, inertial=inertial)
    Y, keys, tau_arm = model
    measured("the regressor", Y, unit="(SI)")
    keys = list(keys)
    K, n, p = Y.shape
    if K * n <= p + n:
        raise IdentificationError(f"{K} samples of {n} joints for {p} parameters; expected many more samples than "
                                  f"parameters")
    yk = tau - tau_arm
    y = yk.reshape(-1)
    A = Y.reshape(-1, p)
    prior = design.theta(arm)
    theta0 = np.array([prior[k] for k in keys])
    norms = np.linalg.norm(A, axis=0)
    zero = norms <= 1e-12 * max(norms.max(), 1e-300)
    reasons = {i: "no effect on the joint torques along this motion (its column is zero)" for i in np.flatnonzero(zero)}
    live = np.flatnonzero(~zero)
    combos = {}
    if live.size:
        # pivoted QR of the scaled regressor, done on the p×p factor S with SᵀS = AᵀA (same R up to signs;
        # a tall LAPACK QR is needlessly slow when BLAS threads oversubscribe a shared machine)
        As = A[:, live] / norms[live]
        lam, V = np.linalg.eigh(As.T @ As)
        S = np.sqrt(np.clip(lam, 0.0, None))[:, None] * V.T
        _, R, piv = qr(S, mode="economic", pivoting=True)
        dR = np.abs(np.diag(R))
        r = int(np.sum(dR > rank_tol * dR[0]))
        for i in piv[r:]:
            reasons[int(live[i])] = ("not identifiable from this motion: its torque is (numerically) a combination of "
                                     "the other parameters' (QR rank test)")
        ident = np.sort(live[piv[:r]])
        # base parameters (Gautier 1990): with R = [R11 R12], each kept parameter stands for itself plus
        # (R11⁻¹R12)·(the dependent ones), in unscaled units
        C = np.linalg.solve(R[:r, :r], R[:r, r:]) if r < live.size else np.zeros((r, 0))
        for a_, ia in enumerate(piv[:r]):
            terms = []
            for b_, ib in enumerate(piv[r:]):
                c = C[a_, b_] * norms[live[ib]] / norms[live[ia]]
                if abs(C[a_, b_]) > 1e-9:
                    terms.append((keys[int(live[ib])], float(c)))
            combos[int(live[ia])] = tuple(terms)
    else:
        ident = np.array([], int)
    if ident.size == 0:
        raise IdentificationError("no parameter has any effect on the measured torques along this motion; expected a "
                                  "motion that moves the suspended links")
    # per-joint Gram matrices of Z = [A | y]: every fit below works on them (p + 1 square), with the noise's part
    # removed when the regressor's noise is stated
    Zj = np.concatenate([Y, yk[..., None]], axis=-1)  # (K, n, p+1)
    Gm = _gram(Zj)
    if regressor_noise is not None and q is None:
        raise IdentificationError("identify: regressor_noise needs the samples' angles q; expected q with it")
    tau_rms = np.sqrt(np.mean(tau**2, axis=0))
    qd_rms = np.sqrt(np.mean(np.asarray(qd, float) ** 2, axis=0)) if qd is not None else np.ones(n)

    def fit(free, fixed_vals, Gram, w):
        """x (free,), inv (unscaled (free, free)), rss per joint (from the measured Gram), condition, s."""
        free = np.asarray(free, int)
        th = theta0.copy()
        for i, v in fixed_vals.items():
            th[i] = v
        fx = np.setdiff1d(np.arange(p), free)
        Gw = np.einsum("i,iab->ab", w**2, Gram)
        Gmw = np.einsum("i,iab->ab", w**2, Gm)

        def normal(G_):
            Af = G_[np.ix_(free, free)]
            bf = G_[free, p] - G_[np.ix_(free, fx)] @ th[fx]
            return Af, bf

        Af, bf = normal(Gw)
        sc = np.sqrt(np.abs(np.diag(normal(Gmw)[0])))
        sc = np.where(sc > 0, sc, 1.0)
        As_ = Af / np.outer(sc, sc)
        ev = np.linalg.eigvalsh(As_)
        cond = float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf
        inv = np.linalg.pinv(As_) / np.outer(sc, sc) if ev[0] <= 0 else np.linalg.inv(As_) / np.outer(sc, sc)
        x = inv @ bf
        th[free] = x
        # rss per joint of the actual residual, from the measured Gram matrices
        z = np.append(-th, 1.0)
        rss = np.einsum("a,iab,b->i", z, Gm, z)
        return x, inv, np.maximum(rss, 0.0), cond, th

    # plain weighted least squares of the rank-identifiable set: the comparison, and the weights
    x0, _, rss0, cond_all, th_ls = fit(ident, {}, Gm, np.ones(n))
    dof_j = max(K - ident.size / n, 1.0)
    sig0 = np.sqrt(rss0 / dof_j)
    w = 1.0 / np.maximum(sig0, 1e-12 * max(sig0.max(), 1e-300)) if weighted else np.ones(n)
    _, _, _, _, th_ls = fit(ident, {}, Gm, w)
    Gc, compensated, qdd_var = Gm, False, None
    if regressor_noise is not None:
        # the noise's Gram matrix (its quadratic form at [θ, −1] / K is the residual variance it adds)
        Cn, _ = regressor_noise_gram(arm, design, q, keys, *regressor_noise, inertial=inertial)
        Gc, compensated = Gm - Cn, True
    elif noise_gram is not None:
        Cn = np.asarray(noise_gram, float)
        Gc, compensated = Gm - Cn, True
    # the weak combinations: eigenvectors of the unit-column normal matrix whose singular value is below
    # the largest / COND_LIMIT
    weak = []
    Gw_all = np.einsum("i,iab->ab", w**2, Gm)[np.ix_(ident, ident)]
    scl = np.sqrt(np.diag(Gw_all))
    lam, V = np.linalg.eigh(Gw_all / np.outer(scl, scl))
    for e_, v_ in zip(lam, V.T):
        if e_ > 0 and math.sqrt(lam[-1] / e_) > COND_LIMIT:
            big = np.flatnonzero(np.abs(v_) >= 0.2)
            big = big[np.argsort(-np.abs(v_[big]))]
            weak.append(tuple((keys[int(ident[b])], float(v_[b] * np.sign(v_[big[0]]))) for b in big))
    t95 = float(student_t.ppf(0.975, max(K * n - ident.size, 1)))
    free = list(ident)
    held = {}
    # a held parameter's prior variance: (its scale)² about its design (parameter_scale with the design as estimate)
    prior_var = np.array([parameter_scale(k, theta0[i], theta0[i], design, arm, tau_rms, qd_rms) ** 2
                          if k[0] != "l" else 0.0 for i, k in enumerate(keys)])

    def covariance(free_, th_, inv):
        """(cov of the free parameters, residual (K, n), HAC bandwidth): the Newey–West sandwich inv·Ω·inv over the
        scores s_k = Σ_i w_i² Y[k, i]·r[k, i] (``hac``), else s²·inv (s²·inv·G·inv when noise-compensated)."""
        free_ = np.asarray(free_, int)
        dof_ = max(K * n - free_.size, 1)
        r_ = yk - np.einsum("knp,p->kn", Y, th_)
        if hac:
            Sc = np.einsum("kip,ki->kp", Y[:, :, free_], (w**2)[None, :] * r_)
            L_ = _bandwidth(r_, window)
            cv = inv @ _newey_west(Sc, L_) @ inv * (K * n / dof_)
        else:
            L_ = 0
            s2 = float(np.sum(w**2 * np.sum(r_**2, axis=0)) / dof_)
            Gmw_ = np.einsum("i,iab->ab", w**2, Gm)[np.ix_(free_, free_)]
            cv = s2 * (inv @ Gmw_ @ inv if compensated else inv)
        if held:
            # consider covariance (B. D. Tapley, B. E. Schutz & G. H. Born, "Statistical Orbit Determination",
            # 2004, section 6.5): a parameter held at its design is uncertain by its prior σ; the free estimates move
            # with it by ∂x/∂θ_h = −inv·G_fh
            h = np.array(sorted(held), int)
            Gw_ = np.einsum("i,iab->ab", w**2, Gc)
            B = -inv @ Gw_[np.ix_(free_, h)]
            cv = cv + (B * prior_var[h]) @ B.T
        return cv, r_, L_

    def stds(inv, th_, free_):
        return np.sqrt(np.maximum(np.diag(covariance(free_, th_, inv)[0]), 0.0))

    while True:
        x, inv, rss, cond, th = fit(free, held, Gc, w)
        if not gate or len(free) == 1:
            break
        s = stds(inv, th, free)
        worst, score, why = None, 0.0, ""
        for a_, i in enumerate(free):
            key = keys[i]
            if key[0] == "l" or combos.get(i):
                continue
            tw = t95 * s[a_]
            lo, hi = BOUNDS.get(key[2], (-math.inf, math.inf))
            if x[a_] < lo - tw or x[a_] > hi + tw:
                sc_ = abs(x[a_] - (lo if x[a_] < lo else hi)) / max(tw, 1e-300)
                if sc_ > score:
                    worst, score = i, sc_
                    why = (f"its estimate {x[a_]:.4g} {UNITS[key[2]]} (95 % interval [{x[a_] - tw:.4g}, "
                           f"{x[a_] + tw:.4g}]) is outside its physical bounds [{lo:g}, {hi:g}]: the model does not "
                           f"explain it from this log")
        if worst is None:
            break
        reasons[worst] = why
        held[worst] = theta0[worst]
        free.remove(worst)
    free = np.array(free, int)
    active = {}
    if bounded:
        lo = np.array([BOUNDS.get(keys[i][2], (-math.inf, math.inf))[0] if not combos.get(i) and keys[i][0] != "l"
                       else -math.inf for i in free])
        hi = np.array([BOUNDS.get(keys[i][2], (-math.inf, math.inf))[1] if not combos.get(i) and keys[i][0] != "l"
                       else math.inf for i in free])
        if np.any(x < lo) or np.any(x > hi):
            from scipy.optimize import lsq_linear

            # the same quadratic as the fit: ‖L x − c‖² with LᵀL = A_f, Lᵀc = b_f (Cholesky of the noise-compensated
            # normal matrix, unit columns)
            Gw = np.einsum("i,iab->ab", w**2, Gc)
            fx = np.setdiff1d(np.arange(p), free)
            Af = Gw[np.ix_(free, free)]
            bf = Gw[free, p] - Gw[np.ix_(free, fx)] @ theta0[fx]
            sc = np.sqrt(np.abs(np.diag(Af)))
            sc = np.where(sc > 0, sc, 1.0)
            # a square root of the (noise-compensated, so possibly not quite positive) normal matrix: LᵀL = A_f
            lam_b, V_b = np.linalg.eigh(0.5 * (Af + Af.T) / np.outer(sc, sc))
            lam_b = np.maximum(lam_b, 1e-14 * max(float(lam_b[-1]), 1e-300))
            Ls = np.sqrt(lam_b)[:, None] * V_b.T
            cs = (V_b.T @ (bf / sc)) / np.sqrt(lam_b)
            sol = lsq_linear(Ls, cs, bounds=(lo * sc, hi * sc), method="bvls", tol=1e-12)
            xb = sol.x / sc
            for a_, i in enumerate(free):
                if sol.active_mask[a_] < 0:
                    active[int(i)] = (float(lo[a_]), "lower")
                elif sol.active_mask[a_] > 0:
                    active[int(i)] = (float(hi[a_]), "upper")
                elif x[a_] < lo[a_] and xb[a_] <= lo[a_] + 1e-9 * max(abs(lo[a_]), abs(x[a_]), 1e-300):
                    active[int(i)] = (float(lo[a_]), "lower")  # on its bound, the solver's mask notwithstanding
                elif x[a_] > hi[a_] and xb[a_] >= hi[a_] - 1e-9 * max(abs(hi[a_]), abs(x[a_]), 1e-300):
                    active[int(i)] = (float(hi[a_]), "upper")
            if active:
                s_unc = stds(inv, th, free)
                unc = {int(i): (float(x[a_]), float(s_unc[a_])) for a_, i in enumerate(free)}
                keep_free = np.array([i for i in free if int(i) not in active], int)
                x, inv, rss, cond, th = fit(keep_free, {i: v for i, (v, _) in active.items()}, Gc, w)
                free_all, free = free, keep_free
    dof = int(max(K * n - free.size - len(active), 1))
    cov_i, res, L = covariance(free, th, inv)
    sig_final = np.sqrt(np.sum(res**2, axis=0) / dof_j)
    wide = {}
    if gate:
        # reported, not held: the other estimates and the orbit prediction keep the fit with it free (holding a
        # parameter the motion does not determine at a design that may be wrong would bias the others)
        for a_, i in enumerate(free):
            key = keys[i]
            if key[0] == "l":
                continue
            tw = t95 * math.sqrt(max(cov_i[a_, a_], 0.0))
            scale = parameter_scale(key, theta0[i], x[a_], design, arm, tau_rms, qd_rms)
            if tw > REL_HALF_WIDTH * scale:
                wide[int(i)] = (f"its 95 % half-width {tw:.3g} {UNITS[key[2]]} is more than {REL_HALF_WIDTH:g} of its "
                                f"scale {scale:.3g} {UNITS[key[2]]}: the motion does not separate it (estimate "
                                f"{x[a_]:.4g} ± {tw:.3g}, not reported as identified; kept in the fit)")
        for i, (v, _) in active.items():
            tw = t95 * unc[i][1]
            scale = parameter_scale(keys[i], theta0[i], v, design, arm, tau_rms, qd_rms)
            if tw > REL_HALF_WIDTH * scale:
                wide[int(i)] = (f"its 95 % half-width {tw:.3g} {UNITS[keys[i][2]]} is more than {REL_HALF_WIDTH:g} of "
                                f"its scale {scale:.3g} {UNITS[keys[i][2]]}: the motion does not separate it (held at "
                                f"its physical bound {v:g} in the fit)")
    cov = np.zeros((p, p))
    cov[np.ix_(free, free)] = cov_i
    fset = set(free.tolist())
    params = []
    for i, key in enumerate(keys):
        combo = combos.get(i, ())
        d0 = float(theta0[i] + sum(c * prior[k] for k, c in combo))
        vls = float(th_ls[i] + sum(c * prior[k] for k, c in combo)) if i in set(ident.tolist()) else None
        if i in fset and combo and key[0] != "l":
            # a rig or joint parameter the motion only gives in a combination with others: not identified itself
            s = float(math.sqrt(max(cov[i, i], 0.0)))
            v = float(th[i] + sum(c * prior[k] for k, c in combo))
            text = Parameter(key, "", 0.0, None, None, None, False, "", combo).combination_text()
            params.append(Parameter(key, UNITS[key[2]], float(theta0[i]), None, None, None, False,
                                    f"not separable from this motion: only the combination {text} = {v:.4g} ± "
                                    f"{t95 * s:.3g} (95 %) is determined (the others at design); held in the fit",
                                    combo, value_ls=vls))
        elif i in wide:
            params.append(Parameter(key, UNITS[key[2]], d0, None, None, None, False, wide[i], combo, value_ls=vls))
        elif i in fset:
            s = float(math.sqrt(max(cov[i, i], 0.0)))
            # the estimate of the base parameter θ_i + Σ c·θ_j, from θ_i's estimate with the θ_j at design
            v = float(th[i] + sum(c * prior[k] for k, c in combo))
            params.append(Parameter(key, UNITS[key[2]], d0, v, s, (v - t95 * s, v + t95 * s), True, "", combo,
                                    far_from_design=_far(key, d0, v), value_ls=vls))
        elif i in active:
            v, side = active[i]
            xu, su = unc[i]
            lo_b, hi_b = BOUNDS[key[2]]
            ci = (max(xu - t95 * su, lo_b), min(xu + t95 * su, hi_b))
            params.append(Parameter(key, UNITS[key[2]], d0, v, su, ci, True, "", combo,
                                    bound=f"{side} bound {v:g} {UNITS[key[2]]} active (unconstrained estimate "
                                          f"{xu:.4g})", far_from_design=_far(key, d0, v), value_ls=vls))
        else:
            params.append(Parameter(key, UNITS[key[2]], float(theta0[i]), None, None, None, False,
                                    reasons.get(i, "not identifiable from this motion") + "; held at its design value",
                                    value_ls=vls))
    if active:
        for i in active:
            cov[i, i] = unc[i][1] ** 2
    diag = None
    if torque_noise is not None:
        if compensated:
            zt = np.append(th, -1.0)
            qdd_var = np.einsum("a,iab,b->i", zt, Cn, zt) / K  # Σ_j σ_j²·mean_k (∂(τ_arm + Yθ)/∂q̈_j)² (+ q̇'s)
        diag = residual_diagnostics(res, np.asarray(torque_noise, float), qdd_var, window, L, np.std(tau, axis=0))
    return Identification(tuple(params), th, cov, tuple(keys), sig_final, int(free.size + len(active)), cond, dof,
                          t95, design, rank_tol, cond_all, tuple(weak), th_ls, diag, compensated)


def residual_diagnostics(res, torque_noise, qdd_var, window, hac_lags, tau_scale):
    """:class:`Diagnostics` of the residual ``res`` (K, n) (see its docstring). qdd_var (n,) or None: the residual
    variance the differentiated angles' noise adds (:func:`regressor_noise_gram`), (N·m)²; tau_scale (n,) the
    torques' std, N·m."""
    from scipy.stats import chi2, jarque_bera

    K, n = res.shape
    rms = np.sqrt(np.mean(res**2, axis=0))
    var = torque_noise**2 + (0.0 if qdd_var is None else qdd_var)
    implied = np.sqrt(var)
    ratio = rms / np.maximum(implied, 1e-300)
    model_error = np.sqrt(np.maximum(rms**2 - implied**2, 0.0))
    # whiteness beyond the differentiator's window: the smoothed q̈'s noise makes the residual a moving average of
    # order qm = window − 1, so its autocorrelations ρ_h vanish for h > qm; their sample values at the m lags
    # qm+1 … qm+m are jointly normal with Bartlett's covariance V_ab = (1/K)·Σ_|l|≤qm ρ_l·ρ_(l + h_b − h_a)
    # (M. S. Bartlett, J. R. Stat. Soc. Suppl. 8, 1946), ρ_l (|l| ≤ qm) from the sample; ρ̂ᵀV⁻¹ρ̂ ~ χ²_m
    qm, m_l = max(window - 1, 0), 20
    lo_lag, hi_lag = qm + 1, qm + m_l
    wp, npv = np.ones(n), np.ones(n)
    for j in range(n):
        x = res[:, j] - res[:, j].mean()
        den = float(x @ x)
        if den <= 0 or K <= hi_lag + 10:
            continue
        f = np.fft.rfft(x, 2 * K)
        acf = np.fft.irfft(f * np.conj(f))[:hi_lag + 1] / den  # Σ_k x_k x_(k+h) / Σ x², h = 0 … hi_lag
        rho_in = np.concatenate([acf[qm:0:-1], acf[:qm + 1]])  # ρ_l, l = −qm … qm
        full = np.zeros(2 * qm + 1 + 2 * m_l)
        full[m_l:m_l + rho_in.size] = rho_in  # ρ_l for l = −qm − m_l … qm + m_l, zero beyond qm
        # V depends on b − a only: its 2m − 1 distinct entries, then the Toeplitz matrix
        vs = np.array([float(np.sum(rho_in * full[m_l + sh:m_l + sh + rho_in.size])) / K
                       for sh in range(-(m_l - 1), m_l)])
        ab = np.arange(m_l)
        V = vs[ab[None, :] - ab[:, None] + m_l - 1]
        r_hat = acf[lo_lag:hi_lag + 1]
        try:
            stat = float(r_hat @ np.linalg.solve(V, r_hat))
        except np.linalg.LinAlgError:
            continue
        wp[j] = float(chi2.sf(stat, m_l))
        npv[j] = float(jarque_bera(x).pvalue)
    explains = bool(np.all(ratio <= RATIO_EXPLAINS) and np.all(wp >= WHITENESS_P))
    refuse = bool(np.any((ratio > RATIO_REFUSE) & (model_error > REFUSE_FRACTION * tau_scale)))
    return Diagnostics(rms, implied, ratio, model_error, wp, npv, (lo_lag, hi_lag), explains, refuse, int(hac_lags))
