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

from .errors import ArgumentError, ZerogError

__all__ = [
    "is_number",
    "number",
    "range_text",
    "numbers",
    "require_arm",
]


def is_number(value) -> bool:
    """True for a real scalar (int, float, numpy scalar) that is not a bool."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def range_text(lo=None, hi=None, *, lo_open: bool = False, hi_open: bool = False) -> str:
    """``'> 0'``, ``'≥ 0 and < 1'``, ... ('' when unbounded)."""
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '≥'} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '≤'} {hi:g}")
    return " and ".join(parts)


def _value_text(x, unit: str) -> str:
    return f"{x!r}{(' ' + unit) if unit else ''}"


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
    allow_inf : +inf (or -inf, if no bound excludes it) is accepted.
    expected : the expectation in words, instead of the generated one.
    """
    u = f" {unit}" if unit else ""
    if not is_number(value):
        want = expected or f"a number{(' in ' + unit) if unit else ''}"
        raise error(f"{what} = {value!r} is not a number; expected {want}", **attrs)
    x = float(value)
    ok = not math.isnan(x) and (allow_inf or math.isfinite(x))
    if ok and lo is not None:
        ok = x > lo if lo_open else x >= lo
    if ok and hi is not None:
        ok = x < hi if hi_open else x <= hi
    if not ok:
        if not expected:
            rng = range_text(lo, hi, lo_open=lo_open, hi_open=hi_open)
            kind = "a number" if allow_inf else "a finite number"
            expected = f"{kind}{(' ' + rng + u) if rng else (' in ' + unit if unit else '')}"
            if allow_inf:
                expected += " (inf for none)"
        raise error(f"{what} = {_value_text(x, unit)}; expected {expected}", **attrs)
    return x


def numbers(value, what: str, *, error: type[ZerogError] = ZerogError, unit: str = "", shape=None,
            expected: str = "", **attrs) -> np.ndarray:
    """``value`` as a float array of finite numbers (of ``shape``, if given; -1 for any length)."""
    want = expected or f"finite numbers{(' in ' + unit) if unit else ''}"
    if isinstance(value, (str, bytes)) or isinstance(value, bool):
        raise error(f"{what} = {value!r} is not numeric; expected {want}", **attrs)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{what} = {value!r} is not an array of numbers; expected {want}", **attrs) from None
    if shape is not None and (arr.ndim != len(shape) or any(s not in (-1, a) for s, a in zip(shape, arr.shape))):
        dims = ", ".join("K" if s == -1 else str(s) for s in shape)
        raise error(f"{what} has shape {arr.shape}; expected ({dims}{',' if len(shape) == 1 else ''}) {want}", **attrs)
    if not np.isfinite(arr).all():
        raise error(f"{what} = {value!r} holds NaN or inf; expected {want}", **attrs)
    return arr


def require_arm(arm, what: str = "arm") -> None:
    """Raise :class:`~zerog.errors.ArgumentError` unless ``arm`` is a :class:`zerog.Arm`."""
    from .arm import Arm

    if not isinstance(arm, Arm):
        hint = f" (for a catalogue arm by name: zerog.get_arm({arm!r}))" if isinstance(arm, str) else ""
        text = repr(arm)
        text = text if len(text) <= 80 else text[:77] + "..."
        raise ArgumentError(f"{what} = {text}; expected a zerog.Arm{hint}")
