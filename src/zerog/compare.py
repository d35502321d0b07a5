"""How far one torque history sits from another: per-joint figures.

All functions take (K, n) arrays sampled at the same K times and return (n,)
arrays, one figure per joint, in N·m (N for prismatic joints).
"""

from __future__ import annotations

import numpy as np

__all__ = ["peak", "rms", "max_abs_diff", "max_rel_diff", "TORQUE_FLOOR"]

#: Absolute floor of the reference in a relative error, N·m (N): a difference is taken relative to
#: max(peak |reference|, TORQUE_FLOOR), so a reference that is (almost) zero, e.g. a static hold in
#: orbit, gives the difference over 1 µN·m instead of a meaningless 0/0 or 1.0.
TORQUE_FLOOR = 1e-6


def peak(tau: np.ndarray) -> np.ndarray:
    """max |τ_j(t)| per joint.

    >>> peak(np.array([[1.0, -3.0], [-2.0, 1.0]])).tolist()
    [2.0, 3.0]
    """
    return np.max(np.abs(tau), axis=0)


def rms(tau: np.ndarray) -> np.ndarray:
    """Root mean square of τ_j over the samples, per joint."""
    return np.sqrt(np.mean(np.square(tau), axis=0))


def max_abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """max |a_j(t) − b_j(t)| per joint."""
    return np.max(np.abs(a - b), axis=0)


def max_rel_diff(a: np.ndarray, b: np.ndarray, *, floor: float = TORQUE_FLOOR) -> np.ndarray:
    """max |a_j − b_j| relative to max(peak |b_j|, ``floor``) of the reference b, per joint.

    >>> max_rel_diff(np.array([[1.0], [2.1]]), np.array([[1.0], [2.0]])).round(6).tolist()
    [0.05]
    >>> max_rel_diff(np.array([[1e-15]]), np.array([[0.0]])).tolist()  # a hold in orbit: 1e-15 over the 1e-6 floor
    [1e-09]
    """
    return max_abs_diff(a, b) / np.maximum(peak(b), floor)
