"""Joint-space dynamics under a field: inverse, forward, and the parts of τ.

Two engines compute the same torques:

- ``method="rnea"`` — recursive Newton–Euler (:mod:`zerog.dynamics.rnea`),
  numeric, batched, any arm, ready at once;
- ``method="lagrange"`` — the paper's method for any arm
  (:mod:`zerog.dynamics.lagrange`): kernels generated per arm structure from
  the customised symbolic recursion (parameters as inputs), compiled and
  cached on disk; the symbolic M(q), C(q, q̇), G(q) come from ``derive``;
- ``method="auto"`` (the default of :func:`inverse_dynamics`) — the compiled
  kernels where they are ready (built in this process or in the cache
  folder), or once a structure has been asked for :data:`AUTO_BUILD_AFTER`
  samples and its estimated build time is within ``$ZEROG_BUILD_BUDGET_S``
  (default :data:`BUILD_BUDGET_S` s); RNEA otherwise, with a one-time
  message when a structure is too large to build within the budget.

τ = M(q)·q̈ + C(q, q̇)·q̇ + G(q) − τ_ext, where G holds gravity *and* the
field's unloading forces (the residual gravity under an offload field) and
τ_ext the torques of any extra applied wrenches. SI units; arrays (..., n).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..arm import Arm, require_arm
from ..errors import (
    FieldError,
    NonFiniteError,
    OptionError,
    ShapeError,
    SingularMassMatrixError,
    SlowPathWarning,
    ZerogError,
)
from ..fields import Field, Ground, Loads, Offload, Orbit, loads
from ..kinematics import all_finite, as_joint_array, require_finite, require_real
from .lagrange import CompiledDynamics, compile_dynamics, generated_module
from .rnea import ExternalWrench, Packed, _rnea_counted, pack, rnea, rnea_forward, rnea_mass_matrix
from . import lagrange

__all__ = [
    "inverse_dynamics",
    "forward_dynamics",
    "mass_matrix",
    "bias_torque",
    "gravity_torque",
    "decompose",
    "TorqueParts",
    "ExternalWrench",
    "resolved_loads",
    "compile_dynamics",
    "generated_module",
    "CompiledDynamics",
    "BUILD_BUDGET_S",
    "AUTO_BUILD_AFTER",
    "Singularity",
    "singular_joint",
]

#: forward_dynamics: a mass matrix whose smallest Cholesky pivot (√ of an LDLᵀ pivot) is below this
#: fraction of its largest counts as singular.
SINGULAR_PIVOT_RATIO = 1e-8
#: singular_joint: an LDLᵀ pivot below this fraction of the sample's largest is (almost) zero; looser than
#: SINGULAR_PIVOT_RATIO² so that a matrix the Cholesky test refused is always explained despite rounding.
SINGULAR_LDL_RATIO = 1e-12


@lru_cache(maxsize=256)
def resolved_loads(arm: Arm, field: Field) -> Loads:
    """:func:`zerog.fields.loads`, cached per (arm, field) pair (both are immutable)."""
    return loads(arm, field)


@lru_cache(maxsize=256)
def _packed(arm: Arm, field: Field) -> Packed:
    return pack(arm, resolved_loads(arm, field))


#: Default build-time budget (s) of method="auto" (override: $ZEROG_BUILD_BUDGET_S).
BUILD_BUDGET_S = 10.0
#: method="auto" builds a structure's kernels once it has been asked for this many samples.
AUTO_BUILD_AFTER = 1_000_000


def _check_method(method: str) -> None:
    if method not in ("rnea", "lagrange", "auto"):
        raise OptionError(f"method = {method!r}; expected 'rnea' (Newton–Euler) or 'lagrange', or 'auto' (the default: whichever is ready)")


class _Auto:
    """What method="auto" knows of one (arm, field): samples asked so far, and whether it gave up."""

    def __init__(self):
        self.samples = 0
        self.compiled = None
        self.refused = False
        self.absent_at = -1  # len(lagrange._BUILT) when the structure was last found neither loaded nor on disk


@lru_cache(maxsize=256)
def _auto_state(arm: Arm, field: Field) -> _Auto:
    return _Auto()


def _budget() -> float:
    try:
        return float(os.environ.get("ZEROG_BUILD_BUDGET_S", BUILD_BUDGET_S))
    except ValueError:
        return BUILD_BUDGET_S


def _auto_compiled(arm: Arm, field: Field, nsamples: int):
    """The CompiledDynamics method="auto" uses for this call, or None for RNEA."""
    a = _auto_state(arm, field)
    if a.compiled is not None:
        return a.compiled
    if a.refused:
        return None
    a.samples += nsamples
    try:
        # Looking for the structure costs ~2 ms (its key, then the cache folder), more than a one-sample
        # call's RNEA: once it was absent, look again only when this process has built a module since
        # (another process filling the cache folder meanwhile is seen at the build threshold).
        if a.absent_at == len(lagrange._BUILT) and a.samples < AUTO_BUILD_AFTER:
            return None
        ready = lagrange.is_ready(arm, field)
        if not ready:
            a.absent_at = len(lagrange._BUILT)
        if not ready and a.samples < AUTO_BUILD_AFTER:
            return None
        if not ready:
            est = lagrange.estimated_build_seconds(arm, field)
            if arm.n > lagrange.MAX_JOINTS or est > _budget():
                a.refused = True
                warnings.warn(
                    f"zerog: compiled dynamics of this {arm.n}-joint structure would take about {est:.0f} s to build "
                    f"(budget {_budget():g} s, $ZEROG_BUILD_BUDGET_S); using Newton–Euler (method='rnea'); "
                    "method='lagrange' builds it anyway", SlowPathWarning, stacklevel=3)
                return None
        a.compiled = compile_dynamics(arm, field)
    except ZerogError:
        a.refused = True  # a structure the compiled path does not take (a rig's field): RNEA
        return None
    return a.compiled


def _pk(arm: Arm, field: Field) -> Packed:
    """The packed arm and loads, after checking that ``arm`` and ``field`` are what they must be."""
    if type(arm) is not Arm:
        require_arm(arm)
    if not isinstance(field, (Orbit, Ground, Offload)):
        text = repr(field)
        raise FieldError(f"field = {text if len(text) <= 80 else text[:77] + '...'}; "
                         "expected zerog.Orbit(), zerog.Ground() or zerog.Offload(...)")
    return _packed(arm, field)


def _shapes_text(names, arrays) -> str:
    return ", ".join(f"{nm} {np.shape(a)}" for nm, a in zip(names, arrays))


def _call(fn, names, arrays, *args, **kw):
    """``fn(*args, *arrays, **kw)``, with numpy's broadcasting failure turned into a ShapeError naming the shapes
    (complex inputs are an ArgumentError: their imaginary part would be dropped)."""
    for nm, a in zip(names, arrays):
        require_real(a, nm)
    try:
        return fn(*args, *arrays, **kw)
    except ZerogError:
        raise
    except ValueError as e:
        try:
            np.broadcast_shapes(*(np.shape(a) for a in arrays))
        except ValueError:
            raise ShapeError(f"the shapes {_shapes_text(names, arrays)} do not broadcast together; expected (..., n) "
                             "arrays whose leading (batch) shapes match or are 1") from None
        raise e


def _finite_out(out: np.ndarray, what: str, names, arrays) -> np.ndarray:
    """``out``, or a NonFiniteError: naming the input's NaN or inf that made it non-finite, or, from finite
    inputs, the overflow. (The compiled kernels carry a NaN or inf of an input the result does not depend
    on into it as 0·x; the RNEA kernel counts its inputs instead.)"""
    if all_finite(out):
        return out
    _require_inputs_finite(names, arrays)
    bad = np.argwhere(~np.isfinite(out))[0]
    where = f" at index {tuple(int(i) for i in bad)}" if out.ndim > 1 else f" for joint {int(bad[-1]) + 1}"
    big = ", ".join(f"{nm} up to {float(np.max(np.abs(a))):.3g}" for nm, a in zip(names, arrays))
    raise NonFiniteError(f"{what} came out as {float(out[tuple(bad)])!r}{where} from finite inputs ({big}): the "
                         "numbers overflow the floating-point range; expected inputs of physical size")


def _auto_for(arm: Arm, field: Field, arrays):
    """The compiled dynamics method="auto" takes for a call on ``arrays`` (..., n), or None for RNEA."""
    try:
        N = int(np.prod(np.broadcast_shapes(*(np.shape(a) for a in arrays))[:-1], dtype=np.int64))
    except ValueError:
        return None  # shapes that do not broadcast: RNEA's checks say what is wrong
    return _auto_compiled(arm, field, max(N, 1)) if N or all(np.ndim(a) == 1 for a in arrays) else None


def inverse_dynamics(arm: Arm, field: Field, q, qd, qdd, *, method: str = "auto",
                     external: ExternalWrench | None = None) -> np.ndarray:
    """Joint torques (N·m, or N for prismatic joints) that realise q̈ at (q, q̇).

    Parameters
    ----------
    q, qd, qdd : (..., n) arrays; they broadcast against each other.
    method : {"auto", "rnea", "lagrange"}
        "auto": the compiled kernels where they are ready, else RNEA (see the module docstring).
    external : extra applied wrenches (RNEA only; "auto" then uses RNEA).

    Returns
    -------
    (..., n) array

    >>> import zerog
    >>> arm = zerog.paper_arm(d3=0.0)
    >>> # holding arm 1 horizontal in 1 g: arm 1 (3 kg at 0.5 m) and arm 2 (2 kg at 1.4 m)
    >>> float(inverse_dynamics(arm, zerog.Ground(), [0, 0, 0], [0, 0, 0], [0, 0, 0])[1].round(6))
    42.183
    """
    _check_method(method)
    names, arrays = ("q", "qd", "qdd"), (q, qd, qdd)
    if method == "lagrange":
        if external is not None:
            raise OptionError("external wrenches are supported by method='rnea' only")
        if type(arm) is not Arm:
            require_arm(arm)
        tau = _call(compile_dynamics(arm, field).inverse, names, arrays)
    else:
        pk = _pk(arm, field)
        dyn = _auto_for(arm, field, arrays) if method == "auto" and external is None else None
        if dyn is not None:
            tau = _call(dyn.inverse, names, arrays)
        else:
            tau, finite = _call(_rnea_counted, names, arrays, arm, pk, external=external, check_finite=False)
            if finite:  # (the kernel counted its inputs and torques as it read and wrote them)
                return tau
            _require_inputs_finite(names, arrays)  # (τ may not depend on the input that is not)
    return _finite_out(tau, "the torque", names, arrays)


def _require_inputs_finite(names, arrays) -> None:
    """A NonFiniteError naming the first input array (in order) that holds a NaN or inf, and where."""
    for nm, a in zip(names, arrays):
        require_finite(np.asarray(a, dtype=float), nm)


def mass_matrix(arm: Arm, field: Field, q, *, method: str = "auto") -> np.ndarray:
    """Joint-space inertia M(q) (..., n, n), including the field's added masses.

    ``method`` as for :func:`inverse_dynamics`: "lagrange" the compiled kernel of this structure
    (built if needed), "rnea" the Newton–Euler columns, "auto" the compiled kernel where it is ready.
    """
    _check_method(method)
    if method == "lagrange":
        if type(arm) is not Arm:
            require_arm(arm)
        return _finite_out(_call(compile_dynamics(arm, field).mass_matrix, ("q",), (q,)), "the mass matrix",
                           ("q",), (q,))
    pk = _pk(arm, field)
    dyn = _auto_for(arm, field, (q,)) if method == "auto" else None
    if dyn is not None:
        return _finite_out(_call(dyn.mass_matrix, ("q",), (q,)), "the mass matrix", ("q",), (q,))
    return rnea_mass_matrix(arm, pk, q)


def bias_torque(arm: Arm, field: Field, q, qd) -> np.ndarray:
    """Coriolis and centrifugal torques C(q, q̇)·q̇ (..., n)."""
    pk = _pk(arm, field)
    return _call(rnea, ("q", "qd"), (q, qd), arm, pk, qdd=np.zeros(arm.n), gravity=False, lift=False)


def gravity_torque(arm: Arm, field: Field, q) -> np.ndarray:
    """G(q) (..., n): torques holding the arm still against gravity and the unloading forces."""
    pk = _pk(arm, field)
    z = np.zeros(arm.n)
    return rnea(arm, pk, q, z, z)


@dataclass(frozen=True)
class TorqueParts:
    """τ split by cause, each (..., n); they add up to ``total``.

    inertial: M(q)·q̈ (links and the device's added masses);
    coriolis: C(q, q̇)·q̇;
    gravity: G(q), gravity net of the unloading forces (the residual gravity
    under an offload field, the full 1 g load on the ground, zero in orbit);
    external: torques balancing extra applied wrenches.
    """

    inertial: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    external: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.inertial + self.coriolis + self.gravity + self.external


def decompose(arm: Arm, field: Field, q, qd, qdd, *, external: ExternalWrench | None = None) -> TorqueParts:
    """Split the inverse-dynamics torques into their :class:`TorqueParts`.

    τ is linear in q̈, in the gravity/lift loads and in the external wrenches,
    and its velocity terms vanish at q̇ = 0, so each part is one Newton–Euler
    pass with the other inputs switched off.
    """
    pk = _pk(arm, field)
    z = np.zeros(arm.n)
    q = as_joint_array(arm, q)
    shape = _call(lambda *a: np.broadcast_shapes(*(np.shape(x) for x in a)), ("q", "qd", "qdd"), (q, qd, qdd))
    b = lambda x: np.broadcast_to(x, shape).copy()  # noqa: E731
    inertial = rnea(arm, pk, q, z, qdd, gravity=False, lift=False)
    coriolis = rnea(arm, pk, q, qd, z, gravity=False, lift=False)
    gravity = rnea(arm, pk, q, z, z)
    if external is None:
        ext = np.zeros(shape)
    else:
        ext = rnea(arm, pk, q, z, z, gravity=False, lift=False, external=external)
    return TorqueParts(b(inertial), b(coriolis), b(gravity), b(ext))


def forward_dynamics(arm: Arm, field: Field, q, qd, tau, *, method: str = "auto",
                     external: ExternalWrench | None = None) -> np.ndarray:
    """Joint accelerations q̈ (..., n) from torques τ: solves M(q)·q̈ = τ − h(q, q̇).

    ``method`` as for :func:`inverse_dynamics` ("lagrange": the compiled kernel's unrolled Cholesky
    solve; external wrenches need "rnea", and "auto" then uses it).

    Raises
    ------
    SingularMassMatrixError
        If M(q) is singular or not positive definite at some sample (a joint
        with nothing to move); the message names the joint (1-based).
    NonFiniteError
        If finite but huge inputs overflow to NaN or inf.
    """
    _check_method(method)
    names, arrays = ("q", "qd", "tau"), (q, qd, tau)
    if method == "lagrange" and external is not None:
        raise OptionError("external wrenches are supported by method='rnea' only")
    if method == "lagrange" and type(arm) is not Arm:
        require_arm(arm)
    pk = _pk(arm, field)
    dyn = (compile_dynamics(arm, field) if method == "lagrange"
           else _auto_for(arm, field, arrays) if method == "auto" and external is None else None)
    if dyn is not None:
        try:
            return _finite_out(_call(dyn.forward, names, arrays), "the joint acceleration", names, arrays)
        except SingularMassMatrixError:
            pass  # the Newton–Euler path below names the joint that moves no mass
    qdd, pivot = _call(rnea_forward, names, arrays, arm, pk, external=external)
    if pivot.ndim:
        if (pivot <= SINGULAR_PIVOT_RATIO).any():
            _singular(arm, pk, q, pivot)
    elif pivot <= SINGULAR_PIVOT_RATIO:
        _singular(arm, pk, q, pivot)
    return _finite_out(qdd, "the joint acceleration", names, arrays)


def _singular(arm: Arm, pk: Packed, q, pivot: np.ndarray):
    k = int(np.argmin(pivot.ravel()))
    sample = tuple(int(i) for i in np.unravel_index(k, pivot.shape))
    where = f" at sample {sample}" if pivot.ndim else ""
    qk = np.broadcast_to(as_joint_array(arm, q), pivot.shape + (arm.n,))[sample]
    Mk = rnea_mass_matrix(arm, pk, qk)
    s = singular_joint(Mk)
    j = s.joint if s is not None else int(np.argmin(np.diag(Mk)))
    unit = "kg·m²" if arm.links[j].revolute else "kg"
    pv = f"LDLᵀ pivot {s.pivot:.3g} {unit}, " if s is not None else ""
    raise SingularMassMatrixError(
        f"the mass matrix is singular or not positive definite{where} ({pv}Cholesky pivot ratio "
        f"{float(pivot.ravel()[k]):.3g}): joint {j + 1} moves (almost) no mass or inertia; expected mass or "
        f"inertia on link {j + 1} or beyond" + (f", away from the joint {j + 1} axis" if arm.links[j].revolute else "")
    )


@dataclass(frozen=True)
class Singularity:
    """Where a mass matrix is singular: the first joint whose LDLᵀ pivot is (almost) zero.

    sample : index of the worst sample in the batch (``()`` for a single matrix)
    joint : 0-based joint index (messages print ``joint + 1``)
    pivot : that pivot (kg·m² for a revolute joint, kg for a prismatic one)
    ratio : the pivot over the sample's largest pivot
    """

    sample: tuple
    joint: int
    pivot: float
    ratio: float


def singular_joint(M, *, tol: float = SINGULAR_LDL_RATIO) -> Singularity | None:
    """The joint that makes M (..., n, n) singular, or None if every sample is positive definite.

    An LDLᵀ factorisation (no square roots, so a zero or negative pivot is
    seen as such) per sample: pivot j is what joint j adds to the inertia
    that joints 1..j−1 do not already carry. The worst sample is the one with
    the smallest pivot ratio (pivot / largest pivot of that sample); the
    joint is the first one there whose ratio is ≤ ``tol``. None when no
    sample has such a pivot.

    >>> import zerog
    >>> arm = zerog.paper_arm(m3=0.0)  # link 3 a massless point: joint 3 moves nothing
    >>> s = singular_joint(mass_matrix(arm, zerog.Orbit(), [[0, 0, 0], [0, 1, 0]]))
    >>> s.joint + 1, s.pivot
    (3, 0.0)
    """
    M = np.asarray(M, dtype=float)
    batch, n = M.shape[:-2], M.shape[-1]
    A = M.reshape(-1, n, n)
    K = A.shape[0]
    d = np.zeros((K, n))
    L = np.zeros((K, n, n))
    for j in range(n):
        d[:, j] = A[:, j, j] - np.einsum("km,km,km->k", L[:, j, :j], L[:, j, :j], d[:, :j])
        dj = np.where(np.abs(d[:, j]) > 0, d[:, j], np.inf)
        for i in range(j + 1, n):
            L[:, i, j] = (A[:, i, j] - np.einsum("km,km,km->k", L[:, i, :j], L[:, j, :j], d[:, :j])) / dj
    scale = np.maximum(np.max(np.abs(d), axis=1, keepdims=True), 1e-300)
    ratio = d / scale
    worst = np.min(ratio, axis=1)
    k = int(np.argmin(worst))
    if worst[k] > tol:
        return None
    j = int(np.flatnonzero(ratio[k] <= tol)[0])
    sample = tuple(int(i) for i in np.unravel_index(k, batch)) if batch else ()
    return Singularity(sample, j, float(d[k, j]), float(ratio[k, j]))
