"""The [trajectory] and [run] sections, and the checks along the motion (joint limits, mass matrix)."""

from __future__ import annotations

import math
import threading
from pathlib import Path
import os
import csv
import io
import stat
import hashlib

import numpy as np

from ..arm import Arm
from ..errors import JointLimitError, LogError, ScenarioError, SingularMassMatrixError, ZerogError
from ..fields import Field
from .. import trajectory as T
from ..dynamics import forward_dynamics, mass_matrix, singular_joint
from . import checked
from .reader import DEG, _and, _choices_text, _Reader
from .schema import allowed as schema_allowed, variants
from .sections import _joint_key, _joint_unit, _joint_vector
from .text import show_value


def _trajectory(r: _Reader, data: dict, arm: Arm, base: Path | None = None):
    kinds = variants("trajectory")
    sec = r.table(data, "trajectory", what=f"a [trajectory] table with type = {_choices_text(kinds)}")
    kind = r.string(sec, "trajectory.type", choices=set(kinds))
    r.variants["trajectory"] = kind
    allowed = r.allowed("trajectory")
    elsewhere = {}
    for other in kinds:
        keys = schema_allowed("trajectory", other)
        for k in keys - allowed:
            elsewhere.setdefault(k, []).append(other)
    elsewhere = {k: f"a {kind} trajectory has no {k} (only {_and(v)} ones do)" for k, v in elsewhere.items()}
    r.unknown(sec, "trajectory", allowed, elsewhere=elsewhere)
    n = arm.n
    if kind == "table":
        traj = _table(r, sec, arm, base)
        t0, t_end = traj.t0, traj.t_end
        samples = r.integer(sec, "trajectory.samples", default=0)
    else:
        samples = r.integer(sec, "trajectory.samples")
    if kind == "table":
        pass
    elif kind in ("cubic", "quintic"):
        times = r.vector(sec, "trajectory.times", None, per="(one per waypoint)")
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise r.bad(f"trajectory.times[{k + 1}]", sec["times"][k],
                            f"a time after trajectory.times[{k}] = {show_value(sec['times'][k - 1])}, in s",
                            hint="times must increase strictly")
        if "waypoints" in sec and "waypoints_deg" in sec:
            raise r.err("trajectory.waypoints", "is given twice, as waypoints and as waypoints_deg; expected only one")
        deg = "waypoints_deg" in sec
        wkey = "waypoints_deg" if deg else "waypoints"
        expected = f"a list of at least 2 postures, each a list of {n} numbers, in {_joint_unit(arm, 'pos', deg)}"
        if wkey not in sec:  # neither given: name both forms, as the other joint vectors do
            raise r.missing("trajectory.waypoints_deg",
                            f"a list of at least 2 postures, each a list of {n} numbers, in "
                            f"{_joint_unit(arm, 'pos', True)} (or trajectory.waypoints in "
                            f"{_joint_unit(arm, 'pos', False)})")
        wp = sec[wkey]
        if not isinstance(wp, list) or len(wp) < 2:
            raise r.bad(f"trajectory.{wkey}", wp, expected)
        W = np.array([r.vector_value(w, f"trajectory.{wkey}[{i + 1}]", n, unit=_joint_unit(arm, "pos", deg),
                                     per="(one per joint)", **r.item_bounds(f"trajectory.{wkey}"))
                      for i, w in enumerate(wp)])
        if deg:
            W = np.where(arm.revolute, W * DEG, W)
        if len(times) != len(W):
            raise r.bad("trajectory.times", sec["times"], f"{len(W)} times, one per waypoint, in s",
                        hint=f"found {len(times)} for {len(W)} waypoints")
        cls = T.Cubic if kind == "cubic" else T.Quintic
        try:
            traj = cls(times, W)
        except ZerogError as e:  # pragma: no cover - every value is checked above
            raise r.err("trajectory", str(e)) from None
        t0, t_end = float(times[0]), float(times[-1])
    else:
        q0 = _joint_vector(r, sec, "trajectory", "q0", arm, "pos")
        if kind == "trapezoidal":
            q1 = _joint_vector(r, sec, "trajectory", "q1", arm, "pos")
            v = _joint_vector(r, sec, "trajectory", "v_max", arm, "vel", positive=True)
            a = _joint_vector(r, sec, "trajectory", "a_max", arm, "acc", positive=True)
            try:
                traj = T.Trapezoidal(q0=q0, q1=q1, v_max=v, a_max=a)
            except ZerogError as e:  # pragma: no cover - every value is checked above
                raise r.err("trajectory", str(e)) from None
            duration = r.number(sec, "trajectory.duration", default=max(traj.t_end, 1e-3))
            t0, t_end = 0.0, max(duration, traj.t_end)
        else:
            duration = r.number(sec, "trajectory.duration")
            t0, t_end = 0.0, duration
            try:
                if kind == "uniform-acceleration":
                    qd0 = _joint_vector(r, sec, "trajectory", "qd0", arm, "vel", default=np.zeros(n))
                    qdd = _joint_vector(r, sec, "trajectory", "qdd", arm, "acc")
                    traj = T.UniformAcceleration(q0=q0, qdd=qdd, qd0=qd0, duration=duration)
                else:
                    q1 = _joint_vector(r, sec, "trajectory", "q1", arm, "pos")
                    traj = T.MinimumJerk(q0=q0, q1=q1, duration=duration)
            except ScenarioError:
                raise
            except ZerogError as e:  # pragma: no cover - every value is checked above
                raise r.err("trajectory", str(e)) from None
    t = np.array(traj.times) if kind == "table" and not samples else np.linspace(t0, t_end, samples)
    if not np.all(np.diff(t) > 0):
        raise r.bad("trajectory.samples", samples, f"fewer samples: {samples} times over {t_end - t0:g} s are not "
                                                   "distinct in double precision")
    try:
        traj.check_limits(arm, t)
    except JointLimitError as e:
        raise _limit_error(r, sec, kind, arm, e) from None
    return traj, t, kind


def _limit_error(r: _Reader, sec: dict, kind: str, arm: Arm, e: JointLimitError) -> ScenarioError:
    j = e.joint
    lk = arm.links[j]
    lo, hi = lk.limits
    show = (lambda x: f"{math.degrees(x):g}°") if lk.revolute else (lambda x: f"{x:g} m")  # noqa: E731
    src = r.limit_keys.get(j)
    lim = f"{show(lo)} … {show(hi)} for joint {j + 1}" + (f" ({src})" if src else "")
    first = "first sample" in str(e)
    q0k = _joint_key(sec, "q0", "pos")
    if kind == "table":
        return r.err("trajectory.file", f"{e}; expected a motion within the joint limits, {lim} (the table's "
                                        f"{'first row' if first else 'rows'})")
    if kind in ("cubic", "quintic"):
        wk = "waypoints_deg" if "waypoints_deg" in sec else "waypoints"
        if first:
            key = f"trajectory.{wk}[1][{j + 1}]"
            return r.make(f"{r.where(key)}{key} = {show_value(sec[wk][0][j])}: {e}; expected a start inside "
                          f"the limits, {lim}", key)
        fix = (f"keep trajectory.{wk}[…][{j + 1}] inside them, or add waypoints where the "
               f"{kind} spline overshoots")
    elif first:
        key = f"trajectory.{q0k}[{j + 1}]"
        return r.make(f"{r.where(key)}{key} = {show_value(sec[q0k][j])}: {e}; expected a start inside the limits, "
                      f"{lim}", key)
    elif kind == "uniform-acceleration":
        fix = f"shorten trajectory.duration or lower trajectory.{_joint_key(sec, 'qdd', 'acc')}[{j + 1}]"
    else:
        fix = f"keep trajectory.{_joint_key(sec, 'q1', 'pos')}[{j + 1}] inside them"
    return r.err("trajectory", f"{e}; expected a motion within the joint limits, {lim} ({fix})")


#: Largest motion table a scenario may name, bytes.
MAX_TABLE_BYTES = 256 * 1024 * 1024


def scenario_folder(base: Path | None) -> Path:
    """The folder a scenario's relative paths are resolved against (its file's; the current one for text)."""
    return Path(base) if base is not None else Path.cwd()


def _inside(r: _Reader, key: str, raw: str, base: Path | None) -> Path:
    """The path ``raw`` of ``key`` resolved against the scenario's folder, refused if it leads outside it.

    As for ``run.out``, a scenario reaches only into its own folder: a path that is absolute, starts with ~ or
    climbs out with .. (after symbolic links are followed) is refused.
    """
    if not raw.strip() or any(ord(c) < 32 for c in raw):
        raise r.bad(key, raw, "a file name or a path relative to the scenario's folder")
    folder = scenario_folder(base)
    p = Path(raw).expanduser()
    p = p if p.is_absolute() else folder / p
    real, top = Path(os.path.realpath(p)), Path(os.path.realpath(folder))
    if top not in real.parents:
        raise r.bad(key, raw, f"a file inside the scenario's folder {top}",
                    hint=f"it leads to {real}; copy the file into the scenario's folder")
    return real


_TABLE_UNITS = {"pos": (("rad", 1.0, "revolute"), ("deg", DEG, "revolute"), ("m", 1.0, "prismatic")),
                "vel": (("rad_s", 1.0, "revolute"), ("deg_s", DEG, "revolute"), ("m_s", 1.0, "prismatic")),
                "acc": (("rad_s2", 1.0, "revolute"), ("deg_s2", DEG, "revolute"), ("m_s2", 1.0, "prismatic"))}


def _table(r: _Reader, sec: dict, arm: Arm, base: Path | None):
    """``[trajectory] type = "table"``: read the CSV (trajectory.Table's docstring states the interpolation)."""
    key = "trajectory.file"
    raw = r.string(sec, key)
    p = _inside(r, key, raw, base)
    try:
        st = os.stat(p)
    except OSError as e:
        raise r.bad(key, raw, "a CSV file of the motion (t_s, q<k>_rad, ...)", hint=f"{p}: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise r.bad(key, raw, "a regular CSV file", hint=f"{p} is not a regular file")
    if st.st_size > MAX_TABLE_BYTES:
        raise r.bad(key, raw, f"a CSV file of at most {MAX_TABLE_BYTES // 2**20} MB", hint=f"{p} holds {st.st_size} bytes")
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise r.bad(key, raw, "a UTF-8 CSV file", hint=f"{p}: {e}") from None
    rows = [row for row in csv.reader(io.StringIO(text)) if row and not row[0].lstrip().startswith("#")]
    if len(rows) < 3:
        raise r.bad(key, raw, "a CSV file with a header row and at least 2 rows of numbers",
                    hint=f"{p} holds {max(len(rows) - 1, 0)} rows")
    header = [h.strip() for h in rows[0]]
    col = {h: i for i, h in enumerate(header)}
    n = arm.n

    def column(kind: str, prefix: str, j: int, required: bool):
        """The column of joint j (0-based) in SI, or None; its name chosen by the joint's kind."""
        joint = "revolute" if arm.links[j].revolute else "prismatic"
        names = [(f"{prefix}{j + 1}_{u}", f) for u, f, k in _TABLE_UNITS[kind] if k == joint]
        found = [(nm, f) for nm, f in names if nm in col]
        if len(found) > 1:
            raise r.bad(key, raw, f"one column for {prefix}{j + 1}", hint=f"{p} has {found[0][0]} and {found[1][0]}")
        if not found:
            if required:
                raise r.bad(key, raw, f"a CSV with the columns t_s and q1 … q{n} ({', '.join(nm for nm, _ in names)} "
                                      f"for joint {j + 1})", hint=f"{p} has {', '.join(header[:8])}"
                                                                    f"{' …' if len(header) > 8 else ''}")
            return None
        return found[0]

    if "t_s" not in col:
        raise r.bad(key, raw, "a CSV whose header names the time column t_s (s)", hint=f"{p} has {', '.join(header[:8])}")
    plan = {"t": [("t_s", 1.0)], "q": [column("pos", "q", j, True) for j in range(n)],
            "qd": [column("vel", "qd", j, False) for j in range(n)],
            "qdd": [column("acc", "qdd", j, False) for j in range(n)]}
    for name in ("qd", "qdd"):
        have = [c is not None for c in plan[name]]
        if any(have) and not all(have):
            missing = next(j for j, h in enumerate(have) if not h)
            raise r.bad(key, raw, f"{name} for every joint or for none", hint=f"{p} has no {name}{missing + 1} column")
        if not any(have):
            plan[name] = None
    if (plan["qd"] is None) != (plan["qdd"] is None):
        has, lacks = ("qd", "qdd") if plan["qd"] is not None else ("qdd", "qd")
        raise r.bad(key, raw, "both velocity and acceleration columns, or neither",
                    hint=f"{p} has {has} columns but no {lacks} columns; the quintic needs both")
    out = {}
    for name, cols in plan.items():
        if cols is None:
            continue
        arr = np.empty((len(rows) - 1, len(cols)))
        for jc, (nm, f) in enumerate(cols):
            ci = col[nm]
            for i, row in enumerate(rows[1:]):
                try:
                    x = float(row[ci])
                except (IndexError, ValueError):
                    x = math.nan
                if not math.isfinite(x):
                    cell = row[ci] if ci < len(row) else "(missing)"
                    raise r.bad(key, raw, "finite numbers in every row",
                                hint=f"{p}:{i + 2}: {nm} = {cell!r}")
                arr[i, jc] = x * f
        out[name] = arr
    t = out["t"][:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0])
        raise r.bad(key, raw, "times t_s increasing strictly, row by row",
                    hint=f"{p}:{i + 3}: t_s = {t[i + 1]!r} after {t[i]!r}")
    try:
        return T.Table(t, out["q"], qd=out.get("qd"), qdd=out.get("qdd"))
    except ZerogError as e:  # pragma: no cover - every value is checked above
        raise r.err(key, str(e)) from None


#: The first word of a ``[pedigree]`` value.
PEDIGREES = ("published", "measured", "assumed")


def _pedigree_section(r: _Reader, data: dict) -> dict:
    """``[pedigree]``: dotted key -> "published" | "measured" | "assumed" [": source"], checked; {} if none."""
    ped = r.table(data, "pedigree", required=False)
    for k, v in ped.items():
        kind = v.split(":", 1)[0].strip() if isinstance(v, str) else None
        if kind not in PEDIGREES or any(ord(c) < 32 for c in v):
            raise r.bad(f"pedigree.{k}", v, '"published", "measured" or "assumed", optionally followed by ": SOURCE"')
    return dict(ped)


def _log_section(r: _Reader, data: dict, arm: Arm):
    """``[log] columns``: the column map ``zerog analyse`` reads a log with (its ``--columns`` format), or None."""
    log = r.table(data, "log", required=False)
    r.unknown(log, "log", r.allowed("log"))
    if "columns" not in log:
        return None
    cols = log["columns"]
    if not isinstance(cols, dict):
        raise r.bad("log.columns", cols, 'a table of KEY = "CHANNEL[UNIT]", e.g. [log.columns] q1 = "enc1[deg]"')
    from ..groundtest.readers import ColumnMap  # lazy: not loaded by zerog check, run paper

    n = arm.n
    names = ["t"] + [f"q{k}" for k in range(1, n + 1)] + [f"tau{k}" for k in range(1, n + 1)] + ["topic", "group"]
    r.unknown(cols, "log.columns", names)
    for k, v in cols.items():
        if not isinstance(v, str) or not v.strip() or any(c in v for c in ",\n=") or any(ord(c) < 32 for c in v):
            raise r.bad(f"log.columns.{k}", v, 'a channel name as text, "NAME" or "NAME[UNIT]" (without , or =)')
        try:
            ColumnMap.parse(f"{k}={v}", n, where=f"log.columns.{k}")
        except LogError as e:
            problem, _, expected = str(e).partition("; expected ")
            problem = problem.rsplit("': ", 1)[-1]  # "log.columns.q1: 'q1=a[x]': angle unit 'x'" -> "angle unit 'x'"
            raise r.bad(f"log.columns.{k}", v, expected or "a channel name, NAME or NAME[UNIT]", hint=problem) from None
    return ColumnMap.parse(", ".join(f"{k}={v}" for k, v in cols.items()), n, where="log.columns")


def _run_section(r: _Reader, data: dict, base: Path | None):
    run = r.table(data, "run", required=False)
    r.unknown(run, "run", r.allowed("run"))
    method = r.string(run, "run.method")
    compare = run.get("compare", r.declared("run.compare").default)
    if not isinstance(compare, list):
        raise r.bad("run.compare", compare, 'a list drawn from "ground" and "orbit", e.g. ["orbit", "ground"]')
    for k, c in enumerate(compare, start=1):
        r.string_value(c, f"run.compare[{k}]", choices=r.declared("run.compare").choices)
    if len(set(compare)) != len(compare):
        raise r.bad("run.compare", compare, "each field at most once")
    crosscheck = r.boolean(run, "run.crosscheck")
    out = None
    if "out" in run:
        o = r.string(run, "run.out")
        if not o.strip() or "\x00" in o or any(ord(c) < 32 for c in o):
            raise r.bad("run.out", o, "a folder name or path")
        out = Path(o).expanduser()
        if not out.is_absolute() and base is not None:
            out = base / out
    return method, tuple(compare), crosscheck, out


def _engine_section(r: _Reader, data: dict, has_rig: bool) -> tuple[str, float, float]:
    """[engine]: (type, dt s, tolerance) of the rig-in-the-loop run; without a [rig], a note that it does nothing."""
    eng = r.table(data, "engine", required=False)
    r.unknown(eng, "engine", r.allowed("engine"))
    kind = r.string(eng, "engine.type", choices=r.declared("engine.type").choices)
    dt = r.number(eng, "engine.dt")
    tol = r.number(eng, "engine.tolerance")
    if eng and not has_rig:
        r.note("engine", "has no effect without a [rig] (it chooses the engine of the rig-in-the-loop run)")
    return kind, dt, tol


#: (arm, field, shape, digest of the postures) of motions whose mass matrix passed, most recent last: a
#: study's scenarios often share the arm, the field and the motion (only the rig's servos differ).
_MASS_OK: dict = {}
_MASS_OK_SIZE = 64
_MASS_OK_LOCK = threading.Lock()


#: The source files whose arithmetic decides the mass-matrix check (zerog.scenario.checked).
_MASS_CHECK_SOURCES = ("dynamics/__init__.py", "dynamics/rnea.py", "dynamics/_rnea_kernels.py", "dynamics/lagrange.py",
                       "arm.py", "fields.py")


def _check_mass_matrix(r: _Reader, arm: Arm, field: Field, traj, t: np.ndarray, data: dict) -> None:
    """The forward runs need M(q) positive definite along the motion: check it at (up to 2001 of) the samples."""
    ts = t if t.size <= 2001 else np.unique(np.concatenate([t[:: max(1, t.size // 2000)], t[-1:]]))
    q = np.ascontiguousarray(traj(ts)[0], dtype=float)
    try:
        key = (arm, field, q.shape, hashlib.blake2b(q.tobytes(), digest_size=16).digest())
        hash(key)
    except TypeError:  # an unhashable field or arm: no memory
        key = None
    with _MASS_OK_LOCK:
        if key is not None and key in _MASS_OK:
            return
    mark = checked.mark("mass", (arm, field, q), _MASS_CHECK_SOURCES, engines=("numba", "numpy"))
    if checked.passed(mark):  # passed in an earlier process: the kernels (numba) need not load
        return
    z = np.zeros_like(q)
    try:
        forward_dynamics(arm, field, q, z, z)
        if key is not None:
            with _MASS_OK_LOCK:
                _MASS_OK[key] = True
                while len(_MASS_OK) > _MASS_OK_SIZE:
                    _MASS_OK.pop(next(iter(_MASS_OK)))
        checked.record(mark)
        return
    except SingularMassMatrixError:
        pass
    s = singular_joint(mass_matrix(arm, field, q))  # the first joint with (almost) nothing to move
    k, j, pivot = (s.sample[0], s.joint, s.pivot) if s is not None else (0, arm.n - 1, 0.0)
    arm_sec = data.get("arm", {}) if isinstance(data.get("arm"), dict) else {}
    if "links" in arm_sec:
        key = f"arm.links[{j + 1}].mass"
        present = isinstance(arm_sec["links"], list) and "mass" in arm_sec["links"][j]
        value = arm_sec["links"][j].get("mass") if present else None
    elif "parameters" in arm_sec and isinstance(arm_sec["parameters"], dict) and f"m{j + 1}" in arm_sec["parameters"]:
        key, present, value = f"arm.parameters.m{j + 1}", True, arm_sec["parameters"][f"m{j + 1}"]
    else:
        key, present, value = "arm", False, None
    unit = "kg·m²" if arm.links[j].revolute else "kg"
    problem = (f"the mass matrix is singular at t = {ts[k]:g} s: joint {j + 1} moves (almost) no mass or inertia "
               f"(pivot {pivot:.3g} {unit}); expected mass or inertia on link {j + 1} or beyond"
               + (f", away from the joint {j + 1} axis" if arm.links[j].revolute else ""))
    params = arm_sec.get("parameters") if isinstance(arm_sec.get("parameters"), dict) else {}
    if present and isinstance(value, (int, float)) and value > 0 and params:
        # the mass is there: a length so small it puts two joints on one axis is the cause (l2 = 1e-308)
        lengths = {p: float(v) for p, v in params.items() if p[0] in "lR" and isinstance(v, (int, float))}
        size = max([abs(float(getattr(lk, a))) for lk in arm.links for a in ("a", "d")] + [1e-300])
        tiny = [p for p, v in lengths.items() if 0 < v < 1e-9 * size]
        if tiny:
            key, value = f"arm.parameters.{tiny[0]}", lengths[tiny[0]]
            problem = (f"the mass matrix is singular at t = {ts[k]:g} s: joint {j + 1} moves (almost) no mass or "
                       f"inertia (pivot {pivot:.3g} {unit}), a length this small puts joints on one axis; expected a "
                       f"length of at least 1e-09 of the arm's size ({size:g} m)")
    head = f"{key} = {show_value(value)}" if present else (f"{key} (not given, so 0)" if key != "arm" else key)
    raise r.make(f"{r.where(key)}{head}: {problem}", key, cls=SingularMassMatrixError)
