"""inversion: structural analysis and bicausal inversion of bond graphs.

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
>>> import inversion
>>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
>>> _ = bg.connect("F", "J")
>>> for x in ["m", "b", "v"]: _ = bg.connect("J", x)
>>> inversion.analyze(bg, inputs=["F"], outputs=["v"]).flat
True
>>> inversion.invert(bg, inputs=["F"], outputs=["v"]).inputs["F"]
b*v(t) + m*Derivative(v(t), t)
"""

from .analysis import StructuralReport, analyze
from .bicausal import BicausalModel, bicausal_assignment, output_function
from .ccodegen import CModule, inverse_to_c
from .flatness import LieAnalysis, lie_analysis, lie_derivative, linearising_law
from .flatsys_export import to_flatsys  # python-control imported only when called
from .inverse import InverseEvaluation, InverseModel, invert
from .paths import CausalGraph, CausalPath, PathSet

__all__ = [
    "analyze", "invert", "StructuralReport", "InverseModel", "InverseEvaluation",
    "CausalGraph", "CausalPath", "PathSet", "BicausalModel", "bicausal_assignment",
    "output_function", "LieAnalysis", "lie_analysis", "lie_derivative", "linearising_law",
    "to_flatsys", "inverse_to_c", "CModule",
]
