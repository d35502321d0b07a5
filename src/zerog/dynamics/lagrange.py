"""The paper's method for any serial arm: Lagrange dynamics, derived with sympy, compiled, cached.

Physics (SI units; world z up, gravity ``−g·z_world``; ``arm.base`` sets how
frame 0 sits in the world, so it decides the direction of gravity)::

    K = Σ_k [ ½ m_k |v_ck|² + ½ ω_kᵀ R_k I_k R_kᵀ ω_k ]  +  Σ_{suspended k} K_dev,k
    K_dev,k = ½ M_k |v_pk|²       (added_mass_model="comoving": the device moves with the link)
            = ½ M_k ż_pk²          ("vertical": only the world-vertical velocity of p_k)
    P = Σ_k m_k g z_ck + Σ_{suspended k} [ M_k g z_pk − (1 + δ)(m_k + M_k) g z_pk ]
    τ = d/dt ∂L/∂q̇ − ∂L/∂q = M(q) q̈ + C(q, q̇) q̇ + G(q),  L = K − P

Link k has mass m_k, centre of mass c_k and inertia I_k about it (link frame k,
the frame its D-H transform ends in); p_k is its suspension point (the centre
of mass unless ``Offload.points`` says otherwise). The device mass M_k is a
separate point body at p_k (never merged into the link), and the unloading
force (1 + δ)(m_k + M_k)·g is a constant vertical force at p_k, so its
potential is −F·z_pk. M comes from K = ½ q̇ᵀ M q̇, C from the Christoffel
symbols C_kj = Σ_i ½(∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i (so Ṁ − 2C is
skew-symmetric), G = ∂P/∂q.

Two entry points:

- :func:`derive` — the :class:`LagrangeModel`: sympy K, P, M, C, G, τ, with the
  physical parameters either as numbers or, ``symbolic=True``, as symbols
  (``model.symbol("delta")``) so that ``sympy.diff(model.tau, δ)`` works.
- :func:`compile_dynamics` — :class:`CompiledDynamics`: batched numba kernels
  for τ, M, C·q̇ and G that take the physical parameters as an input vector,
  so a sweep over masses, lengths, δ, g or added masses reuses one compiled
  function. Generated once per *structure* and cached on disk.

Parameter names (1-based link numbers k = 1..n, as in D-H tables and the
paper's Eq. 7–8: ``arm.links[0]`` is link 1): ``a_k``, ``d_k`` (m),
``m_k`` (kg), ``c_kx, c_ky, c_kz`` (centre of mass, m),
``I_kxx, I_kyy, I_kzz, I_kxy, I_kyz, I_kxz`` (kg·m²), and from the field
``g`` (m/s²), ``delta`` (δ), ``M_k`` (kg, suspended links) and
``p_kx, p_ky, p_kz`` (an explicit suspension point, m). Twists α and θ offsets
are structure, not parameters: they stay numbers (exact where α or θ is a
multiple of π/2).

Structure and cache
-------------------
The structure key is everything but parameter values: n, convention, joint
types, α and θ, the base pose (gravity's direction), the field's type, added-mass model, suspended
set and which links have their own suspension point, and the zero pattern of
the parameters: geometric and inertial parameters that are exactly 0 are
substituted as exact zeros (smaller code), so they are part of the structure;
g, δ and M_k are always kept as inputs (sweeps often start at δ = 0 or M = 0).

The generated module is written to ``$ZEROG_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/zerog`` or ``~/.cache/zerog``, as
``lagrange_<hash>.py`` (hash of the key and :data:`CODE_VERSION`), atomically.
A later process with the same structure imports that file (no sympy at all),
and numba's own ``cache=True`` keeps the machine code beside it.

Importing this module loads only numpy; sympy and numba are imported when
needed.
"""

from __future__ import annotations

from functools import lru_cache

import hashlib
import importlib.util
import json
import math
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arm import Arm
from ..errors import ArgumentError, NameLookupError, ShapeError, StructureMismatchError
from ..fields import FieldError, Ground, Offload, Orbit, loads

__all__ = [
    "LagrangeModel",
    "derive",
    "CompiledDynamics",
    "compile_dynamics",
    "cache_dir",
    "structure_key",
    "CODE_VERSION",
    "StructureMismatchError",
]

#: Bump whenever the derivation or the generated code changes: it is part of every cache file name.
CODE_VERSION = "4"

_INERTIA_ENTRIES = (((0, 0), "xx"), ((1, 1), "yy"), ((2, 2), "zz"), ((0, 1), "xy"), ((1, 2), "yz"), ((0, 2), "xz"))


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


# ---------------------------------------------------------------------------
# structure: pure python, no sympy
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Structure:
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


def _structure(arm: Arm, field) -> _Structure:
    if not isinstance(arm, Arm):
        raise ArgumentError(f"arm = {arm!r}; expected a zerog.Arm")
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
    return _Structure(n, arm.convention, joints, alpha, theta, arm.base, arm.tool, kind, model, suspended,
                      own, tuple(names), values, live, key)


def structure_key(arm: Arm, field) -> str:
    """The structure key (JSON text) of an arm under a field: what the compiled code depends on."""
    return _structure(arm, field).key


def _key_difference(a: str, b: str) -> str:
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


# ---------------------------------------------------------------------------
# the symbolic model
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LagrangeModel:
    """Lagrange dynamics of one arm under one field, as sympy objects.

    Attributes
    ----------
    q, qd, qdd : tuple of sympy Symbol
        Joint positions, rates, accelerations (``q_1 … q_n``, ``qd_k``, ``qdd_k``).
    params : tuple of sympy Symbol
        The physical parameters kept symbolic (empty when derived with numbers).
    K, P : sympy Expr
        Kinetic and potential energy (J).
    M : n×n Matrix, C : n×n Matrix (Christoffel), G : n×1 Matrix
    tau : n×1 Matrix
        ``M q̈ + C q̇ + G`` (N·m or N).
    """

    q: tuple
    qd: tuple
    qdd: tuple
    params: tuple
    K: object
    P: object
    M: object
    C: object
    G: object
    tau: object

    def symbol(self, name: str):
        """The symbol called ``name`` (a parameter such as ``"delta"``, ``"m_2"``, ``"a_3"``, or ``"q_1"``)."""
        for s in self.q + self.qd + self.qdd + self.params:
            if s.name == name:
                return s
        have = [s.name for s in self.params]
        raise NameLookupError(
            f"no symbol {name!r} in this model; parameters: {have or 'none (derived with numbers: use symbolic=True)'}"
        )

    def latex(self) -> dict[str, str]:
        """LaTeX of M, C, G and τ (q̇, q̈ printed with dots)."""
        import sympy as sp

        names = {}
        for i, (a, b, c) in enumerate(zip(self.q, self.qd, self.qdd)):
            names[a] = rf"q_{{{i + 1}}}"
            names[b] = rf"\dot{{q}}_{{{i + 1}}}"
            names[c] = rf"\ddot{{q}}_{{{i + 1}}}"
        return {k: sp.latex(getattr(self, k), symbol_names=names) for k in ("M", "C", "G", "tau")}


def derive(arm: Arm, field, *, symbolic: bool = False) -> LagrangeModel:
    """The Lagrange dynamics of ``arm`` under ``field`` as sympy expressions.

    Parameters
    ----------
    symbolic : bool
        Keep the physical parameters as sympy symbols (look them up with
        :meth:`LagrangeModel.symbol`); parameters that are exactly zero in
        ``arm``/``field`` (other than g, δ, M_k) are exact zeros either way.

    >>> import zerog
    >>> from zerog.fields import Offload
    >>> arm = zerog.paper_arm(d3=0.0)
    >>> model = derive(arm, Offload.paper(arm), symbolic=True)
    >>> sorted(s.name for s in model.tau.free_symbols if s.name in ("delta", "g", "M_2"))
    ['M_2', 'delta', 'g']
    """
    from . import _codegen

    import sympy as sp

    st = _structure(arm, field)
    D = _codegen.derive_polys(st)
    e = _codegen.to_model_exprs(D, symbolic=symbolic, values=st.values)
    tau = e["M"] * sp.Matrix(e["qdd"]) + e["C"] * sp.Matrix(e["qd"]) + e["G"]
    return LagrangeModel(q=e["q"], qd=e["qd"], qdd=e["qdd"], params=e["params"], K=e["K"], P=e["P"],
                         M=e["M"], C=e["C"], G=e["G"], tau=tau)


# ---------------------------------------------------------------------------
# compiled dynamics and the disk cache
# ---------------------------------------------------------------------------


def cache_dir() -> Path:
    """Where generated modules live: $ZEROG_CACHE_DIR, else $XDG_CACHE_HOME/zerog, else ~/.cache/zerog."""
    env = os.environ.get("ZEROG_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "zerog"


_LOCK = threading.Lock()
_MODULES: dict[tuple[str, str], object] = {}


def _module_for(st: _Structure):
    """The generated module of a structure: from memory, from the disk cache, or generated now."""
    digest = hashlib.sha256((CODE_VERSION + "\n" + st.key).encode()).hexdigest()[:24]
    folder = cache_dir()
    path = folder / f"lagrange_{digest}.py"
    mkey = (str(path), st.key)
    with _LOCK:
        mod = _MODULES.get(mkey)
        if mod is not None:
            return mod
        if path.exists():
            mod = _load(path, digest)
            if getattr(mod, "STRUCTURE_KEY", None) != st.key or getattr(mod, "CODE_VERSION", None) != CODE_VERSION:
                mod = None  # a hash collision or a damaged file: regenerate
        if mod is None:
            from . import _codegen

            replacing = path.exists()  # a damaged or colliding file: overwrite it

            D = _codegen.derive_polys(st)
            src = _codegen.generate_source(D, key=st.key, code_version=CODE_VERSION)
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".lagrange_{digest}.", suffix=".tmp", dir=folder)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    fh.write(src)
                os.chmod(tmp, 0o644)
                if path.exists() and not replacing:  # another process wrote it meanwhile: keep theirs (numba's cache stamps its mtime)
                    os.unlink(tmp)
                else:
                    os.replace(tmp, path)
            except BaseException:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
                raise
            mod = _load(path, digest)
        _MODULES[mkey] = mod
        return mod


def _load(path: Path, digest: str):
    name = f"zerog_lagrange_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # numba's cache locates functions through their module
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return mod


class CompiledDynamics:
    """Batched, compiled Lagrange dynamics of one arm structure.

    Every method takes joint arrays of shape (..., n) that broadcast against
    each other, and an optional parameter vector ``p`` — (P,) for all samples
    or (..., P) per sample (broadcast too); ``None`` uses the numbers of the
    arm and field this was compiled from. :attr:`param_names` gives the order
    of ``p``; :meth:`params` makes one from another arm/field of the same
    structure.

    Attributes
    ----------
    n : int
    param_names : tuple of str
    p0 : (P,) array
        The parameters of the arm/field this was compiled from.
    structure_key : str
    source : Path
        The generated module.
    """

    def __init__(self, module, st: _Structure, path: Path | None = None):
        self._mod = module
        self._st = st
        self.n = st.n
        self.param_names = tuple(module.PARAM_NAMES)
        self.structure_key = st.key
        self.p0 = np.array([st.values[nm] for nm in self.param_names], dtype=float)
        self.p0.setflags(write=False)
        self.source = Path(module.__file__)

    def __repr__(self) -> str:
        return f"CompiledDynamics(n={self.n}, params={len(self.param_names)}, source={self.source.name!r})"

    # -- parameters --------------------------------------------------------
    def params(self, arm: Arm, field) -> np.ndarray:
        """The (P,) parameter vector of ``arm``/``field``, which must share this structure.

        Raises
        ------
        StructureMismatchError
            If the arm or field differs in anything but parameter values, or
            a parameter compiled as an exact zero is non-zero there.
        """
        st = _structure(arm, field)
        if st.key != self.structure_key:
            # zero pattern: a subset of live parameters being zero is fine
            a, b = json.loads(st.key), json.loads(self.structure_key)
            a_live, b_live = set(a.pop("live")), set(b.pop("live"))
            if a != b or not a_live <= b_live:
                raise StructureMismatchError(
                    "this arm/field has another structure than the one compiled: "
                    + _key_difference(st.key, self.structure_key)
                    + "; compile it with compile_dynamics(arm, field)"
                )
        return np.array([st.values.get(nm, 0.0) for nm in self.param_names], dtype=float)

    def param_index(self, name: str) -> int:
        """Position of parameter ``name`` in the parameter vector."""
        try:
            return self.param_names.index(name)
        except ValueError:
            raise NameLookupError(f"no parameter {name!r}; this structure's parameters are {list(self.param_names)}") from None

    # -- evaluation --------------------------------------------------------
    def _prep(self, arrays, p):
        n = self.n
        arrs = []
        for what, x in arrays:
            a = np.asarray(x, dtype=float)
            if a.ndim == 0 or a.shape[-1] != n:
                raise ShapeError(f"{what} has shape {a.shape}; expected (..., {n}) for this {n}-joint arm")
            arrs.append(a)
        shapes = [a.shape[:-1] for a in arrs]
        if p is None:
            P = self.p0
        else:
            P = np.asarray(p, dtype=float)
            if P.ndim == 0 or P.shape[-1] != len(self.param_names):
                raise ShapeError(
                    f"p has shape {P.shape}; expected (..., {len(self.param_names)}) parameters in the order of param_names"
                )
            if P.ndim > 1:
                shapes.append(P.shape[:-1])
        try:
            batch = np.broadcast_shapes(*shapes)
        except ValueError:
            raise ShapeError(f"shapes {[a.shape for a in arrs]} and p {np.shape(p)} do not broadcast together") from None
        N = math.prod(batch)
        flat = [np.ascontiguousarray(np.broadcast_to(a, batch + (n,)).reshape(N, n)) for a in arrs]
        if P.ndim == 1:
            mode, Pk = "shared", np.ascontiguousarray(P)
        else:
            mode = "batched"
            Pk = np.ascontiguousarray(np.broadcast_to(P, batch + P.shape[-1:]).reshape(N, P.shape[-1]))
        return flat, Pk, mode, batch, N

    def _run(self, kind, arrays, p, mat=False):
        flat, Pk, mode, batch, N = self._prep(arrays, p)
        n = self.n
        out = np.empty((N, n, n) if mat else (N, n))
        if N:
            getattr(self._mod, f"{kind}_{mode}")(*flat, Pk, out)
        return out.reshape(batch + ((n, n) if mat else (n,)))

    def inverse(self, q, qd, qdd, p=None) -> np.ndarray:
        """τ = M(q) q̈ + C(q, q̇) q̇ + G(q), (..., n)."""
        return self._run("inverse", (("q", q), ("qd", qd), ("qdd", qdd)), p)

    def mass_matrix(self, q, p=None) -> np.ndarray:
        """M(q), (..., n, n), symmetric."""
        return self._run("mass", (("q", q),), p, mat=True)

    def bias(self, q, qd, p=None) -> np.ndarray:
        """C(q, q̇) q̇, (..., n)."""
        return self._run("bias", (("q", q), ("qd", qd)), p)

    def gravity(self, q, p=None) -> np.ndarray:
        """G(q) = ∂P/∂q, (..., n): gravity net of the unloading forces."""
        return self._run("gravity", (("q", q),), p)


@lru_cache(maxsize=64)
def compile_dynamics(arm: Arm, field) -> CompiledDynamics:
    """Compiled Lagrange dynamics of ``arm`` under ``field`` (cached per structure, on disk and in memory).

    The first call for a structure derives it with sympy and writes the
    generated module; later calls (in any process) import that module. Each
    kernel is JIT-compiled by numba on its first call and cached by numba.

    >>> import zerog
    >>> arm = zerog.paper_arm(d3=0.0)
    >>> dyn = compile_dynamics(arm, zerog.Ground())
    >>> dyn.gravity([0.0, 0.0, 0.0]).round(3).tolist()   # arm 1 horizontal: 3 kg·0.5 m + 2 kg·1.4 m
    [0.0, 42.183, 7.848]
    """
    st = _structure(arm, field)
    return CompiledDynamics(_module_for(st), st)
