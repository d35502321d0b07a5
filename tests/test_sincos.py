"""The compiled Lagrange dynamics' sin/cos: within one ulp at any angle (the claim in dynamics/_codegen.py).

Public behaviour only: a one-link arm whose joint axis is horizontal (the base turned by exactly +90°
about x) with m = 1 kg, centre of mass 0.5 m out, g = 2 m/s² has the gravity torque
G(q) = m·g·0.5·cos q = cos q (centre of mass along x1) or −sin q (along y1): every factor is a power of
two, so the compiled G is the kernel's cos or sin of the joint angle with no further rounding. The
reference is mpmath at 300 bits, rounded to the nearest double.
"""

import math

import mpmath
import numpy as np
import pytest

import zerog
from zerog.dynamics.lagrange import compile_dynamics

mpmath.mp.prec = 300
BASE = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
FIELD = zerog.Ground(g=2.0)
ARMS = {
    "cos": (zerog.Arm([zerog.Link(mass=1.0, com=(0.5, 0.0, 0.0), inertia=(0.25, 0.25, 0.25))], base=BASE), 1.0),
    "sin": (zerog.Arm([zerog.Link(mass=1.0, com=(0.0, 0.5, 0.0), inertia=(0.25, 0.25, 0.25))], base=BASE), -1.0),
}


def _angles():
    rng = np.random.default_rng(11)
    k = np.arange(1, 63662, 97)  # k·π/2 up to 1e5 rad: the hardest arguments for a Cody–Waite reduction
    near = np.array([float(mpmath.mpf(int(i)) * mpmath.pi / 2) for i in k])
    return np.concatenate([rng.uniform(-1e5, 1e5, 3000), rng.uniform(-4.0, 4.0, 500), [0.0, -0.0, 1e-300, 99999.99],
                           near, -near, np.nextafter(near, 0.0), np.nextafter(near, np.inf)])


def _ulps(got: np.ndarray, x: np.ndarray, f) -> np.ndarray:
    """|got − f(x) rounded to the nearest double| in units of that double's last place."""
    ref = np.array([float(f(mpmath.mpf(float(v)))) for v in x])
    return np.abs(got - ref) / np.array([math.ulp(r) for r in ref])


@pytest.fixture(scope="module", params=sorted(ARMS))
def kernel(request):
    arm, sign = ARMS[request.param]
    dyn = compile_dynamics(arm, FIELD)
    f = mpmath.cos if request.param == "cos" else mpmath.sin
    return (lambda q: sign * dyn.gravity(np.asarray(q, dtype=float)[:, None])[:, 0]), f


def test_the_torque_is_the_kernels_sin_or_cos(kernel):
    """The set-up above really reduces G to cos q or −sin q (at exactly representable values)."""
    G, f = kernel
    assert np.array_equal(G(np.array([0.0])), [float(f(0))])
    assert abs(G(np.array([math.pi / 3]))[0] - float(f(mpmath.pi / 3))) < 1e-15


def test_within_one_ulp_below_1e5_rad(kernel):
    """Random angles in ±1e5 rad and the doubles nearest to k·π/2 (and their neighbours): at most one ulp
    from the correctly rounded value. (Measured: 1.0 ulp from it, 1.43 ulp from the exact value in 0.2 % of
    random angles; 0.5 ulp at the k·π/2 cases.)"""
    G, f = kernel
    q = _angles()
    assert np.max(_ulps(G(q), q, f)) <= 1.0


def test_beyond_1e5_rad_the_library_takes_over(kernel):
    """Angles beyond ±1e5 rad, up to 1e15 rad, alone or in a batch with small ones: still within one ulp (a
    Cody–Waite reduction with a 118-bit π/2 alone would lose every digit at 1e15 rad)."""
    G, f = kernel
    rng = np.random.default_rng(12)
    big = np.concatenate([10 ** rng.uniform(5.0001, 15.0, 200), -(10 ** rng.uniform(5.0001, 15.0, 200))])
    mixed = np.concatenate([rng.uniform(-3.0, 3.0, 300), big])
    rng.shuffle(mixed)
    for q in (big, mixed):
        assert np.max(_ulps(G(q), q, f)) <= 1.0
