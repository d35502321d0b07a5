"""The cheaper ways `zerog run` writes its outputs give the same files: CSV text, figures that fit their canvas,
the mass-matrix check of a scenario (issue 22: nothing paid twice, no figure's numbers changed)."""


import numpy as np
import pytest

import zerog
from zerog.dynamics import forward_dynamics, positive_definite_along
from zerog.errors import SingularMassMatrixError
from zerog.report import figures as F
from zerog.report.files import csv_bytes

from helpers import csv_module_text


def test_csv_bytes_of_a_table_are_the_csv_writers_text():
    rng = np.random.default_rng(7)
    table = rng.standard_normal((300, 9)) * 10.0 ** rng.integers(-300, 300, (300, 9))
    table[0, :6] = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.0]
    header = ["t_s", "a,b", 'q"uote'] + [f"c{i}" for i in range(6)]
    got = csv_bytes(header, table)
    assert got == csv_module_text(header, table)
    assert got == csv_bytes(header, [list(r) for r in table])  # the general path (rows as lists) agrees
    assert csv_bytes(header, table[:0]) == csv_module_text(header, [])


def _figure(k: int):
    t = np.linspace(0.0, 20.0, 401)
    tau = np.stack([0.25 * np.sin(t), 30.0 + np.cos(t), 1e-4 * t], -1)
    names = ["upright", "arm 1", "arm 2"]
    rev = [True, True, False]
    if k == 0:
        return F.crosscheck_figure(t, tau[:, 0], tau[:, 0] + 1e-13, joint=0, name="upright", revolute=True,
                              field_label="compound force field", scale=0.248)
    if k == 1:
        return F.ground_vs_orbit_figure(t, tau, 0.9 * tau, names=names, revolute=rev,
                                   test_label="ground test (compound force field)")
    return F.fields_figure(t, {"ground test (compound force field)": tau, "orbit (0 g)": 0.9 * tau,
                              "plain 1 g": 3.0 * tau}, names=names, revolute=rev)


@pytest.mark.parametrize("k", range(3))
def test_figures_fit_their_canvas(k):
    """The PNG is the figure's own canvas (not cropped to its content by a second drawing): every artist must lie
    on it. Reference: the figure's tight bounding box (inches) within (0, 0, width, height), to a pixel."""
    fig = _figure(k)
    png = F.png_bytes(fig)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    bb = fig.get_tightbbox(fig.canvas.get_renderer())
    w, h = fig.get_size_inches()
    px = 1.0 / fig.dpi
    assert bb.x0 >= -px and bb.y0 >= -px and bb.x1 <= w + px and bb.y1 <= h + px, (bb, w, h)


def test_mass_check_agrees_with_forward_dynamics():
    """positive_definite_along (M by Newton-Euler columns, numpy's Cholesky) says what forward_dynamics says:
    the paper arm is fine; with m3 = 0 joint 3 (prismatic, a massless point) moves nothing (DESIGN's example)."""
    q = np.stack([np.linspace(0, 1, 50), np.linspace(0, 0.5, 50), np.linspace(0, 0.1, 50)], -1)
    z = np.zeros_like(q)
    good = zerog.paper_arm()
    assert positive_definite_along(good, zerog.Offload.paper(good), q)
    forward_dynamics(good, zerog.Offload.paper(good), q, z, z)  # does not raise
    bad = zerog.paper_arm(m3=0.0)
    assert not positive_definite_along(bad, zerog.Orbit(), q)
    with pytest.raises(SingularMassMatrixError):
        forward_dynamics(bad, zerog.Orbit(), q, z, z, method="rnea")
