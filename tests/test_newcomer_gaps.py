"""The gaps a newcomer met (issue 25, item 3), each closed where it showed."""

import re

import zerog
from zerog.rig import BalanceBeam, Rig, Suspension


def _words(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


def test_a_rig_built_for_zero_delta_reports_zero():
    """BalanceBeam.matching(load, M_r, δ = 0) carries load·g up to rounding: T_s/(load·g) − 1 came out 2.2e-16 for
    this load (found by a scan of loads), and `zerog check` printed δ = 2.22e-14 %. Rig.field gives 0 exactly."""
    load = 9.850753768844221
    beam = BalanceBeam.matching(load, 2.0)
    assert beam.static_force(9.81) / (load * 9.81) - 1.0 != 0.0  # the rounding is there
    arm = zerog.paper_arm(m2=load)
    field = Rig((Suspension(link=1, unloader=beam),)).field(arm, 9.81)
    assert field.unloading_error == 0.0
    from zerog.scenario import loads_text
    from zerog.scenario.loading import describe  # the line `zerog check` prints
    from zerog.tables import _fmt

    sc = loads_text(f"""
name = "zero"
[arm]
catalogue = "paper"
[arm.parameters]
m2 = {load!r}
[trajectory]
type = "uniform-acceleration"
q0_deg = [-50.0, 40.0, -100.0]
qdd_deg_s2 = [0.5, -0.5, 1.0]
duration = 1.0
samples = 11
[rig]
[[rig.suspension]]
link = 2
unloader = "balance-beam"
reflected_mass = 2.0
""")
    assert "link 2: δ = 0 %" in describe(sc), describe(sc)

    assert _fmt(0.0) == "0" and _fmt(-0.0) == "0"


def test_lateral_offset_is_described_once():
    from zerog.scenario.schema import LATERAL_OFFSET, SuspensionTable

    assert SuspensionTable.model_fields["lateral_offset"].description == LATERAL_OFFSET
    assert _words(LATERAL_OFFSET.split(";")[0]) in _words(Suspension.__doc__)
    assert "centre line" in LATERAL_OFFSET and "radial offset" not in LATERAL_OFFSET


def test_reference_states_numbering_engine_and_catalogue_rule():
    from zerog.scenario.docs import reference

    text = reference()
    assert "### `[engine]`" in text and "| `dt` |" in text and "| `tolerance` |" in text
    assert "0-based indices" in text and "Suspension(link=1)" in text
    assert "never both" in text  # catalogue or [[arm.links]]
    assert "0-based index of the suspended link" in Suspension.__doc__ and "link=1`` hangs link 2" in Suspension.__doc__
