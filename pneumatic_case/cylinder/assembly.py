"""The case study's control model assembled from library parts.

:func:`control_model_from_parts` builds the polytropic control model (12),
(13), (17) of :func:`pneumatic_case.cylinder.models.control_model` from
:mod:`bondgraph.library` parts: the double-acting ``pneumatic/cylinder``
(two chambers whose volumes follow the rod position, two
``pneumatic/piston`` parts), the load ``mechanical/mass`` and the viscous
friction ``mechanical/damper``; the servovalves are mass-flow sources and
the external force an effort source, as in the hand-built model.  Every part
parameter is tied to the outer parameter of the same name as in
:data:`~pneumatic_case.cylinder.models.CONTROL_PARAMETERS`, so the flat laws use the
paper's names; the states are the parts' own (``cylinder__y``,
``cylinder__P_P``, ``cylinder__P_N``, ``p_load__mass``).  The servovalves
may be mass-flow sources, ``pneumatic/servovalve`` parts (the static law (16)
as a one-port source modulated by the chamber pressure) or, with
``servo="valve"``, modulated resistors fed by the supply as in
``control_model(servo="valve")`` (:func:`~pneumatic_case.cylinder.models.supplied_servovalve`:
the library has no two-port servovalve part, one with a supply port and a
chamber port).

The thermal model (:func:`~pneumatic_case.cylinder.models.thermal_model`) is
not assembled from parts: the library's chambers (``pneumatic/chamber``,
``pneumatic/cylinder``) are polytropic, one pressure state each.  It would
need a thermal chamber part (a three-port C field, mass, energy and volume
ports, states the gas mass and internal energy, its volume following the rod
position as in ``pneumatic/cylinder``) and a wall exchange whose conductance
follows the rod position too (``thermal/conduction`` has a constant ``G``;
the wetted area ``pi*bore*(l/2 + y) + ...`` needs a modulated conduction or
the exchange inside the chamber part).

Examples
--------
>>> from bondgraph import assign_causality
>>> bg = control_model_from_parts()
>>> sorted(assign_causality(bg).states)
['cylinder__P_N', 'cylinder__P_P', 'cylinder__y', 'p_load__mass']
"""

import sympy

import bondgraph.library as library
from bondgraph import BondGraph, De, MSf, Se, ZeroJunction

from .models import CONTROL_PARAMETERS, _defaults, _known_inputs, supplied_servovalve
from .parameters import CylinderParameters

__all__ = ["control_model_from_parts", "CYLINDER", "LOAD", "SERVOS"]

#: The servovalve models of the model from parts (those of ``control_model``).
SERVOS = ("flow", "polynomial", "valve")

#: Instance names of the cylinder and of the load mass.
CYLINDER = "cylinder"
LOAD = "load"

_CYLINDER_PARAMETERS = ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S")


def control_model_from_parts(params: CylinderParameters | None = None, *, servo: str = "flow",
                             name: str = "cylinder_control_parts",
                             known_inputs: tuple[str, ...] = ()) -> BondGraph:
    """The polytropic control model, assembled from library parts.

    Parameters
    ----------
    params : CylinderParameters, optional
        Numeric defaults of the outer parameters (those of
        :data:`~pneumatic_case.cylinder.models.CONTROL_PARAMETERS`).
    servo : {"flow", "polynomial", "valve"}
        ``"flow"``: the servovalves are mass-flow sources ``servo_P``,
        ``servo_N`` with inputs ``q_P``, ``q_N``.  ``"polynomial"``: each an
        instance ``servo_X`` of ``pneumatic/servovalve``, the static law (16)
        ``q = phi(P) + psi(P) u`` with inputs ``servo_P__u``, ``servo_N__u``;
        each instance binds the part's ``phi``, ``psi`` to its own ``phi_X``,
        ``psi_X``, as :func:`~pneumatic_case.cylinder.models.control_model` gives
        each valve.  ``"valve"``: each
        a modulated resistor ``servo_X`` between ``Se:supply_X`` (``P_S``)
        and the chamber, the law (16) in the chamber pressure with its own
        ``phi_X``, ``psi_X``, inputs ``u_P``, ``u_N``: the elements of
        ``control_model(servo="valve")``.
    name : str
    known_inputs : collection of {"F_ext", "P_S"}, optional
        As for :func:`~pneumatic_case.cylinder.models.control_model`: the
        external force (Se:atmosphere) and, with ``servo="valve"``, the
        supply pressure made signals instead of parameters.

    Returns
    -------
    BondGraph
        Instances ``cylinder`` (pneumatic/cylinder), ``load``
        (mechanical/mass, m = M), ``viscous`` (mechanical/damper, b = b);
        ``servo_P``, ``servo_N`` (MSf elements or servovalve instances), ``JP``, ``JN`` with the
        pressure detectors ``pressure_P``, ``pressure_N``, and
        ``atmosphere`` (Se:F_ext).  The position is the output
        ``cylinder__y``.

    Raises
    ------
    ValueError
        For another *servo*, or a *known_inputs* that model has not.

    Examples
    --------
    >>> control_model_from_parts().input_names()
    ['q_P', 'q_N']
    >>> control_model_from_parts(servo="polynomial").input_names()
    ['servo_P__u', 'servo_N__u']
    >>> control_model_from_parts(servo="valve", known_inputs=("P_S",)).input_names()
    ['P_S', 'u_P', 'u_N']
    """
    if servo not in SERVOS:
        raise ValueError(f"servo must be one of {', '.join(map(repr, SERVOS))} for the model from parts "
                         f"(got {servo!r})")
    known = _known_inputs(known_inputs, servo)
    p = params if params is not None else CylinderParameters()
    values = _defaults(p, CONTROL_PARAMETERS)
    if "F_ext" in known:
        del values["F_ext"]
    bg = BondGraph(name, parameters=values)
    bg.description = "electropneumatic cylinder, polytropic control model (12), (13), (17), from parts"
    bg.add_instance(CYLINDER, library.load("pneumatic/cylinder"),
                    parameters={key: key for key in _CYLINDER_PARAMETERS})
    bg.add_instance(LOAD, library.load("mechanical/mass"), parameters={"m": "M"})
    bg.add_instance("viscous", library.load("mechanical/damper"), parameters={"b": "b"})
    bg.add(Se("atmosphere", value="F_ext", inputs=["F_ext"] if "F_ext" in known else []))
    bg.connect(f"{CYLINDER}.rod", f"{LOAD}.a")
    bg.connect(f"{LOAD}.a", "viscous.a")
    bg.connect(f"{LOAD}.a", "atmosphere")
    for side in ("P", "N"):
        if servo == "flow":
            bg.add(MSf(f"servo_{side}", value=sympy.Symbol(f"q_{side}"), inputs=[f"q_{side}"]))
            valve = f"servo_{side}"
        elif servo == "valve":
            valve = supplied_servovalve(bg, side, p, supply_input="P_S" in known)
        else:
            bg.add_instance(f"servo_{side}", library.load("pneumatic/servovalve"),
                            parameters={"phi": f"phi_{side}", "psi": f"psi_{side}"})
            valve = f"servo_{side}.p"
        bg.add(ZeroJunction(f"J{side}"), De(f"pressure_{side}"))
        bg.connect(valve, f"J{side}")
        bg.connect(f"J{side}", f"{CYLINDER}.{side}")
        bg.connect(f"J{side}", f"pressure_{side}")
    return bg
