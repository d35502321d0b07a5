"""The suspension test rig of the paper's Fig. 1, in the loop with the arm.

- :mod:`zerog.rig.parts`: frozen descriptions (servos, balance beams, suspensions, measurement, the rig);
- :mod:`zerog.rig.sim`: the coupled arm + rig simulation and the ground-vs-orbit error budget.
"""

from .._lazy import lazy_names
from .parts import BalanceBeam, ConstantForce, Measurement, Rig, RigError, Servo, Suspension

#: The simulation's names load on first use (PEP 562): its kernels need numba, which reading or checking a
#: scenario's [rig] does not.
_LAZY = {n: ".sim" for n in ("BUDGET_PARTS", "Budget", "RigResult", "against_target", "servo_acceleration",
                            "simulate_rig")}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = ["BalanceBeam", "ConstantForce", "Measurement", "Rig", "RigError", "Servo", "Suspension",
           "BUDGET_PARTS", "Budget", "RigResult", "against_target", "servo_acceleration", "simulate_rig"]
