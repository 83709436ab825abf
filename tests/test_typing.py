"""The public API is type-hinted: every public callable annotates its parameters and result.

mypy checks that the hints are right (``python -m mypy`` in CI, configured in
``pyproject.toml``); this test checks, by introspection only, that they are
there, so that a new public function or method cannot drop them.
"""

import importlib
import inspect
from pathlib import Path

import pytest

import bondgraph
import inversion
import pneumatic_case

#: Modules whose ``__all__`` is the public API checked here (the packages
#: re-export most of it; these modules hold the rest).
PUBLIC_MODULES = [
    "bondgraph",
    "bondgraph.io",
    "bondgraph.library",
    "bondgraph.components",
    "bondgraph.causal_model",
    "bondgraph.control_export",
    "inversion",
    "inversion.trajectories",
    "inversion.operating_point",
    "inversion.flatsys_export",
    "inversion.codegen",
    "pneumatic_case",
]

#: Classes whose public methods and properties are checked besides their
#: constructors (the element classes' constructors come from ``__all__``).
PUBLIC_CLASSES = [
    "bondgraph.graph.BondGraph",
    "bondgraph.graph.Bond",
    "bondgraph.elements.base.Element",
    "bondgraph.causality.CausalAssignment",
    "bondgraph.causal_model.CausalModel",
    "bondgraph.equations.StateEquations",
    "bondgraph.equations.SimulationResult",
    "inversion.inverse.InverseModel",
    "inversion.inverse.InverseEvaluation",
    "inversion.analysis.StructuralReport",
    "inversion.paths.CausalGraph",
    "inversion.paths.PathSet",
    "inversion.flatness.LieAnalysis",
    "inversion.ccodegen.CModule",
    "inversion.operating_point.OperatingPoint",
    "inversion.trajectories.Trajectory",
    "inversion.trajectories.Constant",
    "inversion.trajectories.PolynomialSegment",
    "inversion.trajectories.RestToRest",
    "inversion.trajectories.PiecewiseTrajectory",
]

PROJECT = ("bondgraph", "inversion", "pneumatic_case")


def _ours(obj):
    """Whether *obj* is defined in this project (not inherited from a library)."""
    return (getattr(obj, "__module__", None) or "").split(".")[0] in PROJECT


def _resolve(dotted):
    module, _, name = dotted.rpartition(".")
    return getattr(importlib.import_module(module), name)


def _missing(function):
    """The parameters of *function* without an annotation, and ``return`` if unannotated."""
    signature = inspect.signature(function)
    missing = [
        name for index, (name, parameter) in enumerate(signature.parameters.items())
        if parameter.annotation is inspect.Parameter.empty
        and not (index == 0 and name in ("self", "cls"))
    ]
    if signature.return_annotation is inspect.Signature.empty:
        missing.append("return")
    return missing


def _members(cls, *, methods):
    """``(label, function)`` for the constructor of *cls* and, if *methods*, its public methods."""
    found, seen = [], set()
    for klass in cls.__mro__:
        for name, value in vars(klass).items():
            wanted = name == "__init__" or methods and not name.startswith("_")
            if not wanted or name in seen:
                continue
            seen.add(name)  # the first definition along the MRO is the one called
            if _ours(klass):
                if isinstance(value, property):
                    value = value.fget
                elif isinstance(value, (staticmethod, classmethod)):
                    value = value.__func__
                if inspect.isfunction(value):
                    found.append((f"{cls.__qualname__}.{name}", value))
    return found


def _public_callables():
    seen, found = set(), []
    targets = []
    for module_name in PUBLIC_MODULES:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            targets.append((f"{module_name}.{name}", getattr(module, name), False))
    targets += [(dotted, _resolve(dotted), True) for dotted in PUBLIC_CLASSES]
    for label, obj, methods in targets:
        if inspect.isclass(obj):
            if issubclass(obj, BaseException) or not _ours(obj):
                continue
            members = _members(obj, methods=methods)
        elif inspect.isfunction(obj) and _ours(obj):
            members = [(label, obj)]
        else:
            continue  # constants, sympy symbols
        for member_label, function in members:
            if (member_label, function) not in seen:
                seen.add((member_label, function))
                found.append((member_label, function))
    return found


PUBLIC_CALLABLES = _public_callables()


def test_the_public_api_is_found():
    labels = {label for label, _ in PUBLIC_CALLABLES}
    # a sample of each kind: package function, module function, constructor, method, property
    for label in ["bondgraph.state_equations", "bondgraph.io.dumps", "inversion.invert",
                  "BondGraph.__init__", "BondGraph.connect", "InverseModel.to_numpy",
                  "OperatingPoint.__init__", "pneumatic_case.inverse_mass_flows"]:
        assert label in labels, label
    assert len(PUBLIC_CALLABLES) > 150


@pytest.mark.parametrize("label,function", PUBLIC_CALLABLES,
                         ids=[label for label, _ in PUBLIC_CALLABLES])
def test_public_callable_is_annotated(label, function):
    missing = _missing(function)
    assert not missing, f"{label} lacks annotations for: {', '.join(missing)}"


def test_each_package_ships_py_typed():
    for package in (bondgraph, inversion, pneumatic_case):
        assert (Path(package.__file__).parent / "py.typed").is_file(), package.__name__


def test_the_checker_notices_a_missing_annotation():
    def partly(a: int, b) -> int:
        return a

    def no_result(a: int):
        return a

    assert _missing(partly) == ["b"]
    assert _missing(no_result) == ["return"]
