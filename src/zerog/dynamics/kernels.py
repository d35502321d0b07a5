"""Public names of the numba Newton–Euler building blocks, for compiled code outside this package.

Importing this module imports numba. The functions are ``@njit`` kernels of
:mod:`zerog.dynamics._rnea_kernels`; their arguments are the flat arrays of
:class:`zerog.dynamics.rnea.Packed` (see the kernels' docstrings):

- ``frames_into(Q, b, dh, trig, rev, modified, base, R, P, Z, O)``: link frames and joint axes at Q[b];
- ``recursion(QD, bd, QDD, ba, gacc, use_lift, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift,
  lpoint, EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, TAU, tb)``: one Newton–Euler pass, τ into TAU[tb];
- ``workspace(n)``: the scratch arrays (R, P, Z, O, W, AL, AO).
"""

from ._rnea_kernels import _kin as frames_into
from ._rnea_kernels import _recursion as recursion
from ._rnea_kernels import _workspace as workspace

__all__ = ["frames_into", "recursion", "workspace"]
