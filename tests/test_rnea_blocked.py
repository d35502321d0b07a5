"""The link-coordinate, block-wise Newton–Euler kernel behind ``method="rnea"``, against independent references.

References: MuJoCo's ``mj_inverse`` on random arms (both conventions, prismatic
joints, a turned and moved base, every field MuJoCo can represent); the
paper's Eq. 7–12 as printed (``tests/helpers.py``); the numeric Lagrangian of
``tests/helpers.py``; and the world-axes, one-sample-at-a-time kernel
(``zerog.dynamics.rnea.rnea_batch_kernel``), a different formulation of the
recursion (full rotations in world axes, no blocks), for the cases MuJoCo
cannot represent (the vertical-only added mass) and for the block edges.
"""

import importlib
import math

import numpy as np
import pytest

import zerog
from zerog import Ground, Offload
from zerog.crosscheck import mujoco as zm
from zerog.dynamics._rnea_blocked import NB, rnea_blocked
from zerog.fields import loads

from helpers import numeric_lagrangian_tau, paper_printed_torques, random_arm, random_fields

G = 9.81
R = importlib.import_module("zerog.dynamics.rnea")  # the module (zerog.dynamics.rnea is also a function)


def world_kernel(arm, field, q, qd, qdd, *, gravity=True, lift=True):
    """τ from the world-axes, one-sample-at-a-time kernel."""
    pk = R.pack(arm, loads(arm, field))
    Q, QD, QDD = (np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, arm.n)) for x in (q, qd, qdd))
    z = np.zeros((1, arm.n, 3))
    out = np.empty_like(Q)
    R.rnea_batch_kernel(Q, QD, QDD, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia,
                        pk.vmass, pk.vpoint, pk.lift, pk.lpoint, pk.g if gravity else 0.0, lift, z, z, z, False, out)
    return out


def fields(rng, arm):
    return {**random_fields(rng, arm), "paper": Offload.paper(arm)}


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


CASES = [(1, "standard", ()), (2, "modified", (1,)), (3, "standard", (0,)), (4, "modified", (0, 3)),
         (5, "standard", (2,)), (6, "modified", (2,)), (7, "standard", (1, 5)), (8, "modified", (7,))]


@pytest.mark.parametrize("n,convention,prismatic", CASES)
def test_equals_mujoco_on_random_arms(n, convention, prismatic, rng):
    """Random twists (right angles and general ones), θ and d offsets, full inertias, a tilted and moved base."""
    arm = random_arm(rng, n, convention, prismatic=prismatic, tilt=True)
    for name, field in fields(rng, arm).items():
        if name == "vertical":  # MuJoCo has no vertical-only mass (see test_mujoco.py)
            continue
        q, qd, qdd = rng.uniform(-1.5, 1.5, (3, 75, n))
        ours = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
        theirs = zm.inverse(zm.build(arm, field), q, qd, qdd)
        assert rel(ours, theirs) < 1e-10, name


@pytest.mark.parametrize("n,convention,prismatic", CASES)
def test_equals_the_world_axes_kernel(n, convention, prismatic, rng):
    """Every field (the vertical-only added mass too), with and without gravity and lift; 1e-13 relative."""
    arm = random_arm(rng, n, convention, prismatic=prismatic, tilt=True)
    for name, field in fields(rng, arm).items():
        q, qd, qdd = rng.uniform(-3, 3, (3, 2 * NB + 7, n))
        pk = R.pack(arm, loads(arm, field))
        for gravity in (True, False):
            for lift in (True, False):
                ours = R.rnea(arm, pk, q, qd, qdd, gravity=gravity, lift=lift)
                ref = world_kernel(arm, field, q, qd, qdd, gravity=gravity, lift=lift)
                assert rel(ours, ref) < 1e-13, (name, gravity, lift)


def test_vertical_added_mass_equals_the_numeric_lagrangian(rng):
    """The field MuJoCo cannot build, against the Lagrangian of tests/helpers.py (finite differences: 1e-6)."""
    arm = random_arm(rng, 4, "modified", prismatic=(2,), tilt=True)
    field = fields(rng, arm)["vertical"]
    for _ in range(3):
        q, qd, qdd = rng.uniform(-1, 1, (3, 4))
        tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
        ref = numeric_lagrangian_tau(arm, field, q, qd, qdd)
        assert np.max(np.abs(tau - ref)) < 1e-6 * max(1.0, np.max(np.abs(ref)))


def test_paper_arm_equals_the_printed_equations(rng):
    """Eq. 7–12 as printed (d3 = 0), δ = −0.005: M2, M3 the links' masses, a = 0.005·g."""
    arm = zerog.paper_arm(d3=0.0)
    m2, m3 = arm.links[1].mass, arm.links[2].mass
    q = rng.uniform(-np.pi, np.pi, (500, 3))
    qd, qdd = rng.uniform(-2, 2, (2, 500, 3))
    field = Offload.paper(arm, unloading_error=-0.005)
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    expected = paper_printed_torques(q, qd, qdd, M2=m2, M3=m3, a=0.005 * G)
    assert rel(tau, expected) < 1e-10


@pytest.mark.parametrize("batch", [0, 1, NB - 1, NB, NB + 1, 3 * NB + 5])
def test_block_edges(batch, rng):
    """Any number of samples, full blocks and a padded last one: each sample's τ is its own."""
    arm = random_arm(rng, 5, "standard", prismatic=(1,), tilt=True)
    field = fields(rng, arm)["comoving"]
    q, qd, qdd = rng.uniform(-2, 2, (3, batch, 5))
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    assert tau.shape == (batch, 5)
    if batch:
        assert rel(tau, world_kernel(arm, field, q, qd, qdd)) < 1e-13
        one = zerog.inverse_dynamics(arm, field, q[-1], qd[-1], qdd[-1], method="rnea")
        assert np.max(np.abs(one - tau[-1])) <= 1e-13 * np.max(np.abs(tau))
        pk = R.pack(arm, loads(arm, field))
        qdd[-1, 2] = math.inf  # in the last block (padded, if partial): the kernel counts what it reads and writes
        out = np.empty_like(q)
        count = rnea_blocked(q, qd, qdd, *pk.links, pk.g, True, out)
        assert count == 1 + np.count_nonzero(~np.isfinite(out)) and np.all(np.isfinite(out[:-1]))


def test_huge_angles_and_nan_stay_in_their_sample(rng):
    """|θ| beyond the polynomial sin/cos's range (1e5 rad) takes the library's sin/cos for that block. The
    public functions refuse a NaN joint value; the kernel itself (for other kernels' callers) gives NaN
    torques in that sample only."""
    arm = random_arm(rng, 3, "modified", prismatic=(), tilt=True)
    field = Ground()
    q, qd, qdd = rng.uniform(-2, 2, (3, NB + 3, 3))
    q[4, 1] += 1.0e7
    q[NB + 1, 0] += -3.0e6
    tau = zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    ref = world_kernel(arm, field, q, qd, qdd)
    assert rel(tau, ref) < 1e-9  # the angle itself carries ~1e-9 of rounding at 1e7 rad
    q[7, 2] = math.nan
    with pytest.raises(zerog.ZerogError, match="q holds nan"):
        zerog.inverse_dynamics(arm, field, q, qd, qdd, method="rnea")
    pk = R.pack(arm, loads(arm, field))
    joint, links, rb = pk.links
    tau2 = np.empty_like(q)
    assert rnea_blocked(q, qd, qdd, joint, links, rb, pk.g, True, tau2) == 1 + 3  # what it reads and writes
    assert np.all(np.isnan(tau2[7]))
    others = np.arange(len(q)) != 7
    assert np.all(np.isfinite(tau2[others]))  # (its block took the library's sin/cos: equal to rounding)
    assert rel(tau2[others], tau[others]) < 1e-14
