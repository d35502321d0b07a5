"""Newton–Euler dynamics under the compound force field, against independent references.

References: the paper's Eq. 7–12 as printed (the energies retyped in
``tests/helpers.py`` and put through sympy's Euler–Lagrange there), the numeric
Lagrangian of ``tests/helpers.py`` (centre-of-mass Jacobians and the field's own
parameters), energy conservation, and hand derivations below.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import zerog
from zerog import Arm, Ground, Link, Offload, Orbit
from zerog.arms import PAPER_DEFAULTS
from zerog.arms.paper import paper_torques

from helpers import (holding_torque, numeric_lagrangian_tau, paper_printed_torques, potential_energy, random_arm,
                     random_fields)

G = 9.81
P = PAPER_DEFAULTS
DEG = math.pi / 180


def paper_fields(arm):
    """The four fields of the printed-equation check, with (M2, M3, a) for Eq. 7–8."""
    m2, m3 = arm.links[1].mass, arm.links[2].mass
    return {
        "paper": (Offload.paper(arm, unloading_error=-0.005), (m2, m3, 0.005 * G)),
        "delta0": (Offload.paper(arm, unloading_error=0.0), (m2, m3, 0.0)),
        "ground": (Ground(), (0.0, 0.0, G)),
        "orbit": (Orbit(), (0.0, 0.0, 0.0)),
    }


def printed(q_dh, qd, qdd, M2, M3, a, **over):
    return paper_printed_torques(q_dh, qd, qdd, M2=M2, M3=M3, a=a, **over)


def paper_trajectory(t):
    """The paper's uniformly accelerated joints, (0.5, -0.5, 1) °/s², from rest at a posture of ours."""
    acc = np.array([0.5, -0.5, 1.0]) * DEG
    q0 = np.array([0.0, 30.0, -60.0]) * DEG
    t = np.asarray(t)[:, None]
    return q0 + 0.5 * acc * t**2, acc * t, np.broadcast_to(acc, (len(t), 3))


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("field_name", ["paper", "delta0", "ground", "orbit"])
def test_rnea_equals_printed_equations(field_name, rng):
    arm = zerog.paper_arm(d3=0.0)
    field, (M2, M3, a) = paper_fields(arm)[field_name]
    q = rng.uniform(-np.pi, np.pi, (2000, 3))
    qd = rng.uniform(-2, 2, (2000, 3))
    qdd = rng.uniform(-2, 2, (2000, 3))
    assert rel_err(zerog.inverse_dynamics(arm, field, q, qd, qdd), printed(q, qd, qdd, M2, M3, a)) < 1e-10
    q, qd, qdd = paper_trajectory(np.linspace(0, 20, 401))
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd)
    ref = printed(q, qd, qdd, M2, M3, a)
    for j in range(3):  # per joint, relative to that joint's peak
        assert np.max(np.abs(tau[:, j] - ref[:, j])) <= 1e-10 * np.max(np.abs(ref[:, j]))


def test_paper_torques_is_the_printed_euler_lagrange(rng):
    """zerog.arms.paper.paper_torques (Eq. 10–12 worked by hand in the package) equals sympy's
    Euler–Lagrange of the printed Eq. 7–8 (tests/helpers.py), other lengths and masses too."""
    over = dict(l1=0.7, l2=1.3, l3=0.6, R1=0.08, m1=4.0, m2=2.5, m3=1.5)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, 500, 3))
    for M2, M3, a in ((0.0, 0.0, G), (2.5, 1.5, 0.005 * G), (1.0, 3.0, 0.0)):
        got = paper_torques(zerog.paper_angles(q), qd, qdd, M2=M2, M3=M3, a=a,
                            **{k: v for k, v in over.items() if k != "l1"})  # l1 only shifts P by a constant
        assert rel_err(got, printed(q, qd, qdd, M2, M3, a, **over)) < 1e-12


def test_d3_coupling_term(rng):
    """With d3 ≠ 0, arm 2's centre of mass sits d3 off the arm's plane, along z1.

    Its horizontal position is ρ3·(c1, s1) + d3·(s1, −c1), with ρ3 = l2·s2 + ½·l3·s23
    (paper angles), so |v_h|² = (ρ̇3 + d3·θ̇1)² + ρ3²·θ̇1²; heights are unchanged. The
    kinetic energy gains ΔK = B·(d3·θ̇1·ρ̇3 + ½·d3²·θ̇1²), B = m3 + M3, nothing else
    changes. With ρ̇3 = J2·θ̇2 + J3·θ̇3, J2 = l2·c2 + ½·l3·c23, J3 = ½·l3·c23 and
    ∂J2/∂θ3 = ∂J3/∂θ2, Euler–Lagrange gives

        Δτ1 = B·d3·(ρ̈3 + d3·θ̈1),  Δτ2 = B·d3·J2·θ̈1,  Δτ3 = B·d3·J3·θ̈1,

    ρ̈3 = J2·θ̈2 + J3·θ̈3 − (l2·s2 + ½·l3·s23)·θ̇2² − l3·s23·θ̇2·θ̇3 − ½·l3·s23·θ̇3².
    """
    d3 = 0.13
    arm = zerog.paper_arm(d3=d3)
    l2, l3 = P["l2"], P["l3"]
    q = rng.uniform(-np.pi, np.pi, (1000, 3))
    qd = rng.uniform(-2, 2, (1000, 3))
    qdd = rng.uniform(-2, 2, (1000, 3))
    qp = zerog.paper_angles(q)
    s2, c2, s23, c23 = np.sin(qp[:, 1]), np.cos(qp[:, 1]), np.sin(qp[:, 1] + qp[:, 2]), np.cos(qp[:, 1] + qp[:, 2])
    J2, J3 = l2 * c2 + 0.5 * l3 * c23, 0.5 * l3 * c23
    t2, t3 = qd[:, 1], qd[:, 2]
    rho_dd = (J2 * qdd[:, 1] + J3 * qdd[:, 2]
              - (l2 * s2 + 0.5 * l3 * s23) * t2**2 - l3 * s23 * t2 * t3 - 0.5 * l3 * s23 * t3**2)
    for field_name, (field, (M2, M3, a)) in paper_fields(arm).items():
        B = arm.links[2].mass + M3
        delta = B * d3 * np.stack([rho_dd + d3 * qdd[:, 0], J2 * qdd[:, 0], J3 * qdd[:, 0]], axis=-1)
        tau = zerog.inverse_dynamics(arm, field, q, qd, qdd)
        expected = printed(q, qd, qdd, M2, M3, a) + delta
        assert rel_err(tau, expected) < 1e-10, field_name
        assert np.max(np.abs(delta)) > 1e-2  # the term is really there


@pytest.mark.parametrize("n,convention", [(2, "standard"), (3, "modified"), (4, "standard"), (5, "modified"), (6, "standard")])
def test_rnea_equals_numeric_lagrangian_on_random_arms(n, convention, rng):
    arm = random_arm(rng, n, convention)
    for name, field in random_fields(rng, arm).items():
        for _ in range(3):
            q, qd, qdd = rng.uniform(-1, 1, (3, n))
            tau = zerog.inverse_dynamics(arm, field, q, qd, qdd)
            ref = numeric_lagrangian_tau(arm, field, q, qd, qdd)
            assert np.max(np.abs(tau - ref)) < 1e-6 * max(1.0, np.max(np.abs(ref))), name


def test_mass_matrix_spd_and_power_identity(rng):
    """M symmetric positive definite; and q̇ᵀ(Ṁ − 2C)q̇ = 0, i.e. q̇ᵀ·(C·q̇) = ½·q̇ᵀ·Ṁ·q̇
    (the power form of the skew-symmetry of Ṁ − 2C; the full matrix form is tested on
    the Lagrange model)."""
    for arm in (zerog.puma560(), zerog.ur5(), zerog.paper_arm()):
        field = Offload(added_mass=(0.0,) + (1.0,) * (arm.n - 1), unloading_error=-0.01, suspended=tuple(range(1, arm.n)))
        q = rng.uniform(-np.pi, np.pi, (50, arm.n))
        qd = rng.uniform(-1, 1, (50, arm.n))
        M = zerog.mass_matrix(arm, field, q)
        assert np.allclose(M, np.swapaxes(M, -1, -2), atol=1e-14)
        assert np.all(np.linalg.eigvalsh(M)[:, 0] > 0)
        h = 1e-6
        Mdot = (zerog.mass_matrix(arm, field, q + h * qd) - zerog.mass_matrix(arm, field, q - h * qd)) / (2 * h)
        lhs = np.einsum("bi,bi->b", qd, zerog.bias_torque(arm, field, q, qd))
        rhs = 0.5 * np.einsum("bi,bij,bj->b", qd, Mdot, qd)
        assert np.max(np.abs(lhs - rhs)) < 1e-7


def test_forward_inverse_round_trip(rng):
    for arm in (zerog.puma560(), zerog.puma560("modified"), zerog.paper_arm()):
        field = Offload.paper(arm)
        q = rng.uniform(-np.pi, np.pi, (200, arm.n))
        qd = rng.uniform(-1, 1, (200, arm.n))
        tau = rng.uniform(-5, 5, (200, arm.n))
        qdd = zerog.forward_dynamics(arm, field, q, qd, tau)
        assert np.max(np.abs(zerog.inverse_dynamics(arm, field, q, qd, qdd) - tau)) < 1e-10


@pytest.mark.parametrize("field_name", ["orbit", "ground", "comoving", "vertical"])
def test_energy_conserved_with_zero_torque(field_name):
    arm = zerog.puma560()
    n = arm.n
    field = {
        "orbit": Orbit(),
        "ground": Ground(),
        "comoving": Offload(added_mass=(0, 3, 1, 0.5, 0.2, 0.1), unloading_error=-0.05, suspended=(1, 2, 3, 4, 5)),
        "vertical": Offload(added_mass=(0, 3, 1, 0.5, 0.2, 0.1), unloading_error=-0.05, suspended=(1, 2, 3, 4, 5),
                            added_mass_model="vertical"),
    }[field_name]
    q0 = np.array([0.1, 0.7, -0.4, 0.3, 0.5, -0.2])
    qd0 = np.array([0.5, -0.3, 0.4, 1.0, -0.8, 0.6])

    def rhs(t, y):
        q, qd = y[:n], y[n:]
        return np.concatenate([qd, zerog.forward_dynamics(arm, field, q, qd, np.zeros(n))])

    def energy(y):
        q, qd = y[:n], y[n:]
        return 0.5 * qd @ zerog.mass_matrix(arm, field, q) @ qd + potential_energy(arm, field, q)

    sol = solve_ivp(rhs, (0, 10), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False)
    assert sol.success
    E = np.array([energy(y) for y in sol.y.T[:: max(1, sol.y.shape[1] // 50)]] + [energy(sol.y[:, -1])])
    scale = max(abs(E[0]), 0.5 * qd0 @ zerog.mass_matrix(arm, field, q0) @ qd0)
    assert np.max(np.abs(E - E[0])) < 1e-8 * scale
    assert np.ptp(sol.y[1]) > 0.1  # it really moved


def test_delta_zero_at_rest_gives_zero_torque(rng):
    for arm in (zerog.paper_arm(), zerog.puma560()):
        for model in ("comoving", "vertical"):
            field = Offload(added_mass=tuple(rng.uniform(0, 3, arm.n)), unloading_error=0.0, added_mass_model=model)
            q = rng.uniform(-np.pi, np.pi, (100, arm.n))
            assert np.max(np.abs(zerog.gravity_torque(arm, field, q))) < 1e-12


def test_residual_gravity_is_minus_delta_times_holding_torque(rng):
    """Every link suspended at its centre of mass: the net vertical force on link k is
    (1 + δ)(m + M)g − (m + M)g = δ(m + M)g up, so τ = −δ·(1 g holding torque of m + M)."""
    for arm in (zerog.paper_arm(), zerog.puma560(), zerog.ur5()):
        M = rng.uniform(0, 3, arm.n)
        for delta in (-0.005, 0.02):
            field = Offload(added_mass=tuple(M), unloading_error=delta)
            q = rng.uniform(-np.pi, np.pi, (100, arm.n))
            tau = zerog.inverse_dynamics(arm, field, q, np.zeros(arm.n), np.zeros(arm.n))
            ref = -delta * holding_torque(arm, arm.masses + M, q)
            assert np.max(np.abs(tau - ref)) < 1e-12 * max(1, np.max(np.abs(ref)) / abs(delta))


def test_puma_standard_and_modified_torques_agree(rng):
    std, mdh = zerog.puma560(), zerog.puma560("modified")
    q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, 500, 6))
    for field in (Orbit(), Ground(), Offload(added_mass=(0, 17.4, 4.8, 0, 0, 0), unloading_error=-0.005, suspended=(1, 2))):
        a = zerog.inverse_dynamics(std, field, q, qd, qdd)
        b = zerog.inverse_dynamics(mdh, field, q, qd, qdd)
        assert np.max(np.abs(a - b)) < 1e-10 * np.max(np.abs(a))


def test_decomposition_adds_up(rng):
    arm = zerog.paper_arm()
    field = Offload.paper(arm)
    q, qd, qdd = rng.uniform(-1, 1, (3, 100, 3))
    force = rng.normal(size=(100, 3, 3))
    ext = zerog.ExternalWrench(force=force)
    parts = zerog.decompose(arm, field, q, qd, qdd, external=ext)
    assert np.max(np.abs(parts.total - zerog.inverse_dynamics(arm, field, q, qd, qdd, external=ext))) < 1e-12
    assert np.allclose(parts.gravity, zerog.gravity_torque(arm, field, q), atol=1e-14)
    assert np.allclose(parts.inertial, np.einsum("bij,bj->bi", zerog.mass_matrix(arm, field, q), qdd), atol=1e-12)
    # an external force F at a com costs -Jvᵀ·F
    Jc = zerog.com_jacobians(arm, q)
    assert np.allclose(parts.external, -np.einsum("bkij,bki->bj", Jc[:, :, :3, :], force), atol=1e-12)
    orbit = zerog.decompose(arm, Orbit(), q, qd, qdd)
    assert np.all(orbit.gravity == 0) and np.all(orbit.external == 0)


def test_vertical_added_mass_only_adds_vertical_inertia(rng):
    """The 'vertical' model adds M·Jzᵀ·Jz to the mass matrix (Jz: the vertical row of
    the suspension point's Jacobian); the 'comoving' one adds M·JvᵀJv."""
    arm = zerog.paper_arm()
    M = (0.0, 3.0, 2.0)
    q = rng.uniform(-np.pi, np.pi, (20, 3))
    base = zerog.mass_matrix(arm, Orbit(), q)
    Jc = zerog.com_jacobians(arm, q)[:, :, :3, :]
    vert = zerog.mass_matrix(arm, Offload(added_mass=M, added_mass_model="vertical"), q)
    como = zerog.mass_matrix(arm, Offload(added_mass=M), q)
    ref_v = base + sum(M[k] * np.einsum("bi,bj->bij", Jc[:, k, 2], Jc[:, k, 2]) for k in range(3))
    ref_c = base + sum(M[k] * np.einsum("bxi,bxj->bij", Jc[:, k], Jc[:, k]) for k in range(3))
    assert np.allclose(vert, ref_v, atol=1e-12) and np.allclose(como, ref_c, atol=1e-12)


def test_massless_distal_chain_is_singular():
    """Link 2 has no mass: joint 2 moves nothing (M's second LDLᵀ pivot is 0), and the message names joint 2."""
    arm = Arm([Link(a=1.0, mass=1.0, com=(-0.5, 0, 0)), Link(a=1.0, mass=0.0)])
    with pytest.raises(zerog.SingularMassMatrixError, match="joint 2 moves"):
        zerog.forward_dynamics(arm, Ground(), [0.1, 0.2], [0, 0], [0, 0])


def test_field_errors():
    arm = zerog.paper_arm()
    with pytest.raises(zerog.FieldError, match=r"added_mass has 2 value\(s\); expected one per link \(3\)"):
        zerog.inverse_dynamics(arm, Offload(added_mass=(1.0, 2.0)), [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(zerog.FieldError, match=r"unloading_error δ = 1.5; expected a finite number > -1 and < 1"):
        Offload(added_mass=(0, 0, 0), unloading_error=1.5)
    with pytest.raises(zerog.FieldError, match=r"Offload added_mass of link 2 = -2.0 kg; expected a finite number ≥ 0 kg"):
        Offload(added_mass=(0, -2.0, 0))
    with pytest.raises(zerog.FieldError, match=r"added_mass of link 1 = 1 kg but link 1 is not suspended"):
        zerog.fields.loads(arm, Offload(added_mass=(1.0, 0, 0), suspended=(1, 2)))
    with pytest.raises(zerog.FieldError, match="expected 'comoving'"):
        Offload(added_mass=(0, 0, 0), added_mass_model="beam")
    with pytest.raises(ValueError, match="method = 'kane'"):
        zerog.inverse_dynamics(arm, Orbit(), [0, 0, 0], [0, 0, 0], [0, 0, 0], method="kane")


@pytest.mark.parametrize("shape", [(), (5,), (2, 4)])
def test_dynamics_batch_shapes(shape, rng):
    arm = zerog.ur5()
    field = Offload.paper(arm)
    q, qd, qdd = (rng.uniform(-1, 1, shape + (6,)) for _ in range(3))
    assert zerog.inverse_dynamics(arm, field, q, qd, qdd).shape == shape + (6,)
    assert zerog.mass_matrix(arm, field, q).shape == shape + (6, 6)
    assert zerog.forward_dynamics(arm, field, q, qd, qdd).shape == shape + (6,)
    flat = zerog.inverse_dynamics(arm, field, q.reshape(-1, 6), qd.reshape(-1, 6), qdd.reshape(-1, 6))
    assert np.array_equal(flat.reshape(shape + (6,)), zerog.inverse_dynamics(arm, field, q, qd, qdd))
