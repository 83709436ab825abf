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
may be mass-flow sources or ``pneumatic/servovalve`` parts.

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

from .models import CONTROL_PARAMETERS, _defaults, _known_inputs
from .parameters import CylinderParameters

__all__ = ["control_model_from_parts", "CYLINDER", "LOAD"]

#: Instance names of the cylinder and of the load mass.
CYLINDER = "cylinder"
LOAD = "load"

_CYLINDER_PARAMETERS = ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r", "T_S")


def control_model_from_parts(params: CylinderParameters | None = None, *, servo: str = "flow",
                             name: str = "cylinder_control_parts") -> BondGraph:
    """The polytropic control model, assembled from library parts.

    Parameters
    ----------
    params : CylinderParameters, optional
        Numeric defaults of the outer parameters (those of
        :data:`~pneumatic_case.cylinder.models.CONTROL_PARAMETERS`).
    servo : {"flow", "polynomial"}
        ``"flow"``: the servovalves are mass-flow sources ``servo_P``,
        ``servo_N`` with inputs ``q_P``, ``q_N``.  ``"polynomial"``: each an
        instance ``servo_X`` of ``pneumatic/servovalve``, the static law (16)
        ``q = phi(P) + psi(P) u`` with inputs ``servo_P__u``, ``servo_N__u``;
        the two valves are alike (the part's functions ``phi``, ``psi`` are
        shared by its instances, where :func:`~pneumatic_case.cylinder.models.control_model`
        gives each valve its own ``phi_X``, ``psi_X``).
    name : str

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
        For another *servo*.

    Examples
    --------
    >>> control_model_from_parts().input_names()
    ['q_P', 'q_N']
    >>> control_model_from_parts(servo="polynomial").input_names()
    ['servo_P__u', 'servo_N__u']
    """
    if servo not in ("flow", "polynomial"):
        raise ValueError(f"servo must be 'flow' or 'polynomial' for the model from parts (got {servo!r})")
    _known_inputs((), servo)
    p = params if params is not None else CylinderParameters()
    bg = BondGraph(name, parameters=_defaults(p, CONTROL_PARAMETERS))
    bg.description = "electropneumatic cylinder, polytropic control model (12), (13), (17), from parts"
    bg.add_instance(CYLINDER, library.load("pneumatic/cylinder"),
                    parameters={key: key for key in _CYLINDER_PARAMETERS})
    bg.add_instance(LOAD, library.load("mechanical/mass"), parameters={"m": "M"})
    bg.add_instance("viscous", library.load("mechanical/damper"), parameters={"b": "b"})
    bg.add(Se("atmosphere", value="F_ext"))
    bg.connect(f"{CYLINDER}.rod", f"{LOAD}.a")
    bg.connect(f"{LOAD}.a", "viscous.a")
    bg.connect(f"{LOAD}.a", "atmosphere")
    for side in ("P", "N"):
        if servo == "flow":
            bg.add(MSf(f"servo_{side}", value=sympy.Symbol(f"q_{side}"), inputs=[f"q_{side}"]))
            valve = f"servo_{side}"
        else:
            bg.add_instance(f"servo_{side}", library.load("pneumatic/servovalve"))
            valve = f"servo_{side}.p"
        bg.add(ZeroJunction(f"J{side}"), De(f"pressure_{side}"))
        bg.connect(valve, f"J{side}")
        bg.connect(f"J{side}", f"{CYLINDER}.{side}")
        bg.connect(f"J{side}", f"pressure_{side}")
    return bg
