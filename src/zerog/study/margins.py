"""Columns of a study's results table as arrays, and the requirements' margins (used by the analysis and the figures).

The margin of requirement ``x <= L`` is (L − x)/|L| (relative, so requirements on different objectives compare);
the worst margin is the minimum over the requirements and their columns; ≥ 0 where every requirement holds.
"""

from __future__ import annotations

import numpy as np

__all__ = ["worst_margin"]


def _col(table, name):
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)


def _ok(table):
    return np.asarray(table.column("status").to_pylist()) == "ok"


def worst_margin(st, table) -> np.ndarray:
    """Per row, the smallest relative margin of the requirements (NaN for failed rows)."""
    names = table.column_names
    m = np.full(table.num_rows, np.inf)
    for req in st.requirements:
        scale = abs(req.limit) if req.limit != 0 else 1.0
        for c in req.cols(names):
            with np.errstate(invalid="ignore"):
                m = np.minimum(m, req.margin(_col(table, c)) / scale)
    m[~_ok(table)] = np.nan
    return m
