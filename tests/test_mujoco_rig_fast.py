"""The MuJoCo rig twin's compiled callback gives the plain-NumPy callback's run, to rounding.

run_rig(compiled=True) (the default) moves the callback's arithmetic (controller torque, servo laws, the
cables' J̇·q̇ and the hard hold of the beam cables) into numba; run_rig(compiled=False) is the NumPy code it
replaces, kept as the reference. They differ only in the order of a few sums (a dot product in a loop where
NumPy calls BLAS), i.e. by rounding: asked within 1e-12 of each series' scale on the shipped paper-rig
(shortened) and on a static hold. The series' scales: the joint's torque scale (torque_scale), the peak of
each position-like series, 1 rad/s (m/s) for rates that stay near zero in a hold.
"""

import numpy as np
import pytest
from helpers import paper_rig_variant

from zerog.crosscheck import mujoco_rig as zmr

REL = 1e-12


@pytest.mark.parametrize("changes,duration,samples", [({}, 0.5, 26),
                                                      ({"trajectory__qdd_deg_s2": [0.0, 0.0, 0.0]}, 0.3, 16)],
                         ids=["paper-rig", "hold"])
def test_compiled_callback_equals_the_numpy_one(changes, duration, samples):
    sc = paper_rig_variant(changes, duration=duration, samples=samples, file="test", crosscheck=True)
    a, b = (zmr.run_rig(sc.arm, sc.rig, sc.trajectory, sc.t, g=sc.field.g, compiled=c) for c in (True, False))
    scale = zmr.torque_scale(sc.arm, sc.rig, b["q"], b["qd"], np.gradient(b["qd"], sc.t, axis=0), b["tau"],
                             g=sc.field.g)
    assert np.all(np.max(np.abs(a["tau"] - b["tau"]), axis=0) <= REL * scale)
    for k in ("q", "boom", "boom_cmd", "carriage", "carriage_cmd", "tension", "cable_length", "offset"):
        assert np.max(np.abs(a[k] - b[k])) <= REL * np.max(np.abs(b[k])), k
    assert np.max(np.abs(a["qd"] - b["qd"])) <= REL * max(np.max(np.abs(b["qd"])), 1.0)
    assert np.max(np.abs(a["cable_angle"] - b["cable_angle"])) <= REL  # rad
    assert np.array_equal(a["t"], b["t"])
