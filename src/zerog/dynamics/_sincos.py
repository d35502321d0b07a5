"""The branch-free sin/cos kernel of every compiled dynamics kernel, as a numba function.

This file is also the text the code generators embed in their modules
(:data:`zerog.dynamics._kernel_text.SINCOS` is this file from the decorator on;
a generated module defines its own ``_CACHE``), so the numeric kernels and the
generated ones use one definition.
"""

import math

from numba import njit

_CACHE = True


@njit(cache=_CACHE, fastmath=False)
def _sincos(x):
    """sin(x), cos(x) to <= 1 ulp for |x| < 1e5: Cody-Waite reduction by pi/2 (fdlibm constants,
    118-bit second round) and fdlibm's kernel polynomials; branch-free so loops vectorise."""
    k = math.floor(x * 6.36619772367581382433e-01 + 0.5)
    t = x - k * 1.57079632673412561417e+00
    w = k * 6.07710050630396597660e-11
    r = t - w
    w = k * 2.02226624879595063154e-21 - ((t - r) - w)
    y = r - w
    z = y * y
    sv = y + y * z * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03 + z * (
        -1.98412698298579493134e-04 + z * (2.75573137070700676789e-06 + z * (
            -2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))))
    rc = z * (4.16666666666666019037e-02 + z * (-1.38888888888741095749e-03 + z * (
        2.48015872894767294178e-05 + z * (-2.75573143513906633035e-07 + z * (
            2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))))
    hz = 0.5 * z
    w1 = 1.0 - hz
    cv = w1 + (((1.0 - w1) - hz) + z * rc)
    half = k * 0.5
    odd = half != math.floor(half)
    q4 = k * 0.25 - math.floor(k * 0.25)
    s_ = cv if odd else sv
    c_ = sv if odd else cv
    s_ = -s_ if q4 >= 0.5 else s_
    c_ = -c_ if (q4 == 0.25 or q4 == 0.5) else c_
    return s_, c_
