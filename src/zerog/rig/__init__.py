"""The suspension test rig of the paper's Fig. 1, in the loop with the arm.

- :mod:`zerog.rig.parts`: frozen descriptions (servos, balance beams, suspensions, measurement, the rig);
- :mod:`zerog.rig.sim`: the coupled arm + rig simulation and the ground-vs-orbit error budget.
"""

from .parts import BalanceBeam, ConstantForce, Measurement, Rig, RigError, Servo, Suspension
from .sim import BUDGET_PARTS, Budget, RigResult, against_target, servo_acceleration, simulate_rig

__all__ = ["BalanceBeam", "ConstantForce", "Measurement", "Rig", "RigError", "Servo", "Suspension",
           "BUDGET_PARTS", "Budget", "RigResult", "against_target", "servo_acceleration", "simulate_rig"]
