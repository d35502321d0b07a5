"""The *structure* of an arm under a field: what generated dynamics code depends on.

Pure Python (no sympy, no numba). The generators (:mod:`zerog.dynamics.newton_euler_codegen`,
:mod:`zerog.dynamics.expanded_codegen`) read a :class:`Structure`; they know nothing of
their callers.

The structure key is everything but parameter values: n, convention, joint
types, α and θ, the base pose (gravity's direction), the field's type,
added-mass model, suspended set and which links have their own suspension
point, and the zero pattern of the parameters: geometric and inertial
parameters that are exactly 0 are substituted as exact zeros (smaller code),
so they are part of the structure; g, δ and M_k are always kept as inputs
(sweeps often start at δ = 0 or M = 0).

Parameter names (1-based link numbers k = 1..n): ``a_k``, ``d_k`` (m),
``m_k`` (kg), ``c_kx, c_ky, c_kz`` (centre of mass, m),
``I_kxx, I_kyy, I_kzz, I_kxy, I_kyz, I_kxz`` (kg·m²), and from the field
``g`` (m/s²), ``delta`` (δ), ``M_k`` (kg, suspended links) and
``p_kx, p_ky, p_kz`` (an explicit suspension point, m).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from ..arm import Arm
from ..errors import ArgumentError
from ..fields import FieldError, Ground, Offload, Orbit, loads

__all__ = ["Structure", "structure_of", "structure_key", "key_difference", "link_param_names", "CODE_VERSION",
           "exact_cos_sin", "INERTIA_ENTRIES"]

#: Bump whenever a derivation or the generated code changes (it is in every structure key and generated file).
#: Cache file names also hash the generator's source bytes (zerog.dynamics.lagrange.generator_fingerprint),
#: so an edit without a bump still gets new kernels.
CODE_VERSION = "7"

INERTIA_ENTRIES = (((0, 0), "xx"), ((1, 1), "yy"), ((2, 2), "zz"), ((0, 1), "xy"), ((1, 2), "yz"), ((0, 2), "xz"))
_INERTIA_ENTRIES = INERTIA_ENTRIES


def exact_cos_sin(angle: float) -> tuple[float, float]:
    """(cos, sin) of an angle: exactly 0/±1 within 1e-15 rad of a multiple of π/2, else math.cos/sin."""
    k = round(angle / (math.pi / 2))
    if abs(angle - k * math.pi / 2) <= 1e-15:
        return [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][k % 4]
    return math.cos(angle), math.sin(angle)


def link_param_names(i: int) -> dict:
    """Parameter names of link index i (0-based; the names use k = i + 1)."""
    k = i + 1
    return {
        "a": f"a_{k}",
        "d": f"d_{k}",
        "m": f"m_{k}",
        "c": [f"c_{k}x", f"c_{k}y", f"c_{k}z"],
        "I": {rc: f"I_{k}{nm}" for rc, nm in _INERTIA_ENTRIES},
        "M": f"M_{k}",
        "p": [f"p_{k}x", f"p_{k}y", f"p_{k}z"],
    }


@dataclass(frozen=True)
class Structure:
    """Everything the generated code depends on: an arm and field minus their parameter values."""

    n: int
    convention: str
    joints: tuple
    alpha: tuple
    theta: tuple
    base: tuple
    tool: tuple
    field_kind: str
    model: str | None
    suspended: tuple
    own_point: tuple
    names: tuple  # every candidate parameter, in order
    values: dict  # name -> float
    live: tuple  # the parameters kept as inputs (in the order of the compiled vector)
    key: str


def structure_of(arm: Arm, field) -> Structure:
    if not isinstance(arm, Arm):
        text = repr(arm)
        raise ArgumentError(f"arm = {text if len(text) <= 80 else text[:77] + '...'}; expected a zerog.Arm")
    if not isinstance(field, (Orbit, Ground, Offload)):
        raise FieldError(f"field = {field!r}; expected zerog.Orbit(), zerog.Ground() or zerog.Offload(...)")
    loads(arm, field)  # validates the field against the arm (raises FieldError naming the problem)
    n = arm.n
    names: list[str] = []
    values: dict[str, float] = {}
    always: set[str] = set()

    def put(name, value, keep=False):
        names.append(name)
        values[name] = float(value)
        if keep:
            always.add(name)

    for i, lk in enumerate(arm.links):
        nm = link_param_names(i)
        put(nm["a"], lk.a)
        put(nm["d"], lk.d)
        put(nm["m"], lk.mass)
        for x, c in zip(nm["c"], lk.com):
            put(x, c)
        for rc, x in nm["I"].items():
            put(x, lk.inertia[rc[0]][rc[1]])
    kind = {Orbit: "orbit", Ground: "ground", Offload: "offload"}[type(field)]
    model, suspended, own = None, (), (False,) * n
    if kind != "orbit":
        put("g", field.g, keep=True)
    if kind == "offload":
        if not field.is_paper_form:
            raise FieldError(
                "the compiled Lagrange dynamics take the paper's compound field only (one δ, added masses that weigh); "
                f"this field has {'one δ per link' if isinstance(field.unloading_error, tuple) else 'a reflected mass'} "
                "(e.g. a rig's field, zerog.rig.Rig.field): use method='rnea'"
            )
        model = field.added_mass_model
        suspended = tuple(sorted(range(n) if field.suspended is None else field.suspended))
        put("delta", field.unloading_error, keep=True)
        own_l = [False] * n
        for k in suspended:
            nm = link_param_names(k)
            put(nm["M"], field.added_mass[k], keep=True)
            pt = None if field.points is None else field.points[k]
            if pt is not None:
                own_l[k] = True
                for x, c in zip(nm["p"], pt):
                    put(x, c)
        own = tuple(own_l)
    live = tuple(nm for nm in names if nm in always or values[nm] != 0.0)
    joints = tuple(lk.joint for lk in arm.links)
    alpha = tuple(float(lk.alpha) for lk in arm.links)
    theta = tuple(float(lk.theta) for lk in arm.links)
    key_obj = {
        "code": CODE_VERSION,
        "n": n,
        "convention": arm.convention,
        "joints": joints,
        "alpha": [repr(x) for x in alpha],
        "theta": [repr(x) for x in theta],
        "base": [[repr(float(x)) for x in row] for row in arm.base],
        "field": kind,
        "added_mass_model": model,
        "suspended": list(suspended),
        "own_point": list(own),
        "live": list(live),
    }
    key = json.dumps(key_obj, sort_keys=True, separators=(",", ":"))
    return Structure(n, arm.convention, joints, alpha, theta, arm.base, arm.tool, kind, model, suspended,
                      own, tuple(names), values, live, key)


def structure_key(arm: Arm, field) -> str:
    """The structure key (JSON text) of an arm under a field: what the compiled code depends on."""
    return structure_of(arm, field).key


def key_difference(a: str, b: str) -> str:
    ka, kb = json.loads(a), json.loads(b)
    diffs = []
    for k in sorted(set(ka) | set(kb)):
        if ka.get(k) != kb.get(k):
            if k == "live":
                la, lb = set(ka[k]), set(kb[k])
                extra, missing = sorted(la - lb), sorted(lb - la)  # a: given, b: compiled
                what = []
                if extra:
                    what.append(f"parameters {extra} are non-zero here but were compiled as exact zeros")
                if missing:
                    what.append(f"parameters {missing} are zero here but were compiled as inputs (that alone would be "
                                "fine if nothing else differed)")
                diffs.append("; ".join(what))
            else:
                diffs.append(f"{k}: compiled {kb.get(k)!r}, given {ka.get(k)!r}")
    return "; ".join(diffs)
