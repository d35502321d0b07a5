"""Sampling plans: the study's parameter values, one row per scenario.

- ``grid``: every combination of the parameters' values (the first parameter
  varies slowest);
- ``random``: points of the unit cube from numpy's PCG64 seeded with ``plan.seed``;
- ``latin-hypercube`` and ``sobol`` (scrambled): :mod:`scipy.stats.qmc`, seeded;
- ``saltelli``: SALib's Saltelli extension of the Sobol' sequence
  (``SALib.sample.sobol.sample``, first and total order, N·(D + 2) rows), seeded.

A point u ∈ (0, 1) of the cube becomes a value through the parameter: a range
uniformly between its ends (log-uniformly for spacing "log"), a list by index
(⌊u·len⌋), a distribution by its inverse CDF (scipy.stats).
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

from ..errors import StudyError

from .spec import Parameter, Study

__all__ = ["unit_points", "to_values", "sample_values", "plan_size"]


def unit_points(plan: str, d: int, samples: int, seed: int) -> np.ndarray:
    """(N, d) points of the unit cube for a non-grid plan."""
    if plan == "random":
        return np.random.default_rng(seed).random((samples, d))
    from scipy.stats import qmc

    if plan == "latin-hypercube":
        return qmc.LatinHypercube(d=d, seed=seed).random(samples)
    if plan == "sobol":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy warns when N is not a power of 2
            return qmc.Sobol(d=d, scramble=True, seed=seed).random(samples)
    if plan == "saltelli":
        from SALib.sample import sobol as salib_sobol

        problem = {"num_vars": d, "names": [f"x{i}" for i in range(d)], "bounds": [[0.0, 1.0]] * d}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return salib_sobol.sample(problem, samples, calc_second_order=False, scramble=True, seed=seed)
    raise StudyError(f"unknown plan {plan!r}")  # pragma: no cover - the study reader checks it


def to_values(p: Parameter, u: np.ndarray) -> np.ndarray:
    """Map points u ∈ [0, 1] of one axis to the parameter's values (study units)."""
    u = np.clip(np.asarray(u, dtype=float), 1e-12, 1 - 1e-12)
    if p.distribution is not None:
        from scipy import stats

        k, q = p.distribution.kind, p.distribution.params
        if k == "uniform":
            return q["low"] + u * (q["high"] - q["low"])
        if k == "normal":
            return stats.norm.ppf(u, loc=q["mean"], scale=q["std"])
        a, b = (q["low"] - q["mean"]) / q["std"], (q["high"] - q["mean"]) / q["std"]
        return stats.truncnorm.ppf(u, a, b, loc=q["mean"], scale=q["std"])
    if p.bounds is not None:
        lo, hi = p.bounds
        if p.spacing == "log":
            return np.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        return lo + u * (hi - lo)
    vals = np.asarray(p.values, dtype=float)
    return vals[np.minimum((u * len(vals)).astype(int), len(vals) - 1)]


def sample_values(st: Study) -> np.ndarray:
    """(N, d) parameter values of every scenario of the study, in the study file's units."""
    if st.plan == "grid":
        return np.array(list(itertools.product(*[p.values for p in st.parameters])), dtype=float)
    u = unit_points(st.plan, len(st.parameters), st.samples, st.seed)
    return np.column_stack([to_values(p, u[:, i]) for i, p in enumerate(st.parameters)])


def plan_size(st: Study) -> int:
    """How many scenarios the study's plan makes (the rows of :func:`sample_values`), without sampling it:
    a grid the product of its parameters' numbers of values, ``saltelli`` N·(D + 2) (first and total order),
    every other plan ``plan.samples``."""
    if st.plan == "grid":
        return math.prod(len(p.values) for p in st.parameters)
    if st.plan == "saltelli":
        return st.samples * (len(st.parameters) + 2)
    return st.samples
