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
rows of joint j are weighted by 1/σ_j and solved again; the covariance of θ
is s²·(YᵀWY)⁻¹ (s²: the weighted residual variance) and the intervals are
θ ± t(0.975, N − p)·σ_θ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..arm import COULOMB_SMOOTHING, Arm
from ..errors import IdentificationError, NameLookupError
from ..fields import Ground, Loads, Offload, loads

__all__ = ["RigDesign", "Parameter", "Identification", "regressor", "identify", "JOINT_PARAMS", "SUSPENSION_PARAMS"]

SUSPENSION_PARAMS = ("net_lift", "hook_mass", "reflected_mass")
JOINT_PARAMS = ("viscous", "coulomb", "offset")
#: a link's standard inertial parameters, link frame i, inertia about the frame's origin (tensor entries)
LINK_PARAMS = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
UNITS = {"net_lift": "N", "hook_mass": "kg", "reflected_mass": "kg", "viscous": "N·m·s/rad", "coulomb": "N·m",
         "offset": "N·m", "XX": "kg·m²", "XY": "kg·m²", "XZ": "kg·m²", "YY": "kg·m²", "YZ": "kg·m²", "ZZ": "kg·m²",
         "MX": "kg·m", "MY": "kg·m", "MZ": "kg·m", "M": "kg", "rotation_lag": "s", "linear_lag": "s"}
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

    @classmethod
    def from_rig(cls, arm: Arm, rig, g: float) -> "RigDesign":
        """From a :class:`zerog.rig.Rig`: the compound field it realises in its ideal limit (``Rig.field``),
        and the boom's geometry and servo lags (:func:`servo_lag` of the rotation and the linear servos; 0 for an
        ideal rig)."""
        from dataclasses import replace

        from ..kinematics import frames, joint_axes

        base = cls.from_field(arm, rig.field(arm, g))
        zeros = np.zeros(arm.n)
        _, o = joint_axes(arm, zeros)
        x1 = frames(arm, zeros)[1, :3, 0]
        lags = (0.0, 0.0) if rig.ideal else tuple(servo_lag(s, rig.measurement) for s in (rig.rotation, rig.linear))
        boom = (o[0, :2].copy(), math.atan2(x1[1], x1[0]), float(np.array(arm.base)[2, 3]) + rig.boom_height,
                np.array(lags))
        return replace(base, boom=boom)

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
        if sc.rig is not None:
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
            out[("j", j, "offset")] = 0.0
            m, c = float(lk.mass), np.asarray(lk.com, float)
            I0 = np.asarray(lk.inertia, float) + m * (c @ c * np.eye(3) - np.outer(c, c))  # about the frame origin
            for name, (a, b) in _TENSOR.items():
                out[("l", j, name)] = float(I0[a, b])
            for name, v in zip(("MX", "MY", "MZ"), m * c):
                out[("l", j, name)] = float(v)
            out[("l", j, "M")] = m
        if self.boom is not None:
            out[("r", 0, "rotation_lag")], out[("r", 0, "linear_lag")] = (float(x) for x in self.boom[3])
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
    from ..kinematics import frames, jacobian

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
    from ..dynamics.rnea import rnea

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


@dataclass(frozen=True)
class Parameter:
    """One parameter: its estimate, std and 95 % interval, or why it is not identified."""

    key: tuple
    unit: str
    design: float
    value: float | None
    std: float | None
    ci95: tuple[float, float] | None
    identified: bool
    reason: str = ""
    combination: tuple = ()

    @property
    def name(self) -> str:
        return label(self.key)

    def combination_text(self) -> str:
        """What the estimate stands for when other parameters share its effect: "θ + c·θ' + …" (base parameter)."""
        if not self.combination:
            return self.name
        return self.name + "".join(f" {'+' if c >= 0 else '−'} {abs(c):.6g}·{label(k)}" for k, c in self.combination)


@dataclass(frozen=True, eq=False)
class Identification:
    """What the test says about the rig and the joints (see the module docstring).

    Attributes
    ----------
    parameters : every parameter, identified or named as not identifiable
    theta, cov : the full parameter vector (design values where not identified) and its covariance
        (zero rows/columns where not identified)
    keys : parameter keys in theta's order
    sigma_tau : (n,) each joint's residual std, N·m (the measurement noise estimate)
    rank, condition : rank of the scaled regressor and its condition number (identified columns)
    dof : N − p, degrees of freedom of the residual
    t95 : the t quantile used for the intervals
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

    def __getitem__(self, key) -> Parameter:
        for p in self.parameters:
            if p.key == key or p.name == key:
                return p
        raise NameLookupError(f"no parameter {key!r}; expected one of: {', '.join(p.key for p in self.parameters)}")

    def linear(self, c: np.ndarray) -> tuple[float, float]:
        """Value and std of the linear combination c·θ."""
        c = np.asarray(c, float)
        return float(c @ self.theta), float(math.sqrt(max(c @ self.cov @ c, 0.0)))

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
            lift_ok = i_lift is not None and self.parameters[i_lift].identified
            entry = {
                "suspension": k + 1, "link": d.links[k] + 1,
                "unloading_error": _est(-R / W, sR / W, self.t95, lift_ok),
                "unloading_error_design": float(d.delta[k]),
                "residual_force_N": _est(R, sR, self.t95, lift_ok),
                "residual_force_design_N": float(-d.delta[k] * W),
                "static_force_N": _est(T, sT, self.t95, lift_ok and self.parameters[i_hook].identified),
                "static_force_design_N": float(d.static_force[k]),
                "carried_weight_N": float(W),
            }
            for name in ("hook_mass", "reflected_mass"):
                p = self.parameters[idx[("s", k, name)]]
                entry[f"{name}_kg"] = _est(p.value, p.std, self.t95, p.identified, p.reason)
                entry[f"{name}_design_kg"] = p.design
            out.append(entry)
        return out


def _est(v, s, t95, ok, reason: str = "") -> dict:
    if not ok or v is None:
        return {"identified": False, "reason": reason or "not identifiable from this motion"}
    return {"value": float(v), "std": float(s), "ci95": [float(v - t95 * s), float(v + t95 * s)], "identified": True}


def identify(arm: Arm, design: RigDesign, q, qd, qdd, tau, *, friction: bool = True, offset: bool = True,
             rank_tol: float = 1e-6, weighted: bool = True, model=None, inertial: bool = False) -> Identification:
    """Identify the rig's and the joints' parameters from K samples of (q, q̇, q̈, τ), each (K, n), SI.

    ``model``: the (Y, keys, τ_arm) of :func:`regressor` for these samples, when already computed
    (q, qd, qdd are then not used).
    Raises IdentificationError when there are fewer samples than parameters or no parameter is identifiable.
    """
    from scipy.linalg import cho_factor, cho_solve, qr
    from scipy.stats import t as student_t

    tau = np.asarray(tau, float)
    if model is None:
        model = regressor(arm, design, q, qd, qdd, friction=friction, offset=offset, inertial=inertial)
    Y, keys, tau_arm = model
    K, n, p = Y.shape
    if K * n <= p + n:
        raise IdentificationError(f"{K} samples of {n} joints for {p} parameters; expected many more samples than "
                                  f"parameters")
    y = (tau - tau_arm).reshape(-1)
    A = Y.reshape(-1, p)
    prior = design.theta(arm)
    theta0 = np.array([prior[k] for k in keys])
    norms = np.linalg.norm(A, axis=0)
    zero = norms <= 1e-12 * max(norms.max(), 1e-300)
    reasons = {i: "no effect on the joint torques along this motion (its column is zero)" for i in np.flatnonzero(zero)}
    live = np.flatnonzero(~zero)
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
        combos = {}
        for a_, ia in enumerate(piv[:r]):
            terms = []
            for b_, ib in enumerate(piv[r:]):
                c = C[a_, b_] * norms[live[ib]] / norms[live[ia]]
                if abs(C[a_, b_]) > 1e-9:
                    terms.append((keys[int(live[ib])], float(c)))
            combos[int(live[ia])] = tuple(terms)
    else:
        ident = np.array([], int)
        combos = {}
    if ident.size == 0:
        raise IdentificationError("no parameter has any effect on the measured torques along this motion; expected a "
                                  "motion that moves the suspended links")
    fixed = np.setdiff1d(np.arange(p), ident)
    yb = y - A[:, fixed] @ theta0[fixed]
    Ai = A[:, ident]
    sc = np.linalg.norm(Ai, axis=0)

    def solve(Aw, yw):
        """Least squares by the normal equations of the unit-norm columns (their condition number is reported)."""
        As_ = Aw / sc
        G_ = As_.T @ As_
        c_ = cho_factor(G_)
        x_ = cho_solve(c_, As_.T @ yw) / sc
        inv_ = cho_solve(c_, np.eye(G_.shape[0])) / np.outer(sc, sc)
        ev = np.linalg.eigvalsh(G_)
        return x_, inv_, float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    x, _, _ = solve(Ai, yb)
    res = (yb - Ai @ x).reshape(K, n)
    dof_j = K - ident.size / n
    sigma = np.sqrt(np.sum(res**2, axis=0) / max(dof_j, 1.0))
    if weighted:
        w = 1.0 / np.maximum(sigma, 1e-12 * max(sigma.max(), 1e-300))
    else:
        w = np.ones(n)
    W = np.tile(w, K)
    x, inv, cond = solve(Ai * W[:, None], yb * W)
    res_w = (yb - Ai @ x) * W
    dof = K * n - ident.size
    s2 = float(res_w @ res_w / dof)
    cov_i = s2 * inv
    sig_final = np.sqrt(np.sum(((yb - Ai @ x).reshape(K, n)) ** 2, axis=0) / max(dof_j, 1.0))
    t95 = float(student_t.ppf(0.975, dof))
    theta = theta0.copy()
    theta[ident] = x
    cov = np.zeros((p, p))
    cov[np.ix_(ident, ident)] = cov_i
    params = []
    for i, key in enumerate(keys):
        if i in set(ident.tolist()):
            s = float(math.sqrt(max(cov[i, i], 0.0)))
            combo = combos.get(i, ())
            # the estimate of the base parameter θ_i + Σ c·θ_j, from θ_i's estimate with the θ_j at design
            v = float(theta[i] + sum(c * prior[k] for k, c in combo))
            params.append(Parameter(key, UNITS[key[2]], float(theta0[i] + sum(c * prior[k] for k, c in combo)), v, s,
                                    (v - t95 * s, v + t95 * s), True, "", combo))
        else:
            params.append(Parameter(key, UNITS[key[2]], float(theta0[i]), None, None, None, False,
                                    reasons.get(i, "not identifiable from this motion") + "; held at its design value"))
    return Identification(tuple(params), theta, cov, tuple(keys), sig_final, int(ident.size), cond, int(dof), t95,
                          design, rank_tol)
