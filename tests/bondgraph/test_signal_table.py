"""plot(), to_pandas() and identifier keys of simulation results and inverse evaluations."""

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

import inversion
from bondgraph import C, Df, I, OneJunction, R, Se, BondGraph, ModelError, state_equations
from bondgraph.signal_table import identifier_for


def _msd():
    bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "c": 0.1})
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
           C("spring", parameter="c"), Df("v"))
    bg.connect("F", "J")
    for name in ("mass", "damper", "spring", "v"):
        bg.connect("J", name)
    bg.set_unit("m", "kg")
    return bg


def test_simulation_result_plots_every_signal_with_units():
    bg = _msd()
    run = state_equations(bg).simulate((0, 1), [0.0, 0.0], inputs={"F": 1.0}, t_eval=np.linspace(0, 1, 11))
    fig = run.plot(["v", "p_mass"], units={"v": "m/s"})
    assert [ax.get_ylabel() for ax in fig.axes] == ["v (m/s)", "p_mass"]
    assert fig.axes[-1].get_xlabel() == "t (s)"
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), run["v"])


def test_inverse_evaluation_identifier_keys_and_pandas():
    pandas = pytest.importorskip("pandas")
    bg = _msd()
    inv = inversion.invert(bg, inputs=["F"], outputs=["v"])
    time = np.linspace(0, 1, 21)
    ev = inv.evaluate({"v": lambda s, derivative=0: np.sin(s) if derivative % 4 == 0 else
                       (np.cos(s) if derivative % 4 == 1 else -np.sin(s))}, time, z0={"q_spring": 0.0})
    assert ev.identifier_keys()["F_effort"] == "F.effort"
    np.testing.assert_array_equal(ev["F_effort"], ev["F.effort"])
    frame = ev.to_pandas(identifiers=True)
    assert isinstance(frame, pandas.DataFrame)
    assert "F_effort" in frame.columns and frame.index.name == "t"
    np.testing.assert_array_equal(frame["F"].to_numpy(), ev["F"])
    with pytest.raises(KeyError, match="known"):
        ev["nope"]


def test_plot_refuses_a_string_of_names():
    bg = _msd()
    run = state_equations(bg).simulate((0, 1), [0.0, 0.0], inputs={"F": 1.0})
    with pytest.raises(ModelError, match="list of signal names"):
        run.plot("v")


@pytest.mark.parametrize("name, alias", [("Q.effort", "Q_effort"), ("2x", "_2x"), ("class", "class_"),
                                         ("sd1.spring", "sd1_spring")])
def test_identifier_for_gives_identifiers(name, alias):
    assert identifier_for(name) == alias and alias.isidentifier()
