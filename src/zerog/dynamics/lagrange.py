"""The paper's method for any serial arm: its dynamics, symbolic (sympy) and compiled (numba), cached.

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
separate point body at p_k, and the unloading force (1 + δ)(m_k + M_k)·g is a
constant vertical force at p_k, so its potential is −F·z_pk. C comes from the
Christoffel symbols of M (so Ṁ − 2C is skew-symmetric), G = ∂P/∂q.

Two entry points:

- :func:`derive` — the :class:`LagrangeModel`: sympy K, P, M, C, G, τ, with the
  physical parameters either as numbers or, ``symbolic=True``, as symbols
  (``model.symbol("delta")``) so that ``sympy.diff(model.tau, δ)`` works.
  ``form="expanded"`` writes each entry as a sum of trig monomials (the
  paper's Eq. 9–12 style; small right-angle arms), ``form="recursive"`` keeps
  the Newton–Euler recursion's named intermediate quantities (any arm; it
  does not swell). The default picks by size.
- :func:`compile_dynamics` — :class:`CompiledDynamics`: batched numba kernels
  for τ, M, C·q̇, G, forward dynamics and an RK4 step that take the physical
  parameters as an input vector, so a sweep over masses, lengths, δ, g or
  added masses reuses one compiled function. The code is generated from the
  customised symbolic Newton–Euler recursion (:mod:`zerog.dynamics._ne_codegen`),
  which the Lagrange form equals (tested to 1e-12 and against the paper's
  printed Eq. 7–12); it grows linearly with the joints, with every constant
  zero, one and right angle folded away at generation time. Generated once
  per *structure* (:mod:`zerog.dynamics.structure`) and cached on disk.

Parameter names: see :mod:`zerog.dynamics.structure` (``a_k``, ``d_k``,
``m_k``, ``c_kx``…, ``I_kxx``…, ``g``, ``delta``, ``M_k``, ``p_kx``…; 1-based
k). Twists α and θ offsets are structure, not parameters.

Cache: :mod:`zerog.dynamics._cache` (``$ZEROG_CACHE_DIR``, else
``$XDG_CACHE_HOME/zerog`` or ``~/.cache/zerog``; ``lagrange_<hash>.py``, the
hash over the structure key and :func:`generator_fingerprint` (the generator
modules' source bytes, numba's, Python's and zerog's versions); a hash line
over the file's name and content checked before the module runs from those
bytes; unsafe, damaged or read-only caches fall back to compiling in memory
with a :class:`zerog.errors.CacheWarning`). A later process with the same
structure and the same generator runs that file (no sympy at all), and
numba's own ``cache=True`` keeps the machine code beside it, in files zerog
checks before numba unpickles them.

Importing this module loads only numpy; sympy and numba are imported when
needed.
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
import importlib.util
import sys

import numpy as np

from ..arm import Arm
from ..errors import (
    CacheWarning,
    CodegenError,
    NameLookupError,
    ShapeError,
    SingularMassMatrixError,
    StructureMismatchError,
    ZerogError,
)
from .. import __version__
from ._cache import _read_verified, cache_dir, in_memory, load_module, purge_numba_cache
from ._kernel_text import BIG_ANGLE, SINCOS
from .structure import (
    CODE_VERSION,
    Structure,
    key_difference,
    link_param_names,
    structure_key,
    structure_of,
)

__all__ = [
    "LagrangeModel",
    "derive",
    "CompiledDynamics",
    "compile_dynamics",
    "cache_dir",
    "structure_key",
    "CODE_VERSION",
    "StructureMismatchError",
    "MAX_JOINTS",
    "estimated_build_seconds",
    "is_ready",
    "clear_memory_cache",
    "generated_module",
    "generator_fingerprint",
    "GENERATOR_MODULES",
    "SINCOS_SOURCE",
    "BIG_ANGLE_SINCOS",
]

#: The largest arm the generator accepts (its build time grows about linearly; see the README).
MAX_JOINTS = 40

# kept for callers of the earlier layout
_structure = structure_of
_Structure = Structure
link_param_names = link_param_names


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
    form : str
        ``"expanded"`` (every entry a sum of trig monomials, like the paper's
        Eq. 9–12) or ``"recursive"`` (the Newton–Euler recursion's nodes,
        nothing expanded: what stays small for general arms).
    steps : tuple of (Symbol, Expr)
        ``form="recursive"``: the named intermediate quantities x_1, x_2, …
        in order, each in terms of the earlier ones; M and P written with
        them are ``M_steps`` and ``P_steps`` (empty/None for "expanded").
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
    form: str = "expanded"
    steps: tuple = ()
    M_steps: object = None
    P_steps: object = None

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


def _right_angles(st: Structure) -> bool:
    h = math.pi / 2
    return all(abs(a - round(a / h) * h) <= 1e-15 for a in st.alpha)


def derive(arm: Arm, field, *, symbolic: bool = False, form: str = "auto") -> LagrangeModel:
    """The Lagrange dynamics of ``arm`` under ``field`` as sympy expressions.

    Parameters
    ----------
    symbolic : bool
        Keep the physical parameters as sympy symbols (look them up with
        :meth:`LagrangeModel.symbol`); parameters that are exactly zero in
        ``arm``/``field`` (other than g, δ, M_k) are exact zeros either way.
    form : {"auto", "expanded", "recursive"}
        ``"expanded"``: sums of trig monomials (readable, exponential in n for
        general twists); ``"recursive"``: the Newton–Euler recursion's nodes as
        sympy (linear in n; ``model.steps`` lists the named intermediates);
        ``"auto"``: expanded for arms of at most 4 joints whose twists are all
        multiples of 90°, recursive otherwise.

    >>> import zerog
    >>> from zerog.fields import Offload
    >>> arm = zerog.paper_arm(d3=0.0)
    >>> model = derive(arm, Offload.paper(arm), symbolic=True)
    >>> sorted(s.name for s in model.tau.free_symbols if s.name in ("delta", "g", "M_2"))
    ['M_2', 'delta', 'g']
    """
    import sympy as sp

    if form not in ("auto", "expanded", "recursive"):
        raise CodegenError(f"form = {form!r}; expected 'auto', 'expanded' or 'recursive'")
    st = structure_of(arm, field)
    if st.n > MAX_JOINTS:
        raise CodegenError(f"this arm has {st.n} joints; derive() accepts at most {MAX_JOINTS}")
    if form == "auto":
        form = "expanded" if st.n <= 4 and _right_angles(st) else "recursive"
    extra = {}
    if form == "expanded":
        from . import _expanded  # lazy: loads sympy

        D = _expanded.derive_polys(st)
        e = _expanded.to_model_exprs(D, symbolic=symbolic, values=st.values)
    else:
        from ._recursive_model import recursive_model_exprs  # lazy: loads sympy

        e = recursive_model_exprs(st, symbolic=symbolic, values=st.values)
        extra = dict(steps=e["steps"], M_steps=e["M_steps"], P_steps=e["P_steps"])
    tau = e["M"] * sp.Matrix(e["qdd"]) + e["C"] * sp.Matrix(e["qd"]) + e["G"]
    return LagrangeModel(q=e["q"], qd=e["qd"], qdd=e["qdd"], params=e["params"], K=e["K"], P=e["P"],
                         M=e["M"], C=e["C"], G=e["G"], tau=tau, form=form, **extra)


# ---------------------------------------------------------------------------
# compiled dynamics
# ---------------------------------------------------------------------------

_LOCK = threading.Lock()
_BUILT: dict[tuple[str, str], tuple] = {}


#: The modules whose source decides the text of a generated ``lagrange_<hash>.py`` (the code generator,
#: the model it unrolls, the expression program, the shared kernel text and the sin/cos kernel it copies,
#: the structure key, this module's call of the generator, and the cache's file format). Their bytes are
#: hashed into every file name (:func:`generator_fingerprint`); tests/test_kernel_cache.py checks that the
#: generator runs or reads no other zerog file.
GENERATOR_MODULES = (
    "zerog.dynamics._ne_codegen",
    "zerog.dynamics._ne_model",
    "zerog.dynamics._ne_points",
    "zerog.dynamics._expr",
    "zerog.dynamics._kernel_text",
    "zerog.dynamics._sincos",
    "zerog.dynamics.structure",
    "zerog.dynamics.lagrange",
    "zerog.dynamics._cache",
)


@lru_cache(maxsize=1)
def generator_fingerprint() -> str:
    """SHA-256 (hex) of what generates and compiles a kernel module: the source bytes of every module in
    :data:`GENERATOR_MODULES`, numba's and llvmlite's versions, the Python implementation and version, and
    zerog's version. Any change to one of them gives every structure a new cache file (read once per
    process, so an edit takes effect in the next process)."""
    import llvmlite
    import numba

    h = hashlib.sha256()
    for name in GENERATOR_MODULES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin:
            raise CodegenError(f"the kernel generator's module {name} cannot be found to fingerprint it")
        data = Path(spec.origin).read_bytes()
        h.update(f"{name} {len(data)}\n".encode())
        h.update(data)
    h.update(f"\nnumba {numba.__version__}\nllvmlite {llvmlite.__version__}\n{sys.implementation.cache_tag} "
             f"{sys.version}\nzerog {__version__}\n".encode())
    return h.hexdigest()


def _stem(st: Structure) -> str:
    from ._ne_codegen import GENERATOR  # lazy: not loaded by zerog check

    ident = "\n".join((generator_fingerprint(), CODE_VERSION, GENERATOR, st.key))
    return f"lagrange_{hashlib.sha256(ident.encode()).hexdigest()[:24]}"


def _source(st: Structure) -> str:
    from ._ne_codegen import generate_source  # lazy: not loaded by zerog check

    return generate_source(st, key=st.key, code_version=CODE_VERSION)


def _module_for(st: Structure):
    """(module, path) of a structure: from memory, from the disk cache, or generated now."""
    if st.n > MAX_JOINTS:
        raise CodegenError(f"this arm has {st.n} joints; the compiled dynamics accept at most {MAX_JOINTS} "
                           "(method='rnea' computes the same torques for any arm)")
    stem = _stem(st)
    mkey = (str(cache_dir()), stem)
    with _LOCK:
        hit = _BUILT.get(mkey)
        if hit is not None:
            return hit

        def check(mod):
            return getattr(mod, "STRUCTURE_KEY", None) == st.key and getattr(mod, "CODE_VERSION", None) == CODE_VERSION

        try:
            got = load_module(stem, lambda: _source(st), check=check)
        except ZerogError:
            raise
        except Exception as e:  # noqa: BLE001 - a structure the generator cannot handle is refused, clearly
            raise CodegenError(f"the {st.n}-joint structure could not be compiled ({type(e).__name__}: {e}); "
                               "method='rnea' computes the same torques") from e
        _BUILT[mkey] = got
        return got


#: Source of ``_sincos(x)`` (sin, cos to ≤ 1 ulp for |x| < BIG_ANGLE, branch-free), for generated modules.
SINCOS_SOURCE = SINCOS
BIG_ANGLE_SINCOS = BIG_ANGLE


def generated_module(stem: str, make_source, *, check=None):
    """(module, path) of the generated module ``<stem>.py`` in the kernel cache folder, written from
    ``make_source()`` when missing or damaged, with the cache's safety rules (:mod:`zerog.dynamics._cache`):
    for code generators outside this package that embed :meth:`CompiledDynamics.kernel_source`.
    The source should set ``_CACHE = True`` at module level and pass it to numba's ``cache=``. ``stem`` must
    change whenever the source would (name it by a hash of the source, as the batched rig module is): a file
    found under that name with a valid hash line (which covers the name) is used without calling
    ``make_source``."""
    return load_module(stem, make_source, check=check)


def clear_memory_cache() -> None:
    """Forget every compiled module loaded in this process (the next use reads the cache folder again)."""
    with _LOCK:
        _BUILT.clear()
    _compiled.cache_clear()


def is_ready(arm: Arm, field) -> bool:
    """True if the compiled dynamics of this structure are loaded or in the cache folder (no generation needed)."""
    st = structure_of(arm, field)
    stem = _stem(st)
    if (str(cache_dir()), stem) in _BUILT:
        return True
    return (cache_dir() / f"{stem}.py").is_file()


def estimated_build_seconds(arm: Arm, field) -> float:
    """A rough estimate of generating and JIT-compiling a structure's inverse-dynamics kernel (s, one core).

    From the operation count of the generated τ: about 2 s of fixed numba cost plus
    2 ms per operation (measured on the paper arm, the PUMA 560 and random 6- and
    12-joint arms; the benchmark benchmarks/codegen.py prints the real figures).
    """
    from ._ne_codegen import estimate  # lazy: not loaded by zerog check

    return 2.0 + 2e-3 * estimate(structure_of(arm, field))["ops_inverse"]


def _kernel(name: str) -> property:
    """A read-only attribute: the generated module's numba kernel ``name`` (see CompiledDynamics)."""
    return property(lambda self: getattr(self._mod, name), doc=f"The numba kernel ``{name}`` of this structure.")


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
    source : Path | None
        The generated module in the cache folder (None when it was compiled
        in memory: no usable cache folder).
    forward_one, inverse_one, mass_one, bias_one, gravity_one, points_one, rk4_one, rk4_shared, rk4_batched : numba dispatchers
        The kernels themselves, callable from other numba code:

        - ``forward_one(q, qd, tau, k, qdd) -> pivot``: q̈ of one sample into
          ``qdd``; all 1-D float64 arrays (n,), ``k`` (nK,) the kernel
          parameters (:meth:`kernel_params` of p, or :attr:`k0`); returns the
          Cholesky pivot ratio min/max of diag(L) (0 where M(q) is not positive
          definite; qdd is NaN there);
        - ``rk4_one(q, qd, tau, k, dt, qn, qdn) -> pivot``: one classical
          Runge–Kutta step of (q, q̇) over ``dt`` with ``tau`` held, into
          ``qn``, ``qdn``; returns the smallest pivot ratio of its 4 stages;
        - ``mass_one(q, k, M)``: M(q) of one sample into ``M`` (n, n);
          ``inverse_one(q, qd, qdd, k, tau)``, ``bias_one(q, qd, k, h)``,
          ``gravity_one(q, k, G)``: τ, C q̇ and G of one sample;
          ``points_one(q, qd, k, P, V, A, J)``: world position, velocity and
          J̇q̇ (m, 3) and Jacobian (m, 3, n) of an offload field's suspension
          points, one per suspended link in increasing link order;
        - ``rk4_shared(Q, QD, TAU, K, dt, QN, QDN, PIVOT)``: that step for N
          samples, 2-D C-contiguous (N, n) arrays, ``K`` (nK,) shared,
          ``PIVOT`` (N,); ``rk4_batched``: the same with ``K`` (N, nK) per sample.
    """

    def __init__(self, module, st: Structure, path: Path | None = None):
        self._mod = module
        self._st = st
        self._path = path
        self.n = st.n
        self.param_names = tuple(module.PARAM_NAMES)
        self.structure_key = st.key
        self.p0 = np.array([st.values[nm] for nm in self.param_names], dtype=float)
        self.p0.setflags(write=False)
        self.k0 = self.kernel_params(self.p0)
        self.k0.setflags(write=False)
        self.source = path

    def kernel_params(self, p) -> np.ndarray:
        """The numba kernels' parameter vector K (..., nK) from physical parameters p (..., P).

        The arithmetic on parameters alone (inertias about the joint frames,
        unloading forces, ...) is done here, in numpy, once per parameter set;
        ``forward_one``, ``rk4_one``, ``rk4_shared`` and ``rk4_batched`` take K.
        """
        P = np.asarray(p, dtype=float)
        if P.ndim == 0 or P.shape[-1] != len(self.param_names):
            raise ShapeError(f"p has shape {P.shape}; expected (..., {len(self.param_names)}) parameters in the order of param_names")
        return np.ascontiguousarray(self._mod.kernel_params(P), dtype=float)

    def __repr__(self) -> str:
        where = self.source.name if self.source is not None else "in memory"
        return f"CompiledDynamics(n={self.n}, params={len(self.param_names)}, source={where!r})"

    forward_one = _kernel("forward_one")
    inverse_one = _kernel("inverse_one")
    mass_one = _kernel("mass_one")
    bias_one = _kernel("bias_one")
    gravity_one = _kernel("gravity_one")
    points_one = _kernel("points_one")
    rk4_one = _kernel("rk4_one")
    rk4_shared = _kernel("rk4_shared")
    rk4_batched = _kernel("rk4_batched")

    def kernel_source(self, *kinds: str) -> str:
        """Source of the per-sample kernels ``<kind>_one`` (kinds among forward, inverse, mass, bias, gravity,
        points), as in this structure's module, for another generated module to embed: they need the globals
        ``math``, ``np``, ``njit`` and ``_CACHE`` and take this structure's kernel parameters (:meth:`kernel_params`)."""
        from ._ne_codegen import per_sample_source  # lazy: not loaded by zerog check

        return per_sample_source(self._st, kinds)

    def kernel_inline(self, *kinds: str, sincos: str | None = None) -> tuple[list[str], dict]:
        """Straight-line code of several kinds (mass, bias, gravity, inverse, points) at one sample, for another
        generated module to write inline: (lines, {kind: output expressions}); the lines read ``q[j]``,
        ``qd[j]``, ``qdd[j]`` (joint arrays) and ``k[r]`` (this structure's kernel parameters) and define
        names ``c<j>``, ``s<j>``, ``v<j>``, ``w<j>``, ``x<j>``, ``k<r>`` and ``e<i>`` (an ``e<i>`` always
        names the same value, whichever call wrote it). The outputs are in the order of the
        ``*_one`` kernels (mass row-major; points per suspended link: P, V, A, J row-major). ``sincos``
        names a function of the generated module giving (sin, cos) of an angle (e.g. one defined from
        :data:`SINCOS_SOURCE`), used instead of math.sin and math.cos."""
        from ._ne_codegen import per_sample_inline  # lazy: not loaded by zerog check

        return per_sample_inline(self._st, kinds, sincos)

    def _call(self, name, *args):
        """Call kernel ``name``; if numba's cache files of a disk module cannot be read, drop them and
        compile that module again in memory."""
        try:
            return getattr(self._mod, name)(*args)
        except Exception as e:  # noqa: BLE001 - any failure to load numba's cached machine code
            if self._path is None:
                raise

            k = purge_numba_cache(self._path)
            warnings.warn(f"zerog: numba's cache files of {self._path.name} in {self._path.parent} could not be used "
                          f"({type(e).__name__}); removed {k} of them, compiling in memory", CacheWarning, stacklevel=3)

            text = _read_verified(self._path, self._path.stem)
            self._mod = in_memory(_source(self._st) if text is None else text, f"zerog_mem_{self._path.stem}")
            self._path = None
            return getattr(self._mod, name)(*args)

    # -- parameters --------------------------------------------------------
    def params(self, arm: Arm, field) -> np.ndarray:
        """The (P,) parameter vector of ``arm``/``field``, which must share this structure.

        Raises
        ------
        StructureMismatchError
            If the arm or field differs in anything but parameter values, or
            a parameter compiled as an exact zero is non-zero there.
        """
        st = structure_of(arm, field)
        if st.key != self.structure_key:
            # zero pattern: a subset of live parameters being zero is fine
            a, b = json.loads(st.key), json.loads(self.structure_key)
            a_live, b_live = set(a.pop("live")), set(b.pop("live"))
            if a != b or not a_live <= b_live:
                raise StructureMismatchError(
                    "this arm/field has another structure than the one compiled: "
                    + key_difference(st.key, self.structure_key)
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
            mode, Pk = "shared", (self.k0 if p is None else self.kernel_params(P))
        else:
            mode = "batched"
            K = self.kernel_params(P)
            Pk = np.ascontiguousarray(np.broadcast_to(K, batch + K.shape[-1:]).reshape(N, K.shape[-1]))
        return flat, Pk, mode, batch, N

    def _run(self, kind, arrays, p, mat=False):
        flat, Pk, mode, batch, N = self._prep(arrays, p)
        n = self.n
        out = np.empty((N, n, n) if mat else (N, n))
        if N:
            self._call(f"{kind}_{mode}", *flat, Pk, out)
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

    def forward(self, q, qd, tau, p=None) -> np.ndarray:
        """q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)), (..., n), by an unrolled Cholesky factorisation.

        Raises
        ------
        SingularMassMatrixError
            If M(q) is singular or not positive definite at some sample.
        """
        flat, Pk, mode, batch, N = self._prep((("q", q), ("qd", qd), ("tau", tau)), p)
        out = np.empty((N, self.n))
        piv = np.empty(N)
        if N:
            self._call(f"forward_{mode}", *flat, Pk, out, piv)
        _check_pivot(piv, batch)
        return out.reshape(batch + (self.n,))

    def rk4_step(self, q, qd, tau, dt: float, p=None) -> tuple[np.ndarray, np.ndarray]:
        """One fixed RK4 step of (q, q̇) over ``dt`` with τ held: (q_next, qd_next), each (..., n).

        Many states of this structure advance in one compiled loop (``p`` per
        sample for many parameter sets). Raises SingularMassMatrixError like
        :meth:`forward`.
        """
        flat, Pk, mode, batch, N = self._prep((("q", q), ("qd", qd), ("tau", tau)), p)
        qn, qdn = np.empty((N, self.n)), np.empty((N, self.n))
        piv = np.empty(N)
        if N:
            self._call(f"rk4_{mode}", *flat, Pk, float(dt), qn, qdn, piv)
        _check_pivot(piv, batch)
        return qn.reshape(batch + (self.n,)), qdn.reshape(batch + (self.n,))


def _check_pivot(piv, batch):
    bad = ~(piv > 1e-8)
    if np.any(bad):
        k = int(np.argmax(bad))
        where = f" at sample {tuple(int(i) for i in np.unravel_index(k, batch))}" if batch else ""
        raise SingularMassMatrixError(
            f"the mass matrix is singular or not positive definite{where} (Cholesky pivot ratio {float(piv[k]):.3g}): "
            "some joint moves (almost) no mass or inertia; give the distal links mass (or inertia about their joint axes)"
        )


def compile_dynamics(arm: Arm, field) -> CompiledDynamics:
    """Compiled dynamics of ``arm`` under ``field`` (cached per structure, on disk and in memory).

    The first call for a structure generates its module (pure Python, no
    sympy) and writes it to the cache folder; later calls (in any process)
    import that file. Each kernel is JIT-compiled by numba on its first call
    and cached by numba.

    Raises
    ------
    CodegenError
        If the structure cannot be compiled (more than :data:`MAX_JOINTS` joints).

    >>> import zerog
    >>> arm = zerog.paper_arm(d3=0.0)
    >>> dyn = compile_dynamics(arm, zerog.Ground())
    >>> dyn.gravity([0.0, 0.0, 0.0]).round(3).tolist()   # arm 1 horizontal: 3 kg·0.5 m + 2 kg·1.4 m
    [0.0, 42.183, 7.848]
    """
    return _compiled(arm, field, str(cache_dir()))


@lru_cache(maxsize=64)
def _compiled(arm: Arm, field, folder: str) -> CompiledDynamics:
    st = structure_of(arm, field)
    mod, path = _module_for(st)
    return CompiledDynamics(mod, st, path)
