"""The electropneumatic cylinder as (pseudo-)bond graphs.

Two models, built with :mod:`bondgraph` and with parameter defaults from
:class:`pneumatic_case.cylinder.parameters.CylinderParameters`:

* :func:`control_model` — the polytropic model (12), (13), (17): states
  ``y`` (position, an integrated flow detector), ``p_M`` (momentum of the
  load), ``P_P`` and ``P_N`` (chamber pressures, rate-form C fields).  Each
  chamber is a two-port C field: a mass port (pressure, mass flow: a
  pseudo-bond) and a volume port (pressure, volume flow: a true bond) linked
  to the load through TF:S_X.  The servovalves are modulated mass-flow
  sources.  With ``friction="smooth"`` the load also carries an R element
  ``dry_friction``, the smooth Coulomb/Stribeck law
  :func:`smooth_friction_force`.
* :func:`thermal_model` — the plant model (1)-(4): each chamber a three-port
  C field with states ``m_X`` (mass) and ``U_X`` (internal energy): mass port
  (P, mass flow), energy port (T, energy flow: enthalpy plus heat) and volume
  port; the heat exchange with the wall is an R element between the chamber
  temperature and Se:T_cyl.

Bond orientation is the drawing's sign convention, and the laws do not
depend on it: chamber P's volume bond points out of the chamber (P_P drives
the load), chamber N's into it (P_N opposes the load), and both chambers'
laws use the flow *into* the chamber, ``f_vol = -dV/dt``, as every port of a
C field does (the toolkit corrects the sign of a bond that points away).

Examples
--------
>>> from bondgraph import assign_causality
>>> bg = control_model()
>>> assign_causality(bg).states
['p_M', 'y', 'P_P', 'P_N']
"""

import sympy

from bondgraph import (
    CField,
    De,
    Dq,
    I,
    MR,
    MSe,
    MSf,
    OneJunction,
    R,
    Se,
    TF,
    BondGraph,
    ZeroJunction,
)

from bondgraph.exceptions import ModelError

from .parameters import CylinderParameters

__all__ = ["control_model", "thermal_model", "supplied_servovalve", "stiffness_expression", "smooth_friction_force",
           "smooth_friction_parameters", "CONTROL_PARAMETERS", "FRICTION_PARAMETERS", "FRICTION_CHOICES"]

#: Parameters of the control model, named as in the reference note.
CONTROL_PARAMETERS = ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b", "F_ext")

#: Parameters of the smooth dry friction (``control_model(friction="smooth")``).
FRICTION_PARAMETERS = ("F_c", "F_s", "v_s", "v_st")
#: Dry friction in the control model: none (the paper's (17)) or the smooth Stribeck law.
FRICTION_CHOICES = (None, "smooth")
#: The smooth law's tanh velocity ``v_s`` as a fraction of the Stribeck velocity ``v_st``.
SMOOTHING_RATIO = 0.25
#: The smoothing ratio of the controller's friction feedforward and of the sizing with friction
#: (``v_s = v_st``): measured in closed loop, 0.25 saturates the valves at each start and stop
#: of a move through the steep rate ``F_f'(v_d) a_d``, 1.0 does not (benchmarks/friction_breakaway.py).
FEEDFORWARD_SMOOTHING_RATIO = 1.0

_V_P = "(V_Pd + S_P*(l/2 + y))"
_V_N = "(V_Nd + S_N*(l/2 - y))"


def stiffness_expression():
    """The pneumatic stiffness (5) in the control model's names.

    Examples
    --------
    >>> stiffness_expression()
    k*(P_N*S_N**2/(S_N*(l/2 - y) + V_Nd) + P_P*S_P**2/(S_P*(l/2 + y) + V_Pd))
    """
    P_P, P_N, y, k, S_P, S_N, V_Pd, V_Nd, l = sympy.symbols("P_P P_N y k S_P S_N V_Pd V_Nd l")
    V_P = V_Pd + S_P * (l / 2 + y)
    V_N = V_Nd + S_N * (l / 2 - y)
    return k * (S_P**2 * P_P / V_P + S_N**2 * P_N / V_N)


def smooth_friction_force(v):
    """The smooth Coulomb/Stribeck dry friction of the control model, a sympy expression in *v*.

    ``F_f(v) = (F_c + (F_s - F_c) (1 - tanh(v/v_st)**2)) tanh(v/v_s)``: odd,
    smooth, ``F_c`` when sliding fast, rising towards ``F_s`` below the
    Stribeck velocity ``v_st``, with ``sgn(v)`` smoothed over ``v_s``. It is
    the law of the R element ``dry_friction`` of
    ``control_model(friction="smooth")`` (``e = F_f(f)``) and of the
    controller's friction feedforward.

    The Stribeck bell is ``sech**2 = 1 - tanh**2`` rather than the plant's
    Gaussian ``exp(-(v/v_st)**2)`` (:mod:`pneumatic_case.bench.friction`; the two
    agree at rest and differ by 0.05 of ``F_s - F_c`` at ``v = v_st``): the
    inversion's rational normalisation turns ``exp(-x)`` into ``1/exp(x)``,
    and the inverse then overflows (inf * 0) at any speed above about
    ``26 v_st``; with tanh alone the inverse stays a polynomial in tanh,
    finite at every speed.

    Examples
    --------
    >>> import sympy
    >>> F = smooth_friction_force(sympy.Symbol("v"))
    >>> float(F.subs({"v": 1, "F_c": 25, "F_s": 40, "v_s": 0.0025, "v_st": 0.01}))
    25.0
    """
    F_c, F_s, v_s, v_st = sympy.symbols("F_c F_s v_s v_st")
    bell = 1 - sympy.tanh(v / v_st) ** 2
    return (F_c + (F_s - F_c) * bell) * sympy.tanh(v / v_s)


def smooth_friction_parameters(params=None, smoothing_ratio=None):
    """Values of ``F_c, F_s, v_s, v_st`` from a CylinderParameters (the plant's friction levels).

    ``F_c = F_coulomb``, ``F_s = F_static``, ``v_st = v_stribeck`` and the
    smoothing velocity ``v_s = SMOOTHING_RATIO * v_stribeck`` (an assumption:
    a quarter of the Stribeck velocity lets the smooth law reach about 89 %
    of ``F_s`` while keeping ``dF_f/dv`` finite for the inverse); *smoothing_ratio*
    overrides ``SMOOTHING_RATIO``.

    Examples
    --------
    >>> from pneumatic_case.cylinder.parameters import CylinderParameters
    >>> smooth_friction_parameters(CylinderParameters(F_coulomb=25.0, F_static=40.0))
    {'F_c': 25.0, 'F_s': 40.0, 'v_s': 0.0025, 'v_st': 0.01}
    """
    p = params if params is not None else CylinderParameters()
    if not p.v_stribeck > 0:
        raise ModelError(f"smooth friction needs v_stribeck > 0 (got {p.v_stribeck!r})")
    ratio = SMOOTHING_RATIO if smoothing_ratio is None else float(smoothing_ratio)
    if not ratio > 0:
        raise ModelError(f"smooth friction needs smoothing_ratio > 0 (got {smoothing_ratio!r})")
    return {"F_c": float(p.F_coulomb), "F_s": float(p.F_static), "v_s": ratio * float(p.v_stribeck),
            "v_st": float(p.v_stribeck)}


def _defaults(params, names):
    p = params if params is not None else CylinderParameters()
    values = {}
    for name in names:
        values[name] = float(getattr(p, name))
    return values


#: Constants of the models that may be known inputs instead (signals whose
#: trajectories are given to the inverse): the external force, the supply pressure.
KNOWN_INPUT_CHOICES = ("F_ext", "P_S")


def _known_inputs(known_inputs, servo):
    chosen = set(known_inputs)
    unknown = sorted(chosen - set(KNOWN_INPUT_CHOICES))
    if unknown or isinstance(known_inputs, str):
        raise ValueError(f"known_inputs must be a collection of {', '.join(KNOWN_INPUT_CHOICES)} "
                         f"(got {known_inputs!r})")
    if "P_S" in chosen and servo != "valve":
        raise ValueError("known_inputs: P_S is a signal of the model only with servo='valve' "
                         "(the other models have no supply element)")
    return chosen


def _mechanics(bg, *, friction_input, external_force_input=False, smooth_friction=False):
    """Load: 1-junction with I:M, R:b, Se:F_ext (and MSe:F_f or R:dry_friction), position detector y."""
    bg.add(OneJunction("load"), I("M", parameter="M"), R("viscous", parameter="b"),
           Se("atmosphere", value="F_ext", inputs=["F_ext"] if external_force_input else []), Dq("y"))
    bg.connect("load", "M")
    bg.connect("load", "viscous")
    bg.connect("load", "atmosphere")
    bg.connect("load", "y")
    if friction_input:
        bg.add(MSe("friction", value=sympy.Symbol("F_f"), inputs=["F_f"]))
        bg.connect("load", "friction")
    if smooth_friction:
        law = sympy.Eq(sympy.Symbol("e"), smooth_friction_force(sympy.Symbol("f")))
        bg.add(R("dry_friction", law=f"e = {law.rhs}"))
        bg.connect("load", "dry_friction")


def _connect_piston(bg, side, chamber):
    """Chamber volume port -- TF:S_X -- load; P drives the load, N opposes it."""
    if side == "P":
        bg.connect(chamber, "piston_P", tail_port="vol")
        bg.connect("piston_P", "load")
    else:
        bg.connect("load", "piston_N")
        bg.connect("piston_N", chamber, head_port="vol")


def supplied_servovalve(bg, side, params, *, supply_input=False):
    """Servovalve *side* as a modulated resistor fed by the supply (``servo="valve"``); its outlet's name.

    Adds ``Se:supply_X`` (the supply pressure ``P_S``, a parameter of *bg* or, with
    *supply_input*, a signal), the 1-junction ``valve_X`` and ``MR:servo_X`` with the law (16)
    written in the chamber pressure: the drop is ``e = P_S - P``, so
    ``f = phi_X(P_S - e) + psi_X(P_S - e) u_X`` (``phi_X``, ``psi_X`` undefined functions,
    ``u_X`` an input).  The caller bonds the returned outlet ``valve_X`` to the chamber's
    mass port.

    Examples
    --------
    >>> bg = BondGraph("valve_only")
    >>> supplied_servovalve(bg, "P", CylinderParameters())
    'valve_P'
    >>> bg.input_names(), bg.parameters["P_S"]
    (['u_P'], 700000.0)
    """
    for fn in (f"phi_{side}", f"psi_{side}"):
        bg.add_function(fn)
    if "P_S" not in bg.parameters and not supply_input:
        bg.add_parameter("P_S", float(params.P_S))
    law = f"f = phi_{side}(P_S - e) + psi_{side}(P_S - e)*u_{side}"
    bg.add(Se(f"supply_{side}", value="P_S", inputs=["P_S"] if supply_input else []),
           OneJunction(f"valve_{side}"), MR(f"servo_{side}", law=law, inputs=[f"u_{side}"]))
    bg.connect(f"supply_{side}", f"valve_{side}")
    bg.connect(f"valve_{side}", f"servo_{side}")
    return f"valve_{side}"


def control_model(params=None, *, servo="flow", name="cylinder_control", known_inputs=(), friction=None):
    """The polytropic control model as a pseudo-bond graph.

    Parameters
    ----------
    params : CylinderParameters, optional
        Numeric defaults of the parameters (all overridable later).
    servo : {"flow", "polynomial", "valve"}
        ``"flow"``: the servovalves are mass-flow sources with inputs ``q_P``,
        ``q_N``.  ``"polynomial"``: modulated sources with the static model
        (16) ``q = phi_X(P) + psi_X(P) u_X`` (``phi_X``, ``psi_X`` undefined
        functions), inputs ``u_P``, ``u_N``.  ``"valve"``: each servovalve a
        modulated resistor ``servo_X`` (MR) between ``Se:P_S`` and the chamber,
        its law (16) in the chamber pressure ``P_S - e``; inputs ``u_P``, ``u_N``.
    name : str
    known_inputs : collection of {"F_ext", "P_S"}, optional
        Constants made signals of the model (known inputs of its inverses,
        their trajectories given, not parameters): the external force
        ``F_ext`` (Se:atmosphere) and, with ``servo="valve"``, the supply
        pressure ``P_S`` (Se:supply_P and Se:supply_N).
    friction : {None, "smooth"}, optional
        ``None`` (default): no dry friction, the paper's (17).  ``"smooth"``:
        an R element ``dry_friction`` on the load's 1-junction with the law
        ``e = F_f(f)`` of :func:`smooth_friction_force`, parameters
        ``F_c, F_s, v_s, v_st`` from :func:`smooth_friction_parameters`
        (overridable like every parameter).

    Returns
    -------
    BondGraph
        Elements: ``servo_P``, ``servo_N`` (sources), ``JP``/``JN``
        (0-junctions at the chamber mass ports) with pressure detectors
        ``pressure_P``/``pressure_N``,
        ``chamber_P``/``chamber_N`` (C fields), ``piston_P``/``piston_N`` (TF),
        ``load`` (1-junction) with ``M``, ``viscous``, ``atmosphere`` and the
        position detector ``y``.

    Examples
    --------
    >>> bg = control_model(servo="polynomial")
    >>> bg.input_names()
    ['u_P', 'u_N']
    >>> sorted(control_model(friction="smooth").parameters)[:4]
    ['F_c', 'F_ext', 'F_s', 'M']
    """
    if friction not in FRICTION_CHOICES:
        raise ModelError(f"control_model: friction must be None or 'smooth' (got {friction!r})")
    known = _known_inputs(known_inputs, servo)
    values = _defaults(params, ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S", "M", "b"))
    p = params if params is not None else CylinderParameters()
    if "F_ext" not in known:
        values["F_ext"] = float(p.F_ext)
    bg = BondGraph(name, parameters=values)
    bg.description = "electropneumatic cylinder, polytropic control model (12), (13), (17)"
    if friction == "smooth":
        for key, value in smooth_friction_parameters(p).items():
            bg.add_parameter(key, value)
    _mechanics(bg, friction_input=False, external_force_input="F_ext" in known,
               smooth_friction=friction == "smooth")
    # every port of a C field takes power in: f_vol is the volume flow INTO
    # the chamber (-dV/dt), whichever way the bond to the piston is drawn
    for side, V in (("P", _V_P), ("N", _V_N)):
        chamber = f"chamber_{side}"
        rate = f"k*r*T_S/{V}*(f_mass + P_{side}/(r*T_S)*f_vol)"
        bg.add(CField(chamber, ports=["mass", "vol"], states=[f"P_{side}"],
                      rates={f"P_{side}": rate},
                      outputs={"mass": f"P_{side}", "vol": f"P_{side}"}))
        if servo == "flow":
            source = MSf(f"servo_{side}", value=sympy.Symbol(f"q_{side}"), inputs=[f"q_{side}"])
        elif servo == "polynomial":
            for fn in (f"phi_{side}", f"psi_{side}"):
                bg.add_function(fn)
            e = sympy.Symbol("e")
            value = sympy.Function(f"phi_{side}")(e) + sympy.Function(f"psi_{side}")(e) * sympy.Symbol(f"u_{side}")
            source = MSf(f"servo_{side}", value=value, inputs=[f"u_{side}"])
        elif servo == "valve":
            source = None
        else:
            raise ValueError(f"servo must be 'flow', 'polynomial' or 'valve' (got {servo!r})")
        if source is None:
            valve = supplied_servovalve(bg, side, p, supply_input="P_S" in known)
            bg.add(ZeroJunction(f"J{side}"), De(f"pressure_{side}"),
                   TF(f"piston_{side}", parameter=f"1/S_{side}" if side == "P" else f"S_{side}"))
            bg.connect(valve, f"J{side}")
            bg.connect(f"J{side}", chamber, head_port="mass")
            bg.connect(f"J{side}", f"pressure_{side}")
            _connect_piston(bg, side, chamber)
            continue
        bg.add(source, ZeroJunction(f"J{side}"), De(f"pressure_{side}"),
               TF(f"piston_{side}", parameter=f"1/S_{side}" if side == "P" else f"S_{side}"))
        bg.connect(f"servo_{side}", f"J{side}")
        bg.connect(f"J{side}", chamber, head_port="mass")
        bg.connect(f"J{side}", f"pressure_{side}")
        _connect_piston(bg, side, chamber)
    return bg


def thermal_model(params=None, *, enthalpy="inputs", name="cylinder_thermal", known_inputs=()):
    """The thermal plant model (1)-(4) as a pseudo-bond graph.

    Parameters
    ----------
    params : CylinderParameters, optional
    enthalpy : {"inputs", "supply"}
        ``"inputs"`` (the simulation plant): mass flows ``q_P``, ``q_N``,
        energy flows ``H_P``, ``H_N`` and the friction force ``F_f`` are
        inputs, computed outside the graph by the servovalve and friction
        models.  ``"supply"`` (for structural analysis): the energy flow is
        tied to the mass flow as if air always came from the supply,
        ``H_X = c_p T_S q_X``, so the inputs are ``q_P``, ``q_N`` only.
    name : str
    known_inputs : collection of {"F_ext"}, optional
        The external force as a signal of the model (a known input of its
        inverses) instead of a parameter.

    Returns
    -------
    BondGraph
        States ``p_M`` (momentum of the load), ``y``, ``m_P``, ``U_P``, ``m_N``, ``U_N``;
        detectors ``pressure_P``, ``temperature_P``, ``pressure_N``,
        ``temperature_N`` and ``y``.

    Examples
    --------
    >>> thermal_model().input_names()
    ['F_f', 'q_P', 'H_P', 'q_N', 'H_N']
    """
    p = params if params is not None else CylinderParameters()
    values = _defaults(p, ("S_P", "S_N", "V_Pd", "V_Nd", "l", "r", "T_S", "T_cyl", "M", "b",
                           "K_th", "bore", "rod_diameter"))
    known = _known_inputs(known_inputs, "thermal")
    if "F_ext" not in known:
        values["F_ext"] = float(p.F_ext)
    values["c_v"] = float(p.c_v)
    values["c_p"] = float(p.c_p)
    bg = BondGraph(name, parameters=values)
    bg.description = "electropneumatic cylinder, thermal plant model (1)-(4)"
    _mechanics(bg, friction_input=(enthalpy == "inputs"), external_force_input="F_ext" in known)
    areas = {
        "P": "(pi*bore*(l/2 + y) + pi*bore**2/2)",
        "N": "(pi*(bore + rod_diameter)*(l/2 - y) + pi*(bore**2 - rod_diameter**2)/2)",
    }
    for side, V in (("P", _V_P), ("N", _V_N)):
        chamber = f"chamber_{side}"
        pressure = f"r*U_{side}/(c_v*{V})"
        # f_vol is the volume flow into the chamber (power-in convention)
        bg.add(CField(chamber, ports=["mass", "energy", "vol"], states=[f"m_{side}", f"U_{side}"],
                      rates={f"m_{side}": "f_mass", f"U_{side}": f"f_energy + {pressure}*f_vol"},
                      outputs={"mass": pressure, "energy": f"U_{side}/(c_v*m_{side})", "vol": pressure}))
        if enthalpy == "inputs":
            mass_src = MSf(f"servo_{side}", value=sympy.Symbol(f"q_{side}"), inputs=[f"q_{side}"])
            energy_src = MSf(f"enthalpy_{side}", value=sympy.Symbol(f"H_{side}"), inputs=[f"H_{side}"])
        elif enthalpy == "supply":
            mass_src = MSf(f"servo_{side}", value=sympy.Symbol(f"q_{side}"), inputs=[f"q_{side}"])
            energy_src = MSf(f"enthalpy_{side}", value=sympy.Symbol("c_p") * sympy.Symbol("T_S")
                             * sympy.Symbol(f"q_{side}"), inputs=[])
        else:
            raise ValueError(f"enthalpy must be 'inputs' or 'supply' (got {enthalpy!r})")
        bg.add(mass_src, energy_src, ZeroJunction(f"J{side}"), De(f"pressure_{side}"),
               ZeroJunction(f"JE{side}"), De(f"temperature_{side}"), OneJunction(f"JQ{side}"),
               R(f"wall_{side}", law=f"f = K_th*{areas[side]}*e"), Se(f"T_cyl_{side}", value="T_cyl"),
               TF(f"piston_{side}", parameter=f"1/S_{side}" if side == "P" else f"S_{side}"))
        bg.connect(f"servo_{side}", f"J{side}")
        bg.connect(f"J{side}", chamber, head_port="mass")
        bg.connect(f"J{side}", f"pressure_{side}")
        bg.connect(f"enthalpy_{side}", f"JE{side}")
        bg.connect(f"JQ{side}", f"JE{side}")
        bg.connect(f"JE{side}", chamber, head_port="energy")
        bg.connect(f"JE{side}", f"temperature_{side}")
        bg.connect(f"T_cyl_{side}", f"JQ{side}")
        bg.connect(f"JQ{side}", f"wall_{side}")
        _connect_piston(bg, side, chamber)
    return bg
