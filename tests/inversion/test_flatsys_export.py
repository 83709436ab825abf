"""Tests of inversion.flatsys_export: flat inverses as python-control flat systems.

The two flat maps come from independent routes (the reverse map from the
bicausal inverse, the forward map from Lie derivatives of the forward
equations), so ``reverse(forward(x, u)) == (x, u)`` checks one against the
other.  Point-to-point plans of ``control.flatsys`` are run through the
forward model of ``bondgraph.to_control`` and compared with the project's
own trajectory tools (rest-to-rest polynomials and ``InverseModel.evaluate``).
"""

from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control")
import control.flatsys as flatsys  # noqa: E402

import bondgraph  # noqa: E402
import inversion  # noqa: E402
from bondgraph import (  # noqa: E402
    C,
    BondGraph,
    De,
    Dq,
    I,
    OneJunction,
    R,
    Se,
    Sf,
    ZeroJunction,
)
from bondgraph.control_export import to_control  # noqa: E402
from bondgraph.exceptions import InversionError  # noqa: E402
from inversion.flatsys_export import to_flatsys  # noqa: E402
from inversion.trajectories import rest_to_rest  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CART = {"m": 2.0, "b": 0.5}


def cart(*, extra_source=False):
    """A mass with a damper pushed by F, its position x measured (Dq): flat, order 2."""
    bg = BondGraph("cart", parameters=dict(CART, r=1.0))
    bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"), Dq("x"))
    for a, b in [("F", "J"), ("J", "mass"), ("J", "damper"), ("J", "x")]:
        bg.connect(a, b)
    if extra_source:  # a second source on a resistor of its own: never determined by x
        bg.add(Se("u2"), R("load", parameter="r"))
        bg.connect("u2", "load")
    return bg


def tank():
    """A tank with an orifice outlet f = a sqrt(e); level h measured: flat and nonlinear."""
    bg = BondGraph("tank", parameters={"A": 2.0, "a": 0.5})
    bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", law="f = a*sqrt(e)"),
           De("h"))
    for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]:
        bg.connect(x, y)
    return bg


def flat_cases():
    return {
        "cart": (cart(), ["F"], ["x"]),
        "tank": (tank(), ["Q"], ["h"]),
        "two_tanks_h2": (bondgraph.load(EXAMPLES / "two_tanks_h2.toml"), ["Q"], ["h2"]),
        "two_by_two": (bondgraph.load(EXAMPLES / "two_by_two.toml"), ["F1", "F2"], ["v1", "v2"]),
    }


@pytest.fixture(scope="module")
def exported():
    out = {}
    for key, (bg, inputs, outputs) in flat_cases().items():
        inverse = inversion.invert(bg, inputs=inputs, outputs=outputs)
        out[key] = (bg, inverse, to_flatsys(inverse))
    return out


# ------------------------------------------------------------------ the two maps


def test_labels_and_flag_lengths(exported):
    _, _, fs = exported["cart"]
    assert isinstance(fs, flatsys.FlatSystem)
    assert (fs.state_labels, fs.input_labels, fs.output_labels) == (["p_mass", "x"], ["F"], ["x"])
    assert [len(z) for z in fs.forward([0.0, 0.0], [0.0])] == [3]
    _, _, fs2 = exported["two_by_two"]
    assert fs2.output_labels == ["v1", "v2"]
    assert [len(z) for z in fs2.forward([0.1, 0.2], [0.0, 0.0])] == [2, 2]


def test_cart_forward_flag_is_the_hand_one(exported):
    _, _, fs = exported["cart"]
    m, b = CART["m"], CART["b"]
    p, x, F = 0.6, -0.3, 1.7
    (flag,) = fs.forward([p, x], [F])
    assert np.allclose(flag, [x, p / m, (F - b * p / m) / m], rtol=1e-14)


def test_cart_reverse_map_is_the_hand_one(exported):
    _, _, fs = exported["cart"]
    m, b = CART["m"], CART["b"]
    x, v, a = 0.2, -1.1, 0.4
    state, force = fs.reverse([[x, v, a]])
    assert np.allclose(state, [m * v, x], rtol=1e-14)
    assert np.allclose(force, [m * a + b * v], rtol=1e-14)


@pytest.mark.parametrize("key", sorted(flat_cases()))
def test_reverse_undoes_forward_at_random_points(exported, key):
    bg, _, fs = exported[key]
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = rng.uniform(0.2, 2.0, size=fs.nstates)  # positive: the orifice needs e > 0
        u = rng.uniform(-1.0, 1.0, size=fs.ninputs)
        x_back, u_back = fs.reverse(fs.forward(x, u))
        assert np.allclose(x_back, x, rtol=1e-10, atol=1e-12)
        assert np.allclose(u_back, u, rtol=1e-10, atol=1e-12)


def test_flat_output_function_is_the_detector(exported):
    bg, _, fs = exported["two_tanks_h2"]
    x = np.array([0.7, 0.3])
    assert np.allclose(fs.output(0.0, x, [0.0]), [0.3 / bg.parameters["C2"]], rtol=1e-14)


def test_parameters_bound_at_export_and_per_call():
    inverse = inversion.invert(cart(), inputs=["F"], outputs=["x"])
    fs = to_flatsys(inverse, parameters={"m": 4.0})
    assert fs.params["m"] == 4.0
    assert np.allclose(fs.forward([8.0, 0.0], [0.0])[0][1], 2.0)  # v = p / m
    assert np.allclose(fs.forward([8.0, 0.0], [0.0], {"m": 8.0})[0][1], 1.0)
    _, force = fs.reverse([[0.0, 0.0, 1.0]], {"m": 8.0})
    assert np.allclose(force, [8.0])


# ------------------------------------------------------------- point to point


def plan_and_run(bg, inverse, fs, start, end, duration, smoothness):
    """Plan with control.flatsys and with the project's rest-to-rest tools; run both."""
    T = np.linspace(0.0, duration, 501)
    trajectories = {o: rest_to_rest(0.0, duration, start[o], end[o], smoothness=smoothness)
                    for o in inverse.outputs}
    ours = inverse.evaluate(trajectories, T)
    eqs = bondgraph.state_equations(bg)
    # rest states and inputs at both ends, from the project's inverse evaluation
    state_at = {s.name: np.asarray(ours[s.name]) if s.name in ours.keys() else
                trajectories[s.name](T) for s in eqs.states}
    x0 = np.array([state_at[s.name][0] for s in eqs.states])
    xf = np.array([state_at[s.name][-1] for s in eqs.states])
    u0 = np.array([ours[u.name][0] for u in eqs.inputs])
    uf = np.array([ours[u.name][-1] for u in eqs.inputs])
    n_coefficients = 2 * (fs.nstates + fs.ninputs) // fs.ninputs + 2
    plan = flatsys.point_to_point(fs, T, x0, u0, xf, uf,
                                  basis=flatsys.PolyFamily(n_coefficients, duration))
    x_plan, u_plan = plan.eval(T)
    forward = to_control(bg)
    kwargs = {"solve_ivp_method": "LSODA", "solve_ivp_kwargs": {"rtol": 1e-9, "atol": 1e-12}}
    run_plan = control.input_output_response(forward, T, u_plan, x0, **kwargs)
    u_ours = np.array([ours[u.name] for u in eqs.inputs])
    run_ours = control.input_output_response(forward, T, u_ours, x0, **kwargs)
    return dict(x0=x0, xf=xf, u0=u0, uf=uf, x_plan=x_plan, u_plan=u_plan,
                run_plan=run_plan, run_ours=run_ours, forward=forward)


def reached_within(run, target, scale, relative):
    """Every final state within *relative* of the target, relative to the state's excursion."""
    error = np.abs(run.states[:, -1] - target)
    return bool(np.all(error <= relative * scale)), error / scale


CASES = {
    "cart": ({"x": 0.0}, {"x": 1.0}, 3.0, 2),
    "two_tanks_h2": ({"h2": 0.5}, {"h2": 1.5}, 10.0, 3),
    "tank": ({"h": 1.0}, {"h": 2.0}, 8.0, 2),
    "two_by_two": ({"v1": 0.0, "v2": 0.0}, {"v1": 1.0, "v2": -0.5}, 4.0, 2),
}


@pytest.fixture(scope="module")
def runs(exported):
    return {key: plan_and_run(*exported[key], *CASES[key]) for key in CASES}


@pytest.mark.parametrize("key", sorted(CASES))
def test_point_to_point_plan_reaches_the_target(runs, key):
    r = runs[key]
    # the target is a rest point of the forward model (an independent check of xf, uf)
    assert np.allclose(r["forward"].dynamics(0.0, r["xf"], r["uf"]), 0.0, atol=1e-10)
    # the planned inputs, run through the forward model, reach the target
    scale = np.abs(r["x_plan"]).max(axis=1)
    ok, error = reached_within(r["run_plan"], r["xf"], scale, 1e-4)
    assert ok, f"relative errors {error}"
    assert np.all(np.abs(r["x_plan"][:, -1] - r["xf"]) <= 1e-9 * (1 + np.abs(r["xf"])))


@pytest.mark.parametrize("key", sorted(CASES))
def test_point_to_point_and_rest_to_rest_share_their_endpoints(exported, runs, key):
    _, inverse, fs = exported[key]
    start, end = CASES[key][:2]
    r = runs[key]
    for k in (0, -1):
        x_end, u_end = (r["x0"], r["u0"]) if k == 0 else (r["xf"], r["uf"])
        assert np.allclose(r["x_plan"][:, k], x_end, rtol=1e-9, atol=1e-12)
        assert np.allclose(r["u_plan"][:, k], u_end, rtol=1e-9, atol=1e-12)
        flag = [np.r_[end[o] if k else start[o], np.zeros(len(z) - 1)]
                for o, z in zip(inverse.outputs, fs.forward(x_end, u_end))]
        x_rev, u_rev = fs.reverse(flag)
        assert np.allclose(x_rev, x_end, rtol=1e-12, atol=1e-12)
        assert np.allclose(u_rev, u_end, rtol=1e-12, atol=1e-12)
    # the project's own inputs reach the same end state
    ok, error = reached_within(r["run_ours"], r["xf"], np.abs(r["x_plan"]).max(axis=1), 1e-4)
    assert ok, f"relative errors {error}"
    assert np.allclose(r["run_ours"].outputs[..., -1], [end[o] for o in inverse.outputs], rtol=1e-4)


# ------------------------------------------------------------------ case study


@pytest.fixture(scope="module")
def cylinder():
    from pneumatic_case.cylinder.inversion_study import inverse_model
    from pneumatic_case.cylinder.models import stiffness_expression

    inverse = inverse_model()  # outputs y and the stiffness K, set by with_output
    fs = to_flatsys(inverse, output_expressions={"K": stiffness_expression()})
    return inverse, fs


def test_cylinder_flat_maps_undo_each_other(cylinder):
    _, fs = cylinder
    assert fs.output_labels == ["y", "K"] and fs.state_labels == ["p_M", "y", "P_P", "P_N"]
    rng = np.random.default_rng(5)
    for _ in range(3):
        x = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.1, 0.1), *rng.uniform(2e5, 5e5, 2)])
        u = rng.uniform(-2e-3, 2e-3, size=2)
        flag = fs.forward(x, u)
        assert [len(z) for z in flag] == [4, 2]  # orders 3 and 1: total 4 = n, flat
        x_back, u_back = fs.reverse(flag)
        assert np.allclose(x_back, x, rtol=1e-9, atol=1e-12)
        assert np.allclose(u_back, u, rtol=1e-9, atol=1e-15)


def test_cylinder_point_to_point_reaches_the_target(cylinder):
    inverse, fs = cylinder
    duration = 0.5
    T = np.linspace(0.0, duration, 801)
    moves = {"y": rest_to_rest(0.0, duration, 0.0, 0.05, smoothness=3),
             "K": rest_to_rest(0.0, duration, 1800.0, 2200.0, smoothness=1)}
    ours = inverse.evaluate(moves, T)
    column = {s: (ours[s] if s in ours.keys() else moves[s](T)) for s in fs.state_labels}
    x0, xf = (np.array([column[s][k] for s in fs.state_labels]) for k in (0, -1))
    u0, uf = (np.array([ours[u][k] for u in fs.input_labels]) for k in (0, -1))
    plan = flatsys.point_to_point(fs, T, x0, u0, xf, uf, basis=flatsys.PolyFamily(8, duration))
    x_plan, u_plan = plan.eval(T)
    assert np.allclose(x_plan[:, -1], xf, rtol=1e-9)
    run = control.input_output_response(
        to_control(inverse.graph), T, u_plan, x0, solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    ok, error = reached_within(run, xf, np.abs(x_plan).max(axis=1), 1e-4)
    assert ok, f"relative errors {error}"


# ----------------------------------------------------------------------- errors


def test_output_that_is_not_a_detector_needs_its_expression(cylinder):
    inverse, _ = cylinder
    with pytest.raises(InversionError, match="output.*K are not detectors.*output_expressions"):
        to_flatsys(inverse)
    with pytest.raises(InversionError, match="output_expressions names K2"):
        to_flatsys(inverse, output_expressions={"K2": "P_N"})


def test_non_flat_inverse_names_its_zero_dynamics():
    bg = bondgraph.load(EXAMPLES / "msd_collocated.toml")
    inverse = inversion.invert(bg, inputs=["F"], outputs=["v"])
    with pytest.raises(InversionError, match="not flat: it has zero dynamics in q_k"):
        to_flatsys(inverse)


def test_known_input_without_a_value_is_named():
    inverse = inversion.invert(cart(extra_source=True), inputs=["F"], outputs=["x"])
    assert inverse.is_flat
    with pytest.raises(InversionError, match="known input.*u2.*constant value in parameters"):
        to_flatsys(inverse)
    with pytest.raises(InversionError, match="known input 'u2' must be given a constant number"):
        to_flatsys(inverse, parameters={"u2": "fast"})


def test_not_an_inverse_model_is_refused():
    with pytest.raises(InversionError, match="expected an InverseModel"):
        to_flatsys(cart())


def test_flag_of_the_wrong_size_is_refused(exported):
    _, _, fs = exported["cart"]
    with pytest.raises(InversionError, match="flag of 'x' needs 3 entries"):
        fs.reverse([[0.0, 1.0]])
    with pytest.raises(InversionError, match="a flag for each of 1 output"):
        fs.reverse([[0.0, 1.0, 0.0], [1.0]])
