"""How far one torque history sits from another: per-joint figures.

All functions take (K, n) arrays sampled at the same K times and return (n,)
arrays, one figure per joint, in N·m (N for prismatic joints).

A relative error needs a scale. A cross-check's is the torque's own peak,
which keeps it as sharp as the engines' agreement, except where the torque is
a small sum of large parts: an arm held still with every link offloaded
exactly needs no torque, its 30 N·m of weight on joint 2 cancelled by 30 N·m
of lift, and any engine's answer is 0 plus the rounding of those. So the scale
is never below :data:`CANCELLATION_SHARE` of what the torque is made of:
:func:`magnitude_scale` (the peak over the motion of the sum of its parts'
magnitudes) over the physical parts of an arm's torque in a field, weight and
lift apart (:func:`torque_magnitudes`), and for a joint they have no torque
about, a small fraction of their moments (:func:`static_moments`,
:data:`MOMENT_ALLOWANCE`). :func:`crosscheck_scale` gives it and
:data:`SCALE_IS` says it in words.
"""

from __future__ import annotations

import numpy as np
from .dynamics import resolved_loads
from .kinematics import frames
from .dynamics.rnea import rnea

__all__ = ["peak", "rms", "max_abs_diff", "max_rel_diff", "magnitude_scale", "static_moments", "torque_magnitudes",
           "crosscheck_scale", "TORQUE_FLOOR", "MOMENT_ALLOWANCE", "CANCELLATION_SHARE", "SCALE_IS", "MAGNITUDE_PARTS"]

#: Absolute floor of the scale of a relative error, N·m (N): a difference is taken relative to
#: max(scale, TORQUE_FLOOR), so a torque made of nothing at all (a hold in orbit, where every part is 0)
#: gives the difference over 1 µN·m instead of a meaningless 0/0.
TORQUE_FLOOR = 1e-6

#: The parts :func:`torque_magnitudes` splits a torque into, in its order.
MAGNITUDE_PARTS = ("inertial", "coriolis", "weight", "unloading", "external")

#: The least scale of a joint, as a fraction of the moments of the weight and lift it carries
#: (:func:`static_moments`): with the 1e-6 tolerance, a difference within 1e-13 of those moments passes
#: (about 500 machine epsilons). It covers a joint about which those forces have no torque though their
#: moments are large (a vertical joint 1: its torque is the rounding of the moments' vertical component,
#: measured 0.01 machine epsilon of them on a 10⁵ N·m arm) and stays far below the parts of any joint
#: that does carry them (the paper's run: 2e-5 N·m on joint 1 beside its 0.30 N·m of inertia).
MOMENT_ALLOWANCE = 1e-7

#: The least scale of a joint, as a fraction of the magnitudes its torque is the sum of: a torque below
#: this share of its parts is a cancellation of them, which no engine resolves better than their
#: rounding. With the 1e-6 tolerance a difference within 1e-12 of the parts passes (some 4,500 machine
#: epsilons; measured: 4e-17 of them on the paper arm's exactly offloaded hold). Above it, the torque's
#: own peak is the scale, so a model error that moves a large part (a mass off by 1e-6 in 1 g: 1e-6 of
#: the weight) fails as it did against the peak.
CANCELLATION_SHARE = 1e-6

#: In words, the scale :func:`crosscheck_scale` gives (summary.json's ``crosscheck.scale_is``).
SCALE_IS = ("per joint, the peak |torque| over the motion, but at least 1e-6 (zerog.compare.CANCELLATION_SHARE) of "
            "the peak of |inertial| + |Coriolis| + |weight| + |lift| + |external| torque (zerog's parts of the "
            "torque, zerog.decompose, with the residual gravity split into the weight and the lift it nets: the "
            "magnitudes it is the sum of, whose rounding is all that is left where they cancel) and at least 1e-7 of "
            "the weight and lift moments about the joint (force × distance, summed over the links it moves: "
            "zerog.compare.static_moments), for a joint they exert no torque about (a vertical joint 1)")


def peak(tau: np.ndarray) -> np.ndarray:
    """max |τ_j(t)| per joint.

    >>> peak(np.array([[1.0, -3.0], [-2.0, 1.0]])).tolist()
    [2.0, 3.0]
    """
    return np.max(np.abs(tau), axis=0)


def rms(tau: np.ndarray) -> np.ndarray:
    """Root mean square of τ_j over the samples, per joint."""
    return np.sqrt(np.mean(np.square(tau), axis=0))


def max_abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """max |a_j(t) − b_j(t)| per joint."""
    return np.max(np.abs(a - b), axis=0)


def max_rel_diff(a: np.ndarray, b: np.ndarray, *, floor: float = TORQUE_FLOOR,
                 scale: np.ndarray | None = None) -> np.ndarray:
    """max |a_j − b_j| relative to max(``scale``_j, ``floor``) per joint.

    ``scale`` (n,): the stated scale of each joint (e.g. :func:`crosscheck_scale`); without it, the peak
    |b_j| of the reference b. A NaN anywhere gives NaN (which fails a check).

    >>> max_rel_diff(np.array([[1.0], [2.1]]), np.array([[1.0], [2.0]])).round(6).tolist()
    [0.05]
    >>> max_rel_diff(np.array([[1e-15]]), np.array([[0.0]])).tolist()  # a hold in orbit: 1e-15 over the 1e-6 floor
    [1e-09]
    >>> max_rel_diff(np.array([[0.0]]), np.array([[2e-14]]), scale=np.array([84.0])).tolist()  # 42 N·m down, 42 up
    [2.380952380952381e-16]
    """
    ref = peak(b) if scale is None else np.asarray(scale, dtype=float)
    return max_abs_diff(a, b) / np.maximum(ref, floor)


def magnitude_scale(parts) -> np.ndarray:
    """max over the samples of Σ_p |part_p(t)|, per joint: the size of what a sum of parts is made of.

    ``parts``: (K, n) arrays that add up to the quantity. Never below the peak of their sum (triangle
    inequality); far above it where the parts cancel.

    >>> magnitude_scale([np.array([[42.0], [41.0]]), np.array([[-42.0], [-41.0]])]).tolist()
    [84.0]
    """
    parts = [np.abs(np.asarray(p, dtype=float)) for p in parts]
    return np.max(sum(parts[1:], parts[0]), axis=0)


def static_moments(arm, field, q) -> tuple[np.ndarray, np.ndarray]:
    """Sizes of the weight and of the lift each joint carries, (K, n) each, N·m (N for a prismatic joint).

    For joint j and every mass and force on the links it moves (links j..n): each link's weight with its
    comoving device's (m_k + M_k)·g at their centre of mass, a vertical-only mass's weight at its point, and
    each cable's lift at its suspension point (:func:`zerog.fields.loads`), the force times its distance
    from the joint's origin (:func:`zerog.kinematics.joint_axes`), summed; for a prismatic joint the
    forces alone. Each term bounds that force's moment about *any* axis through the joint, so the sums
    bound the joint's weight and unloading torques and the rounding of their axial components, also for
    a joint whose axis a force has no moment about (the weight about a vertical joint 1).
    """
    ld = resolved_loads(arm, field)
    q = np.asarray(q, dtype=float)
    F = frames(arm, q)
    R, t = F[..., 1:, :3, :3], F[..., 1:, :3, 3]  # link frames 1..n in the world

    def world(points):  # (n, 3) in link frames -> (K, n, 3)
        return np.einsum("...kij,kj->...ki", R, np.asarray(points, dtype=float)) + t

    axes = F[..., :-1, :, :] if arm.convention == "standard" else F[..., 1:, :, :]
    origin = axes[..., :3, 3]  # (K, n, 3): joint j's origin
    carried = np.triu(np.ones((arm.n, arm.n)))  # [j, k] = 1 where joint j moves link k
    revolute = np.array(arm.revolute, dtype=bool)

    def moments(points, forces):  # Σ_k |p_k − o_j|·|F_k| over the links joint j moves (|F_k| for prismatic j)
        lever = np.linalg.norm(world(points)[..., None, :, :] - origin[..., :, None, :], axis=-1)  # (K, j, k)
        lever = np.where(revolute[:, None], lever, 1.0)
        return np.einsum("...jk,jk,k->...j", lever, carried, np.abs(np.asarray(forces, dtype=float)))

    weight = moments(ld.com, ld.mass * ld.g) + moments(ld.vpoint, ld.vmass * ld.g)
    return weight, moments(ld.lpoint, ld.lift)


def torque_magnitudes(arm, field, q, parts) -> dict:
    """The magnitudes an arm's torque in ``field`` is the sum of, each (K, n) ≥ 0, named as :data:`MAGNITUDE_PARTS`.

    ``parts`` is the torque's :class:`zerog.dynamics.TorqueParts` at the joint values ``q`` (K, n) (e.g.
    ``Result.parts``): |inertial|, |Coriolis| and |external| are its parts' magnitudes; its residual
    gravity, weight less lift, which vanishes where they cancel (δ = 0), is split here into |weight| (the
    gravity of the links and of the devices' masses, lift off) and |unloading| (the lift of the field's
    unloading forces, gravity off), one Newton–Euler pass each at rest.
    """
    ld = resolved_loads(arm, field)
    q = np.asarray(q, dtype=float)
    z = np.zeros_like(q)
    weight = rnea(arm, ld, q, z, z, lift=False)
    unloading = rnea(arm, ld, q, z, z, gravity=False)
    return {"inertial": np.abs(parts.inertial), "coriolis": np.abs(parts.coriolis), "weight": np.abs(weight),
            "unloading": np.abs(unloading), "external": np.abs(parts.external)}


def crosscheck_scale(arm, field, q, parts) -> np.ndarray:
    """The scale (n,) of a cross-check of an arm's torques (:data:`SCALE_IS`).

    Per joint the largest of the peak |τ| (``parts.total``), :data:`CANCELLATION_SHARE` × the
    :func:`magnitude_scale` of :func:`torque_magnitudes`, and :data:`MOMENT_ALLOWANCE` × the peak of
    :func:`static_moments` (weight and lift together). A relative error against it is the error against
    the torque's peak wherever the torque is more than a cancellation of its parts, and against what it
    is made of where it is not (so such a result is not judged on their rounding alone).
    """
    weight, lift = static_moments(arm, field, q)
    return np.maximum.reduce([peak(parts.total),
                              CANCELLATION_SHARE * magnitude_scale(torque_magnitudes(arm, field, q, parts).values()),
                              MOMENT_ALLOWANCE * np.max(weight + lift, axis=0)])
