"""Results as data frames and datasets: every series of timeseries.csv comes back, same numbers, same units.

The reference is the ``timeseries.csv`` that a ``zerog run`` in a separate process wrote for the built-in
``paper`` scenario and for a 2-s version of ``paper-rig`` (the rig in the loop with its MuJoCo twin). The
same scenarios are computed in this process, and their results' ``to_dataframe()`` / ``to_xarray()`` must
give back each column of the file: the same name (unit included), the same numbers (the run is a pure
function of the scenario, and the CSV holds floats at repr precision, so they agree to rounding), and for
the Dataset the unit as an attribute and the number along its named dimension, by the naming rule the
README states for the file — parsed here by this test's own regular expression, not by zerog's.
"""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import HANG_S

SHORT_RIG = "paper-rig-2s"


def _read_csv(path: Path):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="session")
def written_runs(tmp_path_factory, paper_run):
    """{name: (scenario file or name, header, table)} from `zerog run` subprocesses, once a session (the paper's is
    conftest's ``paper_run``, shared with test_run.py)."""
    from zerog.scenario import builtin_path

    tmp = tmp_path_factory.mktemp("tables")
    text = Path(builtin_path("paper-rig")).read_text(encoding="utf-8")
    text = text.replace("duration = 20.0", "duration = 2.0").replace("samples = 2001", "samples = 201")
    text = text.replace('name = "paper-rig"', f'name = "{SHORT_RIG}"')
    rig_file = tmp / f"{SHORT_RIG}.toml"
    rig_file.write_text(text, encoding="utf-8")
    out = {"paper": ("paper", *_read_csv(paper_run[0] / "timeseries.csv"))}
    for name, arg in ((SHORT_RIG, str(rig_file)),):
        proc = subprocess.run([sys.executable, "-m", "zerog.cli", "run", arg, "--out", str(tmp / name)],
                              capture_output=True, text=True, timeout=HANG_S, cwd=tmp)
        assert proc.returncode == 0, proc.stderr
        out[name] = (arg, *_read_csv(tmp / name / "timeseries.csv"))
    return out


@pytest.fixture(scope="session")
def computed(written_runs):
    from zerog import job
    from zerog.scenario import load

    # the forward checks write nothing to timeseries.csv: left out here
    return {name: job.compute(load(arg), forward_check=False) for name, (arg, _, _) in written_runs.items()}


def _close(a, b, what):
    """Equal to the CSV's rounding: floats written with repr come back exactly, so a few ulps of the column."""
    scale = max(float(np.max(np.abs(b))), 1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=4 * np.finfo(float).eps * scale, err_msg=what)


UNIT_NAMES = {"rad": "rad", "m": "m", "rad_s": "rad/s", "m_s": "m/s", "rad_s2": "rad/s²", "m_s2": "m/s²",
              "Nm": "N·m", "N": "N", "deg": "deg"}
# the naming rule of timeseries.csv, as the README states it: series, 1-based number, the rest, the unit
COLUMN = re.compile(r"^(?P<base>q|qd|qdd|tau|budget|cable|carriage)(?P<k>\d+)(?:_(?P<rest>.*?))?_"
                    r"(?P<unit>rad_s2|m_s2|rad_s|m_s|Nm|N|rad|m|deg)$")
TORQUE_PARTS = ("inertial", "coriolis", "gravity", "external")
BUDGET_PARTS = ("residual_gravity", "added_inertia", "cable_angle", "friction", "remainder")


def _selection(column: str):
    """(variable, {dimension: coordinate}, unit suffix) where `column` lies in the Dataset."""
    if column.startswith("boom_"):
        stem, _, unit = column.rpartition("_")
        for u in ("rad_s2", "rad_s"):
            if column.endswith("_" + u):
                stem, unit = column[: -len(u) - 1], u
        return stem, {}, unit
    m = COLUMN.match(column)
    assert m, f"column {column!r} does not follow the documented naming"
    base, k, rest, unit = m["base"], int(m["k"]), m["rest"], m["unit"]
    dim = "cable" if base in ("cable", "carriage") else "joint"
    sel = {dim: k}
    if base == "tau" and rest and rest.rsplit("_", 1)[-1] in TORQUE_PARTS and "_" in rest:
        head, part = rest.rsplit("_", 1)
        return f"tau_{head}_parts", {**sel, "part": part}, unit
    if base == "budget" and rest in BUDGET_PARTS:
        return "budget_parts", sel, unit  # the part dimension's name is looked up by the caller
    return base if not rest else f"{base}_{rest}", sel, unit


@pytest.mark.parametrize("name", ["paper", SHORT_RIG])
def test_dataframe_gives_back_every_column(written_runs, computed, name):
    _, header, table = written_runs[name]
    df = computed[name].to_dataframe()
    assert df.index.name == header[0] == "t_s"
    assert list(df.columns) == header[1:]
    _close(df.index.to_numpy(), table[:, 0], "t_s")
    for i, c in enumerate(header[1:], start=1):
        _close(df[c].to_numpy(), table[:, i], c)
    long = computed[name].to_dataframe(form="long")
    assert len(long) == table.shape[0] * (len(header) - 1)
    one = long[long["column"] == header[-1]]
    _close(one["value"].to_numpy(), table[:, -1], "long form")


@pytest.mark.parametrize("name", ["paper", SHORT_RIG])
def test_xarray_gives_back_every_column_with_its_unit(written_runs, computed, name):
    _, header, table = written_runs[name]
    ds = computed[name].to_xarray()
    _close(ds["time"].to_numpy(), table[:, 0], "time")
    assert ds["time"].attrs["units"] == "s"
    for i, c in enumerate(header[1:], start=1):
        var, sel, unit = _selection(c)
        if var == "budget_parts":
            sel = {**sel, "budget_part": COLUMN.match(c)["rest"]}
        da = ds[var].sel(sel)
        assert da.dims == ("time",), (c, da.dims)
        _close(da.to_numpy(), table[:, i], c)
        assert ds[var].attrs["csv_unit"].split(",")[0] == unit, c  # the paper arm is all revolute: one unit
        assert ds[var].attrs["units"] == UNIT_NAMES.get(unit, unit), c


def test_the_parts_of_a_result_and_a_rig_run(written_runs, computed):
    """The pieces (the model's Result, the RigResult with its budget) give back their own columns of the file."""
    _, header, table = written_runs["paper"]
    test = computed["paper"].test
    df = test.to_dataframe()
    for c in df.columns:
        _close(df[c].to_numpy(), table[:, header.index(c)], c)
    assert {"tau1_offload_model_Nm", "tau3_offload_gravity_Nm", "qdd2_rad_s2"} <= set(df.columns)
    ds = test.to_xarray()
    assert dict(ds.sizes) == {"time": 2001, "joint": 3, "part": 4}
    _, header, table = written_runs[SHORT_RIG]
    rr = computed[SHORT_RIG].rig
    df = rr.to_dataframe()
    assert "budget2_cable_angle_Nm" in df.columns and "cable3_tension_N" in df.columns
    for c in df.columns:
        _close(df[c].to_numpy(), table[:, header.index(c)], c)
    ds = rr.to_xarray()
    assert list(ds["cable"].to_numpy()) == [2, 3] and list(ds["part"].to_numpy()) == list(BUDGET_PARTS)
    # the budget's parts add up to its total (the run's own closure, stated in summary.json)
    gap = float(np.max(np.abs(ds["budget_parts"].sum("part") - ds["budget_total"])))
    assert gap <= 1e-9 * float(np.max(np.abs(ds["budget_total"])))


def test_html_summaries_show_peaks_and_verdicts(computed):
    jr = computed[SHORT_RIG]
    h = jr._repr_html_()
    assert "rig_torque_vs_mujoco" in h and "passed" in h and "peak" in h
    assert "cable_angle" in jr.rig._repr_html_()
    assert "peak |τ|" in jr.test._repr_html_()
    assert set(jr.checks_dataframe()["passed"]) == {True}


def test_study_results_wide_long_and_dataset(tmp_path):
    """A study folder's table (written here by hand, as zerog.study.results.write_results writes it) read back:
    the wide frame is results.csv's table indexed by id; the long form has one row per scenario and objective
    column, with the joint or cable its name's suffix gives (``_j2`` → joint 2, ``_link3`` → cable 3); the Dataset
    puts each objective over (scenario, joint | cable) with its unit."""
    import json

    import pyarrow as pa

    from zerog.study.results import read_results, write_results

    table = pa.table({"id": [0, 1, 2], "delta": [-0.01, -0.005, 0.0],
                      "peak_error_fraction_j1": [0.1, 0.05, 0.0], "peak_error_fraction_j2": [0.2, 0.1, 1e-12],
                      "max_cable_angle_deg_link2": [1.0, 2.0, 3.0], "max_cable_angle_deg_link3": [4.0, 5.0, 6.0],
                      "budget_closure_Nm": [1e-12, 2e-12, 3e-12], "status": ["ok", "ok", "ok"]})
    write_results(tmp_path, table)
    (tmp_path / "summary.json").write_text(json.dumps({"study": "hand", "plan": "grid", "parameters": ["delta"]}))
    res = read_results(tmp_path)
    wide = res.to_dataframe()
    assert wide.index.name == "id" and list(wide.columns) == table.column_names[1:]
    long = res.to_dataframe(form="long")
    assert len(long) == 3 * 5  # 5 objective columns, 3 scenarios
    row = long[(long["column"] == "max_cable_angle_deg_link3") & (long["id"] == 1)].iloc[0]
    assert (row["objective"], row["cable"], row["unit"], row["value"], row["delta"]) == \
        ("max_cable_angle_deg", 3, "deg", 5.0, -0.005)
    assert long[long["column"] == "peak_error_fraction_j2"]["joint"].tolist() == [2, 2, 2]
    ds = res.to_xarray()
    assert ds["peak_error_fraction"].dims == ("scenario", "joint") and list(ds["joint"].values) == [1, 2]
    assert float(ds["peak_error_fraction"].sel(scenario=1, joint=2)) == 0.1
    assert float(ds["max_cable_angle_deg"].sel(scenario=2, cable=2)) == 3.0
    assert ds["max_cable_angle_deg"].attrs["units"] == "deg" and ds["budget_closure_Nm"].dims == ("scenario",)
    assert "hand" in res._repr_html_()
