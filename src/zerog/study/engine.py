"""One task of a study: a chunk of scenarios in, one row per scenario out.

This runs on a Dask worker (or in the calling process). Each scenario is the
base scenario's TOML with the sample's values set, validated by
:func:`zerog.scenario.from_data` exactly as a file would be, then run by the
study's engine:

- ``reference``: :func:`zerog.rig.simulate_rig` (adaptive DOP853, the reference)
  for a scenario with a rig, one scenario after another;
- ``batched``: every scenario of the chunk that shares the arm's structure
  advances together in the fixed-step integrator of :mod:`zerog.study.batched`;
- without a rig, either way: inverse dynamics in the scenario's field along the
  trajectory, batched over the scenarios that share arm and field, against orbit.

A scenario that fails (invalid values, a servo that diverges, a singular mass
matrix) is a row whose ``status`` is the message; the other rows are unaffected.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import StudyError, ZerogError
from ..scenario import from_data
from ..dynamics import inverse_dynamics
from ..fields import target_field

from .objectives import FREE_FLOATING, OBJECTIVES, columns, from_inverse, from_rig_result
from .batched import simulate_batch

__all__ = ["run_chunk", "objective_columns", "scenario_of", "engine_for"]


def objective_columns(st, n: int, cables: tuple[int, ...]) -> list[str]:
    return [c for o in st.objectives for c in columns(o, n, cables)]


def objective_of(column: str) -> str:
    """``peak_error_fraction_j2`` → ``peak_error_fraction``."""
    return column if column in OBJECTIVES else column.rsplit("_", 1)[0]


def structure(sc) -> tuple[int, tuple[int, ...]]:
    """(joints, suspended links) of a scenario: what fixes the columns."""
    cables = tuple(s.link for s in sc.rig.suspensions) if sc.rig is not None else ()
    return sc.arm.n, cables


def scenario_of(st, values):
    """The validated scenario of one sample (raises the scenario's own error if it is invalid)."""
    return from_data(st.scenario_data(values), file=st.base_file, base=st.base_dir)


def engine_for(st) -> str:
    if not st.has_rig:
        return "inverse"
    return "batched" if st.engine in ("auto", "batched") else "reference"


def _message(e: BaseException) -> str:
    s = str(e).strip().replace("\n", " ")
    return s if isinstance(e, ZerogError) else f"{type(e).__name__}: {s}"


def _g(sc) -> float:
    return sc.field.g  # a rig scenario's field is the rig's own (Rig.field), whose g > 0 the loader checked


def _inverse_rows(scs):
    """Objectives of field-only scenarios, batched over those sharing arm and field."""
    out = {}
    groups: dict = {}
    for i, sc in scs.items():
        groups.setdefault((sc.arm, sc.field, sc.t.size, sc.target_g), []).append(i)
    for (arm, field, _, g_t), idx in groups.items():
        refs = [scs[i].trajectory(scs[i].t) for i in idx]
        q, qd, qdd = (np.stack([r[k] for r in refs]) for k in range(3))  # (B, K, n)
        tau = inverse_dynamics(arm, field, q, qd, qdd)
        tau_o = inverse_dynamics(arm, target_field(g_t), q, qd, qdd)  # orbit, or the [target] the test is for
        for b, i in enumerate(idx):
            out[i] = from_inverse(tau[b], tau_o[b])
    return out


def _floating_row(sc) -> dict:
    """The free-floating objectives of one scenario (:func:`zerog.study.objectives.from_floating`): its motion on the
    ``[orbit]`` spacecraft under zero momentum (:func:`zerog.floating_orbit.run`, without the evidence run)."""
    # lazy: free-floating rows only; these load the floating kernels (numba)
    from .. import floating_orbit
    from ..dynamics import inverse_dynamics
    from ..fields import Orbit
    from .objectives import from_floating

    if sc.spacecraft is None:
        raise StudyError('the scenario\'s base is fixed; expected [orbit] base = "free-floating" for the '
                         "free-floating objectives")
    fo = floating_orbit.run(sc.arm, sc.spacecraft, sc.trajectory, sc.t, sc.orbit_step, evidence=False)
    q, qd, qdd = sc.trajectory(sc.t)
    return from_floating(fo, inverse_dynamics(sc.arm, Orbit(), q, qd, qdd))


def _reference_rows(scs):
    from ..rig import against_target, simulate_rig  # lazy: loads numba

    out = {}
    for i, sc in scs.items():
        t0 = time.perf_counter()
        try:
            rr = against_target(simulate_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=_g(sc)), sc.target_g)
            out[i] = from_rig_result(rr)
        except Exception as e:  # noqa: BLE001 - a failing scenario is a row with its message
            out[i] = _message(e)
        out[(i, "wall")] = time.perf_counter() - t0
    return out


def _batched_rows(scs, dt, tolerance):
    out = {}
    groups: dict = {}
    for i, sc in scs.items():
        groups.setdefault(_structure_key(sc), []).append(i)
    for idx in groups.values():
        t0 = time.perf_counter()
        res = simulate_batch([scs[i] for i in idx], dt=dt, tolerance=tolerance)
        wall = (time.perf_counter() - t0) / len(idx)
        for i, r in zip(idx, res):
            out[i] = r
            out[(i, "wall")] = wall
    return out


def _structure_key(sc):
    a = sc.arm
    return (a.n, tuple(bool(x) for x in a.revolute), a.convention, tuple(s.link for s in sc.rig.suspensions),
            sc.t.size, float(sc.t[0]), float(sc.t[-1]))


def run_chunk(st, ids, values, n: int, cables: tuple[int, ...]) -> dict:
    """Run the scenarios ``ids`` (their parameter ``values``, (k, d)) of study ``st``; columns as lists.

    ``n`` and ``cables`` are the base scenario's joints and suspended links (0-based),
    which fix the objective columns; a scenario whose structure differs is a failed row.
    """
    ids = [int(i) for i in ids]
    values = np.asarray(values, dtype=float).reshape(len(ids), -1)
    cols = objective_columns(st, n, cables)
    status = ["ok"] * len(ids)
    wall = [0.0] * len(ids)
    rows: dict[int, dict] = {}
    scs = {}
    for j, v in enumerate(values):
        t0 = time.perf_counter()
        try:
            sc = scenario_of(st, v)
            if structure(sc) != (n, cables):
                raise StudyError(f"the sample changes the arm's joints or the suspended links {structure(sc)}; "
                                 f"expected those of the base {(n, cables)}")
            scs[j] = sc
        except Exception as e:  # noqa: BLE001
            status[j] = "invalid scenario: " + _message(e)
        wall[j] = time.perf_counter() - t0
    kind = engine_for(st)
    try:
        if kind == "inverse":
            t0 = time.perf_counter()
            res = _inverse_rows(scs)
            for j in scs:
                res[(j, "wall")] = (time.perf_counter() - t0) / max(1, len(scs))
        elif kind == "reference":
            res = _reference_rows(scs)
        else:
            res = _batched_rows(scs, st.dt, st.engine_tolerance)
    except Exception as e:  # noqa: BLE001 - the whole batch failed: every row says why
        res = {j: _message(e) for j in scs}
    for j in scs:
        r = res.get(j, "no result")
        wall[j] += float(res.get((j, "wall"), 0.0))
        if isinstance(r, str):
            status[j] = r
        else:
            rows[j] = r
    if any(o in FREE_FLOATING for o in st.objectives):  # the arm on its free-floating spacecraft, row by row
        for j in list(rows):
            t0 = time.perf_counter()
            try:
                rows[j] = {**rows[j], **_floating_row(scs[j])}
            except Exception as e:  # noqa: BLE001 - a failing scenario is a row with its message
                status[j] = _message(e)
                del rows[j]
            wall[j] += time.perf_counter() - t0
    out = {"id": ids}
    for i, p in enumerate(st.parameters):
        out[p.name] = values[:, i].tolist()
    flat = {j: {c: v for o in st.objectives for c, v in zip(columns(o, n, cables), np.atleast_1d(r[o]).tolist())}
            for j, r in rows.items()}
    for c in cols:
        out[c] = [flat[j][c] if j in flat else float("nan") for j in range(len(ids))]
    for j in rows:  # a torque or angle that is not finite is a failure, said so (a fraction of a zero peak is NaN)
        bad = [c for c in cols if not np.isfinite(flat[j][c]) and OBJECTIVES[objective_of(c)][1] != "1"]
        if bad:
            status[j] = f"non-finite result in {', '.join(bad[:3])}"
    # the batched integrator's step-doubling estimate (zerog.study.batched.run_checked) and the step of the
    # run the row's objectives come from; a row still over engine.tolerance at the finest step is marked
    est = [float("nan")] * len(ids)
    step = [float("nan")] * len(ids)
    for j, r in rows.items():
        if "integration_error_est" in r:
            est[j], step[j] = r["integration_error_est"], r["engine_dt_s"]
            if r.get("integration_note") and status[j] == "ok":
                status[j] = r["integration_note"]
    out["integration_error_est"] = est
    out["engine_dt_s"] = step
    out["status"] = status
    out["wall_time_s"] = wall
    out["engine"] = [kind] * len(ids)
    return out
