"""One home for errors: every error raised on purpose is a specific ZerogError, which is a ValueError.

Regression tests for issue #10 item 13 (library errors that were numpy's,
scipy's or Python's own) and item 9 (finite inputs giving NaN silently), and
for issue #14's "one home for errors": the classes defined in other modules
are the ones in ``zerog.errors``.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import zerog
from zerog import errors
from zerog.simulate import PD, OpenLoop, forward, inverse

SRC = Path(zerog.__file__).parent
ARM = zerog.paper_arm()
Z3 = [0.0, 0.0, 0.0]


def test_zerog_error_is_a_value_error():
    assert issubclass(errors.ZerogError, ValueError)
    assert issubclass(errors.OutputError, OSError) and issubclass(errors.ArgumentError, TypeError)
    assert issubclass(errors.NameLookupError, KeyError)
    # a KeyError prints its message quoted; the zerog one prints it as written
    assert str(errors.NameLookupError("no parameter 'x'")) == "no parameter 'x'"


def test_error_classes_live_in_errors_and_old_imports_still_work():
    from zerog.crosscheck.mujoco import CrosscheckError
    from zerog.dynamics.lagrange import StructureMismatchError
    from zerog.export import ExportError
    from zerog.fields import FieldError
    from zerog.rig import RigError

    assert CrosscheckError is errors.CrosscheckError and StructureMismatchError is errors.StructureMismatchError
    assert ExportError is errors.ExportError and FieldError is errors.FieldError and RigError is errors.RigError
    # no exception class is defined anywhere else in the package
    outside = []
    for path in SRC.rglob("*.py"):
        if path.name == "errors.py" and path.parent == SRC:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and any(
                    isinstance(b, ast.Name) and (b.id.endswith("Error") or b.id in ("Exception", "ValueError"))
                    for b in node.bases):
                outside.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name}")
    assert outside == []


MODULES = sorted(str(p.relative_to(SRC)) for p in SRC.rglob("*.py"))


def test_the_source_rules_see_every_module():
    """The parsed rules below run on every module of the package, the ones added later included."""
    assert len(MODULES) > 60 and "study/engine.py" in MODULES and "groundtest/identification.py" in MODULES


@pytest.mark.parametrize("module", MODULES)
def test_no_bare_builtin_or_base_error_raised_on_purpose(module):
    """Parsed, not grepped: every ``raise X(...)`` in every module names a specific zerog error.

    (An ``OSError`` of a system call wrapper, ``report/outdir.py``, is the builtin a system call raises.)
    """
    bare = {"ValueError", "TypeError", "KeyError", "IndexError", "RuntimeError", "ZerogError", "Exception",
            "ArithmeticError", "LookupError", "AssertionError"}
    tree = ast.parse((SRC / module).read_text(encoding="utf-8"))
    found = [f"{module}:{n.lineno} {n.exc.func.id}" for n in ast.walk(tree)
             if isinstance(n, ast.Raise) and isinstance(n.exc, ast.Call) and isinstance(n.exc.func, ast.Name)
             and n.exc.func.id in bare]
    assert found == []


# ---------------------------------------------------------------------------
# issue #10 item 13: what users hit
# ---------------------------------------------------------------------------


def test_mismatched_batch_shapes_are_a_shape_error():
    with pytest.raises(zerog.ShapeError, match=r"q \(2, 3\), qd \(4, 3\), qdd \(3,\) do not broadcast"):
        zerog.inverse_dynamics(ARM, zerog.Orbit(), np.zeros((2, 3)), np.zeros((4, 3)), Z3)
    with pytest.raises(zerog.ShapeError, match=r"tau \(5, 3\) do not broadcast"):
        zerog.forward_dynamics(ARM, zerog.Ground(), np.zeros((2, 3)), Z3, np.zeros((5, 3)))
    with pytest.raises(zerog.ShapeError, match="do not broadcast"):
        zerog.decompose(ARM, zerog.Ground(), np.zeros((2, 3)), np.zeros((4, 3)), Z3)


def test_unknown_method_is_an_option_error():
    with pytest.raises(zerog.OptionError, match=r"method = 'bogus'; expected 'rnea' \(Newton–Euler\) or 'lagrange'"):
        zerog.inverse_dynamics(ARM, zerog.Orbit(), Z3, Z3, Z3, method="bogus")
    with pytest.raises(zerog.SimulationError, match=r"method = 'bogus'; expected one of scipy's solve_ivp methods"):
        forward(ARM, zerog.Orbit(), Z3, Z3, (0.0, 1.0), OpenLoop(lambda t: np.zeros(3)), method="bogus")
    with pytest.raises(zerog.OptionError, match="convention = 'dh'"):
        zerog.puma560("dh")


def test_arm_given_as_a_string_says_how_to_get_one():
    for call in (lambda: zerog.inverse_dynamics("paper", zerog.Orbit(), Z3, Z3, Z3),
                 lambda: zerog.forward_dynamics("paper", zerog.Orbit(), Z3, Z3, Z3),
                 lambda: zerog.mass_matrix("paper", zerog.Orbit(), Z3),
                 lambda: zerog.fk("paper", Z3),
                 lambda: inverse("paper", zerog.Orbit(), zerog.UniformAcceleration(Z3, Z3, duration=1.0), [0.0, 1.0])):
        with pytest.raises(zerog.ArgumentError, match=r"arm = 'paper'; expected a zerog.Arm \(.*get_arm\('paper'\)"):
            call()
    with pytest.raises(zerog.FieldError, match="field = 'orbit'; expected zerog.Orbit()"):
        zerog.inverse_dynamics(ARM, "orbit", Z3, Z3, Z3)


def test_t_eval_outside_the_span_is_a_zerog_error():
    with pytest.raises(zerog.SimulationError, match=r"t_eval spans 0.0 … 2.0 s, outside t_span = \(0.0, 1.0\) s"):
        forward(ARM, zerog.Orbit(), Z3, Z3, (0.0, 1.0), OpenLoop(lambda t: np.zeros(3)), t_eval=[0.0, 2.0])
    with pytest.raises(zerog.SimulationError, match=r"t\[2\] = 0.5 s follows 1.0 s"):
        inverse(ARM, zerog.Orbit(), zerog.UniformAcceleration(Z3, Z3, duration=1.0), [0.0, 1.0, 0.5])


def test_gains_checked_when_the_controller_is_built():
    hold = zerog.UniformAcceleration(Z3, Z3, duration=1.0)
    with pytest.raises(zerog.SimulationError, match=r"PD kp = -1.0; expected finite gains ≥ 0"):
        PD(hold, kp=-1.0, kd=1.0)
    with pytest.raises(zerog.SimulationError, match=r"^PD kd = nan; expected finite gains ≥ 0"):
        PD(hold, kp=1.0, kd=math.nan)
    ctrl = PD(hold, kp=[1.0, 2.0], kd=1.0)
    with pytest.raises(zerog.ShapeError, match="PD kp has 2 values; expected a scalar or 3"):
        ctrl(0.0, np.zeros(3), np.zeros(3))


def test_unknown_parameter_and_symbol_names():
    with pytest.raises(zerog.ArgumentError, match=r"unknown parameter\(s\) \['L2'\]"):
        zerog.paper_arm(L2=1.0)


# ---------------------------------------------------------------------------
# issue #10 item 9: finite but huge inputs
# ---------------------------------------------------------------------------


def test_huge_finite_inputs_raise_non_finite_error_not_nan():
    """q̇ = 1e200: the centrifugal terms ~ m·l·q̇² = 1e400 overflow; the answer is an error, not NaN."""
    with pytest.raises(zerog.NonFiniteError, match=r"torque came out as .* from finite inputs .*qd up to 1e\+200"):
        zerog.inverse_dynamics(ARM, zerog.Orbit(), Z3, [1e200, 1e200, 0.0], Z3)
    with pytest.raises(zerog.NonFiniteError, match="joint acceleration came out as"):
        zerog.forward_dynamics(ARM, zerog.Orbit(), Z3, [1e200, 1e200, 0.0], Z3)
    # large but representable values still compute: τ = M·q̈ is linear, 1e150 × O(1) inertia is finite
    tau = zerog.inverse_dynamics(ARM, zerog.Orbit(), Z3, Z3, [1e150, 0.0, 0.0])
    assert np.isfinite(tau).all() and tau[0] > 1e150


def test_forward_run_with_overflowing_torques_keeps_the_partial_result():
    with pytest.raises(zerog.IntegrationError, match="NaN or inf"):
        forward(ARM, zerog.Orbit(), Z3, Z3, (0.0, 1.0), OpenLoop(lambda t: np.full(3, 1e305 if t > 0.5 else 0.0)))


# ---------------------------------------------------------------------------
# one singular_joint for forward_dynamics and the scenario check
# ---------------------------------------------------------------------------


def test_forward_dynamics_names_the_joint_that_moves_no_mass():
    """m3 = 0 makes link 3 a massless point: joint 3 has nothing to accelerate (hand: M[2,2] = m3·(l3/2)² = 0)."""
    arm = zerog.paper_arm(m3=0.0)
    with pytest.raises(zerog.SingularMassMatrixError, match=r"at sample \(0,\) .*joint 3 moves \(almost\) no mass"):
        zerog.forward_dynamics(arm, zerog.Orbit(), [[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]], Z3, Z3)


def test_singular_joint_on_hand_built_matrices():
    from zerog.dynamics import singular_joint

    assert singular_joint(np.diag([2.0, 1.0, 3.0])) is None
    # joint 2 adds nothing that joint 1 does not carry: rows 1 and 2 equal, LDLᵀ pivot d2 = 1 − 1·1 = 0
    s = singular_joint(np.array([[[4.0, 0, 0], [0, 1, 0], [0, 0, 1]], [[1.0, 1.0, 0], [1.0, 1.0, 0], [0, 0, 2.0]]]))
    assert (s.sample, s.joint, s.pivot) == ((1,), 1, 0.0)


# ---------------------------------------------------------------------------
# one validation module, one message style: WHAT = VALUE UNIT; expected ...
# ---------------------------------------------------------------------------

ONE_STYLE = [
    (lambda: zerog.Link(mass=-1.0, name="forearm"), zerog.ArmError,
     "link ('forearm'): mass = -1.0 kg; expected a finite number ≥ 0 kg"),
    (lambda: zerog.Link(viscous=math.inf), zerog.ArmError,
     "link (unnamed): viscous = inf N·m·s/rad; expected a finite number ≥ 0 N·m·s/rad"),
    (lambda: zerog.Offload(added_mass=(0.0, -2.0, 0.0)), zerog.FieldError,
     "Offload added_mass of link 2 = -2.0 kg; expected a finite number ≥ 0 kg"),
    (lambda: zerog.Ground(g="9.81"), zerog.FieldError,
     "Ground g = '9.81' is not a number; expected a finite number ≥ 0 m/s²"),
    (lambda: zerog.MinimumJerk([0.0], [1.0], duration=-2.0), zerog.TrajectoryError,
     "MinimumJerk duration = -2.0 s; expected a finite number > 0 s"),
    (lambda: __import__("zerog.rig", fromlist=["Servo"]).Servo(damping=-1.0), zerog.RigError,
     "Servo damping ζ = -1.0; expected a finite number > 0"),
    (lambda: __import__("zerog.rig", fromlist=["Servo"]).Servo(v_max=math.nan), zerog.RigError,
     "Servo v_max = nan; expected a number > 0 (inf for none)"),
    (lambda: PD(None, kp=-1.0, kd=1.0), zerog.SimulationError,
     "PD kp = -1.0; expected finite gains ≥ 0 (scalar or one per joint)"),
]


@pytest.mark.parametrize("make, cls, message", ONE_STYLE, ids=[m[:30] for _, _, m in ONE_STYLE])
def test_one_message_style_across_modules(make, cls, message):
    with pytest.raises(cls) as info:
        make()
    assert str(info.value) == message


# ---------------------------------------------------------------------------
# gravity is the field's own, never a default behind the user's back
# ---------------------------------------------------------------------------

G_SCENARIO = """\
name = "g"
[arm]
catalogue = "paper"
[field]
{field}
[trajectory]
type = "uniform-acceleration"
q0_deg = [0.0, 30.0, -60.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 1.0
samples = 11
[run]
crosscheck = false
"""


def test_the_ground_comparison_keeps_the_fields_own_g_and_orbit_says_standard_gravity():
    """Ground g = 0 used to become 9.81 in the 1 g comparison (``getattr(field, 'g', 9.81) or 9.81``)."""
    from zerog import job
    from zerog.scenario import loads_text

    sc = loads_text(G_SCENARIO.format(field='type = "ground"\ng = 0.0'))
    jr = job.compute(sc, forward_check=False)
    assert jr.compare["ground"].field.g == 0.0
    # in zero g the "1 g" comparison is the orbit one: same torques (hand: G(q) = 0 when g = 0)
    assert np.allclose(jr.compare["ground"].tau, jr.compare["orbit"].tau, rtol=0, atol=1e-12)
    assert job.summary(jr)["ground"]["g_m_s2"] == 0.0
    sc = loads_text(G_SCENARIO.format(field='type = "orbit"'))
    jr = job.compute(sc, forward_check=False)
    assert jr.compare["ground"].field.g == zerog.fields.G_STANDARD
    assert job.summary(jr)["ground"]["g_m_s2"] == 9.81


def _gravity_defaults(tree: ast.AST) -> list[tuple[int, str]]:
    """Where a module makes up a gravity: ``getattr(x, "g", ...)``, ``... or 9.81`` / ``or G_STANDARD``,
    a literal 9.81, or a function parameter ``g``/``gravity`` with a default."""
    def is_standard(node):
        return ((isinstance(node, ast.Constant) and isinstance(node.value, float) and abs(node.value - 9.81) < 0.01)
                or (isinstance(node, ast.Name) and node.id == "G_STANDARD")
                or (isinstance(node, ast.Attribute) and node.attr == "G_STANDARD"))

    found = []
    for n in ast.walk(tree):
        if (isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "getattr" and len(n.args) == 3
                and isinstance(n.args[1], ast.Constant) and n.args[1].value in ("g", "gravity")):
            found.append((n.lineno, "getattr with a default g"))
        elif isinstance(n, ast.BoolOp) and isinstance(n.op, ast.Or) and any(is_standard(v) for v in n.values):
            found.append((n.lineno, "'or' standard gravity"))
        elif isinstance(n, ast.Constant) and isinstance(n.value, float) and abs(n.value - 9.81) < 0.01:
            found.append((n.lineno, "literal 9.81"))
        elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            pos = n.args.posonlyargs + n.args.args
            pairs = list(zip(pos[len(pos) - len(n.args.defaults):], n.args.defaults))
            pairs += [(a, d) for a, d in zip(n.args.kwonlyargs, n.args.kw_defaults) if d is not None]
            found += [(n.lineno, f"{n.name}({a.arg}=...)") for a, d in pairs
                      if a.arg in ("g", "gravity", "g_m_s2") and not (isinstance(d, ast.Constant) and d.value in (True, False, None))]
    return found


#: The one home of standard gravity: G_STANDARD's definition, the field classes' documented default
#: (``Ground()``, ``Offload()`` are 1 g unless set, DESIGN.md) and ``Offload.paper`` (the paper's field on Earth).
GRAVITY_HOME = {("fields.py", "literal 9.81"), ("fields.py", "paper(g=...)")}


@pytest.mark.parametrize("module", MODULES)
def test_no_module_defaults_gravity(module):
    """Parsed, not grepped: no module substitutes a gravity for the one the field (or the caller) gives."""
    found = _gravity_defaults(ast.parse((SRC / module).read_text(encoding="utf-8")))
    assert [f"{module}:{line} {what}" for line, what in found if (module, what) not in GRAVITY_HOME] == []


def test_the_gravity_rule_sees_what_it_forbids():
    """The rule itself catches each form (the regression of issue 19: ``getattr(sc.field, "g", 9.81) or 9.81``)."""
    src = ('g = getattr(sc.field, "g", 9.81) or 9.81\n'
           'def f(arm, g=G_STANDARD):\n    return g\n'
           'h = field.g or G_STANDARD\n')
    what = [w for _, w in _gravity_defaults(ast.parse(src))]
    assert "getattr with a default g" in what and "'or' standard gravity" in what and "literal 9.81" in what
    assert "f(g=...)" in what and what.count("'or' standard gravity") == 2
