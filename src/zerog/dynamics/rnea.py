"""Recursive Newton–Euler inverse dynamics of any serial arm, batched and compiled.

Two numba kernels (``@njit(cache=True)``; compiled on first use, then cached
on disk) compute the same recursion:

- :func:`rnea` without external wrenches runs it in link coordinates, a block
  of samples at a time with the samples innermost, so that LLVM vectorises it
  (:mod:`zerog.dynamics._rnea_blocked`: 30–36 ns a sample on the paper arm and
  67–74 on the PUMA 560 through :func:`zerog.inverse_dynamics`, 0.95–1.8× the
  generated kernels through the same call; ``benchmarks/codegen.py``,
  ``benchmarks/dynamics.py``);
- with external wrenches, and for other kernels (:func:`frame_kinematics`,
  ``rnea_batch_kernel``, the mass matrix and forward dynamics), in world axes
  one sample after another (:mod:`zerog.dynamics._rnea_kernels`), as below.

For link k with joint axis (unit z_k through point o_k; see
:func:`zerog.kinematics.joint_axes`):

Forward pass, from the base with ω = α = 0 and every base point accelerating
at +g·ẑ (gravity enters as the base accelerating upward, so every mass feels
its weight):

- revolute:  ω_k = ω_(k−1) + z_k·q̇_k,  α_k = α_(k−1) + z_k·q̈_k + ω_(k−1) × z_k·q̇_k,
  and link k's material point at o_k moves with link k−1's point there;
- prismatic: ω_k = ω_(k−1),  α_k = α_(k−1), and that point gains
  z_k·q̈_k + 2·ω_(k−1) × z_k·q̇_k;
- any point x of link k: a_x = a_(o_k) + α_k × (x − o_k) + ω_k × (ω_k × (x − o_k)).

Backward pass: the force f_k and the moment N_k about o_k that link k−1 exerts
on links k..n−1,

- f_k = m_k·a_(c_k) + f_(k+1) − (applied forces on link k)
- N_k = (c_k − o_k) × m_k·a_(c_k) + I_k·α_k + ω_k × I_k·ω_k + N_(k+1)
  + (o_(k+1) − o_k) × f_(k+1) − Σ (x − o_k) × (applied force at x) − (applied moments)

and τ_k = z_k·N_k (revolute) or z_k·f_k (prismatic). Applied forces: the
field's unloading lift (vertical, constant), the force −M·(a_p·ẑ)·ẑ of a
vertical-only added mass, and any external wrenches the caller passes.

Units: SI. q (rad | m), q̇, q̈: (..., n); torques (N·m | N): (..., n).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..arm import Arm
from ..fields import Loads
from ..kinematics import as_joint_array

__all__ = ["rnea", "rnea_mass_matrix", "rnea_forward", "ExternalWrench", "Packed", "pack", "frame_kinematics",
           "rnea_batch_kernel"]


def __getattr__(name: str):
    """``frame_kinematics``: the numba kernel of every frame and joint axis at one sample, for other kernels.

    ``frame_kinematics(Q, b, dh, trig, rev, modified, base, R, P, Z, O)`` fills R (n+1, 3, 3), P (n+1, 3)
    (frames 0..n) and Z, O (n, 3) (joint axes and their points) at sample ``Q[b]``, world axes; the array
    arguments are those of :class:`Packed`.

    ``rnea_batch_kernel(Q, QD, QDD, dh, trig, rev, modified, base, mass, com, inertia, vmass, vpoint, lift, lpoint,
    g, use_lift, f, p, m, has_external, out)``: the world-axes kernel (behind :func:`rnea` with external
    wrenches) on (B, n) contiguous float arrays
    (f, p, m: (1 or B, n, 3) external forces, points, moments), for callers that evaluate one sample many
    times (a control callback) and cannot afford :func:`rnea`'s checks and broadcasting each time.

    Both load on first access (importing zerog must not load numba).
    """
    if name == "frame_kinematics":
        from ._rnea_kernels import frame_kinematics  # lazy: loads numba

        return frame_kinematics
    if name == "rnea_batch_kernel":
        from ._rnea_kernels import _rnea_batch  # lazy: loads numba

        return _rnea_batch
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class ExternalWrench:
    """Forces and moments applied to the links from outside (cables, contacts, ...).

    Attributes
    ----------
    force : (..., n, 3) N, world axes, one per link (zeros where none)
    point : (n, 3) or (..., n, 3) m, where each force acts, in link frame k
        (default: the link's centre of mass)
    moment : (..., n, 3) N·m, world axes, optional pure moments
    """

    force: np.ndarray
    point: np.ndarray | None = None
    moment: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Packed:
    """An arm and its resolved loads as the flat arrays the kernels read."""

    dh: np.ndarray  # (n, 4) a, alpha, d, theta
    trig: np.ndarray  # (n, 2) cos(alpha), sin(alpha)
    rev: np.ndarray  # (n,) int8
    modified: bool
    base: np.ndarray  # (4, 4)
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    vmass: np.ndarray
    vpoint: np.ndarray
    lift: np.ndarray
    lpoint: np.ndarray
    g: float

    @functools.cached_property
    def links(self):
        """(joint, link, base rotation): the constants of the link-coordinate kernel
        (:func:`zerog.dynamics._rnea_blocked.pack_links`), made once per pack."""
        from ._rnea_blocked import pack_links  # lazy: loads numba

        return pack_links(self)


def pack(arm: Arm, ld: Loads) -> Packed:
    """Flatten ``arm`` and ``ld`` into contiguous float arrays for the kernels."""
    dh = np.ascontiguousarray(arm.dh())
    c = np.ascontiguousarray
    return Packed(
        dh=dh, trig=c(np.stack([np.cos(dh[:, 1]), np.sin(dh[:, 1])], axis=-1)),
        rev=arm.revolute.astype(np.int8), modified=arm.convention == "modified",
        base=c(np.array(arm.base)), mass=c(ld.mass, dtype=float), com=c(ld.com, dtype=float),
        inertia=c(ld.inertia, dtype=float), vmass=c(ld.vmass, dtype=float), vpoint=c(ld.vpoint, dtype=float),
        lift=c(ld.lift, dtype=float), lpoint=c(ld.lpoint, dtype=float), g=float(ld.g),
    )


# ---------------------------------------------------------------------------
# Python entry points
# ---------------------------------------------------------------------------


def _ext_arrays(pk: Packed, external: ExternalWrench | None, batch: tuple[int, ...], n: int):
    if external is None:
        z = np.zeros((1, n, 3))
        return z, z, z, False
    B = int(np.prod(batch)) if batch else 1
    f = np.ascontiguousarray(np.broadcast_to(np.asarray(external.force, dtype=float), batch + (n, 3)).reshape(B, n, 3))
    pt = pk.com if external.point is None else np.asarray(external.point, dtype=float)
    p = np.ascontiguousarray(np.broadcast_to(pt, batch + (n, 3)).reshape(B, n, 3))
    m = np.zeros((B, n, 3)) if external.moment is None else np.ascontiguousarray(
        np.broadcast_to(np.asarray(external.moment, dtype=float), batch + (n, 3)).reshape(B, n, 3))
    return f, p, m, True


def _flat(arrs, n):
    arrs = np.broadcast_arrays(*arrs)
    batch = arrs[0].shape[:-1]
    return batch, [np.ascontiguousarray(a.reshape(-1, n), dtype=float) for a in arrs]


def rnea(arm: Arm, ld: Loads | Packed, q, qd, qdd, *, gravity: bool = True, lift: bool = True,
         external: ExternalWrench | None = None, check_finite: bool = True) -> np.ndarray:
    """Joint torques τ (..., n) that produce q̈ at (q, q̇) under the loads ``ld``.

    Parameters
    ----------
    arm : Arm
    ld : Loads (or its :func:`pack`)
        The field resolved against the arm (:func:`zerog.fields.loads`).
    q, qd, qdd : (..., n) arrays (rad, rad/s, rad/s² or m, m/s, m/s²); they broadcast.
    gravity : include the weight of every mass (g of ``ld``).
    lift : include the field's unloading forces.
    external : optional extra applied wrenches.
    check_finite : refuse NaN and inf in q, q̇, q̈ before computing (False: the caller tests instead, as
        :func:`zerog.inverse_dynamics` does; a NaN or inf input then gives NaN or inf torques, or, where
        τ does not depend on it (q̇ of a lone prismatic joint), no sign at all).
    """
    return _rnea_counted(arm, ld, q, qd, qdd, gravity=gravity, lift=lift, external=external,
                        check_finite=check_finite)[0]


def _rnea_counted(arm: Arm, ld: Loads | Packed, q, qd, qdd, *, gravity: bool = True, lift: bool = True,
                 external: ExternalWrench | None = None, check_finite: bool = True):
    """(τ, finite) as :func:`rnea`. ``finite`` is True when the kernel counted every input and torque finite as
    it read and wrote them, else False (some were not, or, with external wrenches, they were not counted): the
    caller then tests the inputs and τ itself."""
    pk = ld if isinstance(ld, Packed) else pack(arm, ld)
    n = arm.n
    f = check_finite
    batch, (Q, QD, QDD) = _flat((as_joint_array(arm, q, finite=f), as_joint_array(arm, qd, "qd", finite=f),
                                 as_joint_array(arm, qdd, "qdd", finite=f)), n)
    out = np.empty_like(Q)
    gacc = pk.g if gravity else 0.0
    if external is None:  # link coordinates, blocks of samples (zerog.dynamics._rnea_blocked)
        from ._rnea_blocked import rnea_blocked  # lazy: loads numba

        joint, links, rb = pk.links
        finite = rnea_blocked(Q, QD, QDD, joint, links, rb, gacc, lift, out) == 0
    else:  # world axes, one sample at a time
        from . import _rnea_kernels as K  # lazy: loads numba

        ef, ep, em, has = _ext_arrays(pk, external, batch, n)
        K._rnea_batch(Q, QD, QDD, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia,
                      pk.vmass, pk.vpoint, pk.lift, pk.lpoint, gacc, lift, ef, ep, em, has, out)
        finite = False
    return out.reshape(batch + (n,)), finite


def rnea_mass_matrix(arm: Arm, ld: Loads | Packed, q) -> np.ndarray:
    """Joint-space inertia M(q) (..., n, n): column j is τ for q̈ = e_j, q̇ = 0, no gravity."""
    from . import _rnea_kernels as K  # lazy: loads numba

    pk = ld if isinstance(ld, Packed) else pack(arm, ld)
    n = arm.n
    q = as_joint_array(arm, q)
    batch = q.shape[:-1]
    Q = np.ascontiguousarray(q.reshape(-1, n))
    out = np.empty((Q.shape[0], n, n))
    K._mass_batch(Q, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia,
                pk.vmass, pk.vpoint, pk.lift, pk.lpoint, out)
    return out.reshape(batch + (n, n))


def rnea_forward(arm: Arm, ld: Loads | Packed, q, qd, tau, *, external: ExternalWrench | None = None):
    """q̈ (..., n) solving M(q)·q̈ = τ − h(q, q̇), and the Cholesky pivot ratio (...) of M.

    A pivot ratio of 0 means M is not positive definite at that sample (q̈ is NaN there).
    """
    from . import _rnea_kernels as K  # lazy: loads numba

    pk = ld if isinstance(ld, Packed) else pack(arm, ld)
    n = arm.n
    batch, (Q, QD, TAU) = _flat((as_joint_array(arm, q), as_joint_array(arm, qd, "qd"), as_joint_array(arm, tau, "tau")), n)
    f, p, m, has = _ext_arrays(pk, external, batch, n)
    out = np.empty_like(Q)
    pivot = np.empty(Q.shape[0])
    K._forward_batch(Q, QD, TAU, pk.dh, pk.trig, pk.rev, pk.modified, pk.base, pk.mass, pk.com, pk.inertia,
                   pk.vmass, pk.vpoint, pk.lift, pk.lpoint, pk.g, f, p, m, has, out, pivot)
    return out.reshape(batch + (n,)), pivot.reshape(batch)
