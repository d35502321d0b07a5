"""The excitation's condition number against a regressor built here by finite differences of a torque model.

``zerog excite`` reports the condition number of the identification regressor along the designed motion
(columns scaled to unit norm). Here the regressor is rebuilt without :mod:`zerog.groundtest.identification`:
each column is the derivative, by finite differences, of the joint torques the ground test needs with
respect to one parameter, the torques from :func:`zerog.inverse_dynamics` (Newton–Euler):

    τ(θ) = ID(arm, Offload(hooks m_h, reflected masses M_r, lifts T_s), q, q̇, q̈, external = tilted cables)
           + b·q̇ + τc·tanh(q̇/ε) + o

per suspension k (paper-rig: links 2 and 3, at their centres of mass): ``net_lift`` T_s,k − m_h,k·g (N; the
Offload field's unloading error δ_k set so that (1 + δ_k)(m_k + m_h,k)·g − m_h,k·g is that value),
``hook_mass`` m_h,k (kg, at fixed net lift), ``reflected_mass`` M_r,k (kg); for the boom, ``rotation_lag``
and ``linear_lag`` (s): the carriage sits where a servo that lags its command by that time would
put it, ψ_c = ψ − τ_rot·q̇1 and r_c = r − τ_lin·ṙ (r the point's radius along the boom, ṙ its rate), on its
track y across the boom, at the pulleys' height H; the cable pulls the link with the design's static
tension T_s along (c − p)/|c − p|, applied to ID as an external force at the point (its tilt from vertical,
the vertical part being the field's lift); per joint ``viscous`` b, ``coulomb`` τc, ``offset`` o
(zerog.arm.friction_torque of an arm with those coefficients, and a constant).

The model is exactly linear in every parameter but the two lags (masses and forces enter Newton–Euler
linearly; friction is linear in b and τc): forward differences with a unit-scale step, whose error is
round-off only, ≈ ε·|τ|/h. The lags enter through a rotation and a normalisation: central differences at
zero lag with h = 1e-5 s (≈ ε^(1/3) times the lag at which the carriage offset τ·v reaches the cable
length, ~1 s here), truncation O(h²). The time derivative ṙ is a central difference along the motion,
r(q + s·q̇) − r(q − s·q̇) over 2s, s = 1e-5 s.

Tolerance: each column's error is estimated a posteriori as |D(h) − D(2h)| plus the round-off bound; their
relative sizes ρ_c bound the change of the unit-norm matrix, ‖ΔA‖₂ ≤ e = (Σ (2ρ_c)²)^½, so
|Δκ|/κ ≤ e·(1/σ_min + 1/σ_max); the code's κ from the Gram matrix's eigenvalues carries ~p·ε·κ² more.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from zerog import ExternalWrench
from zerog.arm import friction_torque
from zerog.dynamics import inverse_dynamics
from zerog.fields import Offload
from zerog.kinematics import frames

EPS = np.finfo(float).eps
SUSPENDED = (1, 2)  # 0-based links of paper-rig's [[rig.suspension]] (links 2 and 3)
HOOK = (0.1, 0.1)  # kg, paper-rig's hook masses
REFLECTED = (3.0, 2.0)  # kg, its balance beams' reflected masses
DELTA = -0.005  # its unloading error
BOOM_HEIGHT = 3.0
H_LAG = 1e-5  # s
S_TIME = 1e-5  # s

KEYS = ([("s", k, nm) for k in range(2) for nm in ("net_lift", "hook_mass", "reflected_mass")]
        + [("r", 0, "rotation_lag"), ("r", 0, "linear_lag")]
        + [("j", j, nm) for j in range(3) for nm in ("viscous", "coulomb", "offset")])


class TorqueModel:
    """τ(θ) (K, n) along one motion, θ a dict over KEYS (see the module docstring)."""

    def __init__(self, arm, g, q, qd, qdd):
        self.arm, self.g, self.q, self.qd, self.qdd = arm, g, q, qd, qdd
        base = np.asarray(arm.base, float)
        assert np.allclose(base[:3, 2], [0, 0, 1])  # joint 1 (standard D-H: frame 0's z) vertical
        self.o = base[:2, 3]
        x1 = frames(arm, np.zeros(arm.n))[1, :3, 0]
        self.psi0 = math.atan2(x1[1], x1[0])
        self.H = base[2, 3] + BOOM_HEIGHT
        self.m = [arm.links[i].mass for i in SUSPENDED]
        self.Ts = [(1 + DELTA) * (m + h) * g for m, h in zip(self.m, HOOK)]  # each beam's static tension
        P = self.points(q)
        psi = q[:, 0] + self.psi0
        e, f = self._ef(psi)
        rel = P[:, :, :2] - self.o
        self.r = np.einsum("kmi,ki->km", rel, e)
        self.y = np.einsum("kmi,ki->km", rel, f)
        Pp, Pm = self.points(q + S_TIME * qd), self.points(q - S_TIME * qd)
        ep, _ = self._ef(q[:, 0] + S_TIME * qd[:, 0] + self.psi0)
        em, _ = self._ef(q[:, 0] - S_TIME * qd[:, 0] + self.psi0)
        self.rdot = (np.einsum("kmi,ki->km", Pp[:, :, :2] - self.o, ep)
                     - np.einsum("kmi,ki->km", Pm[:, :, :2] - self.o, em)) / (2 * S_TIME)
        self.P = P

    @staticmethod
    def _ef(psi):
        return (np.stack([np.cos(psi), np.sin(psi)], -1), np.stack([-np.sin(psi), np.cos(psi)], -1))

    def points(self, q):
        F = frames(self.arm, q)
        return np.stack([np.einsum("kij,j->ki", F[:, i + 1, :3, :3], np.asarray(self.arm.links[i].com))
                         + F[:, i + 1, :3, 3] for i in SUSPENDED], axis=1)

    def design(self) -> dict:
        th = {}
        for k, i in enumerate(SUSPENDED):
            th[("s", k, "net_lift")] = self.Ts[k] - HOOK[k] * self.g
            th[("s", k, "hook_mass")] = HOOK[k]
            th[("s", k, "reflected_mass")] = REFLECTED[k]
        th[("r", 0, "rotation_lag")] = th[("r", 0, "linear_lag")] = 0.0
        for j in range(self.arm.n):
            th[("j", j, "viscous")] = th[("j", j, "coulomb")] = th[("j", j, "offset")] = 0.0
        return th

    def __call__(self, th: dict) -> np.ndarray:
        arm, n, g = self.arm, self.arm.n, self.g
        hooks, refl, delta = [0.0] * n, [0.0] * n, [0.0] * n
        for k, i in enumerate(SUSPENDED):
            mh = th[("s", k, "hook_mass")]
            hooks[i], refl[i] = mh, th[("s", k, "reflected_mass")]
            delta[i] = (th[("s", k, "net_lift")] + mh * g) / ((self.m[k] + mh) * g) - 1.0
        field = Offload(added_mass=tuple(hooks), unloading_error=tuple(delta), g=g, suspended=SUSPENDED,
                        reflected_mass=tuple(refl))
        # the cables' tilt: carriages where lagging servos put them
        K = self.q.shape[0]
        psi_c = self.q[:, 0] + self.psi0 - th[("r", 0, "rotation_lag")] * self.qd[:, 0]
        e, f = self._ef(psi_c)
        force = np.zeros((K, n, 3))
        for k, i in enumerate(SUSPENDED):
            r_c = self.r[:, k] - th[("r", 0, "linear_lag")] * self.rdot[:, k]
            c = np.column_stack([self.o + r_c[:, None] * e + self.y[:, k, None] * f, np.full(K, self.H)])
            d = c - self.P[:, k]
            u = d / np.linalg.norm(d, axis=1)[:, None]
            force[:, i] = self.Ts[k] * (u - [0.0, 0.0, 1.0])
        wrench = ExternalWrench(force=force, point=np.array([lk.com for lk in arm.links], float))
        tau = inverse_dynamics(arm, field, self.q, self.qd, self.qdd, method="rnea", external=wrench)
        links = [dataclasses.replace(lk, viscous=th[("j", j, "viscous")], coulomb=th[("j", j, "coulomb")])
                 for j, lk in enumerate(arm.links)]
        tau = tau + friction_torque(dataclasses.replace(arm, links=tuple(links)), self.qd)
        return tau + np.array([th[("j", j, "offset")] for j in range(n)])


STEPS = {"net_lift": 1.0, "hook_mass": 0.05, "reflected_mass": 1.0, "viscous": 1.0, "coulomb": 1.0, "offset": 1.0}


def fd_regressor(model: TorqueModel):
    """(Y (K, n, p) by finite differences, per-column error estimates (p,) in the Frobenius norm)."""
    th0 = model.design()
    tau0 = model(th0)
    cols, errs = [], []
    for key in KEYS:
        name = key[2]

        def at(dx):
            th = dict(th0)
            th[key] = th0[key] + dx
            return model(th)

        if name in STEPS:  # exactly linear: forward difference, round-off only
            h = STEPS[name]
            t1, t2 = at(h), at(2 * h)
            D, D2 = (t1 - tau0) / h, (t2 - tau0) / (2 * h)
            rnd = 8 * EPS * np.linalg.norm(np.abs(tau0) + np.abs(t2)) / h
        else:  # the lags: central at zero lag
            h = H_LAG
            tp, tm, tp2, tm2 = at(h), at(-h), at(2 * h), at(-2 * h)
            D, D2 = (tp - tm) / (2 * h), (tp2 - tm2) / (4 * h)
            rnd = 8 * EPS * np.linalg.norm(np.abs(tp2) + np.abs(tm2)) / h
        cols.append(D)
        errs.append(np.linalg.norm(D - D2) + rnd)
    return np.stack(cols, axis=-1), np.array(errs)


def condition_and_tolerance(Y, err):
    """κ of the unit-norm columns by SVD, and the bound on |Δκ| from the columns' FD errors (module docstring)."""
    A = Y.reshape(-1, Y.shape[-1])
    nrm = np.linalg.norm(A, axis=0)
    assert np.all(nrm > 0)
    s = np.linalg.svd(A / nrm, compute_uv=False)
    kappa = s[0] / s[-1]
    e = math.sqrt(float(np.sum((2 * err / nrm) ** 2)))
    p = A.shape[1]
    rel = e * (1 / s[-1] + 1 / s[0]) + 8 * p * EPS * kappa**2
    return kappa, rel * kappa, e


@pytest.fixture(scope="module")
def designed():
    from zerog.scenario import load
    from zerog.groundtest.excitation import design_excitation

    sc = load("paper-rig")
    samples = 24
    ex = design_excitation(sc, harmonics=1, samples=samples, maxiter=3, starts=1, period=10.0)
    return sc, ex, samples


def test_keys_are_the_modelled_parameters(designed):
    """The regressor the excitation conditions holds exactly the parameters modelled here (order aside)."""
    from zerog.groundtest.identification import RigDesign, regressor

    sc, ex, _ = designed
    q, qd, qdd = ex.trajectory(np.linspace(0, 5, 7))
    _, keys, tau_arm = regressor(sc.arm, RigDesign.from_scenario(sc), q, qd, qdd, with_arm=False)
    assert sorted(keys) == sorted(KEYS) and tau_arm is None


def test_excitation_condition_number(designed):
    """The designed motion's κ as reported against κ of the FD regressor, on the instants the design
    evaluates it: the 4× finer grid of 4·samples instants over one period of the periodic part (the
    ramps in and out of it excluded: excitation module)."""
    sc, ex, samples = designed
    tr = ex.periodic
    tt = np.arange(4 * samples) / tr.f0 / (4 * samples)
    q, qd, qdd = tr(tt)
    Y, err = fd_regressor(TorqueModel(sc.arm, sc.field.g, q, qd, qdd))
    kappa, tol, e = condition_and_tolerance(Y, err)
    assert e < 1e-6 and tol < 1e-5 * kappa  # the FD regressor is accurate enough for the check to bite
    assert 10 < kappa < 1e4
    assert abs(ex.condition - kappa) <= tol, (ex.condition, kappa, tol)


def test_reference_condition_number(designed):
    """The scenario's own motion (the paper's uniform acceleration, its 2001 samples over 20 s): the
    reported reference condition number against the FD regressor's."""
    sc, ex, _ = designed
    q, qd, qdd = sc.trajectory(sc.t)
    Y, err = fd_regressor(TorqueModel(sc.arm, sc.field.g, q, qd, qdd))
    kappa, tol, e = condition_and_tolerance(Y, err)
    assert e < 1e-6 and tol < 1e-5 * kappa
    assert kappa > ex.condition  # the designed motion is better conditioned than the paper's
    assert abs(ex.reference_condition - kappa) <= tol, (ex.reference_condition, kappa, tol)


def test_columns_match_the_identification_regressor(designed):
    """Column by column, the code's regressor against the FD one, within each column's FD error estimate
    (a wrongly signed or mislabelled column would leave κ unchanged but fail here)."""
    from zerog.groundtest.identification import RigDesign, regressor

    sc, ex, samples = designed
    tt = np.arange(4 * samples) * ex.trajectory.duration / (4 * samples)
    q, qd, qdd = ex.trajectory(tt)
    Y, err = fd_regressor(TorqueModel(sc.arm, sc.field.g, q, qd, qdd))
    Yc, keys, _ = regressor(sc.arm, RigDesign.from_scenario(sc), q, qd, qdd, with_arm=False)
    for c, key in enumerate(KEYS):
        got = Yc[..., keys.index(key)]
        diff = np.linalg.norm(got - Y[..., c])
        assert diff <= 4 * err[c] + 64 * EPS * np.linalg.norm(Y[..., c]), (key, diff, err[c])
