"""Numba source of one arm structure's dynamics, generated from the Newton–Euler program.

:func:`generate_source` turns a :class:`zerog.dynamics.structure.Structure`
into a Python module of numba kernels (no sympy involved): it builds the
recursion of :mod:`zerog.dynamics._ne_model` once and writes, for each
kernel, only the nodes that kernel needs (parameter-only nodes before the
sample loop when every sample shares one parameter vector).

Parameters. The arithmetic on parameters alone (link inertias moved to the
joint frames' origins, first moments, unloading forces, ...) is not in the
kernels: ``kernel_params(P)`` (plain numpy, any batch shape) turns the
physical parameters P (..., nP), in the order of PARAM_NAMES, into the
kernels' parameters K (..., nK). This keeps numba's compile time (which
grows with every operation it sees) to the per-sample work.

Drivers (flat C-contiguous float64 arrays; N samples, n joints):

- ``inverse_shared(Q, QD, QDD, K, OUT)`` / ``inverse_batched`` — τ (N, n);
- ``mass_*(Q, K, OUT)`` — M (N, n, n); ``bias_*(Q, QD, K, OUT)`` — C q̇;
  ``gravity_*(Q, K, OUT)`` — G;
- ``forward_*(Q, QD, TAU, K, OUT, PIVOT)`` — q̈ = M⁻¹(τ − h) by an unrolled
  Cholesky factorisation; PIVOT (N,) gets min/max of the Cholesky diagonal
  (0 where M is not positive definite; q̈ is NaN there);
- per-sample kernels for other numba code (1-D arrays of one sample, k the
  kernel parameters (nK,)): ``forward_one(q, qd, tau, k, qdd) -> pivot``,
  ``inverse_one(q, qd, qdd, k, tau)``, ``mass_one(q, k, M)`` (M (n, n)),
  ``bias_one(q, qd, k, h)``, ``gravity_one(q, k, G)`` and
  ``points_one(q, qd, k, P, V, A, J)``: the world position, velocity, bias
  acceleration J̇q̇ (m, 3) and Jacobian (m, 3, n) of an offload field's
  suspension points, one per suspended link in increasing link order
  (:mod:`zerog.dynamics._ne_points`; m = 0 for other fields);
- ``rk4_one(q, qd, tau, k, dt, qn, qdn) -> pivot`` and
  ``rk4_shared(Q, QD, TAU, K, dt, QN, QDN, PIVOT)`` / ``rk4_batched`` — one
  classical fixed-step Runge–Kutta step of (q, q̇) with τ held over the step
  (PIVOT: the smallest pivot ratio of the four stages).

K is (nK,) for ``*_shared`` and (N, nK) for ``*_batched``. The vectorised drivers go block by block through flat buffers
(one slot of BLOCK samples per variable), so LLVM vectorises the per-sample
loop; sin/cos come from a branch-free kernel (math.sin/cos for any block
with an angle beyond BIG_ANGLE or a NaN).
"""

from __future__ import annotations

import re

from ._kernel_text import BIG_ANGLE, BLOCK, SINCOS
from ._ne_model import NEModel
from ._ne_points import point_outputs
from .structure import Structure

__all__ = ["generate_source", "estimate", "per_sample_source", "per_sample_inline", "GENERATOR"]

#: Name of this generator (part of the cache key).
GENERATOR = "newton-euler"

_I1, _I2, _I3 = "    ", "        ", "            "

#: kind -> inputs
_KINDS = {
    "inverse": ("Q", "QD", "QDD"),
    "mass": ("Q",),
    "bias": ("Q", "QD"),
    "gravity": ("Q",),
    "forward": ("Q", "QD", "TAU"),
}


def _idents(text: str) -> set[str]:
    return set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", text))


def _cholesky(n: int, Mname, hname) -> tuple[list[str], list[str], str]:
    """Lines of an unrolled Cholesky solve M q̈ = τ − h; returns (lines, qdd names, pivot expr)."""
    L = []
    for j in range(n):
        s = Mname(j, j)
        for m in range(j):
            s += f" - L{j}_{m} * L{j}_{m}"
        L.append(f"d{j} = {s}")
        L.append(f"L{j}_{j} = math.sqrt(max(d{j}, 1e-300))")
        L.append(f"r{j} = 1.0 / L{j}_{j}")
        for i in range(j + 1, n):
            s = Mname(i, j)
            for m in range(j):
                s += f" - L{i}_{m} * L{j}_{m}"
            L.append(f"L{i}_{j} = ({s}) * r{j}")
    for i in range(n):
        s = f"t{i} - {hname(i)}"
        for m in range(i):
            s += f" - L{i}_{m} * y{m}"
        L.append(f"y{i} = ({s}) * r{i}")
    for i in range(n - 1, -1, -1):
        s = f"y{i}"
        for m in range(i + 1, n):
            s += f" - L{m}_{i} * z{m}"
        L.append(f"z{i} = ({s}) * r{i}")
    diag = [f"L{j}_{j}" for j in range(n)]
    ok = " and ".join(f"d{j} > 0.0" for j in range(n))
    L.append(f"ok = {ok}")
    lo = diag[0] if n == 1 else f"min({', '.join(diag)})"
    hi = diag[0] if n == 1 else f"max({', '.join(diag)})"
    L.append(f"piv = ({lo}) / ({hi}) if ok else 0.0")
    for i in range(n):
        L.append(f"z{i} = z{i} if ok else math.nan")
    return L, [f"z{i}" for i in range(n)], "piv"


class _Gen:
    def __init__(self, st: Structure):
        self.st = st
        self.n = st.n
        self.mdl = NEModel(st)
        self._outs = {}
        every = [x for kind in (*_KINDS, "points") for x in self.outputs(kind)]
        self.leaf_nodes = self.mdl.E.leaves(every)
        self.kcode = {node: f"k{r}" for r, node in enumerate(self.leaf_nodes)}

    def sample_ops(self, kind) -> int:
        """Per-sample operations of one kernel (parameter arithmetic excluded)."""
        E = self.mdl.E
        return sum(1 for i in E._reachable(self.outputs(kind), stop=set(self.kcode))
                   if E.sample[i] and E.ops[i][0] != "in")

    def params_function(self) -> str:
        """Python (numpy) source of kernel_params(P): the kernels' parameter vector K from P (..., nP)."""
        E = self.mdl.E
        names = {f"p{i}": f"P[..., {i}]" for i in range(len(self.st.live))}
        lines, outs = E.emit(self.leaf_nodes, prefix="e", input_code=names, numpy=True)
        L = ["def kernel_params(P):",
             f'{_I1}"""The kernels\' parameters K (..., {len(outs)}) from the physical ones P (..., nP), in the order of',
             f'{_I1}PARAM_NAMES: link inertias about the joint frames\' origins, unloading forces, ... (numpy, any batch)."""',
             f"{_I1}P = np.asarray(P, dtype=np.float64)"]
        L += [f"{_I1}{x}" for x in lines]
        if outs:
            L.append(f"{_I1}return np.ascontiguousarray(np.stack(np.broadcast_arrays({', '.join(outs)}), axis=-1))")
        else:
            L.append(f"{_I1}return np.zeros(P.shape[:-1] + (0,))")
        return "\n".join(L) + "\n"

    def outputs(self, kind):
        if kind not in self._outs:
            m = self.mdl
            if kind == "inverse":
                o = m.inverse()
            elif kind == "mass":
                o = m.mass_full()
            elif kind == "bias":
                o = m.bias()
            elif kind == "gravity":
                o = m.gravity()
            elif kind == "points":
                o = point_outputs(m)
            else:  # forward: the lower triangle of M, then h
                low = m.mass_lower()
                self._low_keys = sorted(low)
                o = [low[k] for k in self._low_keys] + m.h()
            self._outs[kind] = o
        return self._outs[kind]

    def body(self, kind):
        """(sample_lines, output texts) of one kernel kind."""
        outs = self.outputs(kind)
        n = self.n
        names = {}
        for j in range(n):
            for x in "csxvwt":
                names[f"{x}{j}"] = f"{x}{j}"
        slines, texts = self.mdl.E.emit(outs, prefix="e", input_code=names, leaves=self.kcode)
        if kind == "forward":
            nl = len(self._low_keys)
            low = dict(zip(self._low_keys, texts[:nl]))
            hs = texts[nl:]
            pre = [f"m{i}_{j} = {e}" for (i, j), e in low.items()] + [f"h{i} = {e}" for i, e in enumerate(hs)]
            ch, qdd, piv = _cholesky(n, lambda i, j: f"m{i}_{j}", lambda i: f"h{i}")
            slines = slines + pre + ch
            texts = qdd + [piv]
        return slines, texts

    # -- block drivers -------------------------------------------------------
    def driver(self, kind: str, mode: str) -> str:
        n, st = self.n, self.st
        inputs = _KINDS[kind]
        slines, outs = self.body(kind)
        used = _idents("\n".join(slines + outs))
        rev = [j for j in range(n) if st.joints[j] == "revolute" and ({f"c{j}", f"s{j}"} & used)]
        pri = [j for j in range(n) if st.joints[j] != "revolute" and f"x{j}" in used]
        vs = [j for j in range(n) if f"v{j}" in used]
        ws = [j for j in range(n) if f"w{j}" in used]
        ts = [j for j in range(n) if f"t{j}" in used]
        pu = [r for r in range(len(self.leaf_nodes)) if f"k{r}" in used]
        slots = [f"A{j}" for j in rev] + [f"S{j}" for j in rev] + [f"C{j}" for j in rev]
        slots += [f"X{j}" for j in pri] + [f"V{j}" for j in vs] + [f"W{j}" for j in ws] + [f"T{j}" for j in ts]
        if mode == "batched":
            slots += [f"KB{r}" for r in pu]
        off = {nm: k * BLOCK for k, nm in enumerate(slots)}

        def B(nm):
            return f"BUF[{off[nm]} + t]" if off[nm] else "BUF[t]"

        def O(r):
            return f"OB[{r * BLOCK} + t]" if r else "OB[t]"

        extra = ("K", "OUT", "PIVOT") if kind == "forward" else ("K", "OUT")
        what = "one kernel-parameter vector K (nK,)" if mode == "shared" else "per-sample kernel parameters K (N, nK)"
        em = ", error_model='numpy'" if kind == "forward" else ""
        L = [f"@njit(cache=_CACHE, fastmath=False{em})", f"def {kind}_{mode}({', '.join(inputs + extra)}):",
             f'{_I1}"""{kind}: a flat batch of N samples, {what}."""', f"{_I1}ns = Q.shape[0]"]
        if mode == "shared":
            L += [f"{_I1}k{r} = K[{r}]" for r in pu]
        L += [f"{_I1}BUF = np.empty({max(1, len(slots)) * BLOCK})",
              f"{_I1}OB = np.empty({len(outs) * BLOCK})",
              f"{_I1}for b0 in range(0, ns, {BLOCK}):",
              f"{_I2}nb = min({BLOCK}, ns - b0)",
              f"{_I2}big = 0.0",
              f"{_I2}for t in range(nb):",
              f"{_I3}i = b0 + t"]
        for j in rev:
            th = float(st.theta[j])
            L.append(f"{_I3}a = Q[i, {j}]" + (f" + {th!r}" if th != 0.0 else ""))
            L += [f"{_I3}{B(f'A{j}')} = a", f"{_I3}big = max(big, abs(a))"]
        L += [f"{_I3}{B(f'X{j}')} = Q[i, {j}]" for j in pri]
        L += [f"{_I3}{B(f'V{j}')} = QD[i, {j}]" for j in vs]
        L += [f"{_I3}{B(f'W{j}')} = QDD[i, {j}]" for j in ws]
        L += [f"{_I3}{B(f'T{j}')} = TAU[i, {j}]" for j in ts]
        if mode == "batched":
            L += [f"{_I3}{B(f'KB{r}')} = K[i, {r}]" for r in pu]
        if rev:
            L.append(f"{_I2}for t in range(nb):")
            for j in rev:
                L += [f"{_I3}sv, cv = _sincos({B(f'A{j}')})", f"{_I3}{B(f'S{j}')} = sv", f"{_I3}{B(f'C{j}')} = cv"]
            L += [f"{_I2}if not big <= {BIG_ANGLE!r}:  # huge angles (or NaN): the library's sin/cos",
                  f"{_I3}for t in range(nb):"]
            for j in rev:
                L += [f"{_I3}{_I1}{B(f'S{j}')} = math.sin({B(f'A{j}')})",
                      f"{_I3}{_I1}{B(f'C{j}')} = math.cos({B(f'A{j}')})"]
        L.append(f"{_I2}for t in range(nb):")
        for j in rev:
            L += [f"{_I3}c{j} = {B(f'C{j}')}", f"{_I3}s{j} = {B(f'S{j}')}"]
        L += [f"{_I3}x{j} = {B(f'X{j}')}" for j in pri]
        L += [f"{_I3}v{j} = {B(f'V{j}')}" for j in vs]
        L += [f"{_I3}w{j} = {B(f'W{j}')}" for j in ws]
        L += [f"{_I3}t{j} = {B(f'T{j}')}" for j in ts]
        if mode == "batched":
            L += [f"{_I3}k{r} = {B(f'KB{r}')}" for r in pu]
        L += [f"{_I3}{x}" for x in slines]
        L += [f"{_I3}{O(r)} = {e}" for r, e in enumerate(outs)]
        L += [f"{_I2}for t in range(nb):", f"{_I3}i = b0 + t"]
        if kind == "mass":
            writes = [f"{_I3}OUT[i, {r // n}, {r % n}] = {O(r)}" for r in range(n * n)]
        elif kind == "forward":
            writes = [f"{_I3}OUT[i, {r}] = {O(r)}" for r in range(n)] + [f"{_I3}PIVOT[i] = {O(n)}"]
        else:
            writes = [f"{_I3}OUT[i, {r}] = {O(r)}" for r in range(n)]
        # inputs the result does not depend on (joint 1's angle about the vertical, say): 0·x is 0 for finite x
        # and NaN for NaN or ±inf, so a caller that tests the output for NaN also sees theirs
        used_cols = {"Q": set(rev) | set(pri), "QD": set(vs), "QDD": set(ws), "TAU": set(ts)}
        unread = [f"0.0 * {a}[i, {j}]" for a in inputs for j in range(n) if j not in used_cols[a]]
        if unread:
            writes[0] += " + " + " + ".join(unread)
        return "\n".join(L + writes) + "\n"

    # -- per-sample kernels for other numba code ------------------------------
    def _input_lines(self, used: set, sincos: str | None = None) -> list[str]:
        """Lines reading one sample's inputs that the code ``used``: k<r> = k[r], c<j>/s<j> of q[j] (+ θ_j)
        (by ``sincos`` if given, else math.cos/math.sin), x<j> = q[j], v<j> = qd[j], w<j> = qdd[j], t<j> = tau[j]."""
        st = self.st
        L = [f"k{r} = k[{r}]" for r in range(len(self.leaf_nodes)) if f"k{r}" in used]
        for j in range(self.n):
            if st.joints[j] == "revolute" and ({f"c{j}", f"s{j}"} & used):
                th = float(st.theta[j])
                a = f"q[{j}]" + (f" + {th!r}" if th != 0.0 else "")
                L += [f"s{j}, c{j} = {sincos}({a})"] if sincos else [f"c{j} = math.cos({a})", f"s{j} = math.sin({a})"]
            elif f"x{j}" in used:
                L.append(f"x{j} = q[{j}]")
            for x, arr in (("v", "qd"), ("w", "qdd"), ("t", "tau")):
                if f"{x}{j}" in used:
                    L.append(f"{x}{j} = {arr}[{j}]")
        return L

    def inline(self, kinds, sincos: str | None = None) -> tuple[list[str], dict]:
        """Straight-line lines computing the outputs of several kinds at one sample (shared
        subexpressions, one sin/cos per joint), reading ``q[j]``, ``qd[j]``, ``qdd[j]`` and ``k[r]``; returns
        (lines, {kind: output texts}). ``sincos``: the name of a function giving (sin, cos) of an angle, used
        instead of math.sin and math.cos."""
        n = self.n
        outs = {kind: self.outputs(kind) for kind in kinds}
        every = [x for kind in kinds for x in outs[kind]]
        names = {f"{x}{j}": f"{x}{j}" for j in range(n) for x in "csxvwt"}
        slines, texts = self.mdl.E.emit(every, prefix="e", input_code=names, leaves=self.kcode)
        L = self._input_lines(_idents("\n".join(slines + texts)), sincos)
        by, i = {}, 0
        for kind in kinds:
            by[kind] = texts[i:i + len(outs[kind])]
            i += len(outs[kind])
        return L + slines, by

    def one(self, kind: str) -> str:
        """Source of ``<kind>_one``, one sample with 1-D inputs (see the module docstring)."""
        n = self.n
        slines, outs = self.body(kind)
        used = _idents("\n".join(slines + outs))
        sig, doc = {
            "forward": ("q, qd, tau, k, qdd", "q̈ of one sample into qdd (n,) from q, qd, tau (n,) and kernel parameters k "
                        "(nK,); returns the\n    Cholesky pivot ratio (0 where M is not positive definite; qdd is NaN there)."),
            "inverse": ("q, qd, qdd, k, tau", "τ of one sample into tau (n,)."),
            "mass": ("q, k, M", "M(q) of one sample into M (n, n)."),
            "bias": ("q, qd, k, h", "C(q, q̇)q̇ of one sample into h (n,)."),
            "gravity": ("q, k, G", "G(q) of one sample into G (n,)."),
            "points": ("q, qd, k, P, V, A, J", "World position, velocity and bias acceleration J̇q̇ (m, 3 each) and "
                       "Jacobian J (m, 3, n)\n    of the suspension points, one per suspended link in increasing "
                       "link order, at one sample."),
        }[kind]
        em = ", error_model='numpy'" if kind == "forward" else ""
        L = [f"@njit(cache=_CACHE, fastmath=False{em})", f"def {kind}_one({sig}):", f'{_I1}"""{doc}"""']
        L += [f"{_I1}{x}" for x in self._input_lines(used) + slines]
        if kind == "forward":
            L += [f"{_I1}qdd[{j}] = {outs[j]}" for j in range(n)]
            L.append(f"{_I1}return {outs[n]}")
        elif kind == "mass":
            L += [f"{_I1}M[{r // n}, {r % n}] = {e}" for r, e in enumerate(outs)]
        elif kind == "points":
            per = 9 + 3 * n
            for i in range(len(outs) // per):
                o = outs[i * per:(i + 1) * per]
                for c in range(3):
                    L += [f"{_I1}P[{i}, {c}] = {o[c]}", f"{_I1}V[{i}, {c}] = {o[3 + c]}", f"{_I1}A[{i}, {c}] = {o[6 + c]}"]
                L += [f"{_I1}J[{i}, {r // n}, {r % n}] = {e}" for r, e in enumerate(o[9:])]
            L.append(f"{_I1}return None")
        else:
            out = sig.rsplit(", ", 1)[1]
            L += [f"{_I1}{out}[{j}] = {e}" for j, e in enumerate(outs)]
        return "\n".join(L) + "\n"


_RK4 = '''
@njit(cache=_CACHE, fastmath=False, error_model='numpy')
def rk4_one(q, qd, tau, k, dt, qn, qdn):
    """One RK4 step of (q, q̇) under a constant tau, one sample: writes qn, qdn (n,); returns the smallest
    Cholesky pivot ratio of the four stages (0: M was not positive definite somewhere, the step is NaN)."""
    n = q.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    x = np.empty(n)
    xd = np.empty(n)
    piv = forward_one(q, qd, tau, k, k1)
    h = 0.5 * dt
    for j in range(n):
        x[j] = q[j] + h * qd[j]
        xd[j] = qd[j] + h * k1[j]
    piv = min(piv, forward_one(x, xd, tau, k, k2))
    for j in range(n):
        x[j] = q[j] + h * (qd[j] + h * k1[j])
        xd[j] = qd[j] + h * k2[j]
    piv = min(piv, forward_one(x, xd, tau, k, k3))
    for j in range(n):
        x[j] = q[j] + dt * (qd[j] + h * k2[j])
        xd[j] = qd[j] + dt * k3[j]
    piv = min(piv, forward_one(x, xd, tau, k, k4))
    s = dt / 6.0
    for j in range(n):
        v2 = qd[j] + h * k1[j]
        v3 = qd[j] + h * k2[j]
        v4 = qd[j] + dt * k3[j]
        qn[j] = q[j] + s * (qd[j] + 2.0 * v2 + 2.0 * v3 + v4)
        qdn[j] = qd[j] + s * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return piv


@njit(cache=_CACHE, fastmath=False, error_model='numpy')
def rk4_shared(Q, QD, TAU, K, dt, QN, QDN, PIVOT):
    """One RK4 step for N samples (N, n) sharing kernel parameters K (nK,)."""
    for i in range(Q.shape[0]):
        PIVOT[i] = rk4_one(Q[i], QD[i], TAU[i], K, dt, QN[i], QDN[i])


@njit(cache=_CACHE, fastmath=False, error_model='numpy')
def rk4_batched(Q, QD, TAU, K, dt, QN, QDN, PIVOT):
    """One RK4 step for N samples (N, n) with kernel parameters K (N, nK)."""
    for i in range(Q.shape[0]):
        PIVOT[i] = rk4_one(Q[i], QD[i], TAU[i], K[i], dt, QN[i], QDN[i])
'''


def estimate(st: Structure) -> dict:
    """Per-sample operation counts of a structure's kernels (a build-time estimate's input)."""
    g = _Gen(st)
    return {f"ops_{kind}": g.sample_ops(kind) for kind in _KINDS}


def per_sample_inline(st: Structure, kinds, sincos: str | None = None) -> tuple[list[str], dict]:
    """(lines, {kind: output texts}) of several kinds at one sample, to be written inline (see _Gen.inline)."""
    return _Gen(st).inline(kinds, sincos)


def per_sample_source(st: Structure, kinds) -> str:
    """Source of the per-sample kernels ``<kind>_one`` of a structure (as in its generated module)."""
    g = _Gen(st)
    return "\n\n".join(g.one(kind) for kind in kinds)


def generate_source(st: Structure, *, key: str, code_version: str) -> str:
    """The generated Python module (numba kernels) for one structure."""
    g = _Gen(st)
    drivers = [g.driver(kind, mode) for kind in _KINDS for mode in ("shared", "batched")]
    stats = {"generator": GENERATOR, "kernel_params": len(g.leaf_nodes)}
    stats.update({f"ops_{kind}": g.sample_ops(kind) for kind in _KINDS})
    head = [
        f'"""zerog compiled dynamics — generated by zerog.dynamics._ne_codegen (code version {code_version}).',
        "",
        "Do not edit: the file name hashes the structure key below and the generator's sources; its first line",
        "hashes the name and the rest.",
        "Drivers: inverse_*, mass_*, bias_*, gravity_*, forward_* (shared or batched parameters); per sample:",
        "forward_one, inverse_one, mass_one, bias_one, gravity_one, points_one; rk4_one, rk4_shared, rk4_batched;",
        "see zerog.dynamics._ne_codegen for their arguments.",
        '"""',
        "import math",
        "",
        "import numpy as np",
        "from numba import njit",
        "",
        "_CACHE = True  # numba's on-disk cache (False when zerog compiles this module in memory)",
        f"CODE_VERSION = {code_version!r}",
        f"STRUCTURE_KEY = {key!r}",
        f"N_JOINTS = {st.n}",
        f"PARAM_NAMES = {tuple(st.live)!r}",
        f"N_KERNEL_PARAMS = {len(g.leaf_nodes)}",
        f"BLOCK = {BLOCK}",
        f"STATS = {stats!r}",
    ]
    ones = [g.one(kind) for kind in (*_KINDS, "points")]
    parts = ["\n".join(head) + "\n", g.params_function(), SINCOS] + drivers + ones + [_RK4]
    return "\n\n".join(parts)
