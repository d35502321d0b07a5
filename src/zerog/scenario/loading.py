"""Scenario files in, :class:`Scenario` out: reading, parsing, validating, describing."""

from __future__ import annotations

import datetime
import difflib
import os
import stat
import tomllib
from dataclasses import dataclass, field as dc_field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..arm import Arm
from ..errors import ScenarioError, ZerogError
from ..fields import Field, Ground, Offload, Orbit, target_field, target_name
from . import checked
from .builtin import builtin_path, builtin_scenarios
from .motion import _check_mass_matrix, _engine_section, _log_section, _pedigree_section, _run_section, _trajectory
from .reader import MAX_FILE_BYTES, _Reader
from .orbit import orbit_section
from .rigfield import rig_field
from .sections import _arm, _field, target_section
from .text import _toml_error, check_structure, key_lines, show_value


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description : str
    arm : Arm
    field : the field of the test (Orbit, Ground or Offload)
    trajectory : a :mod:`zerog.trajectory` profile
    t : (K,) sample times, s
    method : "rnea" or "lagrange"
    compare : fields run beside it for comparison ("orbit", "ground")
    crosscheck : run MuJoCo beside the model
    source : where it came from (a path or "builtin:NAME")
    out : output folder from ``run.out`` (relative to the scenario file), or None
    notes : remarks on values that are valid but look like slips (printed by the CLI)
    kind : the trajectory type as written in the file ("uniform-acceleration", ...)
    lines : dotted key -> 1-based line in the file (for messages after loading)
    rig : the suspension rig of a ``[rig]`` section (:mod:`zerog.rig.config`), or None
    engine, engine_dt, engine_tolerance : the ``[engine]`` of a rig run: "auto", "batched" (the compiled
        integrator, :mod:`zerog.study.batched`) or "reference" (:func:`zerog.rig.simulate_rig`); its step, s,
        and its tolerance on the estimated integration error (fraction of each joint's peak torque)
    target_g : m/s², the ``[target] gravity`` the test stands for (0: orbit); an offload's δ is against its
        load, (m + M)·g − m·g_t (:func:`zerog.fields.weight_error`)
    spacecraft : the ``[orbit]`` table's free-floating :class:`~zerog.spacecraft.Spacecraft`, or None (the base
        held fixed on orbit, the default); ``orbit_step`` the RK4 step (s) of its run
    columns : the ``[log] columns`` map (:class:`zerog.groundtest.readers.ColumnMap`) ``zerog analyse`` reads a
        log of this rig with when ``--columns`` is not given, or None (its default columns)
    text : the TOML text it was read from ("" when built from data): the run's provenance records it

    The joints' friction and torque offsets are the arm's (``arm.links[k].viscous``, ``coulomb``,
    ``torque_offset``); :meth:`design_joint_params` gives them as the identification's design values.
    """

    name: str
    description: str
    arm: Arm
    field: Field
    trajectory: Any
    t: np.ndarray
    method: str
    compare: tuple[str, ...]
    crosscheck: bool
    source: str
    out: Path | None = None
    notes: tuple[str, ...] = ()
    kind: str = ""
    lines: dict = dc_field(default_factory=dict, repr=False)
    rig: Any = None
    columns: Any = None
    engine: str = "auto"
    engine_dt: float = 1e-3
    engine_tolerance: float = 1e-6
    target_g: float = 0.0
    spacecraft: Any = None
    orbit_step: float = 1e-3
    text: str = dc_field(default="", repr=False, compare=False)

    @property
    def target(self) -> Field:
        """The field the ground test is compared with: :class:`~zerog.Orbit` unless ``[target] gravity`` says
        otherwise (then :class:`~zerog.Ground` at that gravity; :func:`zerog.fields.target_field`)."""
        return target_field(self.target_g)

    def design_joint_params(self) -> dict:
        """The joints' friction and torque offsets as designed: {("j", j, name): value}, j 0-based, name one of
        "viscous" (N·m·s/rad), "coulomb" (N·m), "offset" (N·m) (N·s/m, N for a prismatic joint) — the keys
        :mod:`zerog.groundtest.identification` uses.

        >>> sc = load("paper")
        >>> sc.design_joint_params()[("j", 0, "coulomb")]
        0.0
        """
        out = {}
        for j, lk in enumerate(self.arm.links):
            out[("j", j, "viscous")] = float(lk.viscous)
            out[("j", j, "coulomb")] = float(lk.coulomb)
            out[("j", j, "offset")] = float(lk.torque_offset)
        return out


def loads_text(text: str, *, file: str = "<text>", base: str | Path | None = None) -> Scenario:
    """Parse and validate scenario TOML ``text``.

    ``file`` names it in messages; ``base`` is the folder relative paths in it
    are resolved against (the scenario file's folder; default: the current one).
    The text is parsed with :mod:`tomllib`, then validated by :func:`from_data`
    with the line of every key.
    """
    if "\x00" in text:
        raise ScenarioError(f"{file}: holds binary data (NUL bytes), not TOML text; expected a TOML scenario file",
                            file=file)
    check_structure(text, file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _toml_error(text, file, e) from None
    except RecursionError:
        raise ScenarioError(f"{file}: invalid TOML: arrays or tables nested too deeply", file=file) from None
    return replace(from_data(data, file=file, base=base, lines=key_lines(text)), text=text)


#: Deepest nesting of tables and lists :func:`from_data` accepts (a scenario needs 4).
MAX_DEPTH = 32
_SCALARS = (bool, int, float, str, datetime.date, datetime.time)  # datetime.datetime is a date


def _plain(v, key: str, file: str, depth: int = 0):
    """A copy of ``v`` holding TOML's types only: tuples become lists, NumPy scalars Python numbers."""
    if depth > MAX_DEPTH:
        raise ScenarioError(f"{file}: {key or 'the scenario'}: nested more than {MAX_DEPTH} deep; expected a "
                            "scenario's tables and lists", file=file, key=key)
    if isinstance(v, _SCALARS):
        return v
    if isinstance(v, np.generic) and isinstance(v.item(), (bool, int, float)):
        return v.item()
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if not isinstance(k, str):
                raise ScenarioError(f"{file}: {key or 'the scenario'}: has the key {k!r}, which is not text; "
                                    "expected text keys, as in TOML", file=file, key=key)
            out[k] = _plain(x, f"{key}.{k}" if key else k, file, depth + 1)
        return out
    if isinstance(v, (list, tuple)):
        return [_plain(x, f"{key}[{i}]", file, depth + 1) for i, x in enumerate(v, start=1)]
    raise ScenarioError(f"{file}: {key or 'the scenario'} = {type(v).__name__}: expected a TOML value (a number, "
                        "a text, true or false, a date, a list or a table)", file=file, key=key)


def from_data(data: dict, *, file: str = "<data>", base: str | Path | None = None,
              lines: dict[str, int] | None = None) -> Scenario:
    """Validate an already-parsed scenario (the dict :func:`tomllib.loads` returns).

    The same checks and messages as :func:`loads_text`; ``file`` names the
    scenario in them, ``base`` is the folder relative paths (``run.out``) are
    resolved against, and ``lines`` maps dotted keys to 1-based lines (as
    :func:`key_lines` gives) so messages can say ``FILE:LINE:``. A study
    varies keys on the dict and calls this for each variant; ``data`` is not
    modified. Besides TOML's own types, tuples (as lists) and NumPy scalars
    (as Python numbers) are accepted.

    Examples
    --------
    >>> import tomllib
    >>> d = tomllib.loads(builtin_path("paper").read_text())
    >>> d["field"]["unloading_error"] = -0.01
    >>> from_data(d).field.unloading_error
    -0.01
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{file}: is a {type(data).__name__}; expected a table of scenario keys (a dict)",
                            file=file)
    data = _plain(data, "", file)
    r = _Reader(file, dict(lines) if lines else {})
    if not data:
        where = builtin_path("paper")
        raise ScenarioError(f"{file}: holds no settings; expected a scenario with [arm], [field] and [trajectory] "
                            f"tables (an example: {where})", file=file)
    r.unknown(data, "", r.allowed(""))
    if file.startswith("builtin:"):
        default_name = file.split(":", 1)[1]
    else:
        default_name = "scenario" if file in ("<text>", "<data>") else Path(file).stem
    name = r.string(data, "name", default=default_name)
    if (not name.strip() or any(c in name for c in "/\\:") or name in (".", "..") or len(name) > 100
            or any(ord(c) < 32 for c in name)):
        raise r.bad("name", name, "a plain name of at most 100 characters, without / \\ : or control characters")
    description = r.string(data, "description")
    arm = _arm(r, data)
    if isinstance(data["arm"], dict) and "links" in data["arm"]:
        r.joints_text = f"arm.links gives {arm.n} link{'s' if arm.n != 1 else ''}"
    else:
        r.joints_text = f"the {arm.name} arm has {arm.n} joint{'s' if arm.n != 1 else ''}"
    r.target_g = target_section(r, data)
    rig = None
    if "rig" in data:  # one ground test, one field: the rig's (its reader uses this reader's messages)
        field, rig = rig_field(r, data, arm)
    else:
        field = _field(r, data, arm)
    traj, t, kind = _trajectory(r, data, arm, Path(base) if base is not None else None)
    method, compare, crosscheck, out = _run_section(r, data, Path(base) if base is not None else None)
    columns = _log_section(r, data, arm)
    _pedigree_section(r, data)  # checked here; the report reads it from the scenario text the run records
    engine = _engine_section(r, data, rig is not None)
    spacecraft, orbit_step = orbit_section(r, data)
    if rig is not None:
        from ..rig.config import check_rig_along  # lazy: not loaded by zerog check, run paper

        check_rig_along(r, rig, arm, traj(t)[0], t, field.g)
    _check_mass_matrix(r, arm, field, traj, t, data)
    return Scenario(name, description, arm, field, traj, t, method, compare, crosscheck, file, out,
                    tuple(r.notes), kind, r.lines, rig, columns, *engine, r.target_g, spacecraft, orbit_step)


_KINDS = ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _not_regular(p: Path, mode: int) -> ScenarioError | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return ScenarioError(f"{p}: is a folder; expected a scenario .toml file", file=str(p))
    kind = next((k for test, k in _KINDS if test(mode)), "not a regular file")
    return ScenarioError(f"{p}: is {kind}, not a regular file; expected a scenario .toml file", file=str(p))


def _too_large(p: Path, size: float | None) -> ScenarioError:
    cap = f"{MAX_FILE_BYTES // (1024 * 1024)} MB"
    what = f"is {size / 1e6:.1f} MB" if size is not None else f"holds more than {cap}"
    return ScenarioError(f"{p}: {what}, too large for a scenario; expected a TOML file of at most {cap}", file=str(p))


def read_bounded(p: Path) -> bytes:
    """The bytes of the regular file ``p``, at most :data:`MAX_FILE_BYTES` of them.

    Anything but a regular file (a FIFO, which would block; a device such as
    the zero device, which never ends) is refused before it is read, and the
    read itself stops past the cap whatever size the file reported.
    """
    err = _not_regular(p, os.stat(p).st_mode)  # follows a symlink to what it points at
    if err is None and os.stat(p).st_size > MAX_FILE_BYTES:
        err = _too_large(p, os.stat(p).st_size)
    if err is not None:
        raise err
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    try:
        err = _not_regular(p, os.fstat(fd).st_mode)  # swapped for something else since the stat
        if err is not None:
            raise err
        chunks, total = [], 0
        while True:
            b = os.read(fd, min(1 << 20, MAX_FILE_BYTES + 1 - total))
            if not b:
                return b"".join(chunks)
            chunks.append(b)
            total += len(b)
            if total > MAX_FILE_BYTES:
                raise _too_large(p, None)
    finally:
        os.close(fd)


def load(path_or_name: str | Path) -> Scenario:
    """Load a scenario file, or a packaged scenario by name (``"paper"``).

    Raises
    ------
    ScenarioError
        The file cannot be read, is not TOML, or holds a bad value.
    SingularMassMatrixError
        The arm's mass matrix is singular somewhere along the motion (a joint
        that moves no mass); it carries ``file``, ``line`` and ``key`` too.
    """
    p = Path(path_or_name)
    if not p.suffix and not p.exists() and str(path_or_name) in builtin_scenarios():
        text = builtin_path(str(path_or_name)).read_text(encoding="utf-8")
        return loads_text(text, file=f"builtin:{path_or_name}")
    try:
        raw = read_bounded(p)
    except FileNotFoundError:
        names = builtin_scenarios()
        close = difflib.get_close_matches(p.stem, names, n=1)
        hint = f" (did you mean the built-in {close[0]!r}?)" if close and str(p) != close[0] else ""
        raise ScenarioError(f"{p}: no such file{hint}; expected a scenario .toml file or a built-in name "
                            f"({', '.join(names)})", file=str(p)) from None
    except OSError as e:
        raise ScenarioError(f"{p}: cannot read it: {e.strerror or e}", file=str(p)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise ScenarioError(f"{p}:{line}: not a text file (byte {e.start} is not UTF-8); expected a TOML scenario "
                            "saved as UTF-8", file=str(p), line=line) from None
    if text.startswith("\ufeff"):  # a byte-order mark, as some editors write
        text = text[1:]
    return loads_text(text, file=str(p), base=p.parent)


# ---------------------------------------------------------------------------
# after loading: a one-line description, and checks that need the engines
# ---------------------------------------------------------------------------

_FIELD_NAMES = {Orbit: "orbit", Ground: "ground", Offload: "offload"}


def describe(sc: Scenario) -> str:
    """One line: ``paper — paper arm (3 joints), offload field (δ = -0.5 %, links 2, 3 suspended), ...``."""
    arm = sc.arm
    conv = ", modified D-H" if arm.convention == "modified" else ""
    a = f"{arm.name or 'custom'} arm ({arm.n} joint{'s' if arm.n != 1 else ''}{conv})"
    f = sc.field
    if isinstance(f, Orbit):
        fd = "orbit field (0 g)"
    elif isinstance(f, Ground):
        fd = f"ground field (g = {f.g:g} m/s²)"
    else:
        s = f.suspended if f.suspended is not None else tuple(range(arm.n))
        links = ("no link suspended" if not s else
                 f"link{'s' if len(s) > 1 else ''} {', '.join(str(k + 1) for k in s)} suspended")
        extra = ", vertical added mass" if f.added_mass_model == "vertical" else ""
        d = f.unloading_error
        if f.target_g > 0:  # δ as the file gives it: against the target load
            td = f.target_errors(arm)
            d = td[s[0]] if s and max(td[k] for k in s) - min(td[k] for k in s) <= 1e-12 else td
        if isinstance(d, float):
            ds = f"δ = {_percent(d)}"
        else:  # one δ per suspended link
            ds = "δ = " + ", ".join(f"{_percent(d[k])} (link {k + 1})" for k in s)
        if sc.rig is not None:  # one δ per suspension, with what it hangs
            dl = [d] * arm.n if isinstance(d, float) else list(d)
            refl = f.reflected_mass or (0.0,) * arm.n
            per = "; ".join(f"link {k + 1}: δ = {_percent(dl[k])}, hook {f.added_mass[k]:.4g} kg, reflected mass "
                            f"{refl[k]:.4g} kg" for k in s)
            fd = f"offload field derived from the rig ({per})"
        else:
            fd = f"offload field ({ds}, {links}{extra})"
    span = float(sc.t[-1] - sc.t[0])
    rig = ""
    if sc.rig is not None:
        links = ", ".join(str(s.link + 1) for s in sc.rig.suspensions)
        many = "s" if len(sc.rig.suspensions) > 1 else ""
        rig = f", on the suspension rig (cable{many} to link{many} {links})"
    target = ""
    if sc.target_g > 0:
        target = f", against the target {target_name(sc.target_g)} ({sc.target_g:g} m/s²; δ against its load)"
    return f"{sc.name} — {a}, {fd}{rig}{target}, {sc.kind or 'trajectory'} over {span:g} s, {sc.t.size} samples"


def _percent(d: float) -> str:
    """δ as a percentage, 4 significant digits; a δ within 1e-12 of 0 (rounding of a derived δ) is 0.

    >>> _percent(-0.005), _percent(-1.7e-17)
    ('-0.5 %', '0 %')
    """
    return "0 %" if abs(d) < 1e-12 else f"{d * 100:.4g} %"


#: MuJoCo's mjMINVAL: the smallest mass and inertia of a moving body it accepts (kg, kg·m²).
MUJOCO_MIN_MASS = 1e-15


#: The modules whose code decides whether MuJoCo accepts a scenario (zerog.scenario.checked).
_MUJOCO_CHECK_SOURCES = ("crosscheck/__init__.py", "crosscheck/mujoco.py", "crosscheck/mujoco_rig.py", "arm.py",
                         "fields.py", "rig/parts.py", "rig/geometry.py", "rig/sim.py")


def preflight(sc: Scenario, *, crosscheck: bool | None = None) -> None:
    """Checks that need an engine, done before anything is computed: MuJoCo must accept the arm.

    Raises
    ------
    ScenarioError
        At ``run.crosscheck`` when the cross-check is on and MuJoCo cannot
        model the arm (an inertia it refuses, the 'vertical' added mass).
    """
    crosscheck = sc.crosscheck if crosscheck is None else crosscheck
    if not crosscheck:
        return
    r = _Reader(sc.source, sc.lines)
    for j, lk in enumerate(sc.arm.links):  # MuJoCo refuses moving bodies lighter than mjMINVAL
        if 0 < lk.mass < MUJOCO_MIN_MASS:
            key = next((k for k in (f"arm.parameters.m{j + 1}", f"arm.links[{j + 1}].mass") if k in sc.lines), "arm")
            raise r.make(f"{r.where(key)}{key} = {show_value(lk.mass)}: MuJoCo cannot model a body this light "
                         f"(link {j + 1}); expected a mass of 0 or ≥ {MUJOCO_MIN_MASS:g} kg (MuJoCo's mjMINVAL), or "
                         "run.crosscheck = false (or --no-crosscheck) to run without it", key)
    rig = getattr(sc, "rig", None)
    mark = checked.mark("mujoco", (sc.arm, rig if rig is not None else sc.field), _MUJOCO_CHECK_SOURCES,
                        engines=("mujoco",))
    if checked.passed(mark):  # MuJoCo accepted this arm (rig) in an earlier process: it need not load again
        return
    try:
        if rig is not None:  # MuJoCo checks the rig run: can it model this rig?
            from ..crosscheck import mujoco_rig as zmr  # lazy: loads numba

            zmr.check_rig(sc.arm, rig)
        else:
            from ..crosscheck import mujoco as zm  # lazy: not loaded by zerog check

            zm.build(sc.arm, sc.field)
        checked.record(mark)
    except (ZerogError, ValueError) as e:
        given = "run" in sc.lines and "run.crosscheck" in sc.lines
        head = "run.crosscheck = true" if given else "run.crosscheck (on by default)"
        raise r.make(f"{r.where('run.crosscheck')}{head}: MuJoCo cannot model this scenario: {e}; expected an arm "
                     "MuJoCo accepts, or run.crosscheck = false (or --no-crosscheck) to run without it",
                     "run.crosscheck") from None
