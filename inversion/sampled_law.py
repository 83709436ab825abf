"""Sampled control laws described once, generated as Python and as C99.

A :class:`SampledLaw` is the symbolic description of one sampling step of a
discrete-time controller (or any sampled filter):

* **inputs**, read every sample (plain ``double`` arguments, or fields of a
  ``const struct`` argument: :class:`InputStruct`);
* **parameters**, numbers bound when the code is generated;
* **states** persisting from one sample to the next, each with its initial
  value (an expression of the parameters and of the initialisation
  arguments, ``init_inputs``);
* an ordered list of **assignments** ``symbol = expression`` (sympy; a
  ``Piecewise`` for a branch, an anti-windup condition or a clipping,
  ``Min``/``Max``, relations ``<``, ``>=``, ``Eq`` and ``|``, ``&`` in the
  conditions), each in the inputs, parameters, states and earlier
  assignments;
* the **updates**: the next value of the states (a state without an update
  keeps its value), and the **outputs**, both computed from the values of
  this sample (states as they were at its start).

Both generators print the same statements: one ``sympy.cse`` of the whole
step, each temporary placed just before its first use, so that a temporary
depending on an assignment follows it.  :func:`sampled_law_to_python` prints
them with the scalar printer of :mod:`inversion.codegen` (the ``math``
module, parameters as literals) into a checked module compiled in memory,
wrapped by :class:`PythonStep` (``reset``, ``step``);
:func:`sampled_law_to_c` prints them with :class:`inversion.ccodegen.CPrinter`
into a C99 module (``struct <prefix>_state``, ``<prefix>_init``, ``int
<prefix>_step``: 0 when every output is finite, else the 1-based index of
the first that is not; no allocation, no global state), and
:class:`CompiledStep` runs it through :mod:`ctypes`.  Identifiers come from
:class:`~inversion.naming.NameTable` (a symbol called ``int``, ``state`` or
``fabs`` gets another identifier); labels and the law's name reach the
files only inside comments (:func:`~inversion.ccodegen.comment_text`) or
escaped docstrings.  The Python and the C evaluate the same expression tree
in the same order: they agree to the last bit where the C library's
functions are those Python calls (``tanh``, ``pow``, ``sqrt``).

:meth:`SampledLaw.reference_step` evaluates a step by exact substitution in
sympy, sharing no code with either generator (slow: for tests).

Examples
--------
>>> import sympy
>>> x, u, k, s, e = sympy.symbols("x u k s e")
>>> law = SampledLaw("integrator", inputs=[x], parameters={k: 0.5},
...                  states=[("s", s, 0)], assignments=[(e, k * x)],
...                  updates={s: s + e}, outputs=[("s", s + e)])
>>> step = sampled_law_to_python(law)
>>> step.reset(); [step.step(1.0), step.step(2.0)]
[(0.5,), (1.5,)]
>>> print(sampled_law_to_c(law).prototypes["step"])  # doctest: +NORMALIZE_WHITESPACE
int integrator_step(struct integrator_state *state, double x, struct integrator_output *out);
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy

from bondgraph.exceptions import CodegenError, ModelError

from .ccodegen import CModule, CPrinter, build_shared_library, c_stem, comment_text
from .code_printing import PRINTER_SETTINGS, c_double_literal, check_expression_size, clip_text, docstring_literal
from .code_printing import integral_floats
from .codegen import ModuleWriter, NonFiniteResult, ScalarPrinter
from .naming import NameTable

__all__ = ["InputStruct", "SampledLaw", "PythonStep", "SampledLawModule", "CompiledStep", "sampled_law_to_python",
           "sampled_law_to_c"]


@dataclasses.dataclass(frozen=True)
class InputStruct:
    """Inputs passed together, as one ``const struct`` argument in C (flattened in Python).

    Attributes
    ----------
    label : str
        What the group is (``"reference"``): the struct tag is ``<prefix>_<label>``.
    fields : tuple of (str, sympy.Symbol)
        ``(label, symbol)`` per field, in order.

    Examples
    --------
    >>> import sympy
    >>> InputStruct("reference", [("y", sympy.Symbol("y_d"))]).symbols
    (y_d,)
    """

    label: str
    fields: tuple

    def __post_init__(self):
        object.__setattr__(self, "fields", tuple((str(k), s) for k, s in self.fields))

    @property
    def symbols(self):
        """The fields' symbols, in order."""
        return tuple(s for _, s in self.fields)


def _symbol(value, what):
    if not isinstance(value, sympy.Symbol):
        raise ModelError(f"SampledLaw: {what} must be a sympy Symbol (got {clip_text(value, 80)!r})")
    return value


def _expression(value, what):
    try:
        expr = sympy.sympify(value, strict=True)
    except (sympy.SympifyError, TypeError):
        raise ModelError(f"SampledLaw: {what} is not a sympy expression (got {clip_text(value, 80)!r})") from None
    if not isinstance(expr, sympy.Basic):
        raise ModelError(f"SampledLaw: {what} is not a sympy expression (got {clip_text(value, 80)!r})")
    return expr


class SampledLaw:
    """One sampling step of a discrete-time law, described symbolically.

    Parameters
    ----------
    name : str
        What the law is (comments and docstrings only; the C prefix by default).
    inputs : sequence of sympy.Symbol or InputStruct
        The step's arguments, in order.
    parameters : mapping sympy.Symbol -> float
        Numbers bound at generation.
    states : sequence of (str, sympy.Symbol, initial expression)
        The persistent states: label, symbol, value after ``reset``.
    assignments : sequence of (sympy.Symbol, expression)
        Evaluated in order.
    updates : mapping state symbol -> expression
        Next value of a state; states absent keep their value.
    outputs : sequence of (str, expression)
        Labels and values of the step's results.
    init_inputs : sequence of sympy.Symbol, optional
        Arguments of ``reset`` / ``<prefix>_init``.

    Raises
    ------
    ModelError
        A symbol used before it is defined, given two roles or two
        meanings (two symbols of one name), a label given twice, a
        parameter value that is not a finite number.

    Examples
    --------
    >>> import sympy
    >>> y, y0, v, z, b = sympy.symbols("y y0 v z b")
    >>> law = SampledLaw("difference", inputs=[y], parameters={b: 2.0}, states=[("z", z, y0)],
    ...                  assignments=[(v, b * (y - z))], updates={z: y}, outputs=[("v", v)],
    ...                  init_inputs=[y0])
    >>> law.reference_step({z: 1.0}, {y: 1.5})
    ({z: 1.5}, {'v': 1.0})
    """

    def __init__(self, name: str, *, inputs: Sequence[Any], parameters: Mapping[sympy.Symbol, float],
                 states: Sequence[tuple[str, sympy.Symbol, Any]], assignments: Sequence[tuple[sympy.Symbol, Any]],
                 updates: Mapping[sympy.Symbol, Any], outputs: Sequence[tuple[str, Any]],
                 init_inputs: Sequence[sympy.Symbol] = ()):
        self.name = str(name)
        self.inputs = tuple(item if isinstance(item, InputStruct) else _symbol(item, "an input") for item in inputs)
        self.parameters = {_symbol(k, "a parameter"): self._value(k, v) for k, v in dict(parameters).items()}
        self.states = tuple((str(label), _symbol(sym, f"state {clip_text(label, 80)!r}"),
                             _expression(init, f"the initial value of state {clip_text(label, 80)!r}"))
                            for label, sym, init in states)
        self.init_inputs = tuple(_symbol(s, "an init input") for s in init_inputs)
        self.assignments = tuple((_symbol(s, "an assigned symbol"), _expression(e, f"the value of {clip_text(s, 80)}"))
                                 for s, e in assignments)
        self.updates = {_symbol(s, "an updated state"): _expression(e, f"the update of {clip_text(s, 80)}")
                        for s, e in dict(updates).items()}
        self.outputs = tuple((str(label), _expression(e, f"output {clip_text(label, 80)!r}")) for label, e in outputs)
        self._check()

    @staticmethod
    def _value(sym, value):
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number):
            raise ModelError(f"SampledLaw: parameter {clip_text(sym, 80)!r} must be a finite number (got "
                             f"{clip_text(value, 80)!r})")
        return number

    @property
    def input_symbols(self):
        """Every input symbol, struct fields flattened, in argument order."""
        out = []
        for item in self.inputs:
            out += item.symbols if isinstance(item, InputStruct) else [item]
        return tuple(out)

    @property
    def state_symbols(self):
        """The states' symbols, in order."""
        return tuple(s for _, s, _ in self.states)

    def _check(self):
        roles = {}
        names = {}

        def define(sym, role):
            if sym in roles:
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: {clip_text(sym, 80)!r} is both "
                                 f"{roles[sym]} and {role}")
            other = names.get(sym.name)
            if other is not None:
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: two different symbols are named "
                                 f"{clip_text(sym.name, 80)!r} ({roles[other]} and {role})")
            roles[sym] = role
            names[sym.name] = sym

        def uses(expr, known, what):
            missing = expr.free_symbols - known
            if missing:
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: {what} uses "
                                 f"{', '.join(sorted(clip_text(s, 80) for s in missing))}, not defined before it")
            for f in expr.atoms(sympy.core.function.AppliedUndef):
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: {what} calls the undefined function "
                                 f"{clip_text(f.func, 80)!r} (write it out as an expression)")

        for label, group in (("input structs", [i.label for i in self.inputs if isinstance(i, InputStruct)]),
                             ("states", [label for label, _, _ in self.states]),
                             ("outputs", [label for label, _ in self.outputs])):
            if len(set(group)) != len(group):
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: two {label} have the same label")
        for item in self.inputs:
            if isinstance(item, InputStruct):
                labels = [k for k, _ in item.fields]
                if len(set(labels)) != len(labels):
                    raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: input struct {clip_text(item.label, 80)!r} "
                                     "has two fields with the same label")
        for sym in self.input_symbols:
            define(sym, "an input")
        for sym in self.parameters:
            define(sym, "a parameter")
        for sym in self.init_inputs:
            define(sym, "an init input")
        for label, sym, init in self.states:
            define(sym, f"state {label!r}")
        for label, sym, init in self.states:
            uses(init, set(self.parameters) | set(self.init_inputs), f"the initial value of state {label!r}")
        known = set(self.input_symbols) | set(self.parameters) | set(self.state_symbols)
        for sym, expr in self.assignments:
            uses(expr, known, f"the assignment of {sym}")
            define(sym, "an assigned value")
            known.add(sym)
        for sym, expr in self.updates.items():
            if sym not in self.state_symbols:
                raise ModelError(f"SampledLaw {clip_text(self.name, 80)!r}: {clip_text(sym, 80)!r} is updated but is "
                                 "not a state")
            uses(expr, known, f"the update of {sym}")
        for label, expr in self.outputs:
            uses(expr, known, f"output {label!r}")
        check_expression_size([e for _, e in self.assignments] + list(self.updates.values())
                    + [e for _, e in self.outputs], f"SampledLaw {clip_text(self.name, 80)!r}")

    def initial_state(self, init_values: Mapping[sympy.Symbol, float] | None = None) -> dict:
        """The states after ``reset``, by exact substitution: ``{state symbol: float}``."""
        values = dict(self.parameters) | dict(init_values or {})
        return {sym: float(init.xreplace(values)) for _, sym, init in self.states}

    def reference_step(self, state: Mapping[sympy.Symbol, float], inputs: Mapping[sympy.Symbol, float]):
        """One step evaluated by exact substitution in sympy (no generated code): ``(next state, outputs)``.

        Slow; an independent route for tests of the generators.
        """
        values = {k: sympy.Float(v, 30) for k, v in self.parameters.items()}
        values |= {k: sympy.Float(float(v), 30) for k, v in dict(state).items()}
        values |= {k: sympy.Float(float(v), 30) for k, v in dict(inputs).items()}
        for sym, expr in self.assignments:
            values[sym] = sympy.sympify(expr.xreplace(values)).evalf(30)
        after = {sym: float(self.updates[sym].xreplace(values)) if sym in self.updates else float(values[sym])
                 for sym in self.state_symbols}
        return after, {label: float(expr.xreplace(values)) for label, expr in self.outputs}


def _plan(law):
    """The step as one statement list shared by both generators.

    Returns ``(statements, updates, outputs)``: statements ``(symbol,
    expression)`` (assignments and ``sympy.Dummy`` temporaries, each
    temporary just before its first use), then the reduced update and output
    expressions.
    """
    updated = [s for s in law.state_symbols if s in law.updates]
    # assignments nothing needs are left out (an unused C variable is a warning, -Werror)
    live = set().union(*(law.updates[s].free_symbols for s in updated), *(e.free_symbols for _, e in law.outputs))
    kept = []
    for sym, expr in reversed(law.assignments):
        if sym in live:
            kept.append((sym, expr))
            live |= expr.free_symbols
    assignments = kept[::-1]
    exprs = [integral_floats(e) for _, e in assignments]
    exprs += [integral_floats(law.updates[s]) for s in updated]
    exprs += [integral_floats(e) for _, e in law.outputs]
    subs, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("t", cls=sympy.Dummy), order="none")
    definition = dict(subs)
    emitted = set()
    statements = []

    def need(expr):
        for sym in sorted(expr.free_symbols & definition.keys() - emitted, key=lambda s: order[s]):
            if sym not in emitted:
                need(definition[sym])
                emitted.add(sym)
                statements.append((sym, definition[sym]))

    order = {sym: i for i, (sym, _) in enumerate(subs)}
    n = len(assignments)
    for (sym, _), expr in zip(assignments, reduced[:n]):
        need(expr)
        statements.append((sym, expr))
    rest = reduced[n:]
    for expr in rest:
        need(expr)
    return statements, list(zip(updated, rest[:len(updated)])), rest[len(updated):]


# ---------------------------------------------------------------- Python


class _LiteralPrinter(ScalarPrinter):
    """The scalar printer of :mod:`inversion.codegen`, the parameters printed as literals."""

    def __init__(self, table, captures, literals):
        super().__init__(table, captures)
        self._literals = literals

    def _print_Symbol(self, expr):
        text = self._literals.get(expr)
        return text if text is not None else super()._print_Symbol(expr)

    _print_Dummy = _print_Symbol


class PythonStep:
    """A :class:`SampledLaw` generated as Python: ``reset(*init_values)``, then ``step(*inputs)`` per sample.

    Built by :func:`sampled_law_to_python`.  ``step`` takes the inputs
    flattened in argument order (struct fields in place) and returns the
    outputs as a tuple of floats, in the law's order.

    Attributes
    ----------
    law : SampledLaw
    source : str
        The generated module (``initial_state`` and ``step`` functions of plain floats).
    state : tuple of float
        The states, in the law's order (after :meth:`reset`).

    Raises
    ------
    NonFiniteResult
        From :meth:`step`, when an output is not finite (or the arithmetic fails: a division by zero).

    Examples
    --------
    >>> import sympy
    >>> x, z, d = sympy.symbols("x z d")
    >>> law = SampledLaw("delay", inputs=[x], parameters={}, states=[("z", z, 0)], assignments=[(d, z)],
    ...                  updates={z: x}, outputs=[("delayed", d)])
    >>> step = sampled_law_to_python(law); step.reset()
    >>> step.step(1.0), step.step(2.0), step.state
    ((0.0,), (1.0,), (2.0,))
    """

    def __init__(self, law, source, initial, step):
        self.law, self.source = law, source
        self._initial, self._step = initial, step
        self._n = len(law.states)
        self._labels = [label for label, _ in law.outputs]
        self.state = None

    def reset(self, *init_values):
        """Start the states at their initial values (the law's ``init_inputs`` given in order)."""
        if len(init_values) != len(self.law.init_inputs):
            raise ModelError(f"{clip_text(self.law.name, 80)}: reset takes {len(self.law.init_inputs)} values "
                             f"({len(init_values)} given)")
        self.state = self._initial(*(float(v) for v in init_values))

    def step(self, *inputs):
        """One sample: the outputs; the states advance."""
        if self.state is None:
            raise ModelError(f"{clip_text(self.law.name, 80)}: call reset before the first step")
        try:
            result = self._step(*self.state, *inputs)
        except (ArithmeticError, ValueError) as exc:
            raise NonFiniteResult(f"{clip_text(self.law.name, 80)}: the step fails ({type(exc).__name__}: "
                                  f"{clip_text(exc, 80)})") from None
        n = self._n
        self.state = result[:n]
        out = result[n:]
        if not math.isfinite(sum(out)):
            for label, value in zip(self._labels, out):
                if not math.isfinite(value):
                    raise NonFiniteResult(f"{clip_text(self.law.name, 80)}: output {clip_text(label, 80)!r} is not finite")
        return out


def sampled_law_to_python(law: SampledLaw) -> PythonStep:
    """The law as generated Python (the ``math`` module only), compiled in memory.

    Examples
    --------
    >>> import sympy
    >>> x, u, c = sympy.symbols("x u c")
    >>> clip = SampledLaw("clip", inputs=[x], parameters={c: 1.0}, states=[],
    ...                   assignments=[(u, sympy.Piecewise((-c, x < -c), (c, x > c), (x, True)))],
    ...                   updates={}, outputs=[("u", u)])
    >>> step = sampled_law_to_python(clip); step.reset()
    >>> step.step(3.0), step.step(-0.25)
    ((1.0,), (-0.25,))
    """
    if not isinstance(law, SampledLaw):
        raise CodegenError(f"sampled_law_to_python: expected a SampledLaw (got {type(law).__name__})")
    where = f"sampled law {clip_text(law.name, 80)!r}"
    statements, updates, outputs = _plan(law)
    writer = ModuleWriter()
    table = writer.table
    literals = {sym: (repr(v) if v >= 0 else f"({v!r})") for sym, v in law.parameters.items()}
    printer = _LiteralPrinter(table, writer.captures, literals)
    init_func = table.name(("function", "initial_state"), "initial_state")
    step_func = table.name(("function", "step"), "step")
    init_args = [table.name(s) for s in law.init_inputs]
    lines = [f"def {init_func}({', '.join(init_args)}):"]
    lines.append(docstring_literal([f"The initial states of {clip_text(law.name)} (generated code)."], "    "))
    lines.append("    return (" + "".join(f"{writer.print_expression(printer, integral_floats(init), where)}, "
                                          for _, _, init in law.states) + ")")
    writer.blocks.append("\n".join(lines) + "\n")
    args = [table.name(s) for s in law.state_symbols] + [table.name(s) for s in law.input_symbols]
    lines = [f"def {step_func}({', '.join(args)}):"]
    doc = [f"One step of {clip_text(law.name)} (generated code): the next states, then the outputs.", "",
           "Arguments: the states " + clip_text(", ".join(label for label, _, _ in law.states) or "(none)")
           + ", then the inputs.", "Outputs: " + clip_text(", ".join(label for label, _ in law.outputs))]
    lines.append(docstring_literal(doc, "    "))
    for sym, expr in statements:
        if isinstance(sym, sympy.Dummy):
            table.fresh("t", obj=sym)
        lines.append(f"    {table.name(sym)} = {writer.print_expression(printer, expr, where)}")
    after = dict(updates)
    results = [writer.print_expression(printer, after[s], where) if s in after else table[s] for s in law.state_symbols]
    results += [writer.print_expression(printer, e, where) for e in outputs]
    lines.append("    return (" + "".join(f"{r}, " for r in results) + ")")
    writer.blocks.append("\n".join(lines) + "\n")
    source, namespace = writer.compile([f"Sampled law {clip_text(law.name)}, generated by bondgraph-inversion."])
    return PythonStep(law, source, namespace[init_func], namespace[step_func])


# ---------------------------------------------------------------- C


class _TernaryPrinter(CPrinter):
    """:class:`~inversion.ccodegen.CPrinter` with a ``Piecewise`` on one line (nested conditional operators).

    Terms and factors are printed in sympy's order of the arguments, as the Python printers of
    :mod:`inversion.codegen` print them: both languages add and multiply in the same order.
    """

    def __init__(self, table, texts=None):
        super().__init__(table, texts)
        self._settings["order"] = PRINTER_SETTINGS["order"]

    def _print_Piecewise(self, expr):
        if expr.args[-1].cond != True:  # noqa: E712 - sympy's true
            raise CodegenError(f"{getattr(self, '_what', 'expression')}: a Piecewise needs a last branch for "
                               "every other case (condition True)")
        text = f"({self._print(expr.args[-1].expr)})"
        for piece in reversed(expr.args[:-1]):
            text = f"(({self._print(piece.cond)}) ? ({self._print(piece.expr)}) : {text})"
        return text


@dataclasses.dataclass(frozen=True)
class SampledLawModule:
    """A :class:`SampledLaw` as a C99 module.

    Attributes
    ----------
    module : CModule
    law : SampledLaw
    prototypes : dict
        ``"init"`` and ``"step"``.
    names : dict
        C identifiers: ``state``, ``output`` and each input struct's label
        (struct tags), ``init``, ``step`` (functions), and ``fields``: for
        each struct a dict label -> field identifier.

    Examples
    --------
    >>> import sympy
    >>> x, y = sympy.symbols("x y")
    >>> module = sampled_law_to_c(SampledLaw("double", inputs=[x], parameters={}, states=[],
    ...                                      assignments=[(y, 2 * x)], updates={}, outputs=[("y", y)]))
    >>> module.module.stem, module.names["step"], module.names["fields"]["output"]
    ('double_', 'double_step', {'y': 'y'})
    """

    module: CModule
    law: SampledLaw
    prototypes: dict
    names: dict

    def write(self, directory):
        """Write ``<prefix>.h`` and ``<prefix>.c`` into *directory*; return both paths."""
        return self.module.write(directory)


def sampled_law_to_c(law: SampledLaw, *, prefix: str | None = None, title: Iterable[str] = ()) -> SampledLawModule:
    """The law as C99: ``struct <prefix>_state``, ``<prefix>_init``, ``int <prefix>_step``.

    Parameters
    ----------
    law : SampledLaw
    prefix : str, optional
        Prefix of the C names and stem of the files (default: from the law's name).
    title : iterable of str
        Lines of the header's comment (made safe by :func:`~inversion.ccodegen.comment_text`).

    Returns
    -------
    SampledLawModule

    Examples
    --------
    >>> import sympy
    >>> x, s = sympy.symbols("x int")
    >>> law = SampledLaw("sum", inputs=[x], parameters={}, states=[("int", s, 0)], assignments=[],
    ...                  updates={s: s + x}, outputs=[("sum", s + x)])
    >>> module = sampled_law_to_c(law)
    >>> print(module.module.source.split("{")[-1].strip())
    const double bgi_t0 = state->int_ + x;
        const double bgi_next0 = bgi_t0;
        out->sum = bgi_t0;
        state->int_ = bgi_next0;
        if (!isfinite(out->sum)) return 1;
        return 0;
    }
    """
    if not isinstance(law, SampledLaw):
        raise CodegenError(f"sampled_law_to_c: expected a SampledLaw (got {type(law).__name__})")
    where = f"sampled law {clip_text(law.name, 80)!r}"
    stem = c_stem(prefix, law.name)
    table = NameTable(style="c")
    table.name(("api", "prefix"), stem)
    structs = [item for item in law.inputs if isinstance(item, InputStruct)]
    api = {key: table.name(("api", key), f"{stem}_{key}") for key in ("state", "output", "init", "step")}
    for item in structs:
        api[item.label] = table.name(("api", "struct", item.label), f"{stem}_{item.label}")
    state_arg, out_arg = table.name(("arg", "state"), "state"), table.name(("arg", "out"), "out")
    fields: dict = {}

    def field_table(labels):
        names = NameTable(style="c")
        return {label: names.name(label) for label in labels}

    fields["state"] = field_table([label for label, _, _ in law.states])
    fields["output"] = field_table([label for label, _ in law.outputs])
    texts: dict = {}
    step_args = [f"struct {api['state']} *{state_arg}"]
    for item in law.inputs:
        if isinstance(item, InputStruct):
            fields[item.label] = field_table([label for label, _ in item.fields])
            ident = table.name(("arg", "struct", item.label), item.label)
            step_args.append(f"const struct {api[item.label]} *{ident}")
            for label, sym in item.fields:
                texts[sym] = f"{ident}->{fields[item.label][label]}"
        else:
            texts[item] = table.name(item)
            step_args.append(f"double {texts[item]}")
    step_args.append(f"struct {api['output']} *{out_arg}")
    for label, sym, _ in law.states:
        texts[sym] = f"{state_arg}->{fields['state'][label]}"
    statements, updates, outputs = _plan(law)
    used = set().union(*(e.free_symbols for _, e in statements + updates), *(e.free_symbols for e in outputs),
                       *(init.free_symbols for _, _, init in law.states))
    constants = []  # the parameters the code uses (an unused static const is a warning, -Werror)
    for sym, value in ((s, v) for s, v in law.parameters.items() if s in used):
        texts[sym] = table.private(sym.name)
        constants.append(f"static const double {texts[sym]} = {c_double_literal(value, sym.name)}; "
                         f"/* {comment_text(sym.name)} */")
    init_texts = dict(texts)
    init_args = [f"struct {api['state']} *{state_arg}"]
    for sym in law.init_inputs:
        init_texts[sym] = table.name(sym)
        init_args.append(f"double {init_texts[sym]}")
    init_proto = f"void {api['init']}({', '.join(init_args)})"
    step_proto = f"int {api['step']}({', '.join(step_args)})"

    def struct(tag, labels_comments):
        lines = [f"struct {tag} {{"]
        lines += [f"    double {ident}; /* {comment_text(label)} */" for ident, label in labels_comments]
        if not labels_comments:
            lines.append("    double unused; /* (no fields: C needs one) */")
        return lines + ["};", ""]

    guard = table.fresh(f"{stem}_h")
    decls = struct(api["state"], [(fields["state"][label], label) for label, _, _ in law.states])
    for item in structs:
        decls += struct(api[item.label], [(fields[item.label][label], label) for label, _ in item.fields])
    decls += struct(api["output"], [(fields["output"][label], label) for label, _ in law.outputs])
    title_lines = [f" * {comment_text(line)}" for line in title] or [f" * {comment_text(law.name)}"]
    header = "\n".join([
        "/*", *title_lines,
        " * Generated by bondgraph-inversion from a symbolic sampled law (C99, no allocation, no global",
        " * state). Call init once, then step every sample: it returns 0 when every output is finite,",
        " * else k: output field k (1-based) is the first that is not.",
        " */",
        f"#ifndef {guard}", f"#define {guard}", "", "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
        *decls, init_proto + ";", step_proto + ";", "",
        "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""])

    init_printer = _TernaryPrinter(table, init_texts)
    lines = [f"/* {comment_text(law.name)}: generated by bondgraph-inversion. */", "#include <math.h>",
             f'#include "{stem}.h"', "", *constants, "", init_proto, "{"]
    body = [f"    {texts[sym]} = {init_printer.code(integral_floats(init), f'{where}, initial {label}')};"
            for label, sym, init in law.states]
    lines += _unused_arguments([state_arg] + [init_texts[s] for s in law.init_inputs], body) + body
    lines += ["}", "", step_proto, "{"]
    start = len(lines)
    printer = _TernaryPrinter(table, texts)
    for sym, expr in statements:
        name = table.fresh("t") if isinstance(sym, sympy.Dummy) else table.name(sym)
        lines.append(f"    const double {name} = {printer.code(expr, f'{where}, {sym}')};")
        printer.texts[sym] = name
    stores = []
    for sym, expr in updates:
        name = table.fresh("next")
        lines.append(f"    const double {name} = {printer.code(expr, f'{where}, update of {sym}')};")
        stores.append(f"    {texts[sym]} = {name};")
    out_fields = [fields["output"][label] for label, _ in law.outputs]
    for ident, (label, _), expr in zip(out_fields, law.outputs, outputs):
        lines.append(f"    {out_arg}->{ident} = {printer.code(expr, f'{where}, output {clip_text(label, 80)}')};")
    if not law.outputs:
        lines.append(f"    {out_arg}->unused = 0.0;")
    lines += stores
    lines += [f"    if (!isfinite({out_arg}->{ident})) return {i};" for i, ident in enumerate(out_fields, start=1)]
    arguments = [state_arg] + [table[("arg", "struct", item.label)] if isinstance(item, InputStruct) else texts[item]
                               for item in law.inputs]
    lines[start:start] = _unused_arguments(arguments, lines[start:])
    lines += ["    return 0;", "}", ""]
    module = CModule(stem, header, "\n".join(lines), {},
                     tuple((sym.name, texts[sym], value) for sym, value in law.parameters.items() if sym in used))
    return SampledLawModule(module, law, {"init": init_proto + ";", "step": step_proto + ";"},
                            dict(api, fields=fields))


def _unused_arguments(identifiers, body):
    """``(void)x;`` for each argument the body does not read (an unused parameter is a warning, -Werror)."""
    text = "\n".join(body)
    return [f"    (void){ident};" for ident in identifiers if not re.search(rf"\b{ident}\b", text)]


class CompiledStep:
    """A :class:`SampledLawModule` built and loaded: ``reset(*init_values)``, ``step(*inputs)`` as :class:`PythonStep`.

    Parameters
    ----------
    module : SampledLawModule
    directory : path
        A private directory receiving the files and the library
        (:func:`~inversion.ccodegen.build_shared_library`).
    compiler : str, optional

    Raises
    ------
    NonFiniteResult
        From :meth:`step`, when the C step reports a non-finite output.

    Examples
    --------
    >>> import sympy, tempfile
    >>> x, z = sympy.symbols("x z")
    >>> law = SampledLaw("running_sum", inputs=[x], parameters={}, states=[("z", z, 0)], assignments=[],
    ...                  updates={z: z + x}, outputs=[("sum", z + x)])
    >>> with tempfile.TemporaryDirectory() as folder:  # a private directory
    ...     step = CompiledStep(sampled_law_to_c(law), folder)
    ...     step.reset()
    ...     print(step.step(1.5), step.step(2.0), step.state)
    (1.5,) (3.5,) (3.5,)
    """

    def __init__(self, module: SampledLawModule, directory, *, compiler: str | None = None):
        law, names, fields = module.law, module.names, module.names["fields"]
        self.module, self.law = module, law
        self.compiled = build_shared_library(module.module, directory, compiler=compiler)

        def struct_type(tag, idents):
            members = [(ident, ctypes.c_double) for ident in idents] or [("unused", ctypes.c_double)]
            return type(f"C_{tag}", (ctypes.Structure,), {"_fields_": members})

        self._State = struct_type(names["state"], [fields["state"][label] for label, _, _ in law.states])
        self._Output = struct_type(names["output"], [fields["output"][label] for label, _ in law.outputs])
        self._state = self._State()
        self._out = self._Output()
        argtypes: list = [ctypes.POINTER(self._State)]
        self._layout: list = []  # per argument after the state: (struct type or None, first input, last input)
        position = 0
        for item in law.inputs:
            if isinstance(item, InputStruct):
                idents = [fields[item.label][label] for label, _ in item.fields]
                kind = struct_type(names[item.label], idents)
                argtypes.append(ctypes.POINTER(kind))
                self._layout.append((kind, position, position + len(idents)))
                position += len(idents)
            else:
                argtypes.append(ctypes.c_double)
                self._layout.append((None, position, position + 1))
                position += 1
        self._count = position
        argtypes.append(ctypes.POINTER(self._Output))
        self._state_ref, self._out_ref = ctypes.byref(self._state), ctypes.byref(self._out)
        lib = self.compiled.library
        self._init = getattr(lib, names["init"])
        self._init.argtypes = [ctypes.POINTER(self._State)] + [ctypes.c_double] * len(law.init_inputs)
        self._init.restype = None
        self._step = getattr(lib, names["step"])
        self._step.argtypes = argtypes
        self._step.restype = ctypes.c_int
        self._state_idents = [fields["state"][label] for label, _, _ in law.states]
        self._out_idents = [fields["output"][label] for label, _ in law.outputs]
        self._labels = [label for label, _ in law.outputs]
        # the output struct read as an array of doubles (the same layout: double fields only)
        self._out_values = (ctypes.c_double * len(self._out_idents)).from_buffer(self._out)
        self._started = False

    @property
    def state(self):
        """The C state struct's values, in the law's order (settable: a tuple of floats)."""
        return tuple(getattr(self._state, ident) for ident in self._state_idents)

    @state.setter
    def state(self, values):
        values = tuple(float(v) for v in values)
        if len(values) != len(self._state_idents):
            raise ModelError(f"{clip_text(self.law.name, 80)}: the state has {len(self._state_idents)} values "
                             f"({len(values)} given)")
        for ident, value in zip(self._state_idents, values):
            setattr(self._state, ident, value)
        self._started = True

    def reset(self, *init_values):
        """``<prefix>_init`` with the law's ``init_inputs`` in order."""
        if len(init_values) != len(self.law.init_inputs):
            raise ModelError(f"{clip_text(self.law.name, 80)}: reset takes {len(self.law.init_inputs)} values "
                             f"({len(init_values)} given)")
        self._init(ctypes.byref(self._state), *(float(v) for v in init_values))
        self._started = True

    def step(self, *inputs):
        """One call of ``<prefix>_step``: the outputs as a tuple of floats."""
        if not self._started:
            raise ModelError(f"{clip_text(self.law.name, 80)}: call reset before the first step")
        if len(inputs) != self._count:
            raise ModelError(f"{clip_text(self.law.name, 80)}: step takes {self._count} inputs ({len(inputs)} given)")
        arguments = [self._state_ref]
        for kind, first, last in self._layout:
            arguments.append(inputs[first] if kind is None else ctypes.byref(kind(*inputs[first:last])))
        arguments.append(self._out_ref)
        status = self._step(*arguments)
        values = tuple(self._out_values)
        if status:
            raise NonFiniteResult(f"{clip_text(self.law.name, 80)}: output {clip_text(self._labels[status - 1], 80)!r} "
                                  "is not finite")
        return values
