"""Nothing `zerog check` accepts exhausts the machine in `zerog run` (issue #10 item 6).

`check` estimates samples, memory, forward-check steps, rig intervals and the derivation's size from the
scenario and refuses, at the key to change and with exit 2, what would pass the documented limits
(zerog.scenario.limits.LIMITS); `--allow-large` lifts them; `run` refuses the same before computing. Then the
heaviest scenarios that `check` accepts (each numeric key of the shipped scenarios at its declared bound) are run
under a memory limit (setrlimit) and a timeout.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from zerog.cli import app
from zerog.errors import ZerogError
from zerog.scenario import builtin_path, from_data, schema
from zerog.scenario.limits import check_limits
from helpers import HANG_S

runner = CliRunner()
PAPER = builtin_path("paper").read_text(encoding="utf-8")
RIG = builtin_path("paper-rig").read_text(encoding="utf-8")


def _write(tmp_path, text, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _long(text: str) -> str:
    """A 10⁶ s hold (no motion, so no joint limit is passed)."""
    return text.replace("duration = 20.0", "duration = 1e6").replace("qdd_deg_s2 = [0.5, -0.5, 1.0]",
                                                                     "qdd_deg_s2 = [0.0, 0.0, 0.0]")


def _line(text: str, start: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), start=1) if ln.startswith(start))


def _check(path, *args):
    return runner.invoke(app, ["check", str(path), *args])


def test_a_million_second_motion_is_refused_at_its_duration(tmp_path):
    """duration = 1e6 is within the key's bound but needs 2·10⁸ MuJoCo steps (5 ms each): refused by check."""
    p = _write(tmp_path, _long(PAPER))
    res = _check(p)
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {p}:{_line(PAPER, 'duration')}: trajectory.duration: a motion of 1e+06 s: the forward checks and "
                                 "the rig run integrate all of it (MuJoCo alone 2e+08 steps); expected at most "
                                 "10000 s")
    assert "--allow-large" in res.stderr
    assert _check(p, "--allow-large").exit_code == 0
    # the rig scenario too
    p = _write(tmp_path, _long(RIG), "r.toml")
    res = _check(p)
    assert res.exit_code == 2 and "trajectory.duration: a motion of 1e+06 s" in res.stderr, res.output


def test_rig_rates_and_bandwidths(tmp_path):
    """rate_hz = 1e9 (149 GiB) and bandwidth_hz = 1e300 are beyond their declared bounds; 1e5 Hz over 20 s is
    2·10⁶ loop intervals, beyond the limit of 2·10⁴."""
    p = _write(tmp_path, RIG.replace("rate_hz = 50.0", "rate_hz = 1e9"))
    res = _check(p)
    assert res.exit_code == 2
    assert res.stderr == f"error: {p}:{_line(RIG, 'rate_hz')}: rig.measurement.rate_hz = 1000000000.0: expected a number > 0 and ≤ 100000, in Hz\n"
    p = _write(tmp_path, RIG.replace("bandwidth_hz = 2.0", "bandwidth_hz = 1e300"))
    res = _check(p)
    assert res.stderr == f"error: {p}:{_line(RIG, 'bandwidth_hz')}: rig.rotation.bandwidth_hz = 1e+300: expected a number > 0 and ≤ 1000, in Hz\n"
    p = _write(tmp_path, RIG.replace("rate_hz = 50.0", "rate_hz = 1e5"))
    res = _check(p)
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {p}:{_line(RIG, 'rate_hz')}: rig.measurement.rate_hz: 100000 Hz over 20 s: 2e+06 sample "
                                 "intervals of the measure → command loop, each a restart of the integrator; expected "
                                 "at most 20000")


def _links(n: int) -> str:
    rows = []
    for i in range(n):
        rows.append(f"[[arm.links]]\na = 0.2\nalpha_deg = {90 if i % 2 else 0}\nmass = 1.0\ncom = [-0.1, 0.0, 0.0]\n"
                    "inertia = [0.01, 0.01, 0.01]\n")
    return "\n".join(rows)


def test_a_twelve_link_lagrange_arm_is_refused_at_run_method(tmp_path):
    text = (f"[arm]\n{_links(12)}\n[field]\ntype = \"orbit\"\n[trajectory]\ntype = \"minimum-jerk\"\n"
            f"q0 = {[0.0] * 12}\nq1 = {[0.1] * 12}\nduration = 1.0\nsamples = 11\n[run]\nmethod = \"lagrange\"\n"
            "crosscheck = false\n")
    p = _write(tmp_path, text)
    res = _check(p)
    assert res.exit_code == 2, res.output
    line = text.splitlines().index('method = "lagrange"') + 1
    assert res.stderr.startswith(f'error: {p}:{line}: run.method: "lagrange" on 12 joints: the symbolic derivation '
                                 "grows steeply")
    assert 'expected method = "rnea"' in res.stderr
    assert _check(p, "--allow-large").exit_code == 0


def test_run_refuses_before_computing(tmp_path):
    p = _write(tmp_path, _long(PAPER))
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 2 and "trajectory.duration: a motion of 1e+06 s" in res.stderr
    assert not out.exists() or not any(out.iterdir())  # nothing computed, nothing written


# ---------------------------------------------------------------------------
# the heaviest scenarios check accepts, run under a memory limit and a timeout
# ---------------------------------------------------------------------------

MEMORY_LIMIT = 6 * 1024**3  # address space of one `zerog run` (numba and MuJoCo reserve some)
TIMEOUT_S = HANG_S


def _numeric_leaves(d, path=()):
    for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
        if isinstance(v, (dict, list)):
            yield from _numeric_leaves(v, path + (k,))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            yield path + (k,)


def _generic(path) -> str:
    s = ""
    for k in path:
        s = s + "[]" if isinstance(k, int) else (f"{s}.{k}" if s else k)
    return s.replace("[][]", "[]")


def _fuzzed(seed: int = 0, tries: int = 400):
    """Scenarios a fuzzer makes from the shipped ones: 1 to 3 numeric keys set to values drawn log-uniformly
    between their own and their declared bound (the side of the bounds that costs), kept if check accepts them."""
    import random

    rnd = random.Random(seed)
    bases = {name: dict(_at_bound_specs(name)) for name in ("paper", "paper-rig")}
    for _ in range(tries):
        name = rnd.choice(sorted(bases))
        data = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
        picks = rnd.sample(sorted(bases[name]), rnd.randint(1, 3))
        labels = []
        for path in picks:
            hi = bases[name][path]
            parent = data
            for k in path[:-1]:
                parent = parent[k]
            old = parent[path[-1]]
            lo = max(abs(float(old)), 1e-3)
            v = lo * (max(hi, lo) / lo) ** rnd.random()
            parent[path[-1]] = int(v) if isinstance(old, int) else v
            labels.append(f"{_generic(path)}={parent[path[-1]]:.4g}")
        try:
            sc = from_data(data, file=f"{name}.toml")
            e = check_limits(sc)
        except ZerogError:
            continue
        yield f"{name}: " + ", ".join(labels), data, sc.rig is not None, e


def _at_bound_specs(name: str):
    """(path, declared upper bound) of each numeric key of a shipped scenario."""
    base = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
    variants = {"field": base["field"]["type"], "trajectory": base["trajectory"]["type"]}
    for path in _numeric_leaves(base):
        g = _generic(path)
        key = g[:-2] if g.endswith("[]") else g
        try:
            s = schema.spec(key, variants.get(key.split(".")[0], ""))
        except KeyError:
            continue
        hi = s.item[1] if s.item else s.hi
        if hi is not None and hi > 0:
            yield path, float(hi)


def _limited():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


@pytest.mark.skipif(sys.platform != "linux", reason="resource limits as on Linux")
def test_what_check_accepts_runs_within_memory_and_time(tmp_path):
    """Three fuzzed scenarios that check accepts (one with the rig): check, then run, under RLIMIT_AS and a timeout.

    Each run's estimate is within the limits by construction (check accepted it); the run must finish within
    TIMEOUT_S in MEMORY_LIMIT of address space, with a documented exit status (no traceback, no MemoryError).
    """
    from test_validation import dump_toml

    cases = []
    for label, data, has_rig, e in _fuzzed():
        if e.samples > 20_001 or e.duration_s > 200 or e.rig_intervals > 2_000 or e.rig_servo_periods > 200:
            continue  # the suite's time: the cases are capped (the limits bound the rest)
        if (has_rig and not any(c[2] for c in cases)) or (not has_rig and sum(not c[2] for c in cases) < 2):
            cases.append((label, data, has_rig))
        if len(cases) == 3:
            break
    assert len(cases) == 3 and any(c[2] for c in cases)
    zerog = [sys.executable, "-m", "zerog.cli"]
    for i, (label, data, _rig) in enumerate(cases):
        p = tmp_path / f"case{i}.toml"
        p.write_text(dump_toml(data), encoding="utf-8")
        for cmd in (["check", str(p)], ["run", str(p), "--out", str(tmp_path / f"out{i}")]):
            proc = subprocess.run(zerog + cmd, capture_output=True, text=True, timeout=TIMEOUT_S, cwd=tmp_path,
                                  preexec_fn=_limited)
            if cmd[0] == "check":
                assert proc.returncode == 0, (label, proc.stderr)
            assert proc.returncode >= 0, (label, cmd, proc.returncode)  # not killed by a signal
            assert "MemoryError" not in proc.stderr and "internal error" not in proc.stderr, (label, proc.stderr)
            assert "Traceback" not in proc.stderr, (label, proc.stderr)
