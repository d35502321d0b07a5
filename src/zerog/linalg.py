"""Linear algebra on measured data, in one place: what numpy and SciPy raise becomes a zerog error.

Least squares, solves, factorizations and eigen-decompositions of a regressor built from a test log fail on
data they cannot handle: a torque of 1e300 N·m overflows the normal equations to inf, a NaN poisons them, a
regressor with no excitation is singular. numpy then raises ``numpy.linalg.LinAlgError`` ("Eigenvalues did not
converge", "Singular matrix") and SciPy a ``ValueError`` ("array must not contain infs or NaNs"), tracebacks
that name neither the data nor what to do. :func:`guarded` wraps the user-facing entry points of the
identification and fitting (:func:`zerog.groundtest.identification.identify`,
:func:`zerog.groundtest.rigmodel.refine`, :func:`zerog.groundtest.consistency.physical_fit`,
:func:`zerog.groundtest.prediction.analyse`, :func:`zerog.groundtest.excitation.design_excitation`) so that any
such failure inside them becomes one :class:`zerog.errors.IdentificationError` (or the class given) saying what
failed and what the data must be; :func:`measured` checks the data on the way in, naming the sample.
"""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from .errors import IdentificationError, ZerogError

__all__ = ["ABS_LIMIT", "guarded", "solving", "measured"]

#: |angle| (rad or m), |velocity|, |acceleration| or |torque| (N·m or N) above which a sample is not a
#: measurement (the log readers' ``LIMITS["abs_value"]``): its square and the sums of squares a least-squares
#: fit forms stay far from overflow (1e18 · 1e7 samples ≪ 1.8e308).
ABS_LIMIT = 1e9

_EXPECTED = ("expected finite angles, rates and torques of a measured size (|x| ≤ 1e9 in SI units) and a motion "
             "that moves the joints")


def _is_linalg_failure(err: BaseException) -> bool:
    if isinstance(err, np.linalg.LinAlgError):
        return True
    # SciPy's check_finite, and LAPACK wrappers' argument checks on NaN
    return isinstance(err, ValueError) and not isinstance(err, ZerogError) and (
        "infs or NaNs" in str(err) or "illegal value" in str(err))


@contextlib.contextmanager
def solving(what: str, *, error: type[ZerogError] = IdentificationError):
    """``with solving("identification"):`` a LinAlgError (or SciPy's non-finite ValueError) inside becomes
    ``error`` naming ``what``, the failure, and what the data must be."""
    try:
        yield
    except (np.linalg.LinAlgError, ValueError) as e:
        if not _is_linalg_failure(e):
            raise
        raise error(f"{what}: the linear algebra on the data failed ({type(e).__name__}: {e}): the data hold "
                    f"values too large or not finite for it, or the regressor is singular; {_EXPECTED}") from e


def guarded(what: str, *, error: type[ZerogError] = IdentificationError):
    """Decorator: the function's body runs inside :func:`solving` (``what`` names it in the message)."""

    def wrap(fn):
        @functools.wraps(fn)
        def inner(*args, **kwargs):
            with solving(what, error=error):
                return fn(*args, **kwargs)

        return inner

    return wrap


def measured(name: str, values, *, unit: str, error: type[ZerogError] = IdentificationError) -> np.ndarray:
    """``values`` (K, n) as a float array, checked finite and within :data:`ABS_LIMIT`: else ``error`` naming the
    first bad sample (row k, joint j) and its value. None passes through (an argument not given)."""
    if values is None:
        return None
    a = np.asarray(values, dtype=float)
    bad = ~np.isfinite(a) | (np.abs(a) > ABS_LIMIT) if a.size else np.zeros(a.shape, bool)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f"sample {idx[0]} (from 0)" + (f", joint {idx[1] + 1}" if len(idx) > 1 else "")
        raise error(f"{name} at {where} is {float(a[idx])!r} {unit} ({int(bad.sum())} such value(s) in all); "
                    f"{_EXPECTED} (cut or fill the corrupt samples)")
    return a
