"""The symbolic model in recursive form: sympy from the Newton–Euler program, nothing expanded.

For :func:`zerog.dynamics.lagrange.derive` (``form="recursive"``): the nodes
of the program of :mod:`zerog.dynamics._ne_model` become sympy expressions
one for one (shared subexpressions stay shared objects), so the model is as
large as the recursion, not as the expanded polynomials. Each node used more
than once is also listed as a named intermediate step ``x_k = …`` (the form
to print); M, G and P are the outputs in terms of q and the parameters, with
G = ∂P/∂q taken by sympy from the potential (not from the recursion's
gravity pass), and C from the Christoffel symbols of M. Imports sympy.
"""

from __future__ import annotations

import math

import sympy as sp

from ._expr import is_const
from ._ne_model import NEModel
from .structure import Structure

__all__ = ["recursive_model_exprs"]


def _angle(x: float):
    k = round(x / (math.pi / 2))
    if abs(x - k * math.pi / 2) <= 1e-15:
        return sp.Rational(k, 2) * sp.pi
    return sp.Float(x)


def _number(x: float):
    return sp.Integer(int(x)) if x == int(x) and abs(x) < 2**53 else sp.Float(x)


def recursive_model_exprs(st: Structure, *, symbolic: bool, values: dict) -> dict:
    """q, qd, qdd, params, M, C, G, K, P and the named intermediate steps (a tuple of (Symbol, Expr))."""
    n = st.n
    q = tuple(sp.Symbol(f"q_{i + 1}", real=True) for i in range(n))
    qd = tuple(sp.Symbol(f"qd_{i + 1}", real=True) for i in range(n))
    qdd = tuple(sp.Symbol(f"qdd_{i + 1}", real=True) for i in range(n))
    psyms = tuple(sp.Symbol(name, real=True) for name in st.live)
    inputs = {}
    for i, name in enumerate(st.live):
        inputs[f"p{i}"] = psyms[i] if symbolic else sp.Float(values[name])
    for j in range(n):
        if st.joints[j] == "revolute":
            ang = q[j] + _angle(st.theta[j])
            inputs[f"c{j}"], inputs[f"s{j}"] = sp.cos(ang), sp.sin(ang)
        else:
            inputs[f"x{j}"] = q[j]
    mdl = NEModel(st)
    E = mdl.E
    Ml = mdl.mass_lower()
    Pot = mdl.potential()
    outs = list(Ml.values()) + [Pot]
    reach = E._reachable(outs)
    uses: dict = {}
    for i in reach:
        op, a, b = E.ops[i]
        for x in (a, b):
            if x is not None and not is_const(x):
                uses[x] = uses.get(x, 0) + 1
    full: dict = {}  # node -> sympy expression in q and the parameters
    short: dict = {}  # node -> sympy expression in the step symbols
    steps = []
    for i in reach:
        op, a, b = E.ops[i]
        if op == "in":
            full[i] = short[i] = inputs[E.names[i]]
            continue
        fa, sa = (_number(a), _number(a)) if is_const(a) else (full[a], short[a])
        if b is not None:
            fb, sb = (_number(b), _number(b)) if is_const(b) else (full[b], short[b])
        f = {"add": lambda x, y: x + y, "sub": lambda x, y: x - y, "mul": lambda x, y: x * y,
             "neg": lambda x, y: -x, "div": lambda x, y: x / y, "sqrt": lambda x, y: sp.sqrt(x)}[op]
        full[i] = f(fa, fb if b is not None else None)
        e = f(sa, sb if b is not None else None)
        if uses.get(i, 0) > 1:
            s = sp.Symbol(f"x_{len(steps) + 1}", real=True)
            steps.append((s, e))
            short[i] = s
        else:
            short[i] = e

    def val(x):
        return _number(x) if is_const(x) else full[x]

    M = sp.Matrix(n, n, lambda r, c: val(Ml[max(r, c), min(r, c)]))
    P = val(Pot)
    G = sp.Matrix(n, 1, [sp.diff(P, q[j]) for j in range(n)])
    dM = [M.diff(q[i]) for i in range(n)]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.Add(*[sp.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i]
                               for i in range(n)])
    qdv = sp.Matrix(qd)
    K = sp.Rational(1, 2) * (qdv.T * M * qdv)[0, 0]
    shortM = sp.Matrix(n, n, lambda r, c: (lambda x: _number(x) if is_const(x) else short[x])(Ml[max(r, c), min(r, c)]))
    return dict(q=q, qd=qd, qdd=qdd, params=psyms if symbolic else (), M=M, C=C, G=G, K=K, P=P,
                steps=tuple(steps), M_steps=shortM, P_steps=(_number(Pot) if is_const(Pot) else short[Pot]))
