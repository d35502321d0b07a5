"""Kinematics of any arm: conventions, Jacobians, batches, numeric inverse kinematics."""

import math
import warnings

import numpy as np
import pytest

import zerog
from zerog import Arm, Link, ShapeError, UnreachableError

from conftest import CATALOGUE_ARMS
from helpers import random_arm, random_q


def test_puma_standard_equals_modified(rng):
    std, mdh = zerog.puma560("standard"), zerog.puma560("modified")
    q = random_q(std, rng, (2000,))
    assert np.max(np.abs(zerog.fk(std, q) - zerog.fk(mdh, q))) < 1e-12
    # centres of mass, re-expressed by the conversion, land on the same world points
    assert np.max(np.abs(zerog.com_positions(std, q) - zerog.com_positions(mdh, q))) < 1e-12


def test_puma_modified_table_by_hand():
    """Craig's table of the same arm, written by hand from the standard one:
    alpha(i-1), a(i-1) are the standard alpha, a of the link before."""
    mdh = zerog.puma560("modified")
    expected = [  # a(i-1), alpha(i-1), d_i
        (0.0, 0.0, 0.0),
        (0.0, math.pi / 2, 0.0),
        (0.4318, 0.0, 0.15005),
        (0.0203, -math.pi / 2, 0.4318),
        (0.0, math.pi / 2, 0.0),
        (0.0, -math.pi / 2, 0.0),
    ]
    assert np.allclose(mdh.dh()[:, :3], expected, atol=0, rtol=0)


def test_conversion_round_trip(rng):
    arm = zerog.ur5()
    back = arm.to_modified().to_standard()
    q = random_q(arm, rng, (100,))
    assert np.max(np.abs(zerog.fk(arm, q) - zerog.fk(back, q))) < 1e-12
    for a, b in zip(arm.links, back.links):
        assert np.allclose(a.inertia, b.inertia, atol=1e-15) and np.allclose(a.com, b.com, atol=1e-15)


def _fd_jacobian(arm, q, link, point, h=1e-6):
    """Central differences of the point's position and of the link's orientation."""
    n = arm.n
    J = np.zeros((6, n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = h
        Tp = zerog.frames(arm, q + dq)[link + 1]
        Tm = zerog.frames(arm, q - dq)[link + 1]
        J[:3, j] = ((Tp[:3, :3] @ point + Tp[:3, 3]) - (Tm[:3, :3] @ point + Tm[:3, 3])) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
        W = dR @ zerog.frames(arm, q)[link + 1][:3, :3].T  # skew(omega)
        J[3:, j] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@pytest.mark.parametrize("name", CATALOGUE_ARMS + ["random-std", "random-mdh"])
def test_jacobian_against_finite_differences(name, rng):
    if name.startswith("random"):
        arm = random_arm(rng, 5, "standard" if name.endswith("std") else "modified")
    else:
        arm = zerog.get_arm(name)
    for _ in range(5):
        q = random_q(arm, rng)
        for link in range(arm.n):
            point = rng.uniform(-0.3, 0.3, 3)
            J = zerog.jacobian(arm, q, link=link, point=point)
            assert np.max(np.abs(J - _fd_jacobian(arm, q, link, point))) < 1e-7
    # default: the tool point equals the last link's frame for identity tools
    q = random_q(arm, rng)
    T_tool = np.array(arm.tool)
    assert np.allclose(zerog.jacobian(arm, q), zerog.jacobian(arm, q, link=-1, point=T_tool[:3, 3]), atol=1e-14)


def test_com_jacobians_match_single_point(rng):
    arm = zerog.puma560()
    q = random_q(arm, rng, (4,))
    Jc = zerog.com_jacobians(arm, q)
    for k, lk in enumerate(arm.links):
        assert np.allclose(Jc[:, k], zerog.jacobian(arm, q, link=k, point=lk.com), atol=1e-14)


@pytest.mark.parametrize("shape", [(), (7,), (2, 3)])
def test_batch_shapes(shape, rng):
    arm = zerog.ur5()
    q = random_q(arm, rng, shape)
    n = arm.n
    assert zerog.fk(arm, q).shape == shape + (4, 4)
    assert zerog.frames(arm, q).shape == shape + (n + 1, 4, 4)
    assert zerog.link_transforms(arm, q).shape == shape + (n, 4, 4)
    assert zerog.com_positions(arm, q).shape == shape + (n, 3)
    assert zerog.jacobian(arm, q).shape == shape + (6, n)
    assert zerog.com_jacobians(arm, q).shape == shape + (n, 6, n)
    # a batch is the same as the samples one by one
    flat = q.reshape(-1, n)
    one_by_one = np.stack([zerog.fk(arm, qi) for qi in flat]).reshape(shape + (4, 4))
    assert np.array_equal(zerog.fk(arm, q), one_by_one)


def test_wrong_joint_count():
    with pytest.raises(ShapeError, match=r"q has shape \(5,\); expected \(\.\.\., 6\) for this 6-joint arm"):
        zerog.fk(zerog.ur5(), np.zeros(5))


def test_prismatic_joint_moves_along_axis():
    """A single prismatic joint along z0: the tool rises by q."""
    arm = Arm([Link(joint="prismatic", d=0.1, limits=(0.0, 1.0))])
    assert np.allclose(zerog.fk(arm, [0.25])[:3, 3], [0, 0, 0.35])


@pytest.mark.parametrize("name", ["ur5", "puma560", "puma560-mdh"])
def test_numeric_ik_round_trip(name, rng):
    arm = zerog.get_arm(name)
    q_true = random_q(arm, rng, (25,))
    target = zerog.fk(arm, q_true)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", zerog.SingularityWarning)
        sol = zerog.ik(arm, target)
    assert sol.q.shape == (25, arm.n)
    lim = arm.qlim
    assert np.all((sol.q >= lim[:, 0]) & (sol.q <= lim[:, 1]))
    reached = zerog.fk(arm, sol.q)
    assert np.max(np.abs(reached - target)) < 1e-9


def test_numeric_ik_position_only_paper(rng):
    arm = zerog.paper_arm()
    q_true = random_q(arm, rng, (50,))
    p = zerog.fk(arm, q_true)[..., :3, 3]
    sol = zerog.ik(arm, p)
    assert np.max(np.abs(zerog.fk(arm, sol.q)[..., :3, 3] - p)) < 1e-9


def test_numeric_ik_honours_tight_limits(rng):
    """A target reachable only outside the limits is refused, never solved outside them. The
    numeric solver cannot prove that (the target is well within the links' reach), so the error
    is IKNotFoundError, not UnreachableError."""
    arm = zerog.paper_arm()
    narrow = Arm([Link(**{**lk.__dict__, "limits": (-0.3, 0.3)}) for lk in arm.links], name="narrow")
    inside = zerog.fk(narrow, [0.1, 0.2, -0.1])[:3, 3]
    sol = zerog.ik(narrow, inside)
    assert np.all(np.abs(sol.q) <= 0.3)
    outside = zerog.fk(arm, [2.0, 0.2, -0.1])[:3, 3]  # θ1 = 2 rad is outside ±0.3
    with pytest.raises(zerog.IKNotFoundError, match="no inverse-kinematics solution found .* this does not prove "
                       "the target unreachable") as info:
        zerog.ik(narrow, outside, restarts=5)
    assert not isinstance(info.value, UnreachableError)
    assert isinstance(info.value, zerog.IKError) and info.value.distance > 0.1


def test_numeric_ik_unreachable_reports_distance():
    """The paper arm reaches at most l2 + l3 = 1.8 m from the shoulder; a target 3 m out
    along x0 at shoulder height can come no closer than 3 - sqrt(1.8² + 0.1²) m."""
    arm = zerog.paper_arm()
    with pytest.raises(UnreachableError) as info:
        zerog.ik(arm, [3.0, 0.0, 0.5], restarts=3)
    assert info.value.distance == pytest.approx(3.0 - math.hypot(1.8, 0.1), abs=1e-6)
