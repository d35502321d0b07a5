"""Sobol indices through the study's own path, on models whose indices are known in closed form.

The study's plan comes from zerog's sampling code (:func:`zerog.study.execute.plan_table`, SALib's
Saltelli points mapped through each parameter's distribution), the model is evaluated here at those
values, and the results table goes through :func:`zerog.study.analysis.analyse`, which writes
``summary.json``'s ``sobol`` entry. The indices it reports are compared with the exact ones.

Tolerance: each index within 2.5 times its reported 95 % half-width (≈ 5 standard errors, since the
half-width is 1.96 σ). The half-width itself is checked against the plain Monte-Carlo standard error
of the same estimator, computed here from the sample (so a confidence interval inflated by a bug
cannot loosen the test), and the test checks it has the power to see a swap of first-order and
total indices: the tolerance is below the gap |S1 − ST| wherever that gap is not zero.
"""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats

from zerog.study.analysis import analyse
from zerog.study.execute import plan_table
from zerog.study.spec import loads_study

#: base samples N of the Saltelli plan (N·(D + 2) rows); a power of 2 for the Sobol' sequence
N_BASE = 4096
K_CONF = 2.5  # tolerance in units of the reported 95 % half-width

# keys of the base scenario the parameters are attached to: the scenarios are never run, only the plan is used
KEYS = ("rig.linear.bandwidth_hz", "rig.rotation.bandwidth_hz", "rig.boom_height")
COLUMN = "peak_error_Nm_j1"  # an objective column of the study; it holds the analytic model's values here


def _study(distributions: list[str], seed: int):
    params = "\n".join(f'[[parameter]]\nname = "x{i + 1}"\nkey = "{k}"\ndistribution = {d}\n'
                       for i, (k, d) in enumerate(zip(KEYS, distributions)))
    text = (f'base = "paper-rig"\nobjectives = ["peak_error_Nm"]\n[plan]\ntype = "saltelli"\nsamples = {N_BASE}\n'
            f"seed = {seed}\n{params}")
    return loads_study(text)


def _analyse(st, f, tmp_path):
    """The study's table for model f (rows in plan order, every row ok) and analyse()'s summary."""
    ids, X = plan_table(st)
    assert X.shape == (N_BASE * (len(st.parameters) + 2), len(st.parameters))
    y = f(X)
    cols = {"id": ids.tolist(), **{p.name: X[:, i].tolist() for i, p in enumerate(st.parameters)},
            COLUMN: y.tolist(), "status": ["ok"] * len(ids)}
    summary = analyse(st, pa.table(cols), None, tmp_path, [COLUMN])
    return X, y, summary["sobol"]["indices"][COLUMN]


def _mc_half_widths(y, d):
    """95 % half-widths of the Saltelli (2010) first-order and Jansen total estimators, from the plain
    Monte-Carlo standard error of their per-sample terms (SALib's row order for first and total order:
    blocks of d + 2 rows A, AB_1 … AB_d, B per base sample; the output centred as SALib does)."""
    Y = (y - y.mean()).reshape(-1, d + 2)
    A, B = Y[:, 0], Y[:, -1]
    V = np.var(np.r_[A, B])
    n = A.size
    s1, st = [], []
    for i in range(d):
        AB = Y[:, 1 + i]
        s1.append(1.96 * np.std(B * (AB - A), ddof=1) / math.sqrt(n) / V)
        st.append(1.96 * np.std(0.5 * (A - AB) ** 2, ddof=1) / math.sqrt(n) / V)
    return np.array(s1), np.array(st)


def _check(got, exact_s1, exact_st, y):
    names = [f"x{i + 1}" for i in range(len(exact_s1))]
    mc_s1, mc_st = _mc_half_widths(y, len(names))
    for i, nm in enumerate(names):
        g = got[nm]
        for key, exact, mc in (("S1", exact_s1[i], mc_s1[i]), ("ST", exact_st[i], mc_st[i])):
            conf = g[f"{key}_conf"]
            # the reported interval is the sampling error's, not a bug's: within a factor 2 of the MC one
            assert 0.5 * mc <= conf <= 2.0 * mc, (nm, key, conf, mc)
            tol = K_CONF * conf
            assert abs(g[key] - exact) <= tol, (nm, key, g[key], exact, tol)
        gap = abs(exact_s1[i] - exact_st[i])
        if gap > 0:  # power: reporting ST as S1 (or S1 as ST) would fail on this parameter
            assert K_CONF * max(g["S1_conf"], g["ST_conf"]) < gap, (nm, g, gap)


def test_ishigami_indices(tmp_path):
    """Ishigami function f = sin x1 + a·sin² x2 + b·x3⁴·sin x1, x_i ~ U(−π, π) independent, a = 7, b = 0.1
    (T. Ishigami & T. Homma, 1990; A. Saltelli et al., Global Sensitivity Analysis: The Primer, 2008).

    Derivation with E sin² x = 1/2, E sin⁴ x = 3/8, E x⁴ = π⁴/5, E x⁸ = π⁸/9 for x ~ U(−π, π):

    - E[f | x1] = sin x1·(1 + b·π⁴/5) + a/2, so V1 = (1 + b·π⁴/5)²/2;
    - E[f | x2] = a·sin² x2 (+ const), so V2 = a²·(3/8 − 1/4) = a²/8;
    - E[f | x3] = a/2 (E sin x1 = 0), so V3 = 0;
    - the x1-x3 interaction: sin x1·b·(x3⁴ − π⁴/5), V13 = (1/2)·b²·(π⁸/9 − π⁸/25) = 8·b²·π⁸/225;
      no other interaction (x2 enters additively);
    - V = V1 + V2 + V13 = 1/2 + b·π⁴/5 + b²·π⁸/18 + a²/8.

    S1 = (V1, V2, 0)/V, ST = (V1 + V13, V2, V13)/V: 0.3139, 0.4424, 0 and 0.5576, 0.4424, 0.2437.
    """
    a, b = 7.0, 0.1
    pi = math.pi
    V1 = (1 + b * pi**4 / 5) ** 2 / 2
    V2 = a**2 / 8
    V13 = 8 * b**2 * pi**8 / 225
    V = V1 + V2 + V13
    assert V == pytest.approx(0.5 + b * pi**4 / 5 + b**2 * pi**8 / 18 + a**2 / 8, rel=1e-14)
    s1 = np.array([V1, V2, 0.0]) / V
    st_ = np.array([V1 + V13, V2, V13]) / V
    # the literature's values, to the digits printed there
    np.testing.assert_allclose(s1, [0.3139, 0.4424, 0.0], atol=5e-5)
    np.testing.assert_allclose(st_, [0.5576, 0.4424, 0.2437], atol=5e-5)

    unif = f"{{ type = \"uniform\", low = {-pi!r}, high = {pi!r} }}"
    st = _study([unif] * 3, seed=4)

    def ishigami(X):
        assert X.min() >= -pi and X.max() <= pi  # the study's values, not the unit cube's
        return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])

    _, y, got = _analyse(st, ishigami, tmp_path)
    _check(got, s1, st_, y)


def test_linear_model_indices(tmp_path):
    """y = c + Σ w_i·x_i with independent inputs: every index, first-order and total, is w_i²·Var x_i / Σ_j w_j²·Var x_j.

    The inputs come through three kinds of distribution, whose variances are written out here:
    uniform(lo, hi): (hi − lo)²/12; normal(μ, σ): σ²; normal truncated to μ ± c·σ (symmetric):
    σ²·(1 − 2c·φ(c)/(2Φ(c) − 1)) (φ, Φ the standard normal density and distribution).
    """
    lo, hi = 2.0, 5.0
    mu, sd = -1.0, 0.4
    tm, tsd, c = 3.0, 1.0, 1.5
    var = np.array([(hi - lo) ** 2 / 12, sd**2,
                    tsd**2 * (1 - 2 * c * stats.norm.pdf(c) / (2 * stats.norm.cdf(c) - 1))])
    w = np.array([1.5, -4.0, 0.8])
    s = w**2 * var / np.sum(w**2 * var)
    dists = [f'{{ type = "uniform", low = {lo}, high = {hi} }}', f'{{ type = "normal", mean = {mu}, std = {sd} }}',
             f'{{ type = "truncated-normal", mean = {tm}, std = {tsd}, low = {tm - c * tsd}, high = {tm + c * tsd} }}']
    st = _study(dists, seed=11)
    X, y, got = _analyse(st, lambda X: 10.0 + X @ w, tmp_path)
    # the plan's values follow the distributions (the sample variance within 5 % of the exact one)
    np.testing.assert_allclose(np.var(X, axis=0), var, rtol=0.05)
    _check(got, s, s, y)
