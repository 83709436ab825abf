"""Exception hierarchy of the toolkit.

Every exception raised on purpose by :mod:`bondgraph` or :mod:`inversion`
derives from :class:`BondGraphError`, and also from a builtin (``ValueError``
or ``TypeError``) so that ordinary ``except ValueError`` keeps working.

Examples
--------
>>> from bondgraph.exceptions import ModelError, BondGraphError
>>> issubclass(ModelError, ValueError) and issubclass(ModelError, BondGraphError)
True
"""

__all__ = [
    "BondGraphError",
    "ArgumentTypeError",
    "ModelError",
    "ValidationError",
    "ExpressionError",
    "ModelFileError",
    "CausalityError",
    "CausalConflict",
    "AlgebraicLoopError",
    "LawInversionError",
    "EquationError",
    "InversionError",
    "NotInvertibleError",
    "TrajectoryError",
    "CodegenError",
    "StaleResultError",
]


class BondGraphError(Exception):
    """Root of every error raised on purpose by the toolkit."""


class ArgumentTypeError(BondGraphError, TypeError):
    """An argument of the wrong type, where no conversion is meant (``loads(b"...")``: bytes, not text)."""


class ModelError(BondGraphError, ValueError):
    """A model is malformed: a bad element, bond, name or law."""


class ValidationError(ModelError):
    """Several problems found by validation, reported together.

    Parameters
    ----------
    problems : list of str
        One message per problem, each naming the element or bond at fault.
    """

    def __init__(self, problems):
        self.problems = list(problems)
        if len(self.problems) == 1:
            text = self.problems[0]
        else:
            text = f"{len(self.problems)} problems: " + "; ".join(self.problems)
        super().__init__(text)


class ExpressionError(ModelError):
    """An expression (a law, a parameter value) is rejected or cannot be parsed."""


class ModelFileError(ModelError):
    """A model file cannot be read: syntax, unknown keys, bad references."""


class CausalityError(BondGraphError, ValueError):
    """Causality cannot be assigned as requested."""


class CausalConflict(CausalityError):
    """Two elements impose the same variable on one junction or bond.

    Attributes
    ----------
    elements : tuple of str
        Names of the elements in conflict.
    """

    def __init__(self, message, elements=()):
        self.elements = tuple(elements)
        super().__init__(message)


class AlgebraicLoopError(CausalityError):
    """A zero-order causal loop prevents explicit equations."""


class LawInversionError(BondGraphError, ValueError):
    """A constitutive law must be inverted but cannot be (or not uniquely)."""


class EquationError(BondGraphError, ValueError):
    """State or inverse equations cannot be derived."""


class InversionError(BondGraphError, ValueError):
    """An inverse model cannot be formed from the request."""


class NotInvertibleError(InversionError):
    """The requested inputs cannot track the requested outputs."""


class TrajectoryError(BondGraphError, ValueError):
    """A desired trajectory is malformed or not differentiable enough."""


class CodegenError(BondGraphError, ValueError):
    """Code cannot be generated for an expression or name."""


class StaleResultError(BondGraphError, RuntimeError):
    """A result was used after the model it was computed from changed.

    Results (causal assignments, causal models, state equations, inverse
    models) remember the model's :attr:`~bondgraph.BondGraph.version`; using
    one after the model was edited raises this error instead of silently
    answering for the old model.
    """
