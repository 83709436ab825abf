"""State equations derived in causal order by substitution.

The relations of the causal graph are sorted topologically and each
variable is replaced by its expression in the states, inputs and
parameters; no system is ever handed to ``sympy.solve`` as a whole.  Only
the variables of an algebraic loop, or the state derivatives coupled by
derivative causality, are solved together, as the small linear systems they
are.

Examples
--------
>>> from bondgraph import BondGraph, Se, R, C, OneJunction, state_equations
>>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
>>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
>>> eqs = state_equations(bg)
>>> eqs.states, eqs.rhs
([q_C1], [(u - q_C1/C1)/R1])
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy

from .causal_model import CausalModel
from .causality import CausalAssignment
from .derivation import expand_time_derivatives, refuses_deep_nesting, substitute_in_order
from .elements import Detector, t
from .exceptions import EquationError, ModelError
from .expression_walks import distinct_nodes
from .freshness import FreshAttribute
from .intermediate_names import IntermediateNames
from .intermediates import Intermediate, atoms_within, definitions, local_assignments
from .relations import Dt
from .signal_table import SignalTable

if TYPE_CHECKING:
    from .graph import BondGraph

__all__ = [
    "StateEquations",
    "SimulationResult",
    "state_equations",
    "substitute_in_order",
    "expand_time_derivatives",
]


def _dt_as_derivative(expr, bg):
    """Replace the internal ``Dt(g)`` by ``d/dt g`` with variables as functions of t."""
    params = set(bg.parameters)
    rep = {}
    for d in atoms_within([expr], Dt):  # inside named values too (they may hold a Dt)
        arg = d.args[0]
        funcs = {s: sympy.Function(s.name)(t) for s in arg.free_symbols if s.name not in params and s != t}
        rep[d] = sympy.Derivative(arg.xreplace(funcs), t)
    return expr.xreplace(rep)


def _symbols_and_derivatives(exprs):
    """Free symbols and ``Derivative`` subexpressions of *exprs*, each shared subexpression
    visited once (sympy's own walks visit a subexpression once per occurrence), through the
    definitions of named intermediates."""
    symbols: set[sympy.Basic] = set()
    derivatives: set[sympy.Basic] = set()

    def children(node):
        if isinstance(node, Intermediate):
            return (node.definition,)
        return () if isinstance(node, sympy.Derivative) or node.is_Symbol else node.args

    for node in distinct_nodes(exprs, children):
        if isinstance(node, sympy.Derivative):
            derivatives.add(node)
            symbols |= node.free_symbols
        elif node.is_Symbol and not isinstance(node, Intermediate):
            symbols.add(node)
    return symbols, derivatives


class StateEquations:
    """State equations ``dx/dt = f(x, u)`` and outputs ``y = h(x, u)``.

    Attributes
    ----------
    graph : BondGraph
    causality : CausalAssignment
    states : list of sympy.Symbol
    inputs : list of sympy.Symbol
    parameters : list of sympy.Symbol
        Parameters that appear in the equations.
    rhs : list of sympy.Expr
        ``dx/dt`` for each state (explicit whenever it could be made so).
    outputs : dict str -> sympy.Expr
        Detector signals in terms of states and inputs.
    dependent : dict sympy.Symbol -> sympy.Expr
        Dependent states (derivative causality) in terms of the others.
    is_dae : bool
        True when derivative causality or algebraic loops made the model a
        DAE; ``implicit`` then holds the implicit equations as derived and
        ``explicit`` says whether they could be solved.
    implicit : list of sympy.Eq
    explicit : bool
    input_derivatives : list of sympy.Derivative
        Input derivatives the equations need (derivative causality driven by
        a source).
    notes : list of str
    intermediates : list of (sympy.Symbol, sympy.Expr)
        Named intermediate values the expressions above refer to, in causal
        order (each definition uses only those before it); empty unless an
        algebraic loop's solution is too large to write flat (a resistive
        ladder of more than a few cells, :mod:`bondgraph.intermediates`).
        An intermediate behaves as its definition under ``free_symbols``,
        ``diff``, ``xreplace`` and ``subs``; ``bondgraph.intermediates.expand``
        writes an expression flat.
    """

    # every data attribute refuses to be read once the model changed (graph, version excepted)
    causal_model, causality = FreshAttribute(), FreshAttribute()
    states, inputs, parameters = FreshAttribute(), FreshAttribute(), FreshAttribute()
    rhs, outputs, dependent = FreshAttribute(), FreshAttribute(), FreshAttribute()
    is_dae, implicit, explicit = FreshAttribute(), FreshAttribute(), FreshAttribute()
    notes, input_derivatives, intermediates = FreshAttribute(), FreshAttribute(), FreshAttribute()

    def __init__(self, *, graph: BondGraph, causality: CausalAssignment,
                 states: list[sympy.Symbol], inputs: list[sympy.Symbol], rhs: list[sympy.Expr],
                 outputs: dict[str, sympy.Expr], dependent: dict[sympy.Symbol, sympy.Expr],
                 is_dae: bool, implicit: list[sympy.Eq], explicit: bool, notes: list[str],
                 causal_model: CausalModel | None = None) -> None:
        self.causal_model = causal_model
        self.version = graph.version
        self.graph = graph
        self.causality = causality
        self.states = states
        self.inputs = inputs
        self.rhs = rhs
        self.outputs = outputs
        self.dependent = dependent
        self.is_dae = is_dae
        self.implicit = implicit
        self.explicit = explicit
        self.notes = notes
        exprs = list(rhs) + list(outputs.values())
        self.intermediates = definitions(exprs + list(dependent.values()))
        syms, derivs = _symbols_and_derivatives(exprs)
        pnames = set(graph.parameters)
        self.parameters = sorted((s for s in syms if s.name in pnames), key=lambda s: s.name)
        self.input_derivatives = sorted(derivs, key=str)
        self._frozen = True

    def __setattr__(self, attr, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"StateEquations are immutable (cannot set {attr!r})")
        object.__setattr__(self, attr, value)

    def check_fresh(self) -> StateEquations:
        """Raise :class:`StaleResultError` if the model changed after the derivation."""
        self.graph.check_version(self.version, "its state equations were derived")
        return self

    # ------------------------------------------------------------ labels
    @property
    def state_labels(self) -> list[str]:
        """Names of the states, in order."""
        return [s.name for s in self.states]

    @property
    def input_labels(self) -> list[str]:
        """Names of the input signals, in order."""
        return [u.name for u in self.inputs]

    @property
    def output_labels(self) -> list[str]:
        """Names of the outputs (detectors), in order."""
        return list(self.outputs)

    def find_input(self, name: str) -> int:
        """Index of the input called *name*."""
        if name in self.input_labels:
            return self.input_labels.index(name)
        raise ModelError(f"no input named '{name}' (inputs: {', '.join(self.input_labels) or 'none'})")

    def find_output(self, name: str) -> int:
        """Index of the output called *name*."""
        if name in self.outputs:
            return self.output_labels.index(name)
        raise ModelError(f"no output named '{name}' (outputs: {', '.join(self.outputs) or 'none'})")

    # ------------------------------------------------------------ access
    @property
    def algebraic_loops(self) -> list[list[str]]:
        """Algebraic loops (element names) of the causality."""
        return self.causality.algebraic_loops

    def find_state(self, name: str) -> int:
        """Index of the state called *name*."""
        for i, s in enumerate(self.states):
            if s.name == name:
                return i
        raise ModelError(f"no state named '{name}' (states: {', '.join(map(str, self.states))})")

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (expressions as sympy-parsable strings).

        The named intermediates the expressions refer to are listed under
        ``intermediates`` as ``[name, definition]`` in causal order: a program
        parses them one by one (each uses only those before it), then the
        expressions.
        """
        show = self._names().show
        return {
            "model": self.graph.name,
            "states": [s.name for s in self.states],
            "inputs": [u.name for u in self.inputs],
            "parameters": [p.name for p in self.parameters],
            "rhs": [sympy.sstr(show(e)) for e in self.rhs],
            "outputs": {k: sympy.sstr(show(v)) for k, v in self.outputs.items()},
            "dependent": {k.name: sympy.sstr(show(v)) for k, v in self.dependent.items()},
            "is_dae": self.is_dae,
            "explicit": self.explicit,
            "implicit": [sympy.sstr(sympy.Eq(show(e.lhs), show(e.rhs))) for e in self.implicit],
            "input_derivatives": [sympy.sstr(d) for d in self.input_derivatives],
            "algebraic_loops": self.causality.algebraic_loops,
            "notes": list(self.notes),
            "intermediates": self._names().text(),
        }

    def to_json(self, **kwargs: Any) -> str:
        """The :meth:`as_dict` dictionary as JSON text."""
        return json.dumps(self.as_dict(), **kwargs)

    def latex(self) -> str:
        """LaTeX of the equations, one ``\\dot x = ...`` per line."""
        lines = []
        for s, e in zip(self.states, self.rhs):
            lines.append(rf"\dot{{{sympy.latex(s)}}} &= {sympy.latex(e)}")
        for k, v in self.outputs.items():
            lines.append(rf"{sympy.latex(sympy.Symbol(k))} &= {sympy.latex(v)}")
        return "\\begin{aligned}\n" + " \\\\\n".join(lines) + "\n\\end{aligned}"

    def _names(self):
        """Each named intermediate under a name of its own (two may share one: see
        :class:`bondgraph.intermediate_names.IntermediateNames`), computed once."""
        named = self.__dict__.get("_intermediate_names")
        if named is None:
            exprs = (list(self.rhs) + list(self.outputs.values()) + list(self.dependent.values())
                     + [eq.lhs - eq.rhs for eq in self.implicit])
            named = IntermediateNames(exprs, taken=[s.name for s in self.states] + list(self.outputs))
            object.__setattr__(self, "_intermediate_names", named)
        return named

    def __str__(self):
        named = self._names()
        show = named.show
        lines = [f"State equations of {self.graph.name!r} ({len(self.states)} states)"]
        if self.is_dae:
            lines.append("  (derivative causality / algebraic loops: the model is a DAE; "
                         + ("solved explicitly)" if self.explicit else "left implicit)"))
        for s, e in zip(self.states, self.rhs):
            lines.append(f"  d{s}/dt = {show(e)}")
        for k, v in self.outputs.items():
            lines.append(f"  {k} = {show(v)}")
        for k, v in self.dependent.items():
            lines.append(f"  (dependent) {k} = {show(v)}")
        for eq in self.implicit if not self.explicit else []:
            lines.append(f"  0 = {show(eq.lhs - eq.rhs)}")
        printed = list(self.rhs) + list(self.outputs.values()) + list(self.dependent.values())
        if not self.explicit:
            printed += [eq.lhs - eq.rhs for eq in self.implicit]
        where = named.lines_for(printed)
        if where:
            lines.append("  where (in this order)")
            lines.extend(f"    {name} = {named.sstr(name, e)}" for name, e in where)
        for note in self.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)

    def _repr_latex_(self):
        return "$$" + self.latex() + "$$"

    # ------------------------------------------------------------ numeric
    def parameter_values(self, parameters: Mapping[str, float] | None = None,
                         ) -> dict[sympy.Symbol, float]:
        """Numeric values of the parameters used (defaults overridden by *parameters*)."""
        return self.graph.numeric_parameters(parameters, needed=self.parameters)

    def rhs_function(self, parameters: Mapping[str, float] | None = None,
                     ) -> Callable[[float, Sequence[float], Sequence[float]], np.ndarray]:
        """A numpy function ``f(t, x, u) -> dx/dt`` with parameters bound.

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, R, C, OneJunction
        >>> bg = BondGraph("rc", parameters={"R1": 1.0, "C1": 2.0})
        >>> bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
        >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
        >>> f = state_equations(bg).rhs_function()
        >>> float(f(0.0, np.array([1.0]), np.array([1.0]))[0])
        0.5
        """
        self.check_fresh()
        if not self.explicit:
            raise EquationError(
                f"model {self.graph.name!r}: the equations are implicit, no explicit right-hand side"
            )
        if self.input_derivatives:
            raise EquationError(
                f"model {self.graph.name!r}: the equations need input derivatives "
                f"({', '.join(map(str, self.input_derivatives))}); drive the model through states instead"
            )
        from .numeric_checks import substitute_parameters

        values = self.parameter_values(parameters)
        rhs = substitute_parameters(self.rhs, values, self.graph, f"model {self.graph.name!r}")
        x = sympy.MatrixSymbol("_x", len(self.states), 1)
        u = sympy.MatrixSymbol("_u", max(len(self.inputs), 1), 1)
        sub = {s: x[i, 0] for i, s in enumerate(self.states)}
        sub.update({s: u[i, 0] for i, s in enumerate(self.inputs)})
        rhs = [e.xreplace(sub) for e in rhs]
        func = sympy.lambdify((t, x, u), rhs, modules="numpy", cse=local_assignments(rhs, default=True))
        n = len(self.states)

        def f(time, state, inputs=None):
            state = np.asarray(state, dtype=float).reshape(n, 1)
            uu = np.zeros((max(len(self.inputs), 1), 1)) if inputs is None else \
                np.asarray(inputs, dtype=float).reshape(-1, 1)
            return np.array([float(v) for v in func(time, state, uu)])

        return f

    def output_function(self, parameters: Mapping[str, float] | None = None,
                        ) -> Callable[..., dict[str, Any]]:
        """A numpy function ``h(t, x, u=None) -> dict of outputs``.

        Missing inputs (``u=None``) are taken as zero.
        """
        self.check_fresh()
        from .numeric_checks import substitute_parameters

        values = self.parameter_values(parameters)
        names = list(self.outputs)
        exprs = substitute_parameters([self.outputs[k] for k in names], values, self.graph,
                                      f"model {self.graph.name!r}")
        func = sympy.lambdify((t, self.states, self.inputs), exprs, modules="numpy",
                              cse=local_assignments(exprs))
        n_inputs = len(self.inputs)

        def h(time, state, inputs=None):
            uu = [0.0] * n_inputs if inputs is None or len(inputs) == 0 else list(inputs)
            if len(uu) != n_inputs:
                raise ModelError(f"expected {n_inputs} input value(s), got {len(uu)}")
            vals = func(time, list(state), uu)
            return {k: v for k, v in zip(names, vals)}

        return h

    def simulate(self, t_span: tuple[float, float], x0: Sequence[float] | Mapping[str, float], *,
                 inputs: Mapping[str, float | Callable[[float], float]] | None = None,
                 parameters: Mapping[str, float] | None = None,
                 t_eval: Sequence[float] | np.ndarray | None = None,
                 method: str = "LSODA", rtol: float = 1e-8, atol: float = 1e-10,
                 ) -> SimulationResult:
        """Integrate the model with :func:`scipy.integrate.solve_ivp`.

        Parameters
        ----------
        t_span : (float, float)
        x0 : sequence or mapping state name -> value
        inputs : mapping input name -> number or callable of t, optional
        parameters : mapping, optional
        t_eval : array, optional

        Returns
        -------
        SimulationResult

        Examples
        --------
        >>> from bondgraph import BondGraph, Se, R, C, OneJunction
        >>> bg = BondGraph("rc", parameters={"R1": 1.0, "C1": 1.0})
        >>> bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
        >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
        >>> res = state_equations(bg).simulate((0, 5), [0.0], inputs={"u": 1.0})
        >>> round(float(res["q_C1"][-1]), 3)
        0.993
        """
        from scipy.integrate import solve_ivp

        f = self.rhs_function(parameters)
        if isinstance(x0, dict):
            unknown = set(x0) - {s.name for s in self.states}
            if unknown:
                raise ModelError(f"initial value for unknown state(s): {', '.join(sorted(unknown))}")
            x0 = [float(x0.get(s.name, 0.0)) for s in self.states]
        from .numeric_checks import BoundedRhs, finite_vector, time_grid, time_span

        x0 = finite_vector(x0, "x0", len(self.states))
        t_span = time_span(t_span, "t_span")
        if t_eval is not None:
            t_eval = time_grid(t_eval, "t_eval")
            if t_eval[0] < t_span[0] or t_eval[-1] > t_span[1]:
                raise ModelError(f"t_eval: the times must lie within t_span {t_span}")
        ufuncs = []
        from .arguments import require_mapping

        given = require_mapping(inputs, "simulate: inputs")
        unknown = set(given) - {u.name for u in self.inputs}
        if unknown:
            raise ModelError(f"unknown input(s): {', '.join(sorted(unknown))}")
        for u in self.inputs:
            v = given.get(u.name, 0.0)
            ufuncs.append(v if callable(v) else (lambda _t, c=float(v): c))

        rhs = BoundedRhs(lambda time, x: f(time, x, [g(time) for g in ufuncs]), f"simulation of {self.graph.name!r}")

        sol = solve_ivp(rhs, t_span, x0, t_eval=t_eval, method=method, rtol=rtol, atol=atol)
        if not sol.success:
            raise EquationError(f"simulation of {self.graph.name!r} failed: {sol.message}")
        uvals = np.array([[g(tt) for tt in sol.t] for g in ufuncs]) if ufuncs else np.zeros((0, sol.t.size))
        h = self.output_function(parameters)
        outs = {k: np.zeros(sol.t.size) for k in self.outputs}
        for i in range(sol.t.size):
            vals = h(sol.t[i], sol.y[:, i], uvals[:, i] if ufuncs else None)
            for k in outs:
                outs[k][i] = vals[k]
        result = SimulationResult(sol.t, sol.y, [s.name for s in self.states], outs, uvals,
                                  [u.name for u in self.inputs])
        result.units = dict(self.graph.units)
        return result


class SimulationResult(SignalTable):
    """Time, states, outputs and inputs of a simulation, with label access.

    ``result["q_C1"]`` gives a state, an output or an input by name;
    ``plot()`` and ``to_pandas()`` come from :class:`~bondgraph.signal_table.SignalTable`.
    """

    def __init__(self, time: np.ndarray, states: np.ndarray, state_names: list[str],
                 outputs: dict[str, np.ndarray], inputs: np.ndarray, input_names: list[str]) -> None:
        self.t = time
        self.x = states
        self.state_names = state_names
        self.outputs = outputs
        self.u = inputs
        self.input_names = input_names

    def signal_columns(self) -> dict[str, np.ndarray]:
        """States, then outputs, then inputs: name -> array."""
        columns = {name: self.x[i] for i, name in enumerate(self.state_names)}
        columns.update(self.outputs)
        columns.update({name: self.u[i] for i, name in enumerate(self.input_names)
                        if name not in columns})
        return columns

    def __getitem__(self, name):
        if name in self.state_names:
            return self.x[self.state_names.index(name)]
        if name in self.outputs:
            return self.outputs[name]
        if name in self.input_names:
            return self.u[self.input_names.index(name)]
        return self.signal_columns()[self._resolve(name)]

    def __repr__(self):
        return f"<SimulationResult {self.t.size} samples: {', '.join(self.state_names)}>"


@refuses_deep_nesting("state equations")
def state_equations(model: BondGraph | CausalAssignment | CausalModel, *,
                    parameters: Mapping[str, float] | None = None) -> StateEquations:
    """Derive the state equations of a bond graph in causal order.

    Parameters
    ----------
    model : BondGraph, CausalAssignment or CausalModel
        A graph (causality is assigned by SCAP), an existing assignment or
        the causal model built from one.

    Returns
    -------
    StateEquations

    Raises
    ------
    CausalConflict, ValidationError, LawInversionError, StaleResultError

    Notes
    -----
    Derivative causality makes the model a DAE: the dependent state's
    derivative is expressed through the derivatives of the states it depends
    on, and the coupled derivatives are solved as the small linear system
    they form (:func:`bondgraph.derivation.explicit_rates`, the same code
    that derives inverse models).  Algebraic loops are solved jointly
    (linear loops exactly).  If either cannot be solved, the implicit
    equations are returned with ``explicit=False``.
    """
    if isinstance(model, CausalModel):
        cm = model.check_fresh()
    elif isinstance(model, CausalAssignment):
        cm = CausalModel(model)
    else:
        from .arguments import require_graph

        require_graph(model, "state_equations: model")
        cm = CausalModel.regular(model)  # SCAP's, or one whose algebraic loops are regular
    if parameters is not None:  # never used: refused rather than silently ignored
        raise ModelError("state_equations: parameters= is not used (the equations are symbolic); give values "
                         "to StateEquations.rhs_function, simulate or to_control")
    ca = cm.causality
    bg = cm.graph
    derivation = cm.derivation
    if ca._loops is None and not ca.conflicts and ca.free_choices:
        _ = cm.algebraic_loops
    states = list(cm.states)
    inputs = list(cm.inputs)
    loops, unresolved = derivation.loops, derivation.unresolved
    is_dae = bool(ca.derivative) or bool(loops) or bool(unresolved)
    explicit = derivation.explicit
    notes = list(derivation.notes)
    raw = [derivation.raw_rates[s] for s in states]
    # the implicit form: state derivatives as sympy Derivatives of x(t) (built
    # only for a DAE: making a Derivative per state costs more than the rest)
    as_derivatives: dict[sympy.Symbol, sympy.Expr] = {}

    def implicit_form(expr):
        if not as_derivatives:
            as_derivatives.update({s: sympy.Derivative(sympy.Function(s.name)(t), t) for s in states})
            as_derivatives.update(derivation.input_rates)
        return _dt_as_derivative(expand_time_derivatives(expr, as_derivatives), bg)

    implicit = []
    if is_dae:
        implicit = [sympy.Eq(sympy.Derivative(sympy.Function(s.name)(t), t), implicit_form(e))
                    for s, e in zip(states, raw)]
        implicit.extend(sympy.Eq(eq.lhs, implicit_form(eq.rhs), evaluate=False) for eq in unresolved)
    if derivation.rates is not None:
        rhs = [derivation.rates[s] for s in states]
        expand = derivation.expand
    else:
        rhs = [implicit_form(e) for e in raw]
        expand = implicit_form
    outputs = {}
    for element in bg:
        if isinstance(element, Detector):
            sym = sympy.Symbol(element.name)
            expr = sym if element.integrated else derivation.values.get(sym, sym)
            outputs[element.name] = expand(expr)
    dependent = {}
    for sym in cm.dependent_states:
        if sym in derivation.values and derivation.values[sym] != sym:
            dependent[sym] = expand(derivation.values[sym])
    return StateEquations(graph=bg, causality=ca, states=states, inputs=inputs, rhs=rhs, outputs=outputs,
                          dependent=dependent, is_dae=is_dae, implicit=implicit, explicit=explicit,
                          notes=notes, causal_model=cm)
