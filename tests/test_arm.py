"""Validation of links and arms: every bad value is named, with what was expected."""

import math

import numpy as np
import pytest

import zerog
from zerog import Arm, ArmError, Link, arm_from_rows


def test_nan_length_is_named():
    with pytest.raises(ArmError, match=r"link \('elbow'\): a = nan m; expected a finite number in m") as info:
        Link(a=float("nan"), name="elbow")
    assert info.value.field == "a" and info.value.name == "elbow"


def test_negative_mass():
    with pytest.raises(ArmError, match=r"link \('forearm'\): mass = -1.0 kg; expected a finite number ≥ 0 kg"):
        Link(mass=-1.0, name="forearm")


def test_non_symmetric_inertia():
    I = [[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    with pytest.raises(ArmError, match=r"inertia is not symmetric \(largest \|I - Iᵀ\| = 0.2 kg·m²\); expected a symmetric"):
        Link(mass=1.0, inertia=I, name="x")


def test_triangle_inequality():
    """Principal moments (1, 1, 3): 3 > 1 + 1, no real body has them."""
    with pytest.raises(ArmError, match=r"breaks the triangle inequality: principal moment 3 kg·m² exceeds the sum of the other two \(2 kg·m²\)"):
        Link(mass=1.0, inertia=(1.0, 1.0, 3.0), name="x")


def test_triangle_is_checked_on_principal_moments():
    """A rotated tensor is judged by its eigenvalues, not its diagonal."""
    c, s = math.cos(0.3), math.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    with pytest.raises(ArmError, match="triangle inequality"):
        Link(mass=1.0, inertia=R @ np.diag([1.0, 1.0, 3.0]) @ R.T)
    Link(mass=1.0, inertia=R @ np.diag([1.0, 2.0, 3.0]) @ R.T)  # (1, 2, 3): 3 ≤ 1 + 2, fine


def test_not_positive_semidefinite():
    with pytest.raises(ArmError, match="not positive semi-definite"):
        Link(mass=1.0, inertia=(-1.0, 1.0, 1.0))


def test_reversed_limits():
    with pytest.raises(ArmError, match=r"link \('j2'\): limits = \(1.0, -1.0\) rad; expected lo < hi"):
        Link(limits=(1.0, -1.0), name="j2")


def test_bad_joint_and_convention():
    with pytest.raises(ArmError, match=r"joint = 'rotary'; expected 'revolute' or 'prismatic'"):
        Link(joint="rotary")
    with pytest.raises(ArmError, match=r"convention = 'craig'; expected 'standard' \(D-H\) or 'modified' \(Craig\)"):
        Arm([Link()], convention="craig")


def test_massless_inertia_needs_waiver():
    with pytest.raises(ArmError, match="inertia is non-zero but mass = 0"):
        Link(mass=0.0, inertia=(0.1, 0.1, 0.1))
    link = Link(mass=0.0, inertia=(0.1, 0.1, 0.1), waive={"massless-inertia"})
    assert link.waive == frozenset({"massless-inertia"})


def test_unknown_waiver():
    with pytest.raises(ArmError, match=r"waive = \['symmetry'\] names no check; expected a subset of \['massless-inertia', 'triangle'\]"):
        Link(waive={"symmetry"})


def test_rows_report_index_and_name():
    rows = [{"a": 1.0}, {"a": 1.0, "mass": -2.0, "name": "forearm"}]
    with pytest.raises(ArmError, match=r"^link 2 \('forearm'\): mass = -2.0 kg; expected a finite number ≥ 0 kg$") as info:
        arm_from_rows(rows)
    assert info.value.link == 1  # the attribute is the 0-based index; the message numbers links from 1
    with pytest.raises(ArmError, match=r"^link 1: "):
        arm_from_rows([{"a": 1.0, "lenght": 2.0}])


def test_inertia_forms_agree():
    six = Link(mass=1.0, inertia=(1.0, 2.0, 2.5, 0.1, 0.2, 0.3))
    full = Link(mass=1.0, inertia=[[1.0, 0.1, 0.3], [0.1, 2.0, 0.2], [0.3, 0.2, 2.5]])
    assert six.inertia == full.inertia
    assert Link(mass=1.0, inertia=(1.0, 2.0, 2.5)).I.tolist() == np.diag([1.0, 2.0, 2.5]).tolist()


def test_frozen_and_hashable():
    link = Link(a=1.0)
    with pytest.raises(AttributeError):
        link.a = 2.0  # type: ignore[misc]
    arm = Arm([link, Link(a=0.5)])
    assert hash(arm) == hash(Arm([Link(a=1.0), Link(a=0.5)]))
    assert arm.with_link(1, a=0.7).links[1].a == 0.7 and arm.links[1].a == 0.5


def test_bad_base_transform():
    with pytest.raises(ArmError, match="arm base is not a rigid transform"):
        Arm([Link()], base=np.diag([2.0, 1.0, 1.0, 1.0]))


def test_catalogue_publishes_its_waivers():
    """The PUMA 560 loads only through the documented waivers of links 1 and 3."""
    puma = zerog.puma560()
    assert [sorted(lk.waive) for lk in puma.links] == [
        ["massless-inertia", "triangle"], [], ["triangle"], [], [], []]
    for arm_name in zerog.CATALOGUE:
        zerog.get_arm(arm_name)  # every catalogue arm passes its own validation
    with pytest.raises(ArmError, match=r"no arm called 'puma' in the catalogue; expected one of"):
        zerog.get_arm("puma")
