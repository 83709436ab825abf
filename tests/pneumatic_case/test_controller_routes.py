"""The controller decoupled in the flows (two steps) and in the voltages (one step) agree."""

import numpy as np
import pytest

from bondgraph.exceptions import ModelError
from pneumatic_case.control.controller import FlatnessController
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.scenarios import figure7, figure8
from pneumatic_case.bench.simulation import simulate


@pytest.mark.parametrize("scenario", [figure7(), figure8()], ids=["fig7", "fig8"])
def test_the_one_step_route_gives_the_same_voltages_in_closed_loop(scenario):
    p = CylinderParameters()
    runs = [simulate(scenario, params=p, duration=0.8,
                     controller=FlatnessController(scenario, p, law="improved", route=route))
            for route in ("flows", "voltages")]
    a, b = (r.signals for r in runs)
    assert np.max(np.abs(a["u_P"])) > 0.5    # the valves are driven, on both branches of psi
    assert (a["u_P"] < 0).any() and (a["u_P"] > 0).any()
    for name in ("u_P", "u_N"):
        assert np.max(np.abs(a[name] - b[name])) < 1e-9


def test_unknown_route_is_refused():
    with pytest.raises(ModelError, match="route"):
        FlatnessController(figure7(), route="current")
