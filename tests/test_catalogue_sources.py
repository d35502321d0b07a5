"""The catalogue's PUMA 560 and UR5 against their published sources, retyped here.

Sources (the numbers below are typed from them, not from zerog):

- PUMA 560: P. Corke and B. Armstrong-Hélouvry, "A search for consensus among model parameters reported
  for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608–1613, as tabulated (parameters of 8/95) in
  Corke's Robotics Toolbox, ``mdl_puma560.m`` (MATLAB) and ``roboticstoolbox/models/DH/Puma560.py``
  (Python): standard D-H d, a, α; mass; centre of mass r in link frame i; inertia about the centre of
  mass [Ixx, Iyy, Izz, Ixy, Iyz, Ixz]; joint limits from Wang & Chen, IEEE Trans. Robotics and Automation
  7(4), 1991. The toolbox's named postures qz, qr, qs, qn. (The Python model adds a 0.672 m pedestal as
  d1; the MATLAB model, which zerog follows, has d1 = 0.)
- UR5 (CB3): Universal Robots, "DH parameters for calculations of kinematics and dynamics" (support
  article): d1 = 0.089159, a2 = −0.425, a3 = −0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 m,
  α = (π/2, 0, 0, π/2, −π/2, 0); masses 3.7, 8.393, 2.33, 1.219, 1.219, 0.1879 kg; centres of mass in
  the D-H link frames. (The Robotics Toolbox's UR5.py copies that table with three slips — d1 = 0.089459,
  wrist 3 mass 0.1897, wrist 2 centre of mass y = −0.0018 — zerog follows the vendor.) The vendor
  publishes no inertias, so none is compared.

Kinematics are compared with a D-H product written here, Rz(θ)·Tz(d)·Tx(a)·Rx(α), and at the zero
posture with a pose worked out by hand.
"""

import math

import numpy as np
import pytest

import zerog
from zerog.arms.puma560 import PUMA560_POSTURES

from helpers import random_q

DEG = math.pi / 180

# d, a, alpha, mass, r (com), I = [Ixx, Iyy, Izz, Ixy, Iyz, Ixz], qlim (deg)
PUMA_PUBLISHED = [
    (0.0, 0.0, math.pi / 2, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0, 0.0, 0.0, 0.0), (-160, 160)),
    (0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539, 0.0, 0.0, 0.0), (-45, 225)),
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125, 0.0, 0.0, 0.0), (-225, 45)),
    (0.4318, 0.0, math.pi / 2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3, 0.0, 0.0, 0.0), (-110, 170)),
    (0.0, 0.0, -math.pi / 2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3, 0.0, 0.0, 0.0), (-100, 100)),
    (0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3, 0.0, 0.0, 0.0), (-266, 266)),
]

PUMA_POSTURES_PUBLISHED = {
    "qz": (0, 0, 0, 0, 0, 0),
    "qr": (0, math.pi / 2, -math.pi / 2, 0, 0, 0),
    "qs": (0, 0, -math.pi / 2, 0, 0, 0),
    "qn": (0, math.pi / 4, math.pi, 0, math.pi / 4, 0),
}

# d, a, alpha, mass, centre of mass
UR5_PUBLISHED = [
    (0.089159, 0.0, math.pi / 2, 3.7, (0.0, -0.02561, 0.00193)),
    (0.0, -0.425, 0.0, 8.393, (0.2125, 0.0, 0.11336)),
    (0.0, -0.39225, 0.0, 2.33, (0.15, 0.0, 0.0265)),
    (0.10915, 0.0, math.pi / 2, 1.219, (0.0, -0.0018, 0.01634)),
    (0.09465, 0.0, -math.pi / 2, 1.219, (0.0, 0.0018, 0.01634)),
    (0.0823, 0.0, 0.0, 0.1879, (0.0, 0.0, -0.001159)),
]


def dh_fk(rows, q):
    """0T_n by the standard D-H product, for (d, a, alpha) rows and joint angles q (n,) (θ offsets 0)."""
    T = np.eye(4)
    for (d, a, alpha), th in zip(rows, q):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


def _inertia(six):
    xx, yy, zz, xy, yz, xz = six
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def test_puma560_is_the_published_table():
    arm = zerog.puma560()
    assert arm.n == 6 and arm.convention == "standard"
    np.testing.assert_array_equal(np.array(arm.base), np.eye(4))
    for k, (lk, (d, a, alpha, m, r, I, (lo, hi))) in enumerate(zip(arm.links, PUMA_PUBLISHED)):
        assert lk.revolute and lk.theta == 0.0, k
        assert (lk.d, lk.a, lk.alpha, lk.mass) == (d, a, alpha, m), k
        assert lk.com == pytest.approx(r, abs=0), k
        np.testing.assert_array_equal(lk.I, _inertia(I), err_msg=f"link {k + 1}")
        assert lk.limits == pytest.approx((lo * DEG, hi * DEG), rel=1e-15), k


def test_puma560_consistent_variant_changes_only_what_it_documents():
    """puma560(as_published=False): link 1 gets Ixx = Izz = 0.175 kg·m² and 1e-9 kg at its origin, link 3's
    Iyy becomes Ixx + Izz = 0.0785 kg·m²; every other number is the published one."""
    arm = zerog.puma560(as_published=False)
    for k, (lk, (d, a, alpha, m, r, I, _)) in enumerate(zip(arm.links, PUMA_PUBLISHED)):
        I = list(I)
        if k == 0:
            m, I[0], I[2] = 1e-9, 0.175, 0.175
        if k == 2:
            I[1] = 0.066 + 0.0125
        assert (lk.d, lk.a, lk.alpha) == (d, a, alpha) and lk.mass == pytest.approx(m, rel=1e-15), k
        assert lk.com == pytest.approx(r, abs=0), k
        np.testing.assert_allclose(lk.I, _inertia(I), rtol=1e-15, atol=0, err_msg=f"link {k + 1}")


def test_puma560_named_postures_are_the_toolboxs():
    assert set(PUMA560_POSTURES) == set(PUMA_POSTURES_PUBLISHED)
    for name, q in PUMA_POSTURES_PUBLISHED.items():
        assert PUMA560_POSTURES[name] == pytest.approx(q, abs=0), name


def test_puma560_kinematics_from_the_published_table(rng):
    """fk equals the D-H product of the published table at the named postures and at random ones, in
    both conventions. At qz (the L pose), by hand: Rx(90°) turns z1 to −y0; a2 runs along x0, d3 along
    z2 = −y0, a3 along x0, then α3 = −90° turns z3 to +z0 and d4 rises along it, so the wrist centre and
    the flange are at (a2 + a3, −d3, d4) = (0.4521, −0.15005, 0.4318) m with the base's orientation."""
    rows = [row[:3] for row in PUMA_PUBLISHED]
    std, mdh = zerog.puma560(), zerog.puma560("modified")
    postures = [np.array(q, dtype=float) for q in PUMA_POSTURES_PUBLISHED.values()] + list(random_q(std, rng, (50,)))
    for q in postures:
        ref = dh_fk(rows, q)
        assert np.max(np.abs(zerog.fk(std, q) - ref)) < 1e-14
        assert np.max(np.abs(zerog.fk(mdh, q) - ref)) < 1e-14
    T = zerog.fk(std, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.4318 + 0.0203, -0.15005, 0.4318], rtol=0, atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), rtol=0, atol=1e-15)


def test_ur5_is_the_vendors_table():
    arm = zerog.ur5()
    assert arm.n == 6 and arm.convention == "standard"
    for k, (lk, (d, a, alpha, m, com)) in enumerate(zip(arm.links, UR5_PUBLISHED)):
        assert lk.revolute and lk.theta == 0.0, k
        assert (lk.d, lk.a, lk.alpha, lk.mass) == (d, a, alpha, m), k
        assert lk.com == pytest.approx(com, abs=0), k
    assert sum(m for *_, m, _ in UR5_PUBLISHED) == pytest.approx(17.0489, abs=1e-12)


def test_ur5_kinematics_from_the_vendors_table(rng):
    """fk equals the D-H product of the vendor's table. At q = 0, by hand: d1 up; Rx(90°) turns z1 to −y0;
    a2 + a3 = −0.81725 along x0; d4 along z3 = −y0; α4 = 90° turns z4 to −z0, d5 goes down along it;
    α5 = −90° turns z5 to −y0, d6 along it: the flange at (a2 + a3, −(d4 + d6), d1 − d5)
    = (−0.81725, −0.19145, −0.005491) m, its z axis along −y0."""
    rows = [row[:3] for row in UR5_PUBLISHED]
    arm = zerog.ur5()
    for q in [np.zeros(6)] + list(random_q(arm, rng, (50,))):
        assert np.max(np.abs(zerog.fk(arm, q) - dh_fk(rows, q))) < 1e-14
    T = zerog.fk(arm, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [-0.81725, -0.19145, 0.089159 - 0.09465], rtol=0, atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [0.0, -1.0, 0.0], rtol=0, atol=1e-15)
