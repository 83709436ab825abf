"""Tests of bondgraph.control_export: the forward model in python-control.

The exported systems are checked against routes that share no code with
them: the project's own simulator (``StateEquations.simulate``, scipy on
``rhs_function``), transfer functions derived by hand, and python-control's
own numerical linearisation.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control")

import bondgraph  # noqa: E402
from bondgraph import (  # noqa: E402
    C,
    BondGraph,
    De,
    Df,
    OneJunction,
    R,
    Se,
    Sf,
    ZeroJunction,
    state_equations,
)
from bondgraph.control_export import OptionalDependencyError, linearize, to_control  # noqa: E402
from bondgraph.exceptions import BondGraphError, EquationError, ModelError  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture
def msd_file():
    return bondgraph.load(EXAMPLES / "mass_spring_damper.toml")


@pytest.fixture
def ladder():
    return bondgraph.load(EXAMPLES / "rc_ladder.toml")


def tank(a=0.5):
    """A tank filled by Q and emptied through an orifice f = a sqrt(e); level h measured."""
    bg = BondGraph("tank", parameters={"A": 2.0, "a": a})
    bg.add(Sf("Q"), ZeroJunction("J"), C("tank", parameter="A"), R("out", law="f = a*sqrt(e)"),
           De("h"))
    for x, y in [("Q", "J"), ("J", "tank"), ("J", "out"), ("J", "h")]:
        bg.connect(x, y)
    return bg


def simulate_both(bg, x0, u_of_t, t_end, *, atol, parameters=None, control_params=None, outputs=None):
    """The same run through python-control and through StateEquations.simulate.

    Both see the same piecewise-linear input (python-control interpolates
    its input samples linearly, so the project's simulator gets np.interp).
    """
    T = np.linspace(0.0, t_end, 401)
    eqs = state_equations(bg)
    U = np.array([u_of_t(T) for _ in eqs.inputs])
    sys_ = to_control(bg, parameters=parameters, outputs=outputs)
    ours = control.input_output_response(
        sys_, T, U, x0, params=control_params, solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": 1e-11, "atol": atol})
    inputs = {u.name: (lambda tt, row=row: np.interp(tt, T, row)) for u, row in zip(eqs.inputs, U)}
    theirs = eqs.simulate((0.0, t_end), x0, inputs=inputs, t_eval=T, rtol=1e-11, atol=atol,
                          parameters={**(parameters or {}), **(control_params or {})})
    return sys_, ours, theirs


# ----------------------------------------------------------------------- labels


def test_labels_come_from_the_model(msd_file):
    sys_ = to_control(msd_file)
    assert sys_.name == "mass_spring_damper"
    assert sys_.state_labels == ["p_m", "q_k"]
    assert sys_.input_labels == ["F"]
    assert sys_.output_labels == ["v"]
    assert sys_.params == {"b": 0.5, "k_s": 100.0, "m": 1.0}
    assert sys_.isctime()


def test_a_model_without_detectors_outputs_its_states(ladder):
    sys_ = to_control(ladder)
    assert sys_.output_labels == sys_.state_labels == ["q_C1", "q_C2"]


def test_outputs_chosen_by_name_and_by_expression(msd_file):
    assert to_control(msd_file, outputs=["q_k", "v"]).output_labels == ["q_k", "v"]
    sys_ = to_control(msd_file, outputs={"spring_force": "k_s*q_k", "power": "F*v"})
    assert sys_.output_labels == ["spring_force", "power"]
    x, u = np.array([0.4, 0.02]), np.array([3.0])
    assert np.allclose(sys_.output(0.0, x, u), [100.0 * 0.02, 3.0 * 0.4 / 1.0], rtol=1e-14)


def test_update_function_is_the_state_equations(msd_file):
    sys_ = to_control(msd_file, parameters={"b": 0.7})
    f = state_equations(msd_file).rhs_function({"b": 0.7})
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, u = rng.normal(size=2), rng.normal(size=1)
        assert np.allclose(sys_.dynamics(0.0, x, u), f(0.0, x, u), rtol=1e-13, atol=0)


# ------------------------------------------------------------------- simulation


def test_mass_spring_damper_simulation_matches_the_project_simulator(msd_file):
    sys_, ours, theirs = simulate_both(msd_file, [0.0, 0.01], lambda T: np.sin(3.0 * T) + 0.5, 4.0,
                                        atol=1e-14)
    assert np.allclose(ours.states, theirs.x, rtol=1e-6, atol=1e-8)
    assert np.allclose(ours.outputs, theirs["v"], rtol=1e-6, atol=1e-8)
    assert np.ptp(ours.outputs) > 0.05  # the run actually moves


def test_rc_ladder_simulation_matches_the_project_simulator(ladder):
    _, ours, theirs = simulate_both(ladder, [0.0, 0.0], lambda T: np.minimum(T / 2e-3, 1.0), 6e-3,
                                    atol=1e-20)
    assert np.allclose(ours.states, theirs.x, rtol=1e-6, atol=1e-14)
    assert theirs["q_C2"][-1] > 0.5 * 4.7e-7  # C2 charged past half of u C2


def test_parameters_overridden_at_export_and_at_simulation(ladder):
    _, ours, theirs = simulate_both(ladder, [0.0, 0.0], lambda T: np.ones_like(T), 6e-3, atol=1e-20,
                                    parameters={"R1": 500.0}, control_params={"C2": 1e-6})
    assert np.allclose(ours.states, theirs.x, rtol=1e-6, atol=1e-14)
    default = control.input_output_response(to_control(ladder), np.linspace(0, 6e-3, 401), 1.0,
                                            [0.0, 0.0])
    assert not np.allclose(default.states, ours.states, rtol=1e-3)


# ---------------------------------------------------------------- linearisation


def test_rc_ladder_transfer_function_is_the_hand_one(ladder):
    R1, C1, R2, C2 = (ladder.parameters[k] for k in ("R1", "C1", "R2", "C2"))
    lin = linearize(ladder, outputs={"V_C2": "q_C2/C2"})
    assert (lin.state_labels, lin.input_labels, lin.output_labels) == (["q_C1", "q_C2"], ["u"], ["V_C2"])
    for s in (1j * 10.0, 1j * 700.0, 1j * 5e4, -300.0 + 200j):
        hand = 1.0 / (R1 * C1 * R2 * C2 * s**2 + (R1 * C1 + R2 * C2 + R1 * C2) * s + 1.0)
        assert abs(complex(lin(s)) - hand) <= 1e-12 * abs(hand)


def test_mass_spring_damper_transfer_function_is_the_hand_one(msd_file):
    m, k, b = 1.0, 100.0, 0.5
    lin = linearize(msd_file)
    for s in (0.3j, 10j, 2.0 - 1j):
        hand = s / (m * s**2 + b * s + k)
        assert abs(complex(lin(s)) - hand) <= 1e-12 * abs(hand)
    tf = control.ss2tf(lin)
    num, den = np.ravel(tf.num[0][0]), np.ravel(tf.den[0][0])
    assert np.allclose(num / den[0], [0.0, 1.0, 0.0][-num.size:], atol=1e-12)
    assert np.allclose(den / den[0], [1.0, b / m, k / m], rtol=1e-12)


def test_nonlinear_linearisation_at_an_operating_point():
    # dq/dt = Q - a sqrt(q/A): df/dq = -a / (2 A sqrt(q/A)), h = q/A
    A, a, q, Q = 2.0, 0.5, 3.0, 0.7
    lin = linearize(tank(), x0={"q_tank": q}, u0=[Q])
    assert np.allclose(lin.A, [[-a / (2 * A * np.sqrt(q / A))]], rtol=1e-14)
    assert np.allclose(lin.B, [[1.0]]) and np.allclose(lin.C, [[1 / A]]) and np.allclose(lin.D, [[0.0]])


def test_linearisation_agrees_with_python_control_numerical_linearize():
    sys_ = to_control(tank(), parameters={"a": 0.8})
    x0, u0 = [1.3], [0.2]
    ours = linearize(tank(), x0, u0, parameters={"a": 0.8})
    theirs = control.linearize(sys_, x0, u0)
    for name in "ABCD":
        assert np.allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-5, atol=1e-9)


# ----------------------------------------------------------------------- errors


def nonlinear_loop():
    """R1 and an orifice R2 in series: a nonlinear algebraic loop left implicit."""
    bg = BondGraph("nonlinear_loop", parameters={"R1": 1.0, "g2": 1.0, "C2": 1.0})
    bg.add(Se("u"), OneJunction("J1"), R("R1"), ZeroJunction("J2"), OneJunction("J3"),
           R("R2", law="f = g2*e*abs(e)"), ZeroJunction("J4"), C("C2"))
    for x, y in [("u", "J1"), ("J1", "R1"), ("J1", "J2"), ("J2", "J3"), ("J3", "R2"),
                 ("J3", "J4"), ("J4", "C2")]:
        bg.connect(x, y)
    return bg


def source_on_capacitor():
    """Se u straight onto C1: derivative causality, the current needs du/dt."""
    bg = BondGraph("source_on_capacitor", parameters={"C1": 1.0, "R1": 2.0})
    bg.add(Se("u"), OneJunction("J1"), Df("i"), ZeroJunction("J"), C("C1"), R("R1"))
    for x, y in [("u", "J1"), ("J1", "i"), ("J1", "J"), ("J", "C1"), ("J", "R1")]:
        bg.connect(x, y)
    return bg


@pytest.mark.parametrize("export", [to_control, linearize])
def test_implicit_equations_are_refused(export):
    with pytest.raises(EquationError, match="'nonlinear_loop' are implicit"):
        export(nonlinear_loop())


@pytest.mark.parametrize("export", [to_control, linearize])
def test_input_derivatives_are_refused(export):
    with pytest.raises(EquationError, match=r"need input derivatives \(Derivative\(u\(t\), t\)\)"):
        export(source_on_capacitor())


def test_unknown_parameter_is_named(msd_file):
    with pytest.raises(ModelError, match="unknown parameter.*stiffness"):
        to_control(msd_file, parameters={"stiffness": 3.0})


def test_parameter_without_a_value_is_named():
    bg = tank(a=None)
    with pytest.raises(ModelError, match="to_control: parameter a has no value: give it with parameters="):
        to_control(bg)


def test_non_numeric_parameter_is_named(msd_file):
    with pytest.raises(ModelError, match="parameter 'b' must be a number"):
        to_control(msd_file, parameters={"b": "heavy"})


def test_unknown_output_is_named(msd_file):
    with pytest.raises(ModelError, match="'x' is neither a detector nor a state.*detectors: v"):
        to_control(msd_file, outputs=["x"])
    with pytest.raises(ModelError, match="output 'y' uses unknown name.*speed"):
        to_control(msd_file, outputs={"y": "2*speed"})


def test_bad_operating_point_is_named(msd_file):
    with pytest.raises(ModelError, match="x0 must have 2 value"):
        linearize(msd_file, [1.0])
    with pytest.raises(ModelError, match="u0 names unknown signal.*G"):
        linearize(msd_file, u0={"G": 1.0})
    with pytest.raises(ModelError, match="x0 value of 'q_k' must be finite"):
        linearize(msd_file, [0.0, float("nan")])


def test_jacobian_not_finite_at_the_point_is_named():
    # the orifice's sqrt has an infinite slope at an empty tank
    with pytest.raises(EquationError, match="dq_tank/dq_tank in A is not a finite"):
        linearize(tank(), x0=[0.0])


def test_math_error_during_simulation_is_a_project_error():
    sys_ = to_control(tank())
    with pytest.raises(EquationError, match="state equations of 'tank' cannot be evaluated"):
        sys_.dynamics(0.0, np.array([-1.0]), np.array([0.0]))


def test_not_a_model_is_refused():
    with pytest.raises(ModelError, match="expected a BondGraph or StateEquations"):
        to_control("examples/rc_ladder.toml")


def test_missing_python_control_is_a_clear_error(msd_file, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(OptionalDependencyError, match="bondgraph-inversion\\[control\\]") as info:
        to_control(msd_file)
    assert isinstance(info.value, ImportError) and isinstance(info.value, BondGraphError)


def test_importing_the_packages_does_not_import_python_control():
    import subprocess

    code = "import bondgraph, inversion, sys; print('control' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.stdout.strip() == "False"


def driven_rc():
    """An RC cell whose source follows a sin(w t): a law depending on time explicitly."""
    bg = BondGraph("driven_rc", parameters={"R1": 1.0, "C1": 1.0, "w": 2.0})
    bg.add(Se("u", value="a*sin(w*t)", inputs=["a"]), OneJunction("J"), R("R1"), C("C1"))
    for x, y in [("u", "J"), ("J", "R1"), ("J", "C1")]:
        bg.connect(x, y)
    return bg


def test_time_varying_laws_are_evaluated_at_the_given_time():
    # dq/dt = (a sin(w t) - q/C1)/R1
    sys_ = to_control(driven_rc())
    assert np.allclose(sys_.dynamics(0.3, [0.5], [2.0]), [2.0 * np.sin(0.6) - 0.5], rtol=1e-14)
    lin = linearize(driven_rc(), [0.5], [2.0], time=0.3)
    assert np.allclose(lin.B, [[np.sin(0.6)]], rtol=1e-14) and np.allclose(lin.A, [[-1.0]])


def test_output_asked_for_twice_is_refused(msd_file):
    with pytest.raises(ModelError, match="output 'v' is asked for twice"):
        to_control(msd_file, outputs=["v", "v"])
