"""The control model assembled from library parts is today's hand-built one.

(a) Its state equations equal those of :func:`pneumatic_case.cylinder.models.control_model`
exactly (sympy identity), once its flat state names are mapped onto today's:
the mapping is read off the models (a state shown by a detector both models
have, and otherwise the one storage of each element kind), not written by hand.
(b) Its inverse for the outputs (y, K) equals today's inverse and the
hand-derived pressures (7) and mass flows (14)-(15) of
:mod:`pneumatic_case.cylinder.reference_model` at random points.
(c) The same for the servovalves as modulated resistors fed by the supply
(``servo="valve"``, with the known inputs F_ext and P_S): its inverse to the
voltages equals today's one-step inverse and the two-step hand route, (16)
solved for u with the hand-derived flows and pressures, at random points,
with random polynomials for each valve's phi_X and psi_X.
"""

import numpy as np
import pytest
import sympy
from sympy.core.function import AppliedUndef

import inversion
from bondgraph import state_equations
from bondgraph.components import path_of
from bondgraph.io import load, save
from pneumatic_case.cylinder.assembly import CYLINDER, control_model_from_parts
from pneumatic_case.cylinder.inversion_study import inverse_model
from pneumatic_case.cylinder.models import CONTROL_PARAMETERS, control_model, stiffness_expression
from pneumatic_case.cylinder.reference_model import hand_mass_flows, hand_pressures, reference_signals
from pneumatic_case.cylinder.voltage_inversion import voltage_inverse


def storage_kinds(bg, eqs):
    """state name -> kind of the element that stores it."""
    kinds = {}
    for element in bg:
        for state in element.states:
            kinds[state] = type(element).__name__
    return {s.name: kinds[s.name] for s in eqs.states}


def state_map(parts, parts_eqs, today, today_eqs):
    """Flat state names of *parts* -> today's names.

    A state shown alone by a detector of the same name in both models (the
    pressure detectors; the position detector ``cylinder__y``, read as
    ``cylinder.y``, is today's ``y``) maps onto the state that detector shows
    there; any other state onto the one state of the same element kind.
    """
    out = {}
    for name, shown in parts_eqs.outputs.items():
        other = today_eqs.outputs.get(name, today_eqs.outputs.get(path_of(name).rsplit(".", 1)[-1]))
        if isinstance(shown, sympy.Symbol) and isinstance(other, sympy.Symbol):
            out[shown.name] = other.name
    parts_kinds, today_kinds = storage_kinds(parts, parts_eqs), storage_kinds(today, today_eqs)
    for state, kind in parts_kinds.items():
        if state not in out:
            same = [s for s, k in today_kinds.items() if k == kind and s not in out.values()]
            assert len(same) == 1, (state, kind, same)
            out[state] = same[0]
    return out


@pytest.fixture(scope="module")
def models():
    parts, today = control_model_from_parts(), control_model()
    return parts, state_equations(parts), today, state_equations(today)


def test_the_model_is_made_of_library_parts(models):
    parts = models[0]
    assert {i.part.name for i in parts.instances.values()} == {"cylinder", "mass", "damper"}
    assert set(parts.parameters) == set(CONTROL_PARAMETERS)  # every part tied to the paper's names


def test_state_equations_equal_todays_control_model(models):
    assert_same_state_equations(models[0], models[2])


def test_known_external_force_from_parts_equals_todays():
    assert_same_state_equations(control_model_from_parts(known_inputs=("F_ext",)),
                                control_model(known_inputs=("F_ext",)))


def parts_inverse(models):
    """Inputs q_P, q_N for outputs y, K of the model from parts, K (5) in its state names."""
    names = state_map(*models)
    bg = control_model_from_parts()
    inv = inversion.invert(bg, ["q_P", "q_N"], [f"{CYLINDER}__y", "pressure_N"])
    K = stiffness_expression().xreplace({sympy.Symbol(b): sympy.Symbol(a) for a, b in names.items()})
    return inv.with_output("pressure_N", K, "K")


def at_random_point(exprs, rng, t, funcs):
    """Every expression at one random point: parameters, and each output with its derivatives."""
    values = {}
    for func in funcs:
        for order in range(4, 0, -1):
            values[sympy.Derivative(func, (t, order))] = rng.uniform(-1.0, 1.0)
        values[func] = rng.uniform(-0.05, 0.05) if func.func.__name__ in ("y", "cylinder__y") else \
            rng.uniform(2e5, 6e5)
    scale = {"S_P": 8e-4, "S_N": 6e-4, "V_Pd": 1e-5, "V_Nd": 1e-5, "l": 0.5, "k": 1.2, "r": 287.0,
             "T_S": 293.0, "M": 2.0, "b": 50.0, "F_ext": 10.0, "P_S": 7e5}
    params = {sympy.Symbol(n): s * rng.uniform(0.5, 1.5) for n, s in scale.items()}
    out = []
    for expr in exprs:
        value = expr.xreplace(values).xreplace(params)
        leftover = value.atoms(AppliedUndef) | value.free_symbols
        assert not leftover, leftover
        out.append(float(value))
    return out


def test_inverse_equals_todays_and_the_hand_derived_7_14_15(models):
    inv, today = parts_inverse(models), inverse_model()
    t, y, K = reference_signals()
    assert inv.orders == {f"{CYLINDER}__y": 3, "K": 1} and inv.is_flat
    to_today = {inv.output_functions[f"{CYLINDER}__y"]: y, inv.output_functions["K"]: K}
    ours = [inv.inputs["q_P"], inv.inputs["q_N"], inv.states[f"{CYLINDER}__P_P"],
            inv.states[f"{CYLINDER}__P_N"]]
    ours = [e.xreplace(to_today) for e in ours]
    theirs = [today.inputs["q_P"], today.inputs["q_N"], today.states["P_P"], today.states["P_N"]]
    hand = [*hand_mass_flows(y, K, t), *hand_pressures(y, K, t)]
    rng = np.random.default_rng(17)
    for _ in range(5):
        state = rng.bit_generator.state
        a = at_random_point(ours, rng, t, [y, K])
        rng.bit_generator.state = state
        b = at_random_point(theirs, rng, t, [y, K])
        rng.bit_generator.state = state
        c = at_random_point(hand, rng, t, [y, K])
        assert a == pytest.approx(b, rel=1e-9)
        assert a == pytest.approx(c, rel=1e-9)


def test_servovalve_parts_give_todays_polynomial_model_and_voltages():
    parts, today = control_model_from_parts(servo="polynomial"), control_model(servo="polynomial")
    parts_eqs, today_eqs = state_equations(parts), state_equations(today)
    names = state_map(parts, parts_eqs, today, today_eqs)
    # the command of instance servo_X is the input of today's element servo_X
    inputs = {}
    for side in ("P", "N"):
        (ours,), (theirs,) = parts.instances[f"servo_{side}"].part.input_names(), \
            today.elements[f"servo_{side}"].inputs
        inputs[f"servo_{side}__{ours}"] = theirs
    rename = {sympy.Symbol(a): sympy.Symbol(b) for a, b in {**names, **inputs}.items()}
    expected = dict(zip((s.name for s in today_eqs.states), today_eqs.rhs))
    for state, rhs in zip(parts_eqs.states, parts_eqs.rhs):
        assert sympy.simplify(rhs.xreplace(rename) - expected[names[state.name]]) == 0
    assert set(parts.functions) == set(today.functions) == {"phi_P", "psi_P", "phi_N", "psi_N"}

    inv = inversion.invert(parts, list(inputs), [f"{CYLINDER}__y", "pressure_N"])
    K = stiffness_expression().xreplace({sympy.Symbol(b): sympy.Symbol(a) for a, b in names.items()})
    inv = inv.with_output("pressure_N", K, "K")
    t, y, K_t = reference_signals()
    to_today = {inv.output_functions[f"{CYLINDER}__y"]: y, inv.output_functions["K"]: K_t}
    theirs = inverse_model(servo="polynomial")
    for ours, their in inputs.items():
        got = inv.inputs[ours].xreplace(to_today)
        assert sympy.simplify(got - theirs.inputs[their]) == 0, ours


@pytest.mark.parametrize("flat", [False, True])
def test_the_model_from_parts_survives_save_and_load(tmp_path, flat):
    """Written with its parts beside it (the cylinder's pistons as library parts) or flat."""
    bg = control_model_from_parts(servo="polynomial")
    save(bg, tmp_path / "cylinder_parts.toml", flat=flat)
    again = load(tmp_path / "cylinder_parts.toml")
    assert bool(again.instances) is not flat
    ours, theirs = state_equations(bg), state_equations(again)
    assert again.parameters == bg.parameters and theirs.states == ours.states
    assert theirs.rhs == ours.rhs and theirs.outputs == ours.outputs


def assert_same_state_equations(parts, today):
    """The state equations of *parts* are today's (sympy identity), states mapped; same inputs, parameters."""
    parts_eqs, today_eqs = state_equations(parts), state_equations(today)
    names = state_map(parts, parts_eqs, today, today_eqs)
    assert sorted(names.values()) == sorted(s.name for s in today_eqs.states)
    rename = {sympy.Symbol(a): sympy.Symbol(b) for a, b in names.items()}
    expected = dict(zip((s.name for s in today_eqs.states), today_eqs.rhs))
    for state, rhs in zip(parts_eqs.states, parts_eqs.rhs):
        assert sympy.simplify(rhs.xreplace(rename) - expected[names[state.name]]) == 0, state
    assert [u.name for u in parts_eqs.inputs] == [u.name for u in today_eqs.inputs]
    assert parts.parameters == today.parameters and set(parts.functions) == set(today.functions)
    return names


@pytest.mark.parametrize("known", [(), ("P_S",), ("F_ext", "P_S")])
def test_valve_model_from_parts_equals_todays(known):
    parts, today = (control_model_from_parts(servo="valve", known_inputs=known),
                    control_model(servo="valve", known_inputs=known))
    assert {i.part.name for i in parts.instances.values()} == {"cylinder", "mass", "damper"}
    assert_same_state_equations(parts, today)


def polynomial_valves(rng):
    """Each valve's phi_X, psi_X as random quadratics of the pressure in bar (psi_X > 0)."""
    x = sympy.Symbol("x")
    out = {}
    for side in ("P", "N"):
        for name, (low, high) in ((f"phi_{side}", (-1e-3, 1e-3)), (f"psi_{side}", (2e-4, 1e-3))):
            c = rng.uniform(low, high, 3)
            out[sympy.Function(name)] = sympy.Lambda(x, c[0] + c[1] * x / 1e5 + c[2] * (x / 1e5) ** 2)
    return out


def with_valves(expr, valves):
    for function, law in valves.items():
        expr = expr.replace(function, law)
    return expr


def test_valve_inverse_equals_todays_and_the_two_step_hand_route():
    parts = control_model_from_parts(servo="valve")
    names = assert_same_state_equations(parts, control_model(servo="valve"))
    inv = inversion.invert(parts, ["u_P", "u_N"], [f"{CYLINDER}__y", "pressure_N"])
    K = stiffness_expression().xreplace({sympy.Symbol(b): sympy.Symbol(a) for a, b in names.items()})
    inv = inv.with_output("pressure_N", K, "K")
    assert inv.orders == {f"{CYLINDER}__y": 3, "K": 1} and inv.is_flat
    t, y, K_t = reference_signals()
    to_today = {inv.output_functions[f"{CYLINDER}__y"]: y, inv.output_functions["K"]: K_t}
    today = voltage_inverse()
    flows, pressures = hand_mass_flows(y, K_t, t), hand_pressures(y, K_t, t)
    rng = np.random.default_rng(18)
    for _ in range(5):
        valves = polynomial_valves(rng)
        ours, theirs, hand = [], [], []
        for side, q, P in zip(("P", "N"), flows, pressures):
            phi, psi = sympy.Function(f"phi_{side}"), sympy.Function(f"psi_{side}")
            ours.append(inv.inputs[f"u_{side}"].xreplace(to_today))
            theirs.append(today.inputs[f"u_{side}"])
            hand.append((q - phi(P)) / psi(P))  # (16) solved for u, the flows and pressures by hand
        exprs = [with_valves(e, valves) for e in ours + theirs + hand]
        values = at_random_point(exprs, rng, t, [y, K_t])
        assert values[:2] == pytest.approx(values[2:4], rel=1e-9)
        assert values[:2] == pytest.approx(values[4:], rel=1e-9)


def test_other_servos_are_refused():
    with pytest.raises(ValueError, match="servo must be one of 'flow', 'polynomial', 'valve'"):
        control_model_from_parts(servo="thermal")
    with pytest.raises(ValueError, match="P_S is a signal of the model only with servo='valve'"):
        control_model_from_parts(known_inputs=("P_S",))
