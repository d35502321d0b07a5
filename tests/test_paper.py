"""The paper's arm: the angle mapping, its defaults, closed-form IK.

Eq. 1–5 as printed are checked against the general kinematics in test_paper_text.py, with the
equations retyped there (zerog.arms.paper.paper_eq1_3 / paper_eq5 are checked against the same
retyped text there too).
"""

import math

import numpy as np
import pytest

import zerog
from zerog import SingularTargetError, UnreachableError
from zerog.arms.paper import BRANCHES

LENGTHS = [dict(l1=0.5, l2=1.0, l3=0.8, d3=0.1), dict(l1=1.2, l2=0.4, l3=0.9, d3=-0.25), dict(l1=0.3, l2=0.7, l3=0.7, d3=0.0)]


def test_angle_mapping():
    """θ2_paper = θ2_DH + 90°: at D-H θ2 = 0 arm 1 is horizontal, 90° from the downward vertical."""
    q = np.array([[0.3, 0.0, -0.2], [1.0, -math.pi / 2, 0.5]])
    qp = zerog.paper_angles(q)
    assert np.allclose(qp, [[0.3, math.pi / 2, -0.2], [1.0, 0.0, 0.5]], atol=1e-15)
    assert np.allclose(zerog.dh_angles(qp), q, atol=1e-15)
    # D-H θ2 = -90° hangs arm 1 straight down: its tip is l2 below the shoulder
    arm = zerog.paper_arm(d3=0.0)
    assert zerog.frames(arm, [0.0, -math.pi / 2, 0.0])[2, 2, 3] == pytest.approx(0.5 - 1.0, abs=1e-15)


def test_defaults_and_overrides():
    arm = zerog.paper_arm()
    assert [lk.mass for lk in arm.links] == [5.0, 3.0, 2.0]
    assert arm.links[0].inertia[1][1] == pytest.approx(0.5 * 5.0 * 0.05**2)  # ½ m1 R1²
    with pytest.raises(TypeError, match=r"unknown parameter\(s\) \['L2'\]"):
        zerog.paper_arm(L2=1.0)


@pytest.mark.parametrize("dims", LENGTHS)
def test_closed_form_ik_every_branch(dims, rng):
    arm = zerog.paper_arm(**dims)
    q_true = rng.uniform(-np.pi, np.pi, size=(400, 3))
    p = zerog.fk(arm, q_true)[:, :3, 3]
    sol = zerog.paper_ik(arm, p)
    assert sol.q.shape == (400, 4, 3) and sol.branches == BRANCHES
    reached = zerog.fk(arm, sol.q)[..., :3, 3]
    assert np.max(np.abs(reached - p[:, None, :])) < 1e-9
    # the true posture is one of the four branches
    d = np.abs((sol.q - q_true[:, None, :] + np.pi) % (2 * np.pi) - np.pi).max(axis=-1)
    assert np.all(d.min(axis=-1) < 1e-7)
    # the four branches are distinct away from singularities
    assert np.all(sol.singular == "") and np.all(d.max(axis=-1) > 1e-6)


def test_branch_names_are_physical():
    """front: θ1 faces the target and arm 1 leans toward it (cos θ2 > 0);
    back: θ1 turned by 180° and arm 1 pitched over the top (cos θ2 < 0);
    up / down: the elbow above / below the shoulder-target line, here the
    horizontal line z = l1 = 0.5 m since the target is at shoulder height."""
    arm = zerog.paper_arm(d3=0.0)
    sol = zerog.paper_ik(arm, [1.2, 0.0, 0.5])
    elbow_z = zerog.frames(arm, sol.q)[:, 2, 2, 3]
    assert np.allclose(sol.q[:2, 0], 0.0) and np.allclose(np.abs(sol.q[2:, 0]), np.pi)
    assert np.all(np.cos(sol.q[:2, 1]) > 0) and np.all(np.cos(sol.q[2:, 1]) < 0)
    assert np.all(elbow_z[[0, 2]] > 0.5) and np.all(elbow_z[[1, 3]] < 0.5)


def test_closed_form_unreachable_says_how_far():
    arm = zerog.paper_arm(d3=0.0)  # reach l2 + l3 = 1.8 m from the shoulder at (0, 0, 0.5)
    with pytest.raises(UnreachableError, match=r"out of reach by 0.2 m: it lies 2 m from the shoulder \(in the arm's plane\) but l2 \+ l3 = 1.8 m") as info:
        zerog.paper_ik(arm, [2.0, 0.0, 0.5])
    assert info.value.distance == pytest.approx(0.2)
    with pytest.raises(UnreachableError, match=r"closer than \|l2 - l3\| = 0.2 m"):
        zerog.paper_ik(arm, [0.1, 0.0, 0.5])
    offset = zerog.paper_arm(d3=0.1)
    with pytest.raises(UnreachableError, match=r"inside the cylinder of radius \|d3\| = 0.1 m") as info:
        zerog.paper_ik(offset, [0.03, 0.04, 1.0])
    assert info.value.distance == pytest.approx(0.05)


def test_closed_form_singularities():
    arm = zerog.paper_arm(d3=0.0)
    with pytest.raises(SingularTargetError, match="lies on joint 1's axis and d3 = 0"):
        zerog.paper_ik(arm, [0.0, 0.0, 1.5])
    with pytest.warns(zerog.SingularityWarning, match="elbow stretched"):
        sol = zerog.paper_ik(arm, [1.8, 0.0, 0.5])
    assert sol.singular == "elbow stretched"
    assert np.max(np.abs(zerog.fk(arm, sol.q)[..., :3, 3] - [1.8, 0.0, 0.5])) < 1e-9


def test_closed_form_refuses_other_arms():
    with pytest.raises(zerog.ShapeError, match="paper_ik needs an arm with the paper's structure"):
        zerog.paper_ik(zerog.puma560(), [0.5, 0.0, 0.5])


def test_within_limits_flags(rng):
    arm = zerog.paper_arm()
    narrow = zerog.Arm([zerog.Link(**{**lk.__dict__, "limits": (-1.0, 1.0)}) for lk in arm.links])
    q = np.array([0.3, 0.4, -0.5])
    sol = zerog.paper_ik(narrow, zerog.fk(narrow, q)[:3, 3])
    lim = narrow.qlim
    inside = np.all((sol.q >= lim[:, 0]) & (sol.q <= lim[:, 1]), axis=-1)
    assert np.array_equal(sol.within_limits, inside) and inside.any() and not inside.all()
