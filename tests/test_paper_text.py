"""zerog's general D-H code against the seed paper's printed text.

Source: "Robot modeling and simulation analysis of micro-gravity conditions"
(/work/shared/seed/000_eafe46cc83c5df15.txt): Table 1, Eq. 1-5 (kinematics),
Eq. 7 (kinetic energy) and Eq. 8 (potential energy).

Every reference value in this file is retyped by hand from the paper, or
derived by hand in a docstring below. Nothing is taken from zerog's own
transcriptions of the paper: ``zerog.arms.paper.paper_eq1_3`` / ``paper_eq5``
are code under test here (the last test), never a reference. The package side
is otherwise the *general* code: ``paper_arm`` (an ``Arm`` built from Table 1),
``link_transforms``, ``frames``, ``fk``, ``com_positions`` and ``com_jacobians``.

Angle conventions
-----------------
Eq. 1-5 use D-H angles (θ2 = 0: arm 1 horizontal). Eq. 7-8 measure θ2 from
the downward vertical (Eq. 8's arm-1 centre of mass sits at height
l1 - ½ l2 cos θ2, i.e. at l1 - ½ l2 when θ2 = 0: hanging straight down), so
θ2_paper = θ2_DH + π/2, while θ1 and θ3 are the same in both.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import zerog

# ---------------------------------------------------------------------------
# Random postures and several arm sizes (fixed seed: reproducible)
# ---------------------------------------------------------------------------

N_POSTURES = 1500
POSE_TOL = 1e-12


def _length_sets():
    """Several (l1, l2, l3, d3) sets: hand-picked corner cases plus random ones."""
    rng = np.random.default_rng(20240611)
    sets = [
        (0.5, 1.0, 0.8, 0.1),  # bench-scale
        (1.0, 1.0, 1.0, 0.0),  # unit arm, no offset
        (0.05, 2.5, 0.3, -0.2),  # tall reach, short forearm, negative offset
        (2.0, 0.2, 1.7, 0.35),  # tall upright, short arm 1
    ]
    for _ in range(4):
        l1, l2, l3 = rng.uniform(0.05, 3.0, size=3)
        d3 = rng.uniform(-0.5, 0.5)
        sets.append((float(l1), float(l2), float(l3), float(d3)))
    return sets


LENGTHS = _length_sets()
LENGTH_IDS = [f"l1={l1:.3g},l2={l2:.3g},l3={l3:.3g},d3={d3:.3g}" for l1, l2, l3, d3 in LENGTHS]


def _postures(seed: int, n: int = N_POSTURES) -> np.ndarray:
    """(n, 3) D-H joint angles, well beyond ±π so wrap-around is exercised too."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(n, 3))
    # a few exact special postures: stretched, folded, vertical arm 1
    q[:6] = [
        [0.0, 0.0, 0.0],
        [np.pi / 2, np.pi / 2, 0.0],
        [-np.pi / 2, -np.pi / 2, np.pi],
        [np.pi, 0.0, -np.pi],
        [0.3, np.pi / 2, -np.pi / 2],
        [-1.0, -np.pi, np.pi / 2],
    ]
    return q


def _trig(q):
    q = np.asarray(q, dtype=float)
    return (np.cos(q[..., 0]), np.sin(q[..., 0]), np.cos(q[..., 1]), np.sin(q[..., 1]),
            np.cos(q[..., 2]), np.sin(q[..., 2]))


def _mat(rows):
    """Stack a 4×4 nested list of (...) arrays into a (..., 4, 4) array."""
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


# ---------------------------------------------------------------------------
# The paper's equations, retyped from the text (D-H angles)
# ---------------------------------------------------------------------------


def eq1(q, l1):
    """0T1 as printed in Eq. 1."""
    c1, s1, *_ = _trig(q)
    z, o = np.zeros_like(c1), np.ones_like(c1)
    return _mat([
        [c1, z, s1, z],
        [s1, z, -c1, z],
        [z, o, z, l1 * o],
        [z, z, z, o],
    ])


def eq2(q, l2):
    """1T2 as printed in Eq. 2."""
    _, _, c2, s2, _, _ = _trig(q)
    z, o = np.zeros_like(c2), np.ones_like(c2)
    return _mat([
        [c2, -s2, z, l2 * c2],
        [s2, c2, z, l2 * s2],
        [z, z, o, z],
        [z, z, z, o],
    ])


def eq3(q, l3, d3):
    """2T3 as printed in Eq. 3."""
    *_, c3, s3 = _trig(q)
    z, o = np.zeros_like(c3), np.ones_like(c3)
    return _mat([
        [c3, -s3, z, l3 * c3],
        [s3, c3, z, l3 * s3],
        [z, z, o, d3 * o],
        [z, z, z, o],
    ])


def eq5(q, l1, l2, l3, d3):
    """0T3 assembled from the n, o, a, p entries of Eq. 5, term by term as printed."""
    c1, s1, c2, s2, c3, s3 = _trig(q)
    nx = c1 * c2 * c3 - c1 * s2 * s3
    ny = c2 * c3 * s1 - s1 * s2 * s3
    nz = c2 * s3 + c3 * s2
    ox = -c1 * c2 * s3 - c1 * c3 * s2
    oy = -c2 * s1 * s3 - c3 * s1 * s2
    oz = c2 * c3 - s2 * s3
    ax = s1
    ay = -c1
    az = np.zeros_like(c1)
    px = d3 * s1 + l2 * c1 * c2 - c1 * l3 * s2 * s3 + c1 * c2 * c3 * l3
    py = c2 * l2 * s1 - c1 * d3 + c2 * c3 * l3 * s1 - l3 * s1 * s2 * s3
    pz = l1 + l2 * s2 + c2 * l3 * s3 + c3 * l3 * s2
    z, o = np.zeros_like(c1), np.ones_like(c1)
    return _mat([
        [nx, ox, ax, px],
        [ny, oy, ay, py],
        [nz, oz, az, pz],
        [z, z, z, o],
    ])


# ---------------------------------------------------------------------------
# The paper's equations, retyped from the text (paper angles, θ2 from the
# downward vertical). M2, M3 are the unloading device's added masses.
# ---------------------------------------------------------------------------


def eq7_kinetic(qp, qd, *, m1, m2, m3, R1, l2, l3, M2=0.0, M3=0.0):
    """K_a of Eq. 7, term by term as printed (qp: paper angles, qd: rates)."""
    th2, th3 = qp[..., 1], qp[..., 2]
    d1, d2, d3_ = qd[..., 0], qd[..., 1], qd[..., 2]
    return (
        0.25 * m1 * R1**2 * d1**2
        + 0.125 * (m2 + M2) * l2**2 * np.sin(th2) ** 2 * d1**2
        + 0.125 * (m2 + M2) * l2**2 * d2**2
        + 0.5 * (m3 + M3) * (l2 * np.sin(th2) + 0.5 * l3 * np.sin(th2 + th3)) ** 2 * d1**2
        + 0.5 * (m3 + M3) * l2**2 * d2**2
        + 0.125 * (m3 + M3) * l3**2 * (d2 + d3_) ** 2
        + 0.5 * (m3 + M3) * l2 * l3 * np.cos(th3) * (d2**2 + d2 * d3_)
    )


def eq8_heights(qp, *, l1, l2, l3):
    """The three centre-of-mass heights inside Eq. 8's brackets (paper angles).

    P_a = ½ m1 a l1 + (m2+M2) a (l1 - ½ l2 cos θ2)
          + (m3+M3) a l1 - (m3+M3) a l2 cos θ2 - ½ (m3+M3) a l3 cos(θ2+θ3)
        = m1 a h1 + (m2+M2) a h2 + (m3+M3) a h3 with
    h1 = l1/2, h2 = l1 - ½ l2 cos θ2, h3 = l1 - l2 cos θ2 - ½ l3 cos(θ2+θ3).
    """
    th2, th3 = qp[..., 1], qp[..., 2]
    h1 = np.full_like(th2, 0.5 * l1)
    h2 = l1 - 0.5 * l2 * np.cos(th2)
    h3 = l1 - l2 * np.cos(th2) - 0.5 * l3 * np.cos(th2 + th3)
    return np.stack([h1, h2, h3], axis=-1)


def eq8_potential(qp, *, m1, m2, m3, l1, l2, l3, a, M2=0.0, M3=0.0):
    """P_a of Eq. 8, term by term as printed (a: the field's acceleration)."""
    th2, th3 = qp[..., 1], qp[..., 2]
    return (
        0.5 * m1 * a * l1
        + (m2 + M2) * a * (l1 - 0.5 * l2 * np.cos(th2))
        + (m3 + M3) * a * l1
        - (m3 + M3) * a * l2 * np.cos(th2)
        - 0.5 * (m3 + M3) * a * l3 * np.cos(th2 + th3)
    )


# ---------------------------------------------------------------------------
# Kinetic energy from zerog's general code
# ---------------------------------------------------------------------------


def zerog_kinetic(arm, q, qd):
    """K = Σ_k ½ m_k |v_k|² + ½ ω_kᵀ R_k I_k R_kᵀ ω_k from com_jacobians and frames."""
    J = zerog.com_jacobians(arm, q)  # (..., n, 6, n)
    F = zerog.frames(arm, q)  # (..., n+1, 4, 4)
    K = np.zeros(np.shape(q)[:-1])
    for k, link in enumerate(arm.links):
        v = np.einsum("...ij,...j->...i", J[..., k, :3, :], qd)
        w = np.einsum("...ij,...j->...i", J[..., k, 3:, :], qd)
        R = F[..., k + 1, :3, :3]
        I_world = R @ np.array(link.inertia) @ np.swapaxes(R, -1, -2)
        K = K + 0.5 * link.mass * np.einsum("...i,...i->...", v, v)
        K = K + 0.5 * np.einsum("...i,...ij,...j->...", w, I_world, w)
    return K


def zerog_mass_matrix(arm, q):
    """M(q) = Σ_k m_k Jv_kᵀ Jv_k + Jw_kᵀ R_k I_k R_kᵀ Jw_k, so that K = ½ q̇ᵀ M q̇."""
    J = zerog.com_jacobians(arm, q)
    F = zerog.frames(arm, q)
    M = np.zeros(np.shape(q)[:-1] + (arm.n, arm.n))
    for k, link in enumerate(arm.links):
        Jv, Jw = J[..., k, :3, :], J[..., k, 3:, :]
        R = F[..., k + 1, :3, :3]
        I_world = R @ np.array(link.inertia) @ np.swapaxes(R, -1, -2)
        M = M + link.mass * np.einsum("...ji,...jk->...ik", Jv, Jv)
        M = M + np.einsum("...ji,...jl,...lk->...ik", Jw, I_world, Jw)
    return M


def _quadratic_form_matrix(K_of_qd, batch):
    """The symmetric M with K(q̇) = ½ q̇ᵀ M q̇, by polarisation of a quadratic K.

    M_ii = 2 K(e_i);  M_ij = K(e_i + e_j) - K(e_i) - K(e_j)  (i ≠ j).
    Exact (up to rounding) for any K quadratic in q̇, so it reads the mass-matrix
    entry each printed term contributes.
    """
    eye = np.eye(3)
    single = [K_of_qd(np.broadcast_to(eye[i], batch + (3,))) for i in range(3)]
    M = np.zeros(batch + (3, 3))
    for i in range(3):
        M[..., i, i] = 2.0 * single[i]
        for j in range(i + 1, 3):
            both = K_of_qd(np.broadcast_to(eye[i] + eye[j], batch + (3,)))
            M[..., i, j] = M[..., j, i] = both - single[i] - single[j]
    return M


# ===========================================================================
# Table 1
# ===========================================================================


@pytest.mark.parametrize("lengths", LENGTHS, ids=LENGTH_IDS)
def test_table1_dh_rows(lengths):
    """Table 1 (standard D-H, all θ offsets zero, all joints revolute):

    ====  =====  ======  =====
    link  a_i    α_i     d_i
    ====  =====  ======  =====
    1     0      90°     l1
    2     l2     0       0
    3     l3     0       d3
    ====  =====  ======  =====

    (The table's header says α_{i-1}, Craig's modified-D-H notation, but
    Eq. 1-3 are standard D-H matrices Rz(θ)·Tz(d)·Tx(a)·Rx(α) with α_i in
    row i; Eq. 1's [0 1 0] third row is Rx(90°).)
    """
    l1, l2, l3, d3 = lengths
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    assert arm.n == 3
    assert arm.convention == "standard"
    assert all(lk.revolute for lk in arm.links)
    expected = np.array([
        # a,   alpha,      d,   theta
        [0.0, math.pi / 2, l1, 0.0],
        [l2, 0.0, 0.0, 0.0],
        [l3, 0.0, d3, 0.0],
    ])
    np.testing.assert_allclose(arm.dh(), expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.array(arm.base), np.eye(4))
    np.testing.assert_array_equal(np.array(arm.tool), np.eye(4))


# ===========================================================================
# Eq. 1-5: kinematics
# ===========================================================================


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq1_to_eq3_link_transforms(idx):
    """link_transforms(arm, q)[..., i] equals Eq. 1, 2, 3 as printed."""
    l1, l2, l3, d3 = LENGTHS[idx]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(100 + idx)
    A = zerog.link_transforms(arm, q)
    assert A.shape == (N_POSTURES, 3, 4, 4)
    np.testing.assert_allclose(A[:, 0], eq1(q, l1), rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(A[:, 1], eq2(q, l2), rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(A[:, 2], eq3(q, l3, d3), rtol=0, atol=POSE_TOL)


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq4_frames_are_products(idx):
    """Eq. 4: 0T2 = 0T1·1T2, 1T3 = 1T2·2T3, 0T3 = 0T1·1T2·2T3 (built from Eq. 1-3).

    frames(arm, q)[..., k] is 0Tk; 1T3 is recovered as (0T1)⁻¹·0T3.
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(200 + idx)
    T01, T12, T23 = eq1(q, l1), eq2(q, l2), eq3(q, l3, d3)
    F = zerog.frames(arm, q)
    assert F.shape == (N_POSTURES, 4, 4, 4)
    np.testing.assert_allclose(F[:, 0], np.broadcast_to(np.eye(4), F[:, 0].shape), rtol=0, atol=0)
    np.testing.assert_allclose(F[:, 1], T01, rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(F[:, 2], T01 @ T12, rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(F[:, 3], T01 @ T12 @ T23, rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(np.linalg.inv(F[:, 1]) @ F[:, 3], T12 @ T23, rtol=0, atol=POSE_TOL)


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq5_end_effector_pose(idx):
    """fk(arm, q) equals the n, o, a, p of Eq. 5, and Eq. 5 equals Eq. 1·2·3.

    Hand check that Eq. 5 is the product of Eq. 1-3 (c23 = cos(θ2+θ3) etc.):
    1T2·2T3 = [[c23, -s23, 0, l2 c2 + l3 c23], [s23, c23, 0, l2 s2 + l3 s23],
    [0, 0, 1, d3], [0 0 0 1]]; premultiplying by Eq. 1 gives
    n = (c1 c23, s1 c23, s23), o = (-c1 s23, -s1 s23, c23), a = (s1, -c1, 0),
    p = (c1 (l2 c2 + l3 c23) + d3 s1, s1 (l2 c2 + l3 c23) - d3 c1,
         l1 + l2 s2 + l3 s23),
    which is Eq. 5 with c23 and s23 expanded. So the printed Eq. 5 is
    self-consistent with Eq. 1-3, and both are compared with zerog here.
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(300 + idx)
    T_paper = eq5(q, l1, l2, l3, d3)
    T = zerog.fk(arm, q)
    assert T.shape == (N_POSTURES, 4, 4)
    np.testing.assert_allclose(T, T_paper, rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(eq1(q, l1) @ eq2(q, l2) @ eq3(q, l3, d3), T_paper, rtol=0, atol=POSE_TOL)
    # the compact form of the hand derivation above
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    r = l2 * c2 + l3 * c23
    np.testing.assert_allclose(T[:, :3, 3], np.stack([c1 * r + d3 * s1, s1 * r - d3 * c1, l1 + l2 * s2 + l3 * s23], -1),
                               rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(T[:, :3, 0], np.stack([c1 * c23, s1 * c23, s23], -1), rtol=0, atol=POSE_TOL)


def test_eq5_batch_shapes_and_single_posture():
    """fk broadcasts over any leading batch shape and agrees with Eq. 5 for each entry."""
    l1, l2, l3, d3 = LENGTHS[2]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(400).reshape(5, 300, 3)
    T = zerog.fk(arm, q)
    assert T.shape == (5, 300, 4, 4)
    np.testing.assert_allclose(T, eq5(q, l1, l2, l3, d3), rtol=0, atol=POSE_TOL)
    single = zerog.fk(arm, q[3, 17])
    assert single.shape == (4, 4)
    np.testing.assert_allclose(single, eq5(q[3, 17], l1, l2, l3, d3), rtol=0, atol=POSE_TOL)


def test_eq5_home_posture_by_hand():
    """At q = 0 (D-H), Eq. 5 gives n = (1,0,0), o = (0,0,1), a = (0,-1,0),
    p = (l2 + l3, -d3, l1): arm stretched along x0 at the upright's height,
    offset by d3 along -y0."""
    l1, l2, l3, d3 = 0.7, 1.3, 0.9, 0.15
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    expected = np.array([
        [1.0, 0.0, 0.0, l2 + l3],
        [0.0, 0.0, -1.0, -d3],
        [0.0, 1.0, 0.0, l1],
        [0.0, 0.0, 0.0, 1.0],
    ])
    np.testing.assert_allclose(zerog.fk(arm, [0.0, 0.0, 0.0]), expected, rtol=0, atol=POSE_TOL)


# ===========================================================================
# Fig. 3 / Eq. 8: mass model, centre-of-mass heights, angle mapping
# ===========================================================================


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_com_positions_from_paper_frames(idx):
    """Fig. 3's point masses, located with the paper's own matrices.

    Upright: on the vertical axis at height l1/2 → (0, 0, l1/2).
    Arm 1 (frame 2's x axis points along it, from joint 2 at the origin of
    frame 1 to frame 2's origin): mid-point = p(0T2) - (l2/2) n(0T2).
    Arm 2: mid-point = p(0T3) - (l3/2) n(0T3), with 0T3 from Eq. 5.
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(500 + idx)
    com = zerog.com_positions(arm, q)
    assert com.shape == (N_POSTURES, 3, 3)
    T02 = eq1(q, l1) @ eq2(q, l2)
    T03 = eq5(q, l1, l2, l3, d3)
    np.testing.assert_allclose(com[:, 0], np.broadcast_to([0.0, 0.0, l1 / 2], (N_POSTURES, 3)), rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(com[:, 1], T02[:, :3, 3] - 0.5 * l2 * T02[:, :3, 0], rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(com[:, 2], T03[:, :3, 3] - 0.5 * l3 * T03[:, :3, 0], rtol=0, atol=POSE_TOL)


def test_paper_angles_mapping():
    """paper_angles adds π/2 to θ2 only; dh_angles is its exact inverse."""
    q = _postures(600)
    qp = zerog.paper_angles(q)
    assert qp.shape == q.shape
    np.testing.assert_array_equal(qp[:, 0], q[:, 0])
    np.testing.assert_array_equal(qp[:, 2], q[:, 2])
    np.testing.assert_allclose(qp[:, 1], q[:, 1] + np.pi / 2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(zerog.dh_angles(qp), q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(zerog.paper_angles(zerog.dh_angles(q)), q, rtol=0, atol=1e-14)
    # the input is not modified in place
    q_copy = q.copy()
    zerog.paper_angles(q)
    zerog.dh_angles(q)
    np.testing.assert_array_equal(q, q_copy)


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq8_heights_at_paper_angles(idx):
    """com heights from com_positions(q) equal Eq. 8's bracketed heights at paper_angles(q).

    With d3 = 0 (the paper's Fig. 3 has no offset) and θ2p = θ2 + π/2
    (cos θ2p = -sin θ2, cos(θ2p + θ3) = -sin(θ2 + θ3)):
    h2 = l1 - ½ l2 cos θ2p = l1 + ½ l2 sin θ2,
    h3 = l1 - l2 cos θ2p - ½ l3 cos(θ2p+θ3) = l1 + l2 sin θ2 + ½ l3 sin(θ2+θ3).
    The offset d3 is along z1 = (s1, -c1, 0), horizontal, so the heights stay
    the same for d3 ≠ 0; that is checked too.
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    q = _postures(700 + idx)
    qp = zerog.paper_angles(q)
    h_paper = eq8_heights(qp, l1=l1, l2=l2, l3=l3)
    for offset in (0.0, d3):
        arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=offset)
        h = zerog.com_positions(arm, q)[..., 2]
        np.testing.assert_allclose(h, h_paper, rtol=0, atol=POSE_TOL)
    # the D-H form of the same heights (hand derivation above)
    s2, s23 = np.sin(q[:, 1]), np.sin(q[:, 1] + q[:, 2])
    np.testing.assert_allclose(h_paper[:, 1], l1 + 0.5 * l2 * s2, rtol=0, atol=POSE_TOL)
    np.testing.assert_allclose(h_paper[:, 2], l1 + l2 * s2 + 0.5 * l3 * s23, rtol=0, atol=POSE_TOL)


def test_eq8_heights_reject_unshifted_angles():
    """Sanity: Eq. 8 evaluated at D-H angles (no +π/2) does *not* match, so the
    mapping test above is sensitive to the angle convention."""
    l1, l2, l3 = 0.5, 1.0, 0.8
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=0.0)
    q = _postures(750)
    h = zerog.com_positions(arm, q)[..., 2]
    wrong = eq8_heights(q, l1=l1, l2=l2, l3=l3)
    assert np.max(np.abs(h[:, 1:] - wrong[:, 1:])) > 0.1


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq8_potential_energy(idx):
    """P_a of Eq. 8 as printed equals Σ_k m_k a h_k with zerog's com heights
    (M2 = M3 = 0, and with the added masses folded into m2, m3)."""
    l1, l2, l3, d3 = LENGTHS[idx]
    rng = np.random.default_rng(800 + idx)
    m1, m2, m3, M2, M3 = rng.uniform(0.1, 10.0, size=5)
    a = 9.80665
    q = _postures(800 + idx)
    qp = zerog.paper_angles(q)
    for dm2, dm3 in ((0.0, 0.0), (M2, M3)):
        arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3, m1=m1, m2=m2 + dm2, m3=m3 + dm3)
        h = zerog.com_positions(arm, q)[..., 2]
        P = a * h @ arm.masses
        P_paper = eq8_potential(qp, m1=m1, m2=m2, m3=m3, l1=l1, l2=l2, l3=l3, a=a, M2=dm2, M3=dm3)
        np.testing.assert_allclose(P, P_paper, rtol=1e-12, atol=1e-12)


# ===========================================================================
# Eq. 7: kinetic energy
# ===========================================================================


def _masses_and_rates(seed, n=N_POSTURES):
    rng = np.random.default_rng(seed)
    m1, m2, m3 = rng.uniform(0.1, 10.0, size=3)
    R1 = rng.uniform(0.01, 0.3)
    qd = rng.uniform(-3.0, 3.0, size=(n, 3))
    return float(m1), float(m2), float(m3), float(R1), qd


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq7_kinetic_energy_d3_zero(idx):
    """K from zerog's com Jacobians equals the printed Eq. 7 (M2 = M3 = 0, d3 = 0).

    Hand derivation (paper angles, θ2 from the downward vertical, d3 = 0).
    The arm's plane turns about the vertical at rate θ̇1; a point of the
    plane at horizontal distance ρ and height h has velocity
    (in-plane velocity) + θ̇1 ρ (perpendicular to the plane); the two parts are
    orthogonal, so |v|² = ρ̇² + ḣ² + ρ² θ̇1².

    Upright: solid cylinder turning about its own axis, K1 = ½·(½ m1 R1²)·θ̇1²
    = ¼ m1 R1² θ̇1²  (printed term 1).

    Arm 1, point mass m2 at ρ2 = ½ l2 sin θ2, h2 = l1 - ½ l2 cos θ2:
    ρ̇2² + ḣ2² = ¼ l2² θ̇2², so
    K2 = ⅛ m2 l2² sin²θ2 θ̇1² + ⅛ m2 l2² θ̇2²  (printed terms 2, 3).

    Arm 2, point mass m3 at ρ3 = l2 sin θ2 + ½ l3 sin(θ2+θ3),
    h3 = l1 - l2 cos θ2 - ½ l3 cos(θ2+θ3):
    ρ̇3 = l2 cos θ2 θ̇2 + ½ l3 cos(θ2+θ3)(θ̇2+θ̇3),
    ḣ3 = l2 sin θ2 θ̇2 + ½ l3 sin(θ2+θ3)(θ̇2+θ̇3),
    ρ̇3² + ḣ3² = l2² θ̇2² + ¼ l3² (θ̇2+θ̇3)²
                + l2 l3 [cos θ2 cos(θ2+θ3) + sin θ2 sin(θ2+θ3)] θ̇2 (θ̇2+θ̇3)
              = l2² θ̇2² + ¼ l3² (θ̇2+θ̇3)² + l2 l3 cos θ3 (θ̇2² + θ̇2 θ̇3),
    K3 = ½ m3 ρ3² θ̇1² + ½ m3 l2² θ̇2² + ⅛ m3 l3² (θ̇2+θ̇3)²
         + ½ m3 l2 l3 cos θ3 (θ̇2² + θ̇2 θ̇3)  (printed terms 4-7).

    So the printed cross term ½(m3+M3) l2 l3 cos θ3 (θ̇2² + θ̇2θ̇3) is correct
    (the factor ½ is ½·2·l2·(l3/2)), and the whole printed Eq. 7 agrees with
    the derivation. Point masses have no rotational energy: zerog gives
    links 2 and 3 zero inertia, and only the upright's axial moment enters
    because ω1 = θ̇1 z0 is along its axis.
    """
    l1, l2, l3, _ = LENGTHS[idx]
    m1, m2, m3, R1, qd = _masses_and_rates(900 + idx)
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=0.0, m1=m1, m2=m2, m3=m3, R1=R1)
    q = _postures(900 + idx)
    K = zerog_kinetic(arm, q, qd)
    K_paper = eq7_kinetic(zerog.paper_angles(q), qd, m1=m1, m2=m2, m3=m3, R1=R1, l2=l2, l3=l3)
    assert K.shape == (N_POSTURES,)
    assert np.all(K_paper >= 0)
    np.testing.assert_allclose(K, K_paper, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq7_added_masses_enter_as_m_plus_M(idx):
    """Eq. 7 with added masses M2, M3 equals zerog's K for an arm whose link
    masses are m2 + M2 and m3 + M3 (the added mass sits at the link's centre of
    mass, Fig. 3: "unload device added mass is shown as the barycentric
    position of the connecting rod")."""
    l1, l2, l3, _ = LENGTHS[idx]
    m1, m2, m3, R1, qd = _masses_and_rates(1000 + idx)
    M2, M3 = 0.7 * m2, 1.3 * m3
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=0.0, m1=m1, m2=m2 + M2, m3=m3 + M3, R1=R1)
    q = _postures(1000 + idx)
    K = zerog_kinetic(arm, q, qd)
    K_paper = eq7_kinetic(zerog.paper_angles(q), qd, m1=m1, m2=m2, m3=m3, R1=R1, l2=l2, l3=l3, M2=M2, M3=M3)
    np.testing.assert_allclose(K, K_paper, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_eq7_term_by_term_mass_matrix(idx):
    """Pin each entry of the mass matrix implied by the printed Eq. 7.

    K = ½ q̇ᵀ M q̇. Reading the printed terms (paper angles, s2 = sin θ2p,
    s23 = sin(θ2p+θ3), c3 = cos θ3):
    M11 = ½ m1 R1² + ¼ m2 l2² s2² + m3 (l2 s2 + ½ l3 s23)²,
    M12 = M13 = 0 (no printed θ̇1θ̇2 or θ̇1θ̇3 term),
    M22 = ¼ m2 l2² + m3 l2² + ¼ m3 l3² + m3 l2 l3 c3   (from ½ m3 l2 l3 c3 θ̇2²),
    M23 = ¼ m3 l3² + ½ m3 l2 l3 c3                     (from ½ m3 l2 l3 c3 θ̇2θ̇3),
    M33 = ¼ m3 l3².
    Each is compared separately with zerog's M from the com Jacobians, and
    also with the M read off the printed formula by polarisation, so a wrong
    printed term would show up as exactly one failing entry.
    """
    l1, l2, l3, _ = LENGTHS[idx]
    m1, m2, m3, R1, _ = _masses_and_rates(1100 + idx)
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=0.0, m1=m1, m2=m2, m3=m3, R1=R1)
    q = _postures(1100 + idx)
    qp = zerog.paper_angles(q)
    M = zerog_mass_matrix(arm, q)
    assert M.shape == (N_POSTURES, 3, 3)

    s2, s23, c3 = np.sin(qp[:, 1]), np.sin(qp[:, 1] + qp[:, 2]), np.cos(qp[:, 2])
    hand = {
        (0, 0): 0.5 * m1 * R1**2 + 0.25 * m2 * l2**2 * s2**2 + m3 * (l2 * s2 + 0.5 * l3 * s23) ** 2,
        (0, 1): np.zeros(N_POSTURES),
        (0, 2): np.zeros(N_POSTURES),
        (1, 1): 0.25 * m2 * l2**2 + m3 * l2**2 + 0.25 * m3 * l3**2 + m3 * l2 * l3 * c3,
        (1, 2): 0.25 * m3 * l3**2 + 0.5 * m3 * l2 * l3 * c3,
        (2, 2): np.full(N_POSTURES, 0.25 * m3 * l3**2),
    }
    printed = _quadratic_form_matrix(
        lambda qd: eq7_kinetic(qp, qd, m1=m1, m2=m2, m3=m3, R1=R1, l2=l2, l3=l3), (N_POSTURES,)
    )
    scale = max(m1 * R1**2, m2 * l2**2, m3 * (l2 + l3) ** 2)
    for (i, j), ref in hand.items():
        np.testing.assert_allclose(M[:, i, j], ref, rtol=0, atol=1e-13 * scale, err_msg=f"zerog M[{i},{j}] vs hand")
        np.testing.assert_allclose(M[:, j, i], ref, rtol=0, atol=1e-13 * scale, err_msg=f"zerog M[{j},{i}] vs hand")
        np.testing.assert_allclose(printed[:, i, j], ref, rtol=0, atol=1e-12 * scale,
                                   err_msg=f"printed Eq. 7 M[{i},{j}] vs hand")


def test_eq7_test_detects_a_wrong_cross_term():
    """Sanity: the comparison is sharp enough to catch a misprinted cross term.

    Variants a reader might suspect — l2 l3 cos θ3 (θ̇2² + θ̇2θ̇3) without the ½,
    ½ l2 l3 cos θ3 (θ̇2² + 2θ̇2θ̇3), or cos(θ2+θ3) in place of cos θ3 — all
    disagree with zerog's K by far more than the tolerance, while the printed
    form agrees (test above).
    """
    l1, l2, l3 = 0.5, 1.0, 0.8
    m1, m2, m3, R1, qd = _masses_and_rates(1200)
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=0.0, m1=m1, m2=m2, m3=m3, R1=R1)
    q = _postures(1200)
    qp = zerog.paper_angles(q)
    K = zerog_kinetic(arm, q, qd)
    base = eq7_kinetic(qp, qd, m1=m1, m2=m2, m3=m3, R1=R1, l2=l2, l3=l3)
    d2, d3_ = qd[:, 1], qd[:, 2]
    printed_cross = 0.5 * m3 * l2 * l3 * np.cos(qp[:, 2]) * (d2**2 + d2 * d3_)
    variants = {
        "no ½": base - printed_cross + m3 * l2 * l3 * np.cos(qp[:, 2]) * (d2**2 + d2 * d3_),
        "2θ̇2θ̇3": base - printed_cross + 0.5 * m3 * l2 * l3 * np.cos(qp[:, 2]) * (d2**2 + 2 * d2 * d3_),
        "cos(θ2+θ3)": base - printed_cross + 0.5 * m3 * l2 * l3 * np.cos(qp[:, 1] + qp[:, 2]) * (d2**2 + d2 * d3_),
    }
    np.testing.assert_allclose(K, base, rtol=1e-12, atol=1e-12)
    for name, Kv in variants.items():
        assert np.max(np.abs(Kv - K)) > 1e-3, name


@pytest.mark.parametrize("idx", [i for i, (_, _, _, d3) in enumerate(LENGTHS) if d3 != 0.0],
                         ids=[LENGTH_IDS[i] for i, (_, _, _, d3) in enumerate(LENGTHS) if d3 != 0.0])
def test_eq7_omits_the_d3_offset(idx):
    """Eq. 7 (and Fig. 3) ignore Table 1's offset d3; this pins what it leaves out.

    With d3 ≠ 0 arm 2's point mass sits d3 off the arm's plane along
    z1 = (s1, -c1, 0) (Eq. 3's d3 along z2 = z1). In frame 0 it is at
    (ρ3 c1 + d3 s1, ρ3 s1 - d3 c1, h3), ρ3 as in the d3 = 0 derivation.
    Its horizontal velocity is ρ̇3 (c1, s1) + θ̇1 (-ρ3 s1 + d3 c1, ρ3 c1 + d3 s1), so
    |v_h|² = ρ̇3² + θ̇1² (ρ3² + d3²) + 2 ρ̇3 θ̇1 d3 and the correct K is
    K = K_Eq7 + ½ m3 d3² θ̇1² + m3 d3 θ̇1 ρ̇3,
    ρ̇3 = l2 cos θ2p θ̇2 + ½ l3 cos(θ2p+θ3)(θ̇2+θ̇3)  (paper angles).
    Arm 1 and the upright are unaffected. Eq. 8 is unaffected too (the offset
    is horizontal; see test_eq8_heights_at_paper_angles).
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    m1, m2, m3, R1, qd = _masses_and_rates(1300 + idx)
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3, m1=m1, m2=m2, m3=m3, R1=R1)
    q = _postures(1300 + idx)
    qp = zerog.paper_angles(q)
    K = zerog_kinetic(arm, q, qd)
    K_eq7 = eq7_kinetic(qp, qd, m1=m1, m2=m2, m3=m3, R1=R1, l2=l2, l3=l3)
    th2, th3 = qp[:, 1], qp[:, 2]
    rho3_dot = l2 * np.cos(th2) * qd[:, 1] + 0.5 * l3 * np.cos(th2 + th3) * (qd[:, 1] + qd[:, 2])
    extra = 0.5 * m3 * d3**2 * qd[:, 0] ** 2 + m3 * d3 * qd[:, 0] * rho3_dot
    np.testing.assert_allclose(K, K_eq7 + extra, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(K - K_eq7)) > 1e-6  # Eq. 7 alone is not exact for d3 ≠ 0


# ===========================================================================
# The com Jacobians themselves, independently of Eq. 7
# ===========================================================================


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_com_jacobians_against_paper_geometry(idx):
    """Rows 0-2 of com_jacobians are d(com)/dq, rows 3-5 the links' angular velocities.

    Linear rows: checked by central differences of the centre-of-mass positions
    built from the paper's matrices (Eq. 1-5, as in
    test_com_positions_from_paper_frames), step h = 1e-6, error O(h²).
    Angular rows (standard D-H: joint i turns about z(i-1)): ω1 = θ̇1 z0,
    ω2 = θ̇1 z0 + θ̇2 z1, ω3 = θ̇1 z0 + (θ̇2 + θ̇3) z1, with z0 = (0, 0, 1) and
    z1 = third column of Eq. 1 = (s1, -c1, 0) (z2 = z1 since α2 = 0).
    """
    l1, l2, l3, d3 = LENGTHS[idx]
    arm = zerog.paper_arm(l1=l1, l2=l2, l3=l3, d3=d3)
    q = _postures(1400 + idx, n=1000)
    J = zerog.com_jacobians(arm, q)
    assert J.shape == (1000, 3, 6, 3)

    def paper_coms(qq):
        T02 = eq1(qq, l1) @ eq2(qq, l2)
        T03 = eq5(qq, l1, l2, l3, d3)
        c0 = np.broadcast_to([0.0, 0.0, l1 / 2], qq.shape[:-1] + (3,))
        c1 = T02[..., :3, 3] - 0.5 * l2 * T02[..., :3, 0]
        c2 = T03[..., :3, 3] - 0.5 * l3 * T03[..., :3, 0]
        return np.stack([c0, c1, c2], axis=-2)

    h = 1e-6
    scale = l1 + l2 + l3 + abs(d3)
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = h
        fd = (paper_coms(q + dq) - paper_coms(q - dq)) / (2 * h)  # (N, 3 links, 3)
        np.testing.assert_allclose(J[:, :, :3, j], fd, rtol=0, atol=1e-8 * scale, err_msg=f"d com / d q{j + 1}")

    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    z0 = np.broadcast_to([0.0, 0.0, 1.0], (1000, 3))
    z1 = np.stack([s1, -c1, np.zeros_like(c1)], axis=-1)
    zero = np.zeros((1000, 3))
    expected_w = [
        [z0, zero, zero],
        [z0, z1, zero],
        [z0, z1, z1],
    ]
    for k in range(3):
        for j in range(3):
            np.testing.assert_allclose(J[:, k, 3:, j], expected_w[k][j], rtol=0, atol=POSE_TOL,
                                       err_msg=f"angular row of link {k + 1}, joint {j + 1}")


# ===========================================================================
# zerog's own transcriptions of Eq. 1-5 (public in zerog.arms.paper)
# ===========================================================================


@pytest.mark.parametrize("idx", range(len(LENGTHS)), ids=LENGTH_IDS)
def test_package_transcriptions_equal_the_retyped_text(idx):
    """paper_eq1_3 and paper_eq5 (the package's transcriptions, for users who want the printed
    form) equal this file's retyping of Eq. 1-3 and Eq. 5, entry by entry."""
    from zerog.arms.paper import paper_eq1_3, paper_eq5

    l1, l2, l3, d3 = LENGTHS[idx]
    q = _postures(1500 + idx)
    T01, T12, T23 = paper_eq1_3(q, l1=l1, l2=l2, l3=l3, d3=d3)
    np.testing.assert_allclose(T01, eq1(q, l1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(T12, eq2(q, l2), rtol=0, atol=1e-15)
    np.testing.assert_allclose(T23, eq3(q, l3, d3), rtol=0, atol=1e-15)
    np.testing.assert_allclose(paper_eq5(q, l1=l1, l2=l2, l3=l3, d3=d3), eq5(q, l1, l2, l3, d3), rtol=0, atol=1e-15)
