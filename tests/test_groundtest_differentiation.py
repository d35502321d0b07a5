"""The Savitzky–Golay differentiator against analytic derivatives: the error it adds, quantified.

Reference: q = A·sin(2πft) + B·t², whose q̇ = 2πfA·cos(2πft) + 2Bt and q̈ = −(2πf)²A·sin(2πft) + 2B by hand.
"""

import math

import numpy as np
import pytest

from zerog.errors import LogError
from zerog.groundtest.differentiation import default_cutoff_hz, differentiate

FS = 200.0
A, F, B = 0.5, 0.4, 0.02


def signal(t):
    w = 2 * math.pi * F
    q = A * np.sin(w * t) + B * t**2
    qd = w * A * np.cos(w * t) + 2 * B * t
    qdd = -w * w * A * np.sin(w * t) + 2 * B
    return q, qd, qdd


def test_noise_free_error_is_small():
    """Well below the cut-off (0.4 Hz against 8 Hz) the smoother's bias is under 3e-5 of the q̇ and q̈ amplitudes.

    (Measured when written: 1.0e-5 and 0.7e-5 with the 43-sample window at 200 Hz.)"""
    t = np.arange(0, 10, 1 / FS)
    q, qd, qdd = signal(t)
    d = differentiate(t, np.column_stack([q, -q]))
    assert d.cutoff_hz == pytest.approx(default_cutoff_hz(FS), rel=0.15)
    i = d.index
    amp_qd, amp_qdd = 2 * math.pi * F * A, (2 * math.pi * F) ** 2 * A
    assert np.max(np.abs(d.qd[:, 0] - qd[i])) < 3e-5 * amp_qd
    assert np.max(np.abs(d.qdd[:, 0] - qdd[i])) < 3e-5 * amp_qdd
    np.testing.assert_allclose(d.qdd[:, 1], -d.qdd[:, 0])
    assert d.trimmed == (d.window - 1) // 2 and d.t.size == t.size - 2 * d.trimmed


def test_noise_gain_predicts_the_error():
    """With white angle noise σ the q̇, q̈ errors have std σ·‖c_1‖, σ·‖c_2‖ (±10 %), and σ is estimated (±10 %)."""
    rng = np.random.default_rng(7)
    t = np.arange(0, 30, 1 / FS)
    q, qd, qdd = signal(t)
    sigma = 2e-4
    Q = q[:, None] + rng.normal(0, sigma, (t.size, 4))
    d = differentiate(t, Q)
    i = d.index
    e_qd = d.qd - qd[i, None]
    e_qdd = d.qdd - qdd[i, None]
    assert np.std(e_qd) == pytest.approx(sigma * d.noise_gain[1], rel=0.1)
    assert np.std(e_qdd) == pytest.approx(sigma * d.noise_gain[2], rel=0.1)
    np.testing.assert_allclose(d.sigma_q, sigma, rtol=0.1)
    info = d.describe()
    assert info["cutoff_hz"] == d.cutoff_hz and info["window_samples"] == d.window
    assert info["acceleration_noise_estimate_rad_s2"][0] == pytest.approx(sigma * d.noise_gain[2], rel=0.1)


def test_stated_cutoff_is_the_half_power_point():
    """A sine at the stated cut-off comes out of the smoother with amplitude 1/√2 (±2 %)."""
    t = np.arange(0, 20, 1 / FS)
    d0 = differentiate(t, np.column_stack([np.sin(t)]))
    fc = d0.cutoff_hz
    d = differentiate(t, np.sin(2 * math.pi * fc * t)[:, None])
    amp = np.max(np.abs(d.q[d.window:-d.window, 0]))
    assert amp == pytest.approx(1 / math.sqrt(2), rel=0.02)


def test_bad_input():
    t = np.arange(0, 1, 0.01)
    with pytest.raises(LogError, match="uniformly spaced"):
        differentiate(np.r_[t[:10], t[11:]], np.zeros((t.size - 1, 1)))
    with pytest.raises(LogError, match="needs a .*-sample window"):
        differentiate(t[:20], np.zeros((20, 1)))
    with pytest.raises(LogError, match="polyorder = 1"):
        differentiate(t, np.zeros((t.size, 1)), polyorder=1)


def test_reversals_marked():
    """cos(2π·0.4t) over 10 s: q̇ ∝ −sin changes sign at t = k/(2·0.4) = 1.25 s, 2.5 s, …: 7 reversals inside;
    a joint at rest with noise has none."""
    t = np.arange(0, 10, 1 / FS)
    rng = np.random.default_rng(1)
    q = np.column_stack([np.cos(2 * math.pi * 0.4 * t), 1e-4 * rng.normal(size=t.size)])
    d = differentiate(t, q)
    assert d.reversals.tolist() == [7, 0]
    for k in range(1, 8):
        i = np.argmin(np.abs(d.t - k * 1.25))
        assert not d.valid[i - d.trimmed - 1:i + d.trimmed + 2].any()
    assert d.valid.mean() > 0.5
