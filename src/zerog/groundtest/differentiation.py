"""Joint rates and accelerations from measured angles: a Savitzky–Golay smoothing differentiator.

The angles of each joint are fitted, in a sliding window of ``2m + 1``
samples, by a polynomial of degree ``p`` (least squares), and the fit's value,
slope and curvature at the window's centre are q, q̇ and q̈ there
(Savitzky & Golay 1964; ``scipy.signal.savgol_filter``). It is a linear-phase
FIR filter: no lag, a flat pass band, and a low-pass cut-off that the window
sets.

Bandwidth
---------
The cut-off is chosen from the sample rate f_s: ``f_c = min(f_s / 25, 10 Hz)``
unless given. The half-width that gives it follows Schafer's approximation of
the −3 dB frequency of a Savitzky–Golay smoother (R. W. Schafer, "What is a
Savitzky–Golay filter?", IEEE Signal Processing Magazine 28(4), 2011, eq. 12):
f_c ≈ (p + 1) / (3.2·m − 4.6) · f_s/2. The cut-off reported is then the one of
the window actually used, measured from its coefficients' frequency response
(not the approximation).

What it adds
------------
- bias: a component at frequency f is scaled by the smoother's response
  H(f) (≈ 1 well below f_c), so q̇ and q̈ of the motion's content below f_c
  are kept;
- noise: white angle noise of standard deviation σ_q comes out with standard
  deviations σ_q·‖c_d‖ (c_d: the window's coefficients for derivative d,
  ``noise_gain``); ``sigma_q`` estimates σ_q from the residual q − q_smooth;
- edges: the first and last m samples (where the window does not fit) are
  dropped (``trimmed``);
- velocity reversals: where a joint's speed changes sign, Coulomb friction
  makes q̈ jump, which no smoother follows; samples within a window
  (m + 2 samples) of a reversal of any joint are marked not ``valid`` for
  identification. A reversal is a change of sign between samples where
  |q̇| exceeds 5 times its noise (at least 1e-3 rad/s), so a joint at rest does
  not flicker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import LogError

__all__ = ["Derivatives", "differentiate", "default_cutoff_hz", "savgol_cutoff_hz", "reversal_mask"]


def default_cutoff_hz(rate_hz: float) -> float:
    """f_c = min(f_s / 25, 10 Hz)."""
    return min(rate_hz / 25.0, 10.0)


def savgol_cutoff_hz(window: int, polyorder: int, rate_hz: float) -> float:
    """−3 dB frequency (Hz) of the Savitzky–Golay smoother (derivative 0), from its coefficients' response."""
    from scipy.signal import freqz, savgol_coeffs

    c = savgol_coeffs(window, polyorder)
    w, h = freqz(c, worN=8192, fs=rate_hz)
    a = np.abs(h)
    below = np.flatnonzero(a < 1.0 / math.sqrt(2.0))
    return float(w[below[0]]) if below.size else float(rate_hz / 2)


@dataclass(frozen=True, eq=False)
class Derivatives:
    """Smoothed q, q̇, q̈ on the log's time base less ``trimmed`` samples at each end.

    Attributes
    ----------
    t : (K,) s;  q (K, n) rad;  qd (K, n) rad/s;  qdd (K, n) rad/s²
    index : (K,) indices of these samples in the log
    window : samples in the window (2m + 1);  polyorder : p
    cutoff_hz : −3 dB frequency of the smoother actually used
    noise_gain : (3,) ‖c_0‖, ‖c_1‖ (1/s), ‖c_2‖ (1/s²): output std per unit white angle noise std
    sigma_q : (n,) rad, angle noise estimated from the residual q − q_smooth (corrected for the smoother's own gain)
    trimmed : m, samples dropped at each end
    valid : (K,) bool, False within m + 2 samples of a velocity reversal of any joint
    reversals : (n,) number of velocity reversals of each joint
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    index: np.ndarray
    window: int
    polyorder: int
    rate_hz: float
    cutoff_hz: float
    noise_gain: np.ndarray
    sigma_q: np.ndarray
    trimmed: int
    valid: np.ndarray
    reversals: np.ndarray

    def describe(self) -> dict:
        """The differentiator as stated in summary.json."""
        return {
            "method": "Savitzky-Golay smoothing differentiator (scipy.signal.savgol_filter)",
            "window_samples": self.window, "window_s": self.window / self.rate_hz, "polyorder": self.polyorder,
            "sample_rate_hz": self.rate_hz, "cutoff_hz": self.cutoff_hz,
            "noise_gain": {"q": float(self.noise_gain[0]), "qd_per_s": float(self.noise_gain[1]),
                           "qdd_per_s2": float(self.noise_gain[2])},
            "angle_noise_estimate_rad": [float(x) for x in self.sigma_q],
            "rate_noise_estimate_rad_s": [float(x) for x in self.sigma_q * self.noise_gain[1]],
            "acceleration_noise_estimate_rad_s2": [float(x) for x in self.sigma_q * self.noise_gain[2]],
            "trimmed_samples_each_end": self.trimmed,
            "velocity_reversals": [int(x) for x in self.reversals],
            "samples_near_reversals_excluded": int(np.sum(~self.valid)),
        }


def differentiate(t, q, *, cutoff_hz: float | None = None, polyorder: int = 4) -> Derivatives:
    """q̇ and q̈ of uniformly sampled angles ``q`` (K, n) at times ``t`` (K,) s.

    Parameters
    ----------
    cutoff_hz : the smoother's target −3 dB frequency, Hz (default :func:`default_cutoff_hz`)
    polyorder : degree p of the local polynomial (≥ 2 for q̈)
    """
    from scipy.signal import savgol_coeffs, savgol_filter

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or t.shape != (q.shape[0],):
        raise LogError(f"differentiate: t has shape {t.shape} and q {q.shape}; expected (K,) and (K, n)")
    h = np.diff(t)
    if t.size < 3 or not np.all(h > 0) or np.max(np.abs(h - h.mean())) > 1e-6 * h.mean():
        raise LogError("differentiate: expected at least 3 uniformly spaced, increasing times (read the log with "
                       "zerog.groundtest.read_log, which resamples)")
    if polyorder < 2:
        raise LogError(f"differentiate: polyorder = {polyorder}; expected ≥ 2 (q̈ needs a curvature)")
    dt = float(h.mean())
    fs = 1.0 / dt
    fc = default_cutoff_hz(fs) if cutoff_hz is None else float(cutoff_hz)
    if not 0 < fc < fs / 2:
        raise LogError(f"differentiate: cutoff {fc:g} Hz; expected between 0 and the Nyquist frequency {fs / 2:g} Hz")
    m = max(int(round(((polyorder + 1) / (fc / (fs / 2)) + 4.6) / 3.2)), polyorder // 2 + 1)
    window = 2 * m + 1
    if window > q.shape[0] // 2:
        raise LogError(f"differentiate: the {fc:g} Hz cut-off needs a {window}-sample window; the log has "
                       f"{q.shape[0]} samples, expected at least {2 * window}")
    qs = savgol_filter(q, window, polyorder, deriv=0, axis=0, mode="interp")
    qd = savgol_filter(q, window, polyorder, deriv=1, delta=dt, axis=0, mode="interp")
    qdd = savgol_filter(q, window, polyorder, deriv=2, delta=dt, axis=0, mode="interp")
    c0 = savgol_coeffs(window, polyorder)
    gains = np.array([np.linalg.norm(c0), np.linalg.norm(savgol_coeffs(window, polyorder, deriv=1, delta=dt)),
                      np.linalg.norm(savgol_coeffs(window, polyorder, deriv=2, delta=dt))])
    sl = slice(m, q.shape[0] - m)
    resid = (q - qs)[sl]
    # white noise σ gives residual variance σ²·(1 − 2c₀[m] + ‖c₀‖²) = σ²·(1 − c₀[m]) (c₀ is a projection row)
    sigma_q = np.sqrt(np.mean(resid**2, axis=0) / max(1.0 - c0[m], 1e-12))
    valid, reversals = reversal_mask(qd[sl], np.maximum(5 * sigma_q * gains[1], 1e-3), m + 2)
    return Derivatives(t=t[sl], q=qs[sl], qd=qd[sl], qdd=qdd[sl], index=np.arange(q.shape[0])[sl], window=window,
                       polyorder=polyorder, rate_hz=fs, cutoff_hz=savgol_cutoff_hz(window, polyorder, fs),
                       noise_gain=gains, sigma_q=sigma_q, trimmed=m, valid=valid, reversals=reversals)


def reversal_mask(qd, threshold, margin: int):
    """(valid (K,), reversals (n,)): False from ``margin`` samples before the last |q̇_j| > threshold
    ahead of a change of sign to ``margin`` samples after the first one past it."""
    K, n = qd.shape
    valid = np.ones(K, bool)
    count = np.zeros(n, int)
    for j in range(n):
        big = np.flatnonzero(np.abs(qd[:, j]) > threshold[j])
        if big.size < 2:
            continue
        sg = np.sign(qd[big, j])
        flips = np.flatnonzero(sg[1:] != sg[:-1])
        count[j] = flips.size
        for f in flips:
            valid[max(big[f] - margin, 0):big[f + 1] + margin + 1] = False
    return valid, count


def smoothing_noise_std(x, window: int, polyorder: int) -> np.ndarray:
    """(n,) the white-noise std of uniformly sampled signals ``x`` (K, n) from their Savitzky–Golay smoothing
    residual: var(x − x_smooth) = σ²·(1 − c₀[m]) for white noise (c₀ the smoother's coefficients, m the window's
    centre), edges left out. An upper estimate: content of the signal above the smoother's cut-off counts as noise."""
    from scipy.signal import savgol_coeffs, savgol_filter

    x = np.asarray(x, float)
    m = window // 2
    xs = savgol_filter(x, window, polyorder, deriv=0, axis=0, mode="interp")
    c0 = savgol_coeffs(window, polyorder)
    r = (x - xs)[m:x.shape[0] - m]
    return np.sqrt(np.mean(r**2, axis=0) / max(1.0 - c0[m], 1e-12))
