"""A small straight-line expression layer for generated code: fold constants, share, emit.

Values are either Python floats (constants, folded at generation time) or
integer node ids of a :class:`Program`. Every operation folds what it can
(``0·x = 0``, ``1·x = x``, ``−1·x = −x``, ``x + 0 = x``, constant arithmetic)
and numbers its result by value (the same operation on the same operands
returns the same node: common subexpressions are shared as they are built).
Each node knows whether it depends on the per-sample inputs or only on the
parameter inputs, so the emitter can hoist parameter-only work out of the
sample loop. Nothing is ever expanded: an expression is as large as the
recursion that built it, node for node.

:meth:`Program.emit` writes Python/numba lines for the nodes that the given
outputs need (dead code is never written); a node used once is written
inline into its user, up to a small nesting depth.
"""

from __future__ import annotations

import math

__all__ = ["Program", "is_const"]

_MAX_INLINE_DEPTH = 6


def is_const(x) -> bool:
    return isinstance(x, float)


class Program:
    """A DAG of scalar nodes: inputs, +, −, ·, negation, division, square root."""

    def __init__(self):
        self.ops: list[tuple] = []  # (op, a, b)  op in {"in", "add", "sub", "mul", "neg", "div", "sqrt"}
        self.sample: list[bool] = []  # depends on the per-sample inputs
        self.names: list[str | None] = []  # input names
        self._memo: dict = {}

    # -- building ----------------------------------------------------------
    def input(self, name: str, *, sample: bool) -> int:
        key = ("in", name)
        if key in self._memo:
            return self._memo[key]
        return self._new(key, ("in", None, None), sample, name)

    def _new(self, key, op, sample, name=None) -> int:
        i = len(self.ops)
        self.ops.append(op)
        self.sample.append(sample)
        self.names.append(name)
        self._memo[key] = i
        return i

    def _node(self, op, a, b=None):
        key = (op, a, b)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        s = (not is_const(a) and self.sample[a]) or (b is not None and not is_const(b) and self.sample[b])
        return self._new(key, (op, a, b), s)

    def neg(self, a):
        if is_const(a):
            return -a if a != 0.0 else 0.0
        op = self.ops[a]
        if op[0] == "neg":
            return op[1]
        return self._node("neg", a)

    def add(self, a, b):
        if is_const(a) and is_const(b):
            return a + b
        if is_const(a) and a == 0.0:
            return b
        if is_const(b) and b == 0.0:
            return a
        # x + (−y) = x − y
        if not is_const(b) and self.ops[b][0] == "neg":
            return self.sub(a, self.ops[b][1])
        if not is_const(a) and self.ops[a][0] == "neg":
            return self.sub(b, self.ops[a][1])
        if is_const(a) or (not is_const(b) and b < a):
            a, b = b, a  # canonical order: constants first, then by id
        return self._node("add", a, b)

    def sub(self, a, b):
        if is_const(a) and is_const(b):
            return a - b
        if is_const(b) and b == 0.0:
            return a
        if is_const(a) and a == 0.0:
            return self.neg(b)
        if a == b and not is_const(a):
            return 0.0
        if not is_const(b) and self.ops[b][0] == "neg":
            return self.add(a, self.ops[b][1])
        return self._node("sub", a, b)

    def mul(self, a, b):
        if is_const(a) and is_const(b):
            return a * b
        if is_const(b):
            a, b = b, a
        if is_const(a):
            if a == 0.0:
                return 0.0
            if a == 1.0:
                return b
            if a == -1.0:
                return self.neg(b)
        # pull negations out: (−x)·y = −(x·y), so products of the same magnitudes share one node
        sign = 1
        if not is_const(a) and self.ops[a][0] == "neg":
            a, sign = self.ops[a][1], -sign
        if self.ops[b][0] == "neg":
            b, sign = self.ops[b][1], -sign
        if is_const(a) and a < 0.0:
            a, sign = -a, -sign
        if not is_const(a) and b < a:
            a, b = b, a
        r = self._node("mul", a, b)
        return r if sign > 0 else self.neg(r)

    def div(self, a, b):
        if is_const(b):
            return self.mul(1.0 / b, a) if b != 0.0 else self._node("div", a, b)
        if is_const(a) and a == 0.0:
            return 0.0
        return self._node("div", a, b)

    def sqrt(self, a):
        if is_const(a) and a >= 0.0:
            return math.sqrt(a)
        return self._node("sqrt", a)

    def sum(self, terms):
        out = 0.0
        for t in terms:
            out = self.add(out, t)
        return out

    def dot(self, a, b):
        return self.sum(self.mul(x, y) for x, y in zip(a, b))

    def cross(self, a, b):
        return [self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
                self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
                self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0]))]

    def vadd(self, a, b):
        return [self.add(x, y) for x, y in zip(a, b)]

    def vsub(self, a, b):
        return [self.sub(x, y) for x, y in zip(a, b)]

    def scale(self, s, a):
        return [self.mul(s, x) for x in a]

    # -- reading -----------------------------------------------------------
    def count(self, outputs) -> int:
        """Number of operations the outputs need (inputs and constants are free)."""
        return sum(1 for i in self._reachable(outputs) if self.ops[i][0] != "in")

    def _reachable(self, outputs, stop=()) -> list[int]:
        """Nodes the outputs need, in build (topological) order; nodes in ``stop`` are not entered."""
        seen = set()
        stack = [o for o in outputs if not is_const(o)]
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            if i in stop:
                continue
            op, a, b = self.ops[i]
            for x in (a, b):
                if x is not None and not is_const(x):
                    stack.append(x)
        return sorted(seen)

    def leaves(self, outputs) -> list[int]:
        """The parameter-only nodes that per-sample work reads directly (or that are outputs): what a
        kernel needs of the parameters once their own arithmetic is done outside it."""
        out = set()
        for i in self._reachable(outputs):
            if not self.sample[i]:
                continue
            op, a, b = self.ops[i]
            for x in (a, b):
                if x is not None and not is_const(x) and not self.sample[x]:
                    out.add(x)
        out |= {o for o in outputs if not is_const(o) and not self.sample[o]}
        return sorted(out)

    def evaluate(self, outputs, env: dict):
        """Numeric values of the outputs (floats), with ``env`` mapping input names to numbers (a check)."""
        vals: dict = {}
        for i in self._reachable(outputs):
            op, a, b = self.ops[i]
            x = None if a is None else (a if is_const(a) else vals[a])
            y = None if b is None else (b if is_const(b) else vals[b])
            vals[i] = {"in": lambda: env[self.names[i]], "add": lambda: x + y, "sub": lambda: x - y,
                       "mul": lambda: x * y, "neg": lambda: -x, "div": lambda: x / y,
                       "sqrt": lambda: math.sqrt(x)}[op]()
        return [o if is_const(o) else vals[o] for o in outputs]

    # -- emitting ----------------------------------------------------------
    def emit(self, outputs, *, prefix: str, input_code: dict, leaves: dict | None = None, numpy: bool = False):
        """Lines of code computing ``outputs``; returns (lines, output texts).

        input_code maps input names to the code that reads them; ``leaves``
        maps nodes to the code that reads their (precomputed) values: they
        are not recomputed. A node used once is written inline into its user
        (up to a small nesting depth); ``numpy=True`` writes ``np.sqrt``.
        """
        leaves = leaves or {}
        reach = self._reachable(outputs, stop=set(leaves))
        uses: dict[int, int] = {}
        for i in reach:
            if i in leaves:
                continue
            op, a, b = self.ops[i]
            for x in (a, b):
                if x is not None and not is_const(x):
                    uses[x] = uses.get(x, 0) + 1
        for o in outputs:
            if not is_const(o):
                uses[o] = uses.get(o, 0) + 2  # outputs are always named
        text: dict[int, tuple[str, int]] = {}  # node -> (code, depth)
        lines: list[str] = []
        sqrt = "np.sqrt" if numpy else "math.sqrt"

        def ref(x) -> tuple[str, int]:
            if is_const(x):
                return (repr(x) if x >= 0 else f"({x!r})"), 0
            return text[x]

        for i in reach:
            if i in leaves:
                text[i] = (leaves[i], 0)
                continue
            op, a, b = self.ops[i]
            if op == "in":
                text[i] = (input_code[self.names[i]], 0)
                continue
            (x, dx) = ref(a)
            (y, dy) = ref(b) if b is not None else ("", 0)
            code = {"add": f"({x} + {y})", "sub": f"({x} - {y})", "mul": f"({x} * {y})", "neg": f"(-{x})",
                    "div": f"({x} / {y})", "sqrt": f"{sqrt}({x})"}[op]
            depth = max(dx, dy) + 1
            if uses.get(i, 0) == 1 and depth < _MAX_INLINE_DEPTH:
                text[i] = (code, depth)
                continue
            name = f"{prefix}{i}"
            if code.startswith("(") and code.endswith(")") and _balanced(code[1:-1]):
                code = code[1:-1]
            lines.append(f"{name} = {code}")
            text[i] = (name, 0)
        return lines, [ref(o)[0] for o in outputs]


def _balanced(s: str) -> bool:
    d = 0
    for ch in s:
        if ch == "(":
            d += 1
        elif ch == ")":
            d -= 1
            if d < 0:
                return False
    return d == 0
