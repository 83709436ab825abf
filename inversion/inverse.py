"""The inverse model derived from the bicausal bond graph.

The relations of the bicausal graph are resolved in causal order, exactly
as the forward state equations are: the outputs are sympy functions of
``t`` (``y(t)``), the derivatives that storage elements in derivative
causality need are taken symbolically (``Derivative(y(t), (t, 3))``), and
the storage elements left in integral causality carry the zero dynamics,
an ODE driven by the outputs.  Where a DeDf stands for a modulated source,
the source's law is inverted for its input signal.

Examples
--------
>>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
>>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
>>> _ = bg.connect("F", "J")
>>> for x in ["m", "b", "v"]: _ = bg.connect("J", x)
>>> inv = invert(bg, inputs=["F"], outputs=["v"])
>>> inv.inputs["F"]
b*v(t) + m*Derivative(v(t), t)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, KeysView, Mapping, Sequence
from os import PathLike
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import sympy
from sympy.core.function import AppliedUndef

from bondgraph.causal_model import CausalModel
import bondgraph.derivation as causal_derivation
from bondgraph.derivation import name_variables, refuses_deep_nesting
from bondgraph.elements import DeDf, t, to_expression
from bondgraph.exceptions import (
    EquationError,
    InversionError,
    LawInversionError,
    ModelError,
    NotInvertibleError,
    TrajectoryError,
)
from bondgraph.arguments import name_list, name_mapping
from bondgraph.numeric_checks import check_parameters_bound
from bondgraph.freshness import FreshAttribute
from bondgraph.expression_walks import distinct_nodes
from bondgraph.intermediates import (Intermediate, atoms_within, definitions, expand, flat_size,
                                     name_shared, smaller_than, xreplace_all)
from bondgraph.relations import solve_one
from bondgraph.signal_table import SignalTable

from .bicausal import output_function, regular_assignment, signal_slopes
from .notation import IntermediateNames, format_expression, latex_expression, where_lines
from .paths import CausalGraph

if TYPE_CHECKING:
    from bondgraph.graph import BondGraph

    from .bicausal import BicausalModel
    from .operating_point import OperatingPoint
    from .paths import PathSet
    from .trajectories import Trajectory

    class InverseFunction(Protocol):
        """What :meth:`InverseModel.to_numpy` returns: a function with its argument names."""

        arguments: list[str]
        zero_dynamics: Any  # the same kind of function for the zero-dynamics rates, or None

        def __call__(self, *args: Any) -> dict[str, Any]: ...

__all__ = ["InverseModel", "InverseEvaluation", "invert", "derivative_order", "signal_derivatives",
           "differentiability", "condition_text"]


def derivative_order(expr, func):
    """Highest derivative of *func* (a function of t) in *expr* (-1 if absent).

    Named intermediate values are looked through (their definitions count).

    Examples
    --------
    >>> y = sympy.Function("y")(t)
    >>> derivative_order(y.diff(t, 3) + y, y)
    3
    """
    return max(signal_derivatives([expr]).get(func, ()), default=-1)


def signal_derivatives(exprs) -> dict[sympy.Basic, set[int]]:
    """Each function of t in *exprs* -> the orders of its derivatives that appear (0: itself).

    One walk over the distinct subexpressions, through the definitions of
    named intermediate values (sympy's ``atoms`` and ``has`` stop at them).

    Examples
    --------
    >>> from bondgraph.intermediates import Intermediate
    >>> y, d = sympy.Function("y")(t), sympy.Function("d")(t)
    >>> w = Intermediate(y.diff(t, 2) + y.diff(t) * d.diff(t) + sympy.Symbol("x"), "w")
    >>> sorted((str(f), sorted(k)) for f, k in signal_derivatives([3 * w]).items())
    [('d(t)', [1]), ('y(t)', [1, 2])]
    """
    used: dict[sympy.Basic, set[int]] = {}

    def children(node):
        if isinstance(node, Intermediate):
            return (node.definition,)
        if isinstance(node, sympy.Derivative) and isinstance(node.expr, AppliedUndef):
            return ()
        return node.args

    for node in distinct_nodes(exprs, children):
        if isinstance(node, sympy.Derivative) and isinstance(node.expr, AppliedUndef):
            used.setdefault(node.expr, set()).add(int(sum(c for v, c in node.variable_count if v == t)))
        elif isinstance(node, AppliedUndef):
            used.setdefault(node, set()).add(0)
    return used


def differentiability(name, order, *, known=False):
    """How many times signal *name* must be differentiable, in words for people.

    Parameters
    ----------
    name : str
    order : int
        Highest derivative needed (-1: not needed at all).
    known : bool
        *name* is a known input (not an output).

    Examples
    --------
    >>> differentiability("y", 3), differentiability("v", 1), differentiability("h", 0)
    ('y must be differentiable 3 times', 'v must be differentiable 1 time', 'h is used without derivatives')
    >>> differentiability("d", -1, known=True)
    'known input d is not needed by the inverse'
    """
    label = f"known input {name}" if known else name
    if order < 0:
        return f"{label} is not needed by the inverse"
    if order == 0:
        return f"{label} is used without derivatives"
    return f"{label} must be differentiable {order} time{'s' if order > 1 else ''}"


class InverseModel:
    """Inputs as functions of the desired outputs and their derivatives.

    Attributes
    ----------
    graph : BondGraph
        The forward model.
    bicausal : BicausalModel
        The bicausal graph the model was derived from.
    outputs : list of str
    output_functions : dict str -> sympy function of t
    inputs : dict str -> sympy.Expr
        Each input signal (or imposed source variable) in terms of outputs.
    port_variables : dict str -> {"effort": expr, "flow": expr}
        What each input source must deliver at its bond (the DeDf values).
    states : dict str -> sympy.Expr
        States of the forward model fixed by the outputs (derivative causality).
    zero_dynamics : dict sympy.Symbol -> sympy.Expr
        Rates of the states left in integral causality (empty if flat).
    known_inputs : dict str -> sympy function of t
        The *known inputs*: every source signal and modulating signal of
        the model that is not an inversion input (a load, a disturbance, a
        base motion, a supply pressure), as the function ``d(t)`` it is in
        every expression of this model (inputs, port variables, states,
        zero dynamics, variables, conditions), with ``Derivative(d(t), t)``
        ... where the inverse needs its derivatives.  Never a plain symbol.
    known_input_orders : dict str -> int
        Highest derivative of each known input the inverse needs (inputs,
        port variables, fixed states and zero dynamics); -1 when the
        inverse does not depend on it at all.
    orders : dict str -> int
        How many times each output must be differentiable (everything the
        inverse computes, the zero dynamics included).
    conditions : dict str -> sympy.Expr or sympy.Boolean
        Input signal -> the coefficient that must not vanish for the
        inverse to exist (laws affine in the signal), or a Boolean that must
        hold (a law solved by isolating a root: the branch where the
        solution satisfies it, see
        :func:`bondgraph.relations.solve_with_condition`); ``"law of
        '<element>' for <variable>"`` -> such a Boolean for a law solved for
        a variable.  :func:`condition_text` writes either.
    variables : dict sympy.Symbol -> sympy.Expr
        Every variable of the bicausal graph (efforts, flows, signals).
    """

    # every data attribute refuses to be read once the model changed (graph, version excepted)
    conditions, bicausal, causal_model, path_set = (FreshAttribute() for _ in range(4))
    outputs, output_functions, inputs, port_variables = (FreshAttribute() for _ in range(4))
    states, zero_dynamics, variables, notes, known_inputs = (FreshAttribute() for _ in range(5))

    def __init__(self, *, graph: BondGraph, bicausal: BicausalModel, outputs: Iterable[str],
                 output_functions: Mapping[str, sympy.Expr], inputs: Mapping[str, sympy.Expr],
                 port_variables: Mapping[str, dict[str, sympy.Expr]],
                 states: Mapping[str, sympy.Expr], zero_dynamics: Mapping[sympy.Symbol, sympy.Expr],
                 variables: Mapping[sympy.Symbol, sympy.Expr], path_set: PathSet | None = None,
                 notes: Iterable[str] = (), causal_model: CausalModel | None = None,
                 conditions: Mapping[str, sympy.Basic] | None = None,
                 known_inputs: Mapping[str, sympy.Expr] | None = None) -> None:
        self.graph = graph
        #: input signal -> the coefficient that must not vanish for the inverse
        #: to exist (laws affine in the signal, such as a servovalve's)
        self.conditions = dict(conditions or {})
        self.version = graph.version
        self.bicausal = bicausal
        self.causal_model = causal_model
        self.outputs = list(outputs)
        self.output_functions = dict(output_functions)
        self.inputs = dict(inputs)
        self.port_variables = dict(port_variables)
        self.states = dict(states)
        self.zero_dynamics = dict(zero_dynamics)
        self.variables = dict(variables)
        self.path_set = path_set
        self.notes = list(notes)
        self.known_inputs = dict(known_inputs or {})
        self._derivative_symbols: dict[tuple[str, int], sympy.Dummy] | None = None

    def _replace(self, **changes):
        fields = dict(graph=self.graph, bicausal=self.bicausal, outputs=self.outputs,
                      output_functions=self.output_functions, inputs=self.inputs,
                      port_variables=self.port_variables, states=self.states,
                      zero_dynamics=self.zero_dynamics, variables=self.variables,
                      path_set=self.path_set, notes=self.notes, causal_model=self.causal_model,
                      conditions=self.conditions, known_inputs=self.known_inputs)
        fields.update(changes)
        return InverseModel(**fields)

    def check_fresh(self) -> InverseModel:
        """Raise :class:`StaleResultError` if the forward model changed after the inversion."""
        self.graph.check_version(self.version, "it was inverted")
        return self

    # ------------------------------------------------------------ labels
    @property
    def input_labels(self) -> list[str]:
        """Names of the inputs the inverse computes."""
        return list(self.inputs)

    @property
    def output_labels(self) -> list[str]:
        """Names of the imposed outputs."""
        return list(self.outputs)

    @property
    def fixed_states(self) -> dict[str, sympy.Expr]:
        """Forward states fixed by the outputs (derivative causality): name -> expression."""
        return dict(self.states)

    @property
    def zero_dynamics_labels(self) -> list[str]:
        """Names of the zero-dynamics states."""
        return [z.name for z in self.zero_dynamics]

    def find_input(self, name: str) -> int:
        """Index of the input called *name*."""
        if name in self.inputs:
            return self.input_labels.index(name)
        raise InversionError(f"no input named '{name}' (inputs: {', '.join(self.inputs)})")

    def find_output(self, name: str) -> int:
        """Index of the output called *name*."""
        if name in self.outputs:
            return self.outputs.index(name)
        raise InversionError(f"no output named '{name}' (outputs: {', '.join(self.outputs)})")

    # ------------------------------------------------------------ derived facts
    def _all_expressions(self):
        """Everything the inverse computes: inputs, port variables, fixed states, zero-dynamics rates."""
        return list(self.expressions().values()) + list(self.zero_dynamics.values())

    @property
    def intermediates(self) -> list[tuple[sympy.Symbol, sympy.Expr]]:
        """``(intermediate, definition)`` of the named values the expressions refer to, in causal order.

        Empty unless the inverse of a long chain of substitutions (thousands of
        transformers) or of a large algebraic loop was too large to write flat;
        an intermediate behaves as its definition under ``free_symbols``,
        ``diff``, ``xreplace`` and ``subs`` (see :mod:`bondgraph.intermediates`).
        """
        return definitions(self._all_expressions() + list(self.variables.values())
                           + list(self.conditions.values()))

    def _signal_derivatives(self) -> dict[sympy.Basic, set[int]]:
        """:func:`signal_derivatives` of everything the inverse computes (one walk, kept while the
        expressions are the same objects)."""
        exprs = tuple(self._all_expressions())
        key = tuple(map(id, exprs))
        cached = self.__dict__.get("_signal_derivatives_of")
        if cached is None or cached[0] != key:
            cached = (key, exprs, signal_derivatives(exprs))  # exprs kept: their ids stay theirs
            self.__dict__["_signal_derivatives_of"] = cached
        return cached[2]

    @property
    def orders(self) -> dict[str, int]:
        """Highest derivative of each output the inverse needs (zero dynamics included)."""
        used = self._signal_derivatives()
        return {name: max(used.get(func, ()), default=0) for name, func in self.output_functions.items()}

    @property
    def known_input_orders(self) -> dict[str, int]:
        """Highest derivative of each known input the inverse needs (-1: not needed at all)."""
        used = self._signal_derivatives()
        return {name: max(used.get(func, ()), default=-1) for name, func in self.known_inputs.items()}

    def signal_function(self, name: str) -> sympy.Expr:
        """The function of ``t`` standing for output or known input *name* (``y(t)``, ``d(t)``)."""
        if name in self.output_functions:
            return self.output_functions[name]
        if name in self.known_inputs:
            return self.known_inputs[name]
        raise InversionError(f"'{name}' is neither an output nor a known input of this inverse model "
                             f"(outputs: {', '.join(self.outputs)}; known inputs: "
                             f"{', '.join(self.known_inputs) or 'none'})")

    def signal_orders(self) -> list[tuple[str, int]]:
        """The signals the inverse is computed from, in argument order, with their highest derivative.

        The outputs first (each from order 0, even when only its derivatives
        appear), then the known inputs the inverse depends on: the order of
        the arguments of the generated code (``y, y_d1, ..., d, d_d1``).

        Returns
        -------
        list of (str, int)
        """
        out = list(self.orders.items())
        out += [(name, k) for name, k in self.known_input_orders.items() if k >= 0]
        return out

    @property
    def is_flat(self) -> bool:
        """No zero dynamics: inputs are algebraic in the outputs and their derivatives."""
        return not self.zero_dynamics

    def expressions(self) -> dict[str, sympy.Expr]:
        """Every named result: inputs, port variables (``q_P.flow``), states."""
        out = {}
        for name, expr in self.inputs.items():
            out[name] = expr
        for src, pv in self.port_variables.items():
            for kind, expr in pv.items():
                out[f"{src}.{kind}"] = expr
        for name, expr in self.states.items():
            out[name] = expr
        return out

    # ------------------------------------------------------------ transforms
    def with_output(self, old: str, expression: sympy.Expr | str, new: str) -> InverseModel:
        """Change an imposed output for a function of the states.

        The case study imposes the chamber pressure ``P_N`` on the bicausal
        graph and then asks for the stiffness ``K = h(x)``: the forward
        states in *expression* are replaced by their inverse-model values,
        ``h = K(t)`` is solved for ``P_N(t)``, and ``P_N(t)`` and its
        derivatives are replaced everywhere.

        Parameters
        ----------
        old : str
            An output of this model.
        expression : sympy.Expr or str
            The new output in terms of the forward model's states, signals
            and parameters.
        new : str
            Name of the new output.

        Returns
        -------
        InverseModel
        """
        if not isinstance(new, str) or not new.isascii() or not new.isidentifier() or new.startswith("_"):
            raise InversionError(f"new output name {new!r:.100} is not valid (an ASCII identifier, not starting with _)")
        if old not in self.output_functions:
            raise InversionError(f"'{old}' is not an output of this inverse model ({', '.join(self.outputs)})")
        if isinstance(expression, str):
            expression = self.graph.expression(expression, f"output '{new}'")
        expression = to_expression(expression, f"output '{new}'")
        subs = {sympy.Symbol(k): v for k, v in self.states.items()}
        for name, func in self.output_functions.items():
            subs.setdefault(sympy.Symbol(name), func)
        for name, func in self.known_inputs.items():
            subs.setdefault(sympy.Symbol(name), func)
        for sym, val in self.variables.items():
            subs.setdefault(sym, val)
        h = expression.xreplace(subs)
        old_f = self.output_functions[old]
        new_f = output_function(new)
        dummy = sympy.Dummy(old)
        if max(signal_derivatives([h]).get(old_f, ()), default=0) > 0:
            raise InversionError(f"output '{new}' depends on derivatives of '{old}': not an algebraic change")
        if flat_size([h], most=INVERSE_FLAT_LIMIT) > INVERSE_FLAT_LIMIT:
            raise InversionError(f"output '{new}' written in the outputs has more than {INVERSE_FLAT_LIMIT} tree "
                                 f"nodes flat (INVERSE_FLAT_LIMIT): too large to solve for '{old}'")
        h = expand(h)  # solved written flat (an intermediate is a symbol to sympy's solvers)
        eq = h.xreplace({old_f: dummy}) - new_f
        try:
            g = solve_one(eq, dummy, f"output '{new}' solved for '{old}'")
        except LawInversionError as exc:
            raise InversionError(str(exc)) from None
        g = sympy.factor_terms(sympy.together(g))  # rational: no simplify needed (it took 0.9 s here)

        # old_f and each of its derivatives replaced in one rule (a derivative is matched whole before
        # the function inside it), in every expression together: the named intermediate values
        # they share are substituted once and stay shared
        groups: dict[Any, Mapping[Any, sympy.Basic]] = {
            "inputs": self.inputs, "states": self.states, "zero_dynamics": self.zero_dynamics,
            "variables": self.variables, "conditions": self.conditions,
            **{("port", name): pv for name, pv in self.port_variables.items()}}
        keys = [(group, k) for group, values in groups.items() for k in values]
        exprs = [groups[group][k] for group, k in keys]
        rep = {old_f: g}
        for k in sorted(signal_derivatives(exprs).get(old_f, ())):
            if k:
                rep[old_f.diff(t, k)] = sympy.diff(g, t, k)
        swapped: dict[Any, dict[Any, sympy.Basic]] = {group: {} for group in groups}
        for (group, k), value in zip(keys, xreplace_all(exprs, rep)):
            swapped[group][k] = value

        outputs = [new if o == old else o for o in self.outputs]
        funcs = {(new if k == old else k): (new_f if k == old else v) for k, v in self.output_functions.items()}
        states = swapped["states"]
        states[old] = g
        return self._replace(
            outputs=outputs, output_functions=funcs,
            inputs=swapped["inputs"],
            port_variables={name: swapped[("port", name)] for name in self.port_variables},
            states=states,
            zero_dynamics=swapped["zero_dynamics"],
            variables=swapped["variables"],
            conditions=swapped["conditions"],
            notes=self.notes + [f"output '{old}' replaced by '{new}' = {expression}"],
        )

    def simplified(self) -> InverseModel:
        """A copy with every expression simplified (slower to build, faster to read).

        Named intermediate values are simplified one by one (each definition
        with the intermediates it uses as symbols; those over
        :data:`SIMPLIFY_MOST` tree nodes are left as they are), and the
        expressions with them as symbols: nothing is written flat.
        """
        exprs = (list(self.inputs.values()) + [v for pv in self.port_variables.values() for v in pv.values()]
                 + list(self.states.values()) + list(self.zero_dynamics.values()))
        pairs = definitions(exprs)
        if not pairs:
            def s(e):
                return sympy.simplify(e)
        else:
            opaque = {w: sympy.Dummy(w.name) for w, _ in pairs}  # what simplify sees of each
            simplified: dict[sympy.Basic, Intermediate] = {}
            for w, definition in pairs:  # causal order: the ones it uses are done
                plain = definition.xreplace(opaque)
                if smaller_than(plain, SIMPLIFY_MOST):
                    plain = sympy.simplify(plain)
                simplified[opaque[w]] = Intermediate(plain.xreplace(simplified), w.name)

            def s(e):
                return sympy.simplify(e.xreplace(opaque)).xreplace(simplified)

        return self._replace(
            inputs={k: s(v) for k, v in self.inputs.items()},
            port_variables={n: {k: s(v) for k, v in pv.items()} for n, pv in self.port_variables.items()},
            states={k: s(v) for k, v in self.states.items()},
            zero_dynamics={k: s(v) for k, v in self.zero_dynamics.items()},
        )

    # ------------------------------------------------------------ numeric
    def derivative_symbols(self) -> dict[tuple[str, int], sympy.Dummy]:
        """Symbols standing for each signal and its derivatives, keyed ``(signal, k)``.

        The signals are the outputs and the known inputs the inverse depends
        on (:meth:`signal_orders`, in that order), each from order 0 up to
        the highest derivative needed.  They are :class:`sympy.Dummy`
        symbols (printed ``y``, ``y_d1``, ...): no name in the model,
        however chosen, can be mistaken for one.  The same objects are
        returned on every call.
        """
        if self._derivative_symbols is None:
            self._derivative_symbols = {
                (name, k): sympy.Dummy(name if k == 0 else f"{name}_d{k}")
                for name, order in self.signal_orders() for k in range(order + 1)}
        return dict(self._derivative_symbols)

    def ordered_derivative_symbols(self) -> list[tuple[tuple[str, int], sympy.Dummy]]:
        """``[((signal, k), symbol), ...]`` of :meth:`derivative_symbols` in argument order."""
        return list(self.derivative_symbols().items())

    def to_plain(self, expr: sympy.Expr,
                 symbols: Mapping[tuple[str, int], sympy.Symbol] | None = None) -> sympy.Expr:
        """*expr* with each output, known input and derivative replaced by its symbol.

        Parameters
        ----------
        expr : sympy.Expr
        symbols : dict, optional
            ``(signal, k) -> symbol`` (default: :meth:`derivative_symbols`).

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
        >>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
        >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
        >>> inv = invert(bg, ["F"], ["v"])
        >>> inv.to_plain(inv.inputs["F"])
        _v*b + _v_d1*m
        """
        return self.to_plain_all([expr], symbols)[0]

    def to_plain_all(self, exprs: Iterable[sympy.Expr],
                     symbols: Mapping[tuple[str, int], sympy.Symbol] | None = None) -> list[sympy.Expr]:
        """:meth:`to_plain` of each of *exprs*, the named intermediates they share substituted once.

        The derivatives inside the definitions of named intermediates are
        replaced too, and the results share the substituted intermediates
        (one pass: separate calls would copy each shared one per expression).

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
        >>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
        >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
        >>> inv = invert(bg, ["F"], ["v"])
        >>> inv.to_plain_all([inv.inputs["F"], inv.states["p_m"]])
        [_v*b + _v_d1*m, _v*m]
        """
        dsyms = self.derivative_symbols() if symbols is None else symbols
        rep = {}
        for (name, k), sym in dsyms.items():
            f = self.signal_function(name)
            rep[f.diff(t, k) if k else f] = sym
        # one rule: xreplace matches from the top, so y'(t) is replaced before the y(t) inside it
        return xreplace_all(list(exprs), rep)

    def parameter_values(self, parameters: Mapping[str, float] | None = None,
                         ) -> dict[sympy.Symbol, float]:
        """Numeric parameter values: the model's defaults overridden by *parameters* (a mapping)."""
        return self.graph.numeric_parameters(name_mapping(parameters, "parameters", f"inverse of {self.graph.name!r}"))

    def evaluate(self, trajectories: Mapping[str, Trajectory | Callable[..., Any] | float],
                 time: Sequence[float] | np.ndarray, *,
                 parameters: Mapping[str, float] | None = None,
                 z0: Mapping[str, float] | None = None, rtol: float = 1e-9, atol: float = 1e-12,
                 zero_dynamics: str = "causal",
                 sensitivities: Sequence[str] | None = None) -> InverseEvaluation:
        """Evaluate the inverse model along desired trajectories.

        Parameters
        ----------
        trajectories : mapping signal -> trajectory
            One trajectory per output and per known input the inverse
            depends on (:attr:`known_inputs`), in the same mapping
            (``{"y": y_traj, "d": d_traj}``).  Each is called
            ``traj(time, derivative=k)`` and must return the k-th derivative
            analytically (see :mod:`inversion.trajectories`); a number is a
            constant.  A key that is neither an output nor a known input is
            refused (a misspelt name is not ignored).
        time : array
        parameters : mapping, optional
            Numeric parameter values (defaults from the model).
        z0 : mapping, optional
            Initial values of the zero-dynamics states.
        zero_dynamics : {"causal", "stable"}
            "causal" (default): integrated forward from *z0*; a
            non-minimum-phase inverse warns that it diverges
            (:class:`~inversion.stable_inversion.DivergenceWarning`).
            "stable": the bounded non-causal solution between the
            equilibria at the ends of *time* (:mod:`inversion.stable_inversion`).
        sensitivities : list of str, optional
            Parameters whose sensitivities ``ev.sensitivities[input][parameter]``
            (d input / d parameter along *time*, z0 held fixed) are also
            computed (:mod:`inversion.sensitivity`).

        Returns
        -------
        InverseEvaluation
        """
        from bondgraph.numeric_checks import time_grid

        self.check_fresh()
        time = time_grid(time, "evaluate: time")
        trajectories = name_mapping(trajectories, "trajectories", "evaluate", error=TrajectoryError)
        signals = [*self.outputs, *self.known_inputs]
        unknown = [name for name in trajectories if name not in signals]
        if unknown:  # a misspelt name would otherwise be ignored, and the signal it meant missing or stale
            raise TrajectoryError(f"evaluate: trajectory {unknown[0][:80]!r} names no signal of this inverse "
                                  f"model (expected: {', '.join(signals)})")
        for name, traj in trajectories.items():  # before any work: a callable or a number
            if not callable(traj):
                try:
                    float(traj)
                except (TypeError, ValueError):
                    raise TrajectoryError(f"trajectory of {name!r}: expected a Trajectory, a callable "
                                          f"f(t, derivative=k) or a number (got {str(traj)[:80]!r})") from None
        z0 = name_mapping(z0, "z0", "evaluate")
        missing = [o for o in self.outputs if o not in trajectories]
        if missing:
            raise TrajectoryError(f"no trajectory given for output(s) {', '.join(missing)}")
        missing = [name for name, order in self.known_input_orders.items() if order >= 0 and name not in trajectories]
        if missing:
            raise TrajectoryError(f"no trajectory given for known input(s) {', '.join(missing)} (the inverse "
                                  "depends on them; a number is a constant)")
        dsyms = self.derivative_symbols()
        needed: dict[str, int] = {}
        for (name, k) in dsyms:
            needed[name] = max(needed.get(name, 0), k)
        for name, k in needed.items():
            need = getattr(trajectories[name], "require", None)
            if need is not None and k:
                need(k)
        columns = {}
        for (name, k), sym in dsyms.items():
            traj = trajectories[name]
            if callable(traj):
                columns[sym] = np.broadcast_to(np.asarray(traj(time, derivative=k), dtype=float), time.shape)
            else:
                columns[sym] = np.full(time.shape, float(traj) if k == 0 else 0.0)
        pvals = self.parameter_values(parameters)
        zsyms = list(self.zero_dynamics)
        zvals = {}
        if z0 and not zsyms:
            raise InversionError(f"z0 given but the inverse model has no zero dynamics ({', '.join(z0)})")
        if zero_dynamics not in ("causal", "stable"):
            raise InversionError(f"zero_dynamics must be 'causal' or 'stable' (got {zero_dynamics!r:.60})")
        if sensitivities is not None and zero_dynamics == "stable" and zsyms:
            raise InversionError("sensitivities are computed with z0 held fixed: use zero_dynamics='causal'")
        if zsyms and zero_dynamics == "stable":
            from .stable_inversion import stable_zero_dynamics

            zvals = stable_zero_dynamics(self, trajectories, time, parameters=parameters, z0=z0)
        elif zsyms:
            from .stable_inversion import warn_if_diverging

            warn_if_diverging(self, trajectories, time, parameters, z0)
            zvals = self._integrate_zero_dynamics(trajectories, time, dsyms, pvals, z0, rtol, atol)
        results = {}
        args = list(columns) + zsyms
        labelled = self.expressions()
        from .signal_values import bind_parameters, compile_numeric

        plains = []
        for label, plain in zip(labelled, bind_parameters(self, self.to_plain_all(labelled.values(), dsyms), pvals,
                                                          f"inverse of {self.graph.name!r}")):
            leftover = plain.free_symbols - set(args) - {t}
            check_parameters_bound([plain], self.graph, f"evaluate (inverse of {self.graph.name!r})")
            if leftover:
                raise ModelError(
                    f"'{label}' needs values for {', '.join(sorted(map(str, leftover)))} (parameters without defaults?)"
                )
            plains.append(plain)
        # one function for every result: the intermediates they share are its local assignments,
        # each computed once (never written flat)
        f = compile_numeric([t] + args, plains)
        with np.errstate(all="ignore"):
            every = f(time, *[columns[a] for a in columns], *[zvals[z] for z in zsyms]) if plains else []
        for label, vals in zip(labelled, every):
            vals = np.broadcast_to(np.asarray(vals, dtype=float), time.shape).copy()
            bad = ~np.isfinite(vals)
            if bad.any():
                from .codegen import NonFiniteResult

                i = int(np.flatnonzero(bad)[0])
                raise NonFiniteResult(
                    f"'{label}' is not finite at t = {time[i]:g} (sample {i}): the trajectory leaves the "
                    "model's domain (e.g. a zero chamber volume)"
                )
            results[label] = vals
        for z in zsyms:
            results[str(z)] = zvals[z]
        evaluation = InverseEvaluation(time, results)
        evaluation.units = dict(self.graph.units)
        if sensitivities is not None:
            from .sensitivity import input_sensitivities

            evaluation.sensitivities = input_sensitivities(self, trajectories, time, sensitivities,
                                                           parameters=parameters, z0=z0, rtol=rtol, atol=atol)
        return evaluation

    def _integrate_zero_dynamics(self, trajectories, time, dsyms, pvals, z0, rtol, atol):
        from scipy.integrate import solve_ivp

        zsyms = list(self.zero_dynamics)
        where = f"zero dynamics of the inverse of {self.graph.name!r}"
        from .signal_values import bind_parameters, compile_numeric

        exprs = bind_parameters(self, self.to_plain_all(self.zero_dynamics.values(), dsyms), pvals, where)
        dlist = list(dsyms.items())
        f = compile_numeric([t, zsyms] + [s for _, s in dlist], exprs)
        given = dict(z0 or {})
        unknown = set(given) - {str(z) for z in zsyms}
        if unknown:
            raise InversionError(
                f"z0 names unknown zero-dynamics state(s) {', '.join(sorted(unknown))} "
                f"(zero dynamics: {', '.join(map(str, zsyms)) or 'none'})"
            )
        from bondgraph.numeric_checks import BoundedRhs, finite_vector

        x0 = finite_vector([given.get(str(z), 0.0) for z in zsyms], "z0", len(zsyms))

        def outputs_at(tt):
            vals = []
            for (name, k), _ in dlist:
                traj = trajectories[name]
                vals.append(float(traj(tt, derivative=k)) if callable(traj) else (float(traj) if k == 0 else 0.0))
            return vals

        rates = BoundedRhs(lambda tt, z: np.array(f(tt, z, *outputs_at(tt)), dtype=float),
                           f"zero dynamics of the inverse of {self.graph.name!r}",
                           span=(time[0], time[-1]), names=[str(z) for z in zsyms])
        if time.size == 1:
            return {z: np.array([x0[i]]) for i, z in enumerate(zsyms)}
        try:
            sol = solve_ivp(rates, (time[0], time[-1]), x0, t_eval=time, rtol=rtol, atol=atol, method="LSODA")
        except EquationError as exc:
            raise InversionError(str(exc)) from None
        if not sol.success:
            raise InversionError(f"zero dynamics integration failed: {sol.message}")
        return {z: sol.y[i] for i, z in enumerate(zsyms)}

    # ------------------------------------------------------------ operating points
    def operating_point(self, at: Mapping[str, float], *,
                        parameters: Mapping[str, float] | None = None,
                        start: Mapping[str, float] | None = None) -> OperatingPoint:
        """The equilibrium with the outputs held at *at* (see :mod:`inversion.operating_point`).

        *at* maps every output (and known input) to a constant; it may also
        override parameters.  Returns an :class:`~inversion.operating_point.OperatingPoint`
        with the inputs, every state and the minimum-phase verdict.
        """
        from .operating_point import operating_point

        return operating_point(self, at, parameters=parameters, start=start)

    def operating_points(self, at: Mapping[str, float], *,
                         parameters: Mapping[str, float] | None = None,
                         start: Mapping[str, float] | None = None) -> list[OperatingPoint]:
        """Every equilibrium with the outputs held at *at* (see :meth:`operating_point`)."""
        from .operating_point import operating_points

        return operating_points(self, at, parameters=parameters, start=start)

    # ------------------------------------------------------------ codegen
    def to_numpy(self, **options: Any) -> InverseFunction:
        """A vectorised numpy function of the outputs' derivatives (see :mod:`inversion.codegen`)."""
        from .codegen import inverse_to_numpy

        self.check_fresh()
        return inverse_to_numpy(self, **options)

    def to_source(self, path: PathLike[str] | str | None = None, **options: Any) -> str:
        """A standalone Python module (text, written atomically to *path* if given)."""
        from .codegen import inverse_to_source

        self.check_fresh()
        return inverse_to_source(self, path, **options)

    # ------------------------------------------------------------ display
    def known_inputs_description(self) -> dict[str, dict[str, Any]]:
        """Each known input and the derivatives of it the inverse needs (JSON-ready).

        Returns
        -------
        dict str -> dict
            ``{"order": k, "derivatives": [orders that appear], "arguments":
            [names in generated code]}``; order -1 and empty lists for a
            known input the inverse does not depend on.
        """
        orders, usage = self.known_input_orders, self._signal_derivatives()
        out = {}
        for name, func in self.known_inputs.items():
            order = orders[name]
            used = sorted(usage.get(func, ()))
            out[name] = {"order": order, "derivatives": used,
                         "arguments": [name if k == 0 else f"{name}_d{k}" for k in range(order + 1)]}
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary; expressions are sympy-parsable strings.

        ``names`` lists the symbols and functions the strings use, so that a
        program can parse them back with every name a plain symbol (``S``,
        ``E``, ``I`` or ``N`` would otherwise be sympy objects):
        ``sympy.parse_expr(text, {n: sympy.Symbol(n) for n in names["symbols"]}
        | {f: sympy.Function(f) for f in names["functions"]})``.

        ``intermediates`` lists ``[name, definition]`` of the named intermediate
        values the strings refer to (a chain of thousands of transformers), in
        causal order; empty for ordinary models.  Parse each definition with
        those names, then add it to them under its name: each definition uses
        only the intermediates listed before it, and the expressions parsed
        with all of them are the inverse's values.

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, I, R, OneJunction, Df
        >>> bg = BondGraph("m"); bg.add(Se("F"), OneJunction("J"), I("m"), R("b"), Df("v"))
        >>> for a, b in [("F", "J"), ("J", "m"), ("J", "b"), ("J", "v")]: _ = bg.connect(a, b)
        >>> d = invert(bg, ["F"], ["v"]).as_dict()
        >>> names = {n: sympy.Symbol(n) for n in d["names"]["symbols"]}
        >>> names |= {f: sympy.Function(f) for f in d["names"]["functions"]}
        >>> for name, text in d["intermediates"]:
        ...     names[name] = sympy.parse_expr(text, names)
        >>> sympy.parse_expr(d["inputs"]["F"], names)
        b*v(t) + m*Derivative(v(t), t)
        """
        exprs = self._printed_expressions()
        symbols = set()
        for e in exprs:
            symbols |= {s.name for s in e.free_symbols}
        functions = {type(f).__name__ for f in atoms_within(exprs, AppliedUndef)}
        symbols |= {z.name for z in self.zero_dynamics}
        named = self.intermediate_names()

        def text(e):
            return sympy.sstr(named.show(e))

        return {
            "outputs": self.outputs,
            "orders": self.orders,
            "known_inputs": self.known_inputs_description(),
            "inputs": {k: text(v) for k, v in self.inputs.items()},
            "port_variables": {s: {k: text(v) for k, v in pv.items()} for s, pv in self.port_variables.items()},
            "states": {k: text(v) for k, v in self.states.items()},
            "zero_dynamics": {str(k): text(v) for k, v in self.zero_dynamics.items()},
            "zero_dynamics_states": [z.name for z in self.zero_dynamics],
            "conditions": {k: condition_text(named.show(v)) for k, v in self.conditions.items()},
            "names": {"symbols": sorted(symbols), "functions": sorted(functions)},
            "flat": self.is_flat,
            "notes": self.notes,
            "intermediates": named.text(sympy.sstr),
        }

    def _printed_expressions(self) -> list[sympy.Basic]:
        """What :meth:`as_dict`, ``str`` and the report write: inputs, port variables, states,
        zero-dynamics rates, conditions."""
        return (list(self.inputs.values()) + [v for pv in self.port_variables.values() for v in pv.values()]
                + list(self.states.values()) + list(self.zero_dynamics.values()) + list(self.conditions.values()))

    def intermediate_names(self) -> IntermediateNames:
        """The named intermediate values the printed expressions refer to, each under its own name.

        What ``str``, the notebook displays, :meth:`as_dict` and the report
        print (:class:`inversion.notation.IntermediateNames`: ``show(expr)``,
        the "where" lines in causal order).  Empty for ordinary models.
        """
        exprs = tuple(self._printed_expressions())
        key = tuple(map(id, exprs))
        cached = self.__dict__.get("_intermediate_names_of")
        if cached is None or cached[0] != key:
            cached = (key, exprs, IntermediateNames(exprs, taken=[z.name for z in self.zero_dynamics]))
            self.__dict__["_intermediate_names_of"] = cached
        return cached[2]

    def __str__(self):
        named = self.intermediate_names()

        def show(e):
            return format_expression(named.show(e))

        lines = [f"Inverse model of {self.graph.name!r}: outputs {', '.join(self.outputs)}"]
        for name, order in self.orders.items():
            lines.append(f"  {differentiability(name, order)}")
        for name, order in self.known_input_orders.items():
            lines.append(f"  {differentiability(name, order, known=True)}")
        for k, v in self.inputs.items():
            lines.append(f"  {k} = {show(v)}")
        for k, v in self.states.items():
            lines.append(f"  (state) {k} = {show(v)}")
        if self.zero_dynamics:
            lines.append(f"  zero dynamics ({len(self.zero_dynamics)} states):")
            for k, v in self.zero_dynamics.items():
                lines.append(f"    d{k}/dt = {show(v)}")
        else:
            lines.append("  no zero dynamics: the outputs are flat")
        lines += where_lines(named, [*self.inputs.values(), *self.states.values(), *self.zero_dynamics.values()])
        return "\n".join(lines)

    def _repr_latex_(self):
        """Notebook display: inputs, fixed states and zero dynamics as aligned equations.

        Derivatives follow :func:`inversion.notation.set_derivative_notation`
        (dots or primes; sympy's own form by default); the named intermediate
        values they refer to follow, in causal order.
        """
        from sympy.printing.latex import latex

        named = self.intermediate_names()
        names = named.latex_names()

        def name(text):
            return latex(sympy.Symbol(text))

        def show(e):
            return latex_expression(named.show(e), names=names)

        rows = [f"{name(k)} &= {show(v)}" for k, v in self.inputs.items()]
        rows += [f"{name(k)} &= {show(v)}" for k, v in self.states.items()]
        rows += [rf"\frac{{d{name(str(k))}}}{{dt}} &= {show(v)}" for k, v in self.zero_dynamics.items()]
        shown = [*self.inputs.values(), *self.states.values(), *self.zero_dynamics.values()]
        rows += [f"{names[symbol]} &= {latex_expression(definition, names=names)}"
                 for symbol, definition in named.lines_for(shown)]
        return "$\\begin{aligned}" + r" \\ ".join(rows) + "\\end{aligned}$"

    def _repr_html_(self):
        """Notebook display as HTML: the equations (MathJax) under a one-line summary."""
        import html

        named = self.intermediate_names()
        summary = (f"Inverse model of {html.escape(repr(self.graph.name))}: outputs "
                   f"{html.escape(', '.join(self.outputs))}; orders "
                   f"{html.escape(', '.join(f'{k} {v}' for k, v in self.orders.items()))}; "
                   + ("flat" if self.is_flat else f"{len(self.zero_dynamics)} zero-dynamics state(s)")
                   + (f"; {len(named.lines)} named intermediate values" if named else ""))
        return f"<p>{summary}</p>{self._repr_latex_()}"

    def __repr__(self):
        return f"<InverseModel {self.graph.name!r}: {', '.join(self.inputs)} from {', '.join(self.outputs)}>"


def condition_text(condition, show=sympy.sstr):
    """A condition of :attr:`InverseModel.conditions` as text: an expression must not vanish, a Boolean hold.

    *show* writes the expressions (``sympy.sstr``, or the report's notation).

    Examples
    --------
    >>> f, k = sympy.symbols("f k")
    >>> condition_text(k), condition_text(sympy.And(sympy.Ne(k, 0), f/k >= 0))
    ('k != 0', 'k != 0 and f/k >= 0')
    """
    if isinstance(condition, sympy.And):
        return " and ".join(condition_text(part, show) for part in sorted(condition.args, key=_condition_order))
    if isinstance(condition, sympy.core.relational.Relational):
        return f"{show(condition.lhs)} {condition.rel_op} {show(condition.rhs)}"
    if isinstance(condition, sympy.logic.boolalg.Boolean) and not isinstance(condition, sympy.Expr):
        return sympy.sstr(condition)
    return f"{show(condition)} != 0"


def _condition_order(part):
    # "x != 0" first: it says where the second part is defined
    return (not isinstance(part, sympy.Ne), sympy.default_sort_key(part))


class InverseEvaluation(SignalTable):
    """Values of an inverse model along trajectories, with limit checks.

    ``ev["u"]`` gives an array (``ev["Q_effort"]`` for ``ev["Q.effort"]``);
    :meth:`check_limits` reports excursions; ``plot()`` and ``to_pandas()``
    come from :class:`~bondgraph.signal_table.SignalTable`.
    """

    def __init__(self, time: np.ndarray, values: dict[str, np.ndarray]) -> None:
        self.t = time
        self.values = values
        #: input -> parameter -> d input / d parameter along t (``evaluate(..., sensitivities=[...])``)
        self.sensitivities: dict[str, dict[str, np.ndarray]] = {}

    def signal_columns(self) -> dict[str, np.ndarray]:
        """Every result: name -> array."""
        return self.values

    def __getitem__(self, name):
        if name in self.values:
            return self.values[name]
        return self.values[self._resolve(name)]

    def keys(self) -> KeysView[str]:
        return self.values.keys()

    def check_limits(self, limits: Mapping[str, tuple[float | None, float | None]],
                     ) -> list[dict[str, Any]]:
        """Where and by how much values leave their bounds.

        Parameters
        ----------
        limits : mapping name -> (low, high)
            Either bound may be None.

        Returns
        -------
        list of dict
            One entry per violated bound: ``name``, ``bound`` ("low"/"high"),
            ``limit``, ``worst`` value, ``excess`` (how far beyond),
            ``t_worst``, ``t_first``, ``t_last`` and ``fraction`` of samples.
            Empty when everything is within bounds.

        Examples
        --------
        >>> ev = InverseEvaluation(np.array([0., 1., 2.]), {"P": np.array([1., 8., 3.])})
        >>> [(v["bound"], v["excess"]) for v in ev.check_limits({"P": (0.5, 7.0)})]
        [('high', 1.0)]
        """
        out = []
        for name, (low, high) in limits.items():
            vals = self[name]
            for bound, lim in (("low", low), ("high", high)):
                if lim is None:
                    continue
                bad = vals < lim if bound == "low" else vals > lim
                if not np.any(bad):
                    continue
                idx = np.flatnonzero(bad)
                worst = idx[np.argmin(vals[idx])] if bound == "low" else idx[np.argmax(vals[idx])]
                out.append({
                    "name": name,
                    "bound": bound,
                    "limit": float(lim),
                    "worst": float(vals[worst]),
                    "excess": float(abs(vals[worst] - lim)),
                    "t_worst": float(self.t[worst]),
                    "t_first": float(self.t[idx[0]]),
                    "t_last": float(self.t[idx[-1]]),
                    "fraction": float(idx.size / vals.size),
                })
        return out


#: :meth:`InverseModel.simplified` leaves a named intermediate value whose definition has more
#: tree nodes than this as it is (``sympy.simplify`` is slow on large expressions).
SIMPLIFY_MOST = 400


#: An expression that must be written flat (:meth:`InverseModel.with_output` solves one for an
#: output: sympy's solvers take a named intermediate for an independent symbol) is refused past
#: this many tree nodes flat.
INVERSE_FLAT_LIMIT = 1_000_000

#: An inverse whose values, written with their intermediates (each definition once), would have
#: more tree nodes than this is refused.  Written flat, a chain of substitutions that uses each
#: value twice doubles its size at each step (the inverse of a resistive ladder with a capacitor
#: at its end grows about 2.6 times per cell: 2.2e9 tree nodes at 20 cells); :func:`invert` names
#: the values such chains share (:func:`bondgraph.intermediates.name_shared`), which makes the
#: written size linear in the distinct subexpressions the derivation built.  What is left over
#: the limit is an inverse whose derivation itself built that many distinct subexpressions:
#: every consumer (the report, the evaluation, the generated code) would walk them all.
INVERSE_SIZE_LIMIT = 1_000_000


def _written_size(exprs, most):
    """Tree nodes of *exprs* and of the definitions of their intermediates, each definition once
    (counting stops past *most*)."""
    from bondgraph.expression_walks import fold_shared

    sizes: dict[sympy.Basic, int] = {}
    total = 0
    for expr in list(exprs) + [d for _, d in definitions(exprs)]:
        total += fold_shared(expr, lambda node, parts: 1 + sum(parts),
                             lambda node: () if isinstance(node, Intermediate) else node.args, sizes)
        if total > most:
            return total
    return total


def _refuse_unbounded(where, exprs):
    """Raise :class:`InversionError` when *exprs*, written with their intermediates, exceed
    :data:`INVERSE_SIZE_LIMIT` tree nodes (counting stops at the limit).

    Examples
    --------
    >>> x = sympy.Symbol("x")
    >>> deep = x
    >>> for _ in range(25):
    ...     deep = deep * (deep + 1)
    >>> _refuse_unbounded("inverse of 'demo'", [deep])
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.InversionError: inverse of 'demo': its values would have more than 1000000 tree nodes written with their intermediates (INVERSE_SIZE_LIMIT): ...
    >>> from bondgraph.intermediates import name_shared
    >>> _refuse_unbounded("inverse of 'demo'", name_shared([deep]))  # named, it is small
    """
    if _written_size(exprs, INVERSE_SIZE_LIMIT) > INVERSE_SIZE_LIMIT:
        raise InversionError(
            f"{where}: its values would have more than {INVERSE_SIZE_LIMIT} tree nodes written with their "
            f"intermediates (INVERSE_SIZE_LIMIT): the derivation built that many distinct subexpressions, "
            f"more than a report, an evaluation or generated code can walk; invert a smaller model")


def _named_values(derivation, where):
    """The derivation's values (every ``Dt`` taken) and rates, with their shared parts named when
    large written flat.

    Written flat when they have at most :data:`bondgraph.derivation.CHAIN_FLAT_LIMIT` tree nodes
    flat (every model of a few hundred elements: exactly the expressions of a flat derivation);
    else the large values they share become intermediates (``_s1``, ...), in time and size
    linear in their shared structure.  Refused past :data:`INVERSE_SIZE_LIMIT`.
    """
    names, rate_names = list(derivation.values), list(derivation.rates)
    # every value expanded in one walk: the values of a chain share most of their nodes
    expanded = derivation.expand(sympy.Tuple(*derivation.values.values())).args if names else ()
    exprs = list(expanded) + list(derivation.rates.values())
    if flat_size(exprs, most=causal_derivation.CHAIN_FLAT_LIMIT) > causal_derivation.CHAIN_FLAT_LIMIT:
        exprs = name_shared(exprs, prefix="s", limit=causal_derivation.CHAIN_NAME_FROM)
    _refuse_unbounded(where, exprs)
    return dict(zip(names, exprs[:len(names)])), dict(zip(rate_names, exprs[len(names):]))


@refuses_deep_nesting("inversion")
def invert(bg: BondGraph, inputs: Sequence[str], outputs: Sequence[str], *,
           path_set: PathSet | None = None,
           causal_graph: CausalGraph | None = None) -> InverseModel:
    """Derive the inverse model of *bg* for the given inputs and outputs.

    The inverse is "assign bicausality, build the causal model, derive in
    causal order, invert the source laws": the derivation is the one the
    forward state equations use (:mod:`bondgraph.derivation`), with the
    imposed outputs as functions of ``t`` and the states left in integral
    causality as the zero dynamics; every time derivative of every state is
    taken through its true rate.

    Parameters
    ----------
    bg : BondGraph
    inputs : list of str
        Sources (by element name or input-signal name) to be determined.
    outputs : list of str
        Detectors whose signals are imposed.
    path_set : PathSet, optional
        The disjoint paths to propagate bicausality along (default: a set of
        least total order).
    causal_graph : CausalGraph, optional
        The forward causal graph of *bg*, when the caller already has it.

    Returns
    -------
    InverseModel

    Raises
    ------
    NotInvertibleError
        No complete set of disjoint paths, an ill-posed bicausal graph, or
        outputs that a singular algebraic loop shows not to be independent.
    LawInversionError
        A constitutive law the bicausal graph needs inverted cannot be.
    InversionError
        Every bicausal assignment tried leaves an algebraic loop implicit
        while the outputs may be independent (a limitation, not a verdict;
        see :func:`inversion.bicausal.regular_assignment`).
    """
    from bondgraph.arguments import require_graph

    require_graph(bg, "invert: bg", error=InversionError)
    inputs, outputs = name_list(inputs, "inputs", "invert"), name_list(outputs, "outputs", "invert")
    if len(inputs) != len(outputs):
        raise NotInvertibleError(
            f"inversion needs as many inputs as outputs (got {len(inputs)} inputs, {len(outputs)} outputs)"
        )
    cg = causal_graph if causal_graph is not None else CausalGraph(bg)
    if cg.bg is not bg:
        raise InversionError("causal_graph belongs to another model")
    cg.model.check_fresh()
    where = f"inverse of {bg.name!r}"
    bi, model, ps = regular_assignment(cg, inputs, outputs, path_set, where=where)
    derivation = model.derivation
    slopes = signal_slopes(bi, model)  # refuses a signal that cancels, before any loop left implicit
    if derivation.unresolved:
        raise InversionError(f"{where}: algebraic loop left implicit: {derivation.unresolved}")
    if derivation.rates is None:
        raise InversionError(f"{where}: " + "; ".join(derivation.notes))
    variables, rates = _named_values(derivation, where)
    funcs = {o: output_function(o) for o in outputs}
    inputs_out, ports, conditions = {}, {}, {}
    for element in bi.graph:
        if isinstance(element, DeDf):  # what the source must deliver at its bond
            ports[element.name] = {"effort": variables[sympy.Symbol(f"e_{element.name}")],
                                   "flow": variables[sympy.Symbol(f"f_{element.name}")]}
            if element.signal is None:
                raise NotInvertibleError(f"source '{element.name}' has no input signal to determine")
    for name, slope in slopes.items():  # each signal, solved in the derivation from its actuator's law
        inputs_out[name] = variables[sympy.Symbol(name)]
        if not slope.has(sympy.Symbol(name)) and not slope.is_number:
            # affine in the signal: the inverse exists where the slope of the whole relation is not 0
            conditions[name] = slope.xreplace(variables)
    for relation in model.relations:  # a law solved by isolating a root holds on one branch (issue 20)
        if relation.condition is not None:
            branch = relation.condition.xreplace(variables)
            key = relation.target.name if relation.target.name in inputs_out else (
                f"law of '{relation.element}' for {relation.target}")
            conditions[key] = branch if key not in conditions else sympy.And(sympy.Ne(conditions[key], 0), branch)
    states = {}
    for sym in model.dependent_states:
        if sym in variables:
            states[sym.name] = variables[sym]
    notes = []
    for loop in derivation.loops:
        size = f"{len(loop)} variables together" if len(loop) > 1 else "one variable that depends on itself"
        notes.append(f"algebraic loop through {name_variables(loop)} solved in the inverse model ({size})")
    # the signals the bicausal graph still takes from outside are the known
    # inputs: one representation, d(t), wherever they appear (the derivation
    # already wrote their derivatives as Derivative(d(t), t))
    known = {u.name: sympy.Function(u.name)(t) for u in model.inputs}
    clash = sorted(set(known) & set(funcs))
    if clash:
        raise InversionError(f"{where}: {', '.join(clash)} is both an output and a known input signal")
    as_functions = {sympy.Symbol(name): f for name, f in known.items()}
    if as_functions:
        notes.append("known inputs (not inverted, functions of t): " + ", ".join(known))
    # one substitution over everything, so that the results share their intermediates
    groups = [inputs_out, *ports.values(), states, rates, variables, conditions]
    if as_functions:
        keys = [(group, key) for group in groups for key in group]
        for (group, key), value in zip(keys, xreplace_all([group[key] for group, key in keys], as_functions)):
            group[key] = value
    return InverseModel(graph=bg, bicausal=bi, outputs=outputs, output_functions=funcs,
                        inputs=inputs_out, port_variables=ports, states=states, zero_dynamics=rates,
                        variables=variables, path_set=ps, notes=notes, causal_model=model,
                        conditions=conditions, known_inputs=known)
