"""Public names of the numba Newton–Euler building blocks, for compiled code outside this package.

Importing this module imports numba. The functions are ``@njit`` kernels of
:mod:`zerog.dynamics._rnea_kernels`; their arguments are the flat arrays of
:class:`zerog.dynamics.rnea.Packed` (see the kernels' docstrings):

- ``frames_into(Q, b, dh, trig, rev, modified, base, R, P, Z, O)`` (also
  ``frame_kinematics``): link frames and joint axes at Q[b];
- ``recursion(QD, bd, QDD, ba, gacc, use_lift, rev, R, P, Z, O, mass, com, inertia, vmass, vpoint, lift,
  lpoint, EXTF, EXTP, EXTM, eb, has_ext, W, AL, AO, TAU, tb)``: one Newton–Euler pass, τ into TAU[tb];
- ``workspace(n)``: the scratch arrays (R, P, Z, O, W, AL, AO);
- ``rnea_batch(Q, QD, QDD, dh, …, lpoint, gacc, use_lift, EXTF, EXTP, EXTM, has_ext, OUT)``: τ for N samples;
  ``mass_batch(Q, dh, …, lpoint, OUT)``: M (N, n, n); ``forward_batch(Q, QD, TAU, dh, …, lpoint, gacc,
  EXTF, EXTP, EXTM, has_ext, OUT, PIVOT)``: q̈ by Cholesky, PIVOT the pivot ratio (0: not positive definite).

The generated per-structure kernels (forward dynamics of one sample, an RK4
step, batched) are attributes of :func:`zerog.dynamics.compile_dynamics`'s
result (``forward_one``, ``rk4_one``, ``rk4_shared``, ``rk4_batched``).
"""

from ._rnea_kernels import _forward_batch as forward_batch
from ._rnea_kernels import frame_kinematics as frames_into
from ._rnea_kernels import _mass_batch as mass_batch
from ._rnea_kernels import _recursion as recursion
from ._rnea_kernels import _rnea_batch as rnea_batch
from ._rnea_kernels import _workspace as workspace

frame_kinematics = frames_into

__all__ = ["frames_into", "frame_kinematics", "recursion", "workspace", "rnea_batch", "mass_batch", "forward_batch"]
