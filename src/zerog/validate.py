"""Checks of the values handed to zerog's objects and functions, with one message style.

Every message reads ``WHAT = VALUE [UNIT]; expected EXPECTATION``, for example
``Servo damping ζ = -1.0; expected a finite number > 0`` or
``Link 2 ('upper arm'): mass = -3.0 kg; expected a mass ≥ 0 in kg``: the
caller says WHAT (the object and the field, with the link where it matters)
and which :class:`~zerog.errors.ZerogError` subclass to raise, so each module
keeps its own error class (``ArmError``, ``FieldError``, ``RigError``,
``TrajectoryError``, ...), and this module keeps one wording.

The checks are cheap: plain ``isinstance`` tests and ``math.isfinite`` on
scalars; arrays are scanned once with numpy. Functions that run on every
step of an integrator (controller gains, for example) are checked when the
object is built, not per call.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ZerogError

__all__ = [
    "is_number",
    "show",
    "number",
    "numbers",
    "bounded",
    "expectation",
    "range_text",
]


def is_number(value) -> bool:
    """True for a real scalar (int, float, numpy scalar) that is not a bool."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def show(value) -> str:
    """A value as messages print it: ``-2.0``, ``nan``, ``(0.0, 1.5)``, ``((0.0,), (nan,))``, or its repr.

    Numbers print exactly (Python's repr of the float); an array of more than
    24 numbers prints as its shape.
    """
    if is_number(value):
        return repr(float(value))
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        a = value
        if a.ndim == 0:
            return repr(float(a))
        if a.size > 24:
            return f"an array of shape {a.shape}"
        if a.ndim == 1:
            inner = ", ".join(repr(float(x)) for x in a)
            return f"({inner},)" if a.size == 1 else f"({inner})"
        return "(" + ", ".join(show(row) for row in a) + ")"
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


def range_text(lo=None, hi=None, *, lo_open: bool = False, hi_open: bool = False) -> str:
    """``'> 0'``, ``'≥ 0 and < 1'``, ... ('' when unbounded)."""
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '≥'} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '≤'} {hi:g}")
    return " and ".join(parts)


def expectation(*, unit: str = "", lo=None, hi=None, lo_open: bool = False, hi_open: bool = False,
                allow_inf: bool = False, plural: bool = False) -> str:
    """The generated 'expected ...' text: ``a finite number > 0 s``, ``finite numbers in m``, ..."""
    rng = range_text(lo, hi, lo_open=lo_open, hi_open=hi_open)
    kind = ("numbers" if plural else "a number") if allow_inf else ("finite numbers" if plural else "a finite number")
    text = f"{kind} {rng}{(' ' + unit) if unit else ''}" if rng else f"{kind}{(' in ' + unit) if unit else ''}"
    return text + (" (inf for none)" if allow_inf else "")


def _with_unit(text: str, unit: str) -> str:
    return f"{text} {unit}" if unit else text


def number(value, what: str, *, error: type[ZerogError] = ZerogError, unit: str = "", lo=None, hi=None,
           lo_open: bool = False, hi_open: bool = False, allow_inf: bool = False, expected: str = "",
           **attrs) -> float:
    """``value`` as a float, or ``error`` saying ``WHAT = VALUE UNIT; expected ...``.

    Parameters
    ----------
    what : the object and field, e.g. ``"Servo bandwidth_hz"``.
    error : the ZerogError subclass to raise; ``attrs`` are passed to it.
    unit : shown after the value and the bounds.
    lo, hi, lo_open, hi_open : bounds (open: strict).
    allow_inf : ±inf is accepted (where the bounds allow it).
    expected : the expectation in words, instead of the generated one.

    >>> number(2, "Servo damping ζ", lo=0, lo_open=True)
    2.0
    >>> number(-1.0, "MinimumJerk duration", unit="s", lo=0, lo_open=True)
    Traceback (most recent call last):
    ...
    zerog.errors.ZerogError: MinimumJerk duration = -1.0 s; expected a finite number > 0 s
    """
    if not is_number(value):
        want = expected or expectation(unit=unit, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, allow_inf=allow_inf)
        raise error(f"{what} = {value!r} is not a number; expected {want}", **attrs)
    x = float(value)
    ok = not math.isnan(x) and (allow_inf or math.isfinite(x))
    if ok and lo is not None:
        ok = x > lo if lo_open else x >= lo
    if ok and hi is not None:
        ok = x < hi if hi_open else x <= hi
    if not ok:
        want = expected or expectation(unit=unit, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, allow_inf=allow_inf)
        raise error(f"{what} = {_with_unit(show(x), unit)}; expected {want}", **attrs)
    return x


def numbers(value, what: str, *, error: type[ZerogError] = ZerogError, unit: str = "", expected: str = "",
            **attrs) -> np.ndarray:
    """``value`` as a new float array (any shape) of finite real numbers, or ``error`` saying what is wrong.

    >>> numbers([0.0, float("nan")], "MinimumJerk q0", unit="rad or m")
    Traceback (most recent call last):
    ...
    zerog.errors.ZerogError: MinimumJerk q0 = (0.0, nan) rad or m holds NaN; expected finite numbers in rad or m
    """
    want = expected or expectation(unit=unit, plural=True)
    if value is None or isinstance(value, (str, bytes, bool)):
        raise error(f"{what} = {value!r} is not numeric; expected {want}", **attrs)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise error(f"{what} = {show(value)} is not a rectangular array of numbers; expected {want}", **attrs) from None
    if raw.dtype.kind not in "iuf":
        raise error(f"{what} = {show(value)} is not an array of real numbers; expected {want}", **attrs)
    arr = np.array(raw, dtype=float)
    if not np.isfinite(arr).all():
        bad = "" if arr.ndim == 0 else f" holds {'NaN' if np.isnan(arr).any() else 'inf'}"
        raise error(f"{what} = {_with_unit(show(arr), unit)}{bad}; expected {want}", **attrs)
    return arr


def bounded(arr: np.ndarray, what: str, *, error: type[ZerogError] = ZerogError, unit: str = "", lo=None, hi=None,
            lo_open: bool = False, hi_open: bool = False, **attrs) -> np.ndarray:
    """``arr`` (finite numbers, from :func:`numbers`) if every entry lies within the bounds, else ``error``."""
    ok = np.ones(arr.shape, bool)
    if lo is not None:
        ok &= arr > lo if lo_open else arr >= lo
    if hi is not None:
        ok &= arr < hi if hi_open else arr <= hi
    if not ok.all():
        want = expectation(unit=unit, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, plural=arr.ndim > 0)
        raise error(f"{what} = {_with_unit(show(arr), unit)}; expected {want}", **attrs)
    return arr
