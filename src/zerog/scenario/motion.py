"""The [trajectory] and [run] sections, and the checks along the motion (joint limits, mass matrix)."""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np

from ..arm import Arm
from ..errors import JointLimitError, ScenarioError, SingularMassMatrixError, ZerogError
from ..fields import Field
from .reader import DEG, _and, _choices_text, _Reader
from .schema import allowed as schema_allowed, variants
from .sections import _joint_key, _joint_unit, _joint_vector
from .text import show_value


def _trajectory(r: _Reader, data: dict, arm: Arm):
    from .. import trajectory as T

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
    samples = r.integer(sec, "trajectory.samples")
    if kind in ("cubic", "quintic"):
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
        if wkey not in sec:
            raise r.missing(f"trajectory.{wkey}", expected)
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
    t = np.linspace(t0, t_end, samples)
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


#: (arm, field, shape, digest of the postures) of motions whose mass matrix passed, most recent last: a
#: study's scenarios often share the arm, the field and the motion (only the rig's servos differ).
_MASS_OK: dict = {}
_MASS_OK_SIZE = 64
_MASS_OK_LOCK = threading.Lock()


def _check_mass_matrix(r: _Reader, arm: Arm, field: Field, traj, t: np.ndarray, data: dict) -> None:
    """The forward runs need M(q) positive definite along the motion: check it at (up to 2001 of) the samples."""
    import hashlib

    from ..dynamics import forward_dynamics, mass_matrix, singular_joint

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
    z = np.zeros_like(q)
    try:
        forward_dynamics(arm, field, q, z, z)
        if key is not None:
            with _MASS_OK_LOCK:
                _MASS_OK[key] = True
                while len(_MASS_OK) > _MASS_OK_SIZE:
                    _MASS_OK.pop(next(iter(_MASS_OK)))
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
