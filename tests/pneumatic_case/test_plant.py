"""The fair plant: its parameters, its stick-slip friction and its independence from the controller."""

import math

import numpy as np
import pytest

from bondgraph.exceptions import ModelError, ValidationError
from pneumatic_case.bench.friction import friction_with_stiction, stribeck_curve
from pneumatic_case.cylinder.parameters import CylinderParameters
from pneumatic_case.bench.plant import PERTURBATIONS, Plant, PlantParameters
from pneumatic_case.bench.simulation import initial_pressures, plant_for

NOMINAL = CylinderParameters()


def _plant(**changes):
    return plant_for(PlantParameters(**changes))


def _state_with_force(plant, force, y0=0.0, P_N=3e5):
    """Rest state whose pressures push the load with *force* (N) beyond the atmospheric load."""
    c = plant.cylinder
    P_P = (c.S_N * P_N + c.F_ext + force) / c.S_P
    return plant.initial_state(y0, P_P, P_N)


def _hold(plant, x, duration, dt=1e-3):
    """Integrate with both valves closed (0 V); return the positions and momenta per step."""
    ys, ps = [], []
    for _ in range(int(round(duration / dt))):
        x = plant.step(x, 0.0, 0.0, dt, 2)
        ys.append(x[plant.state_names.index("y")])
        ps.append(x[plant.state_names.index("p_M")])
    return np.array(ys), np.array(ps), x


# -- parameters ----------------------------------------------------------------------------


def test_default_plant_parameters_are_nominal_with_stick_slip_noise_and_delay():
    pp = PlantParameters()
    assert pp.cylinder == NOMINAL
    assert pp.friction_model == "karnopp"
    assert pp.position_noise_std > 0 and pp.pressure_noise_std > 0 and pp.quantise
    assert pp.valve_delay > 0


@pytest.mark.parametrize("name", sorted(PERTURBATIONS))
def test_perturbed_scales_exactly_the_named_fields(name):
    pp = PlantParameters().perturbed(**{name: 1.25})
    for field in PERTURBATIONS[name]:
        assert getattr(pp.cylinder, field) == pytest.approx(1.25 * getattr(NOMINAL, field), rel=1e-12)
    untouched = {"M", "b", "F_coulomb", "F_static", "V_Pd", "V_Nd", "valve_frequency", "P_S", "T_S", "K_th"}
    untouched -= set(PERTURBATIONS[name])
    for field in untouched:
        assert getattr(pp.cylinder, field) == getattr(NOMINAL, field)


@pytest.mark.parametrize("factors", [{"P_S": 0.8}, {"T_S": 1.1}, {"P_S": 1.1, "T_S": 0.95}])
def test_supply_changes_keep_the_valve_conductance(factors):
    pp = PlantParameters().perturbed(**factors)
    assert pp.cylinder.valve_conductance == pytest.approx(NOMINAL.valve_conductance, rel=1e-12)


def test_valve_capacity_scales_the_conductance_also_with_a_supply_change():
    pp = PlantParameters().perturbed(valve_capacity=0.8, P_S=0.9)
    assert pp.cylinder.valve_conductance == pytest.approx(0.8 * NOMINAL.valve_conductance, rel=1e-12)


def test_perturbed_reports_every_bad_factor():
    with pytest.raises(ValidationError) as info:
        PlantParameters().perturbed(mass=2.0, b=-1.0, M=float("nan"))
    text = str(info.value)
    assert "unknown factor 'mass'" in text and "factor b must be" in text and "factor M must be" in text


def test_plant_parameters_validation_names_the_field():
    with pytest.raises(ValidationError, match="friction_model must be one of karnopp, lugre, tanh"):
        PlantParameters(friction_model="coulomb")
    with pytest.raises(ValidationError, match="valve_delay must be a finite number >= 0"):
        PlantParameters(valve_delay=-1e-3)
    with pytest.raises(ModelError, match="Plant takes PlantParameters or CylinderParameters"):
        Plant("nominal")


def test_plant_accepts_bare_cylinder_parameters():
    plant = Plant(NOMINAL.replace(M=20.0))
    assert plant.params.cylinder.M == 20.0 and plant.params.friction_model == "karnopp"


def test_plant_is_the_thermal_bond_graph_not_the_control_model():
    plant = _plant()
    assert plant.equations.graph.name == "cylinder_thermal"
    assert plant.state_names[:6] == ["p_M", "y", "m_P", "U_P", "m_N", "U_N"]


# -- stick-slip friction -------------------------------------------------------------------


def test_karnopp_load_stays_exactly_still_below_the_static_force():
    plant = _plant()
    x = _state_with_force(plant, 0.6 * NOMINAL.F_static)
    ys, ps, x = _hold(plant, x, 0.05)
    assert np.all(ps == 0.0) and np.all(ys == 0.0)
    assert x[-1] == 1.0
    assert plant.measure(x)["F_f"] == pytest.approx(plant.measure(x)["F_app"], abs=1e-12)


def test_smooth_tanh_friction_lets_the_same_load_creep():
    plant = _plant(friction_model="tanh")
    x = _state_with_force(plant, 0.6 * NOMINAL.F_static)
    ys, ps, _ = _hold(plant, x, 0.05)
    assert ys[-1] > 1e-6 and np.all(ps > 0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_karnopp_breaks_away_above_the_static_force_in_the_force_direction(sign):
    plant = _plant()
    x = _state_with_force(plant, sign * 2.0 * NOMINAL.F_static)
    ys, ps, x = _hold(plant, x, 0.02)
    assert sign * ys[-1] > 1e-5 and np.all(sign * ps[1:] > 0)
    v = x[plant.state_names.index("p_M")] / NOMINAL.M
    assert plant.measure(x)["F_f"] == pytest.approx(sign * float(stribeck_curve(v, NOMINAL)), rel=1e-12)


def test_karnopp_load_sticks_again_when_the_force_drops():
    plant = _plant()
    x = _state_with_force(plant, 2.0 * NOMINAL.F_static)
    _, _, x = _hold(plant, x, 0.005)
    assert x[plant.state_names.index("p_M")] > 0
    # empty chamber P's excess: the applied force falls below the static level, the load stops and sticks
    stuck = False
    for _ in range(400):
        x = plant.step(x, -2.0, 0.0, 1e-3, 2)
        if x[-1] == 1.0:
            stuck = True
            break
    assert stuck and x[plant.state_names.index("p_M")] == 0.0
    assert abs(plant.measure(x)["F_app"]) <= NOMINAL.F_static


def test_friction_force_agrees_with_the_vectorised_karnopp_law():
    plant = _plant()
    ip = plant.state_names.index("p_M")
    x = plant.initial_state(0.0, 3e5, 3e5)
    for applied in (-40.0, -12.0, 0.0, 5.0, 15.0, 30.0):
        assert plant.friction_force(x, applied) == pytest.approx(
            float(friction_with_stiction(0.0, applied, NOMINAL)), abs=1e-12)
    for v in (-0.3, -1e-3, 2e-3, 0.5):
        x[ip] = NOMINAL.M * v
        assert plant.friction_force(x, 0.0) == pytest.approx(float(friction_with_stiction(v, 0.0, NOMINAL)),
                                                             rel=1e-12)


def test_lugre_presliding_is_a_small_spring_then_sliding():
    plant = _plant(friction_model="lugre")
    x = _state_with_force(plant, 0.6 * NOMINAL.F_static)
    ys, _, _ = _hold(plant, x, 0.2)
    presliding = 0.6 * NOMINAL.F_static / plant.params.lugre_stiffness
    assert 0.0 < np.max(np.abs(ys)) < 5 * presliding  # bounded, micrometres: the load does not slide
    x = _state_with_force(plant, 3.0 * NOMINAL.F_static)
    ys, _, _ = _hold(plant, x, 0.05)
    assert ys[-1] > 10 * NOMINAL.F_static / plant.params.lugre_stiffness  # far beyond the bristle range


def test_friction_enters_only_the_momentum_equation():
    plant = _plant()
    x = plant.initial_state(0.05, 4e5, 3e5)
    x[plant.state_names.index("p_M")] = NOMINAL.M * 0.1
    dx = plant.derivative(x, 3.0, -2.0)
    free = plant._rhs(*x[:10], 3.0, -2.0)
    ip = plant.state_names.index("p_M")
    assert dx[ip] == pytest.approx(free[ip] - float(stribeck_curve(0.1, NOMINAL)), rel=1e-12)
    assert [dx[i] for i in range(10) if i != ip] == [free[i] for i in range(10) if i != ip]


# -- initial state ---------------------------------------------------------------------------


def test_initial_state_gas_at_wall_temperature():
    plant = Plant(NOMINAL.replace(T_cyl=300.0))
    P_P, P_N = initial_pressures(-0.1, 2500.0, NOMINAL)
    m = plant.measure(plant.initial_state(-0.1, P_P, P_N))
    assert m["T_P"] == pytest.approx(300.0) and m["T_N"] == pytest.approx(300.0)
    assert m["P_P"] == pytest.approx(P_P) and m["P_N"] == pytest.approx(P_N)
    assert math.isclose(m["v"], 0.0)
