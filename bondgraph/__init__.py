"""bondgraph: bond-graph models, causality (SCAP) and state equations.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, state_equations
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> state_equations(bg).rhs
[(u - q_C1/C1)/R1]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .causality import CausalAssignment, assign_causality
from .elements import (
    C,
    CField,
    De,
    DeDf,
    Df,
    Dp,
    Dq,
    Element,
    GY,
    I,
    IField,
    MGY,
    MR,
    MSe,
    MSf,
    MTF,
    OneJunction,
    R,
    RField,
    Se,
    SeSf,
    Sf,
    TF,
    ZeroJunction,
    make_element,
    t,
)
from .equations import SimulationResult, StateEquations, state_equations
from .exceptions import (
    AlgebraicLoopError,
    BondGraphError,
    CausalConflict,
    CausalityError,
    EquationError,
    ExpressionError,
    InversionError,
    LawInversionError,
    ModelError,
    ModelFileError,
    NotInvertibleError,
    ValidationError,
)
from .graph import Bond, BondGraph
from .control_export import linearize, to_control  # python-control imported only when called

if TYPE_CHECKING:
    from os import PathLike


def load(path: PathLike[str] | str) -> BondGraph:
    """Read a TOML model file (see :func:`bondgraph.io.load`)."""
    from .io import load as _load

    return _load(path)


__version__ = "0.1.0"

__all__ = [
    "BondGraph", "Bond", "Element", "Se", "Sf", "MSe", "MSf", "SeSf", "De", "Df", "Dq", "Dp",
    "DeDf", "ZeroJunction", "OneJunction", "TF", "MTF", "GY", "MGY", "R", "MR", "RField", "C", "I",
    "CField", "IField", "make_element", "t", "assign_causality", "CausalAssignment",
    "state_equations", "StateEquations", "SimulationResult", "load", "to_control", "linearize",
    "BondGraphError", "ModelError", "ValidationError", "ExpressionError", "ModelFileError",
    "CausalityError", "CausalConflict", "AlgebraicLoopError", "LawInversionError",
    "EquationError", "InversionError", "NotInvertibleError",
]
