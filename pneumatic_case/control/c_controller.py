"""The case study's flatness controller exported as C99, and run in the loop from Python.

:func:`controller_to_c` writes the complete sampled controller of
:class:`~pneumatic_case.control.controller.FlatnessController` (trajectory
derivatives and sensor readings in, valve voltages out) as a C99 module:

* a ``struct <prefix>_state`` (velocity-filter state, and for the improved
  law the integrators and the saturation flag of the anti-windup), an
  ``<prefix>_init(state, y0)`` and an ``int <prefix>_step(state, reference,
  y, P_P, P_N, out)``; no globals, no allocation; the status is 0 when every
  output is finite, else the 1-based index of the first that is not, in the
  order of ``struct <prefix>_output``;
* the linearising law (19)-(22), the stiffness (5) and the model's
  acceleration are printed from the very sympy expressions the Python
  controller compiles (:func:`~pneumatic_case.control.controller.flatness_law`,
  :func:`~pneumatic_case.cylinder.models.stiffness_expression`, the control model's
  state equations), bound to the same parameter values, through
  :mod:`inversion.ccodegen` (common subexpressions shared between the
  estimates and the law: those that do not depend on ``w_y, w_K`` are
  computed once, before the feedback);
* the glue mirrors the Python controller step for step, in the same
  floating-point order: the filtered derivative (transposed direct form II
  with the filter's own coefficients), the feedback (23) (plus, when the
  controller has them, the conditional integration of the improved law and
  the Coulomb-friction feedforward), the inversion of the valve model (16)
  by Horner's rule on the fitted polynomials, clipped to ``+-u_max``.  This
  glue is written here, not generated: the tests check it against the
  Python controller step by step and in closed loop (voltages to 1e-9 V).

:class:`CompiledController` builds and loads it (system ``cc``, strict
flags) and has the Python controller's call signature, so
``simulate(scenario, controller=CompiledController(scenario))`` runs the C
code in the loop.  The command::

    python -m pneumatic_case.control.c_controller --out DIR [--law paper|improved] [--duration S]

writes the C files and compares a closed-loop run of the compiled and the
Python controllers.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7
>>> from pneumatic_case.control.controller import FlatnessController
>>> module = controller_to_c(FlatnessController(figure7(), law="paper"))
>>> print(module.prototypes["step"])  # doctest: +NORMALIZE_WHITESPACE
int pneumatic_controller_step(struct pneumatic_controller_state *state,
    const struct pneumatic_controller_reference *reference, double y, double P_P, double P_N,
    struct pneumatic_controller_output *out);
"""

import ctypes
import dataclasses
import os
import sys
import tempfile

import numpy as np
import scipy.signal
import sympy

from bondgraph.commands import CommandParser, run_command
from bondgraph.exceptions import CodegenError, ModelError
from bondgraph.files import check_output_path
from inversion.ccodegen import CModule, CPrinter, build_shared_library, comment_text
from inversion.codegen import NonFiniteResult
from inversion.naming import NameTable

from .controller import W_K, W_Y, FlatnessController, control_analysis, flatness_law
from ..cylinder.models import stiffness_expression

__all__ = ["ControllerModule", "controller_to_c", "CompiledController", "main"]

#: Fields of the reference struct: the desired trajectory at the sample (the keys of ``d``).
REFERENCE = ("y", "v", "a", "j", "K", "dK")
#: Fields of the output struct, in status order.
OUTPUTS = ("u_P", "u_N", "q_P", "q_N", "K_hat", "v_hat", "a_hat")


@dataclasses.dataclass(frozen=True)
class ControllerModule:
    """The generated controller: a :class:`~inversion.ccodegen.CModule` and its C API.

    Attributes
    ----------
    module : CModule
    prototypes : dict
        ``"init"`` and ``"step"``.
    names : dict
        C identifiers: ``state``, ``reference``, ``output`` (struct tags),
        ``init``, ``step`` (functions), and ``fields``: for each struct a
        dict label -> field identifier.
    filter_order : int
        Length of the filter state array.
    law : str
    """

    module: CModule
    prototypes: dict
    names: dict
    filter_order: int
    law: str

    def write(self, directory):
        """Write ``<prefix>.h`` and ``<prefix>.c`` into *directory*; return both paths."""
        return self.module.write(directory)


def _law_expressions(params):
    """The controller's four expressions (q_P, q_N, K, acceleration) bound to *params*, and their arguments."""
    eqs, _ = control_analysis()
    law = flatness_law()
    values = {sympy.Symbol(k): v for k, v in eqs.graph.parameters.items() if v is not None}
    values.update({sympy.Symbol(k): float(getattr(params, k)) for k in eqs.graph.parameters if hasattr(params, k)})
    states = list(eqs.states)
    accel = eqs.rhs[[s.name for s in states].index("p_M")] / sympy.Symbol("M")
    exprs = [law[sympy.Symbol("q_P")], law[sympy.Symbol("q_N")], stiffness_expression(), accel]
    return [e.xreplace(values) for e in exprs], states


def _literal(value):
    value = float(value)
    if not np.isfinite(value):
        raise CodegenError(f"controller constant {value!r} is not finite")
    return repr(value)


def _array(name, values):
    return f"static const double {name}[{len(values)}] = {{{', '.join(_literal(v) for v in values)}}};"


def _horner(poly):
    """(offset, scale, coefficients from the highest power) of a numpy Polynomial, as voltage_scalar uses them."""
    offset, scale = (float(v) for v in poly.mapparms())
    return offset, scale, [float(c) for c in reversed(poly.coef)]


#: Prefix of the C names and stem of the files by default.
DEFAULT_PREFIX = "pneumatic_controller"


def controller_to_c(controller, *, prefix=DEFAULT_PREFIX):
    """C99 module of a :class:`~pneumatic_case.control.controller.FlatnessController`.

    Parameters
    ----------
    controller : FlatnessController
        Its law (``"paper"`` or ``"improved"``), gains, parameters, velocity
        filter and valve model are compiled in.
    prefix : str
        Prefix of the C names and stem of the files.

    Returns
    -------
    ControllerModule

    Raises
    ------
    CodegenError
        An open-loop (feedforward) controller, an unknown law, a bad prefix.
    """
    if not controller.feedback:
        raise CodegenError("controller_to_c: the open-loop (feedback=False) controller has no C export")
    law = controller.law
    if law not in ("paper", "improved"):
        raise CodegenError(f"controller_to_c: no C export for the law {law!r}")
    if not (isinstance(prefix, str) and prefix.isidentifier() and prefix.isascii() and len(prefix) <= 32):
        raise CodegenError(f"controller_to_c: prefix must be an ASCII identifier of at most 32 characters "
                           f"(got {prefix!r})")
    if getattr(controller, "friction_compensation", False) == "smooth":
        raise CodegenError("controller_to_c: no C export for friction_compensation='smooth' (Coulomb only)")
    p, g, valve, filt = controller.params, controller.gains, controller.valve, controller.velocity
    friction = bool(getattr(controller, "friction_compensation", False))
    table = NameTable(style="c")
    stem = table.name(("api", "prefix"), prefix)
    api = {key: table.name(("api", key), f"{stem}_{key}") for key in ("state", "reference", "output", "init", "step")}
    arg = {key: table.name(("arg", key), key) for key in ("state", "reference", "out", "y", "P_P", "P_N", "y0")}
    fields = {"reference": {k: NameTable(style="c").name(k) for k in REFERENCE}}
    out_fields = NameTable(style="c")
    fields["output"] = {k: out_fields.name(k) for k in OUTPUTS}
    state_fields = NameTable(style="c")
    fields["state"] = {k: state_fields.name(k) for k in ("filter", "integral_y", "integral_K", "saturated")}
    private = {k: table.private(k) for k in ("b", "a", "zi", "phi", "psi_positive", "psi_negative", "horner",
                                               "voltage", "u_max", "M", "Ts", "i", "acc", "z", "excess", "u",
                                               "v", "p_M", "K_hat", "a_hat", "e_y", "e_K", "w_y", "w_K",
                                               "q_P", "q_N", "u_P", "u_N", "coef", "n", "P", "q", "a_model",
                                               "th", "F_hat", "dF_hat", "w_y_ff", "v0", "F_coulomb", "P_measured",
                                               "P_low", "P_high", "psi", "psi_minimum")}
    gain_names = {k: table.private(k) for k in g}

    b = [float(v) for v in filt.b]
    a = [float(v) for v in filt.a]
    zi = [float(v) for v in scipy.signal.lfilter_zi(filt.b, filt.a)]
    order = len(zi)

    # ---------------------------------------------------------------- header
    sf, rf, of = fields["state"], fields["reference"], fields["output"]
    state_decl = [f"struct {api['state']} {{",
                  f"    double {sf['filter']}[{order}]; /* velocity filter (transposed direct form II) */"]
    if law == "improved":
        state_decl += [f"    double {sf['integral_y']}; /* integral of the position error (m s) */",
                       f"    double {sf['integral_K']}; /* integral of the stiffness error (N s/m) */",
                       f"    int {sf['saturated']}; /* previous command saturated a valve: hold the integrals */"]
    state_decl.append("};")
    units = {"y": "m", "v": "m/s", "a": "m/s^2", "j": "m/s^3", "K": "N/m", "dK": "N/(m s)"}
    ref_decl = [f"struct {api['reference']} {{"]
    ref_decl += [f"    double {rf[k]}; /* desired {k} ({units[k]}) */" for k in REFERENCE] + ["};"]
    out_units = {"u_P": "V", "u_N": "V", "q_P": "kg/s", "q_N": "kg/s", "K_hat": "N/m", "v_hat": "m/s",
                 "a_hat": "m/s^2"}
    out_decl = [f"struct {api['output']} {{"]
    out_decl += [f"    double {of[k]}; /* {k} ({out_units[k]}) */" for k in OUTPUTS] + ["};"]
    init_proto = f"void {api['init']}(struct {api['state']} *{arg['state']}, double {arg['y0']})"
    step_proto = (f"int {api['step']}(struct {api['state']} *{arg['state']}, const struct {api['reference']} "
                  f"*{arg['reference']}, double {arg['y']}, double {arg['P_P']}, double {arg['P_N']}, "
                  f"struct {api['output']} *{arg['out']})")
    guard = table.private(f"{stem}_h")
    gains_text = ", ".join(f"{k} = {v!r}" for k, v in g.items())
    header = "\n".join([
        f"/* Flatness-based position and stiffness controller of the electropneumatic cylinder ({law} law).",
        " * Generated by bondgraph-inversion from the case study's symbolic law (C99, no allocation,",
        " * no global state). Call init once at rest at y0, then step every sample with the desired",
        " * trajectory and the sensor readings (m, Pa). step returns 0 when every output is finite,",
        " * else k: output field k (1-based) is the first that is not.",
        f" * Sampling period {p.Ts!r} s; gains {comment_text(gains_text)}.",
        " */",
        f"#ifndef {guard}", f"#define {guard}", "", "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
        *state_decl, "", *ref_decl, "", *out_decl, "",
        init_proto + ";", step_proto + ";", "",
        "#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""])

    # ---------------------------------------------------------------- source
    exprs, states = _law_expressions(p)
    texts = {}
    for sym in states:
        texts[sym] = {"p_M": private["p_M"], "y": arg["y"], "P_P": arg["P_P"], "P_N": arg["P_N"]}[sym.name]
    texts[W_Y], texts[W_K] = private["w_y"], private["w_K"]
    printer = CPrinter(table, texts)
    subs, reduced = sympy.cse(exprs, symbols=sympy.numbered_symbols("x", cls=sympy.Dummy), order="none")
    late = {W_Y, W_K}
    early_lines, late_lines = [], []
    for sym, expr in subs:
        name = table.fresh("x")
        text = f"    const double {name} = {printer.code(expr, 'controller law')};"
        if expr.free_symbols & late:
            late.add(sym)
            late_lines.append(text)
        else:
            early_lines.append(text)
        printer.texts[sym] = name
    q_P, q_N, K, accel = reduced
    if (K.free_symbols | accel.free_symbols) & late:
        raise CodegenError("controller_to_c: the stiffness or the acceleration depends on w_y, w_K")
    phi, psi_pos, psi_neg = (_horner(poly) for poly in (valve.phi_polynomial, valve.psi_positive,
                                                       valve.psi_negative))
    s, r, o = arg["state"], arg["reference"], arg["out"]
    pv = private
    lines = [
        f"/* {comment_text(law)} law: generated by bondgraph-inversion. */",
        "#include <math.h>", f'#include "{stem}.h"', "",
        "/* velocity filter H(s) = w^2 s / (s^2 + 2 zeta w s + w^2), bilinear, and its rest state per unit input */",
        _array(pv["b"], b), _array(pv["a"], a), _array(pv["zi"], zi),
        "/* valve model (16): q = phi(P) + psi(P, sgn u) u; {offset, scale, coefficients from the highest} */",
        _array(pv["phi"], [phi[0], phi[1], *phi[2]]), _array(pv["psi_positive"], [psi_pos[0], psi_pos[1], *psi_pos[2]]),
        _array(pv["psi_negative"], [psi_neg[0], psi_neg[1], *psi_neg[2]]),
        f"static const double {pv['u_max']} = {_literal(valve.u_max)};",
        f"static const double {pv['P_low']} = {_literal(valve.pressure_range[0])};",
        f"static const double {pv['P_high']} = {_literal(valve.pressure_range[1])};",
        f"static const double {pv['psi_minimum']} = {_literal(valve.psi_minimum)};",
        f"static const double {pv['M']} = {_literal(p.M)};",
        *([f"static const double {pv['F_coulomb']} = {_literal(p.F_coulomb)};",
           f"static const double {pv['v0']} = {_literal(p.v_stribeck if p.v_stribeck > 0 else 0.01)};"]
          if friction else []),
        *([f"static const double {pv['Ts']} = {_literal(p.Ts)};"] if law == "improved" else []),
        *[f"static const double {gain_names[k]} = {_literal(v)}; /* {comment_text(k)} */" for k, v in g.items()
          if law == "improved" or k in ("lambda_K", "lambda_y", "lambda_v", "lambda_a")],
        "",
        f"static double {pv['horner']}(const double *{pv['coef']}, int {pv['n']}, double {pv['P']})",
        "{",
        f"    const double {pv['z']} = {pv['coef']}[0] + {pv['coef']}[1]*{pv['P']};",
        f"    double {pv['acc']} = 0.0;",
        f"    int {pv['i']};",
        f"    for ({pv['i']} = 2; {pv['i']} < {pv['n']}; ++{pv['i']}) "
        f"{pv['acc']} = {pv['acc']}*{pv['z']} + {pv['coef']}[{pv['i']}];",
        f"    return {pv['acc']};",
        "}", "",
        "/* the voltage that delivers the flow q at the pressure P: (16) inverted, clipped to +-u_max */",
        "/* guards: the measured pressure clamped to the fitted range, psi at least its fitted lower bound */",
        f"static double {pv['voltage']}(double {pv['q']}, double {pv['P_measured']})",
        "{",
        f"    const double {pv['P']} = {pv['P_measured']} < {pv['P_low']} ? {pv['P_low']} : "
        f"({pv['P_measured']} > {pv['P_high']} ? {pv['P_high']} : {pv['P_measured']});",
        f"    const double {pv['excess']} = {pv['q']} - {pv['horner']}({pv['phi']}, {len(phi[2]) + 2}, {pv['P']});",
        f"    const double {pv['psi']} = {pv['excess']} >= 0 ? "
        f"{pv['horner']}({pv['psi_positive']}, {len(psi_pos[2]) + 2}, {pv['P']}) : "
        f"{pv['horner']}({pv['psi_negative']}, {len(psi_neg[2]) + 2}, {pv['P']});",
        f"    const double {pv['u']} = {pv['excess']} / ({pv['psi']} > {pv['psi_minimum']} ? {pv['psi']} : "
        f"{pv['psi_minimum']});",
        f"    return {pv['u']} < -{pv['u_max']} ? -{pv['u_max']} : ({pv['u']} > {pv['u_max']} ? {pv['u_max']} : "
        f"{pv['u']});",
        "}", "",
        init_proto, "{",
        f"    int {pv['i']};",
        f"    for ({pv['i']} = 0; {pv['i']} < {order}; ++{pv['i']}) "
        f"{s}->{sf['filter']}[{pv['i']}] = {pv['zi']}[{pv['i']}]*{arg['y0']};",
    ]
    if law == "improved":
        lines += [f"    {s}->{sf['integral_y']} = 0.0;", f"    {s}->{sf['integral_K']} = 0.0;",
                  f"    {s}->{sf['saturated']} = 0;"]
    lines += ["}", "", step_proto, "{",
              "    /* velocity: one step of the filtered derivative of the measured position */",
              f"    const double {pv['v']} = {pv['b']}[0]*{arg['y']} + {s}->{sf['filter']}[0];"]
    for i in range(order):
        nxt = f"{s}->{sf['filter']}[{i + 1}]" if i + 1 < order else "0.0"
        lines.append(f"    {s}->{sf['filter']}[{i}] = {pv['b']}[{i + 1}]*{arg['y']} - {pv['a']}[{i + 1}]*{pv['v']} "
                     f"+ {nxt};")
    lines += [f"    const double {pv['p_M']} = {pv['M']}*{pv['v']};",
              "    /* estimates from the measured state: stiffness (5), acceleration of the model */",
              *early_lines,
              f"    const double {pv['K_hat']} = {printer.code(K, 'stiffness')};",
              f"    const double {pv['a_model']} = {printer.code(accel, 'acceleration')};",
              "    /* feedback (23) */",
              f"    const double {pv['e_y']} = {arg['y']} - {r}->{rf['y']};",
              f"    const double {pv['e_K']} = {pv['K_hat']} - {r}->{rf['K']};",
              f"    double {pv['w_K']} = {r}->{rf['dK']} - {gain_names['lambda_K']}*{pv['e_K']};"]
    if friction:
        lines += ["    /* friction feedforward: the nominal Coulomb level along the desired velocity, smoothed over",
                  "       the Stribeck velocity, is taken off the acceleration and its rate added to the jerk */",
                  f"    const double {pv['th']} = tanh({r}->{rf['v']} / {pv['v0']});",
                  f"    const double {pv['F_hat']} = {pv['F_coulomb']}*{pv['th']};",
                  f"    const double {pv['dF_hat']} = {pv['F_coulomb']}*(1.0 - {pv['th']}*{pv['th']})/{pv['v0']}"
                  f"*{r}->{rf['a']};",
                  f"    const double {pv['a_hat']} = {pv['a_model']} - {pv['F_hat']}/{pv['M']};",
                  f"    const double {pv['w_y_ff']} = {r}->{rf['j']} + {pv['dF_hat']}/{pv['M']};"]
    else:
        lines += [f"    const double {pv['a_hat']} = {pv['a_model']};",
                  f"    const double {pv['w_y_ff']} = {r}->{rf['j']};"]
    lines += [f"    double {pv['w_y']} = {pv['w_y_ff']} - {gain_names['lambda_y']}*{pv['e_y']} - "
              f"{gain_names['lambda_v']}*({pv['v']} - {r}->{rf['v']}) - "
              f"{gain_names['lambda_a']}*({pv['a_hat']} - {r}->{rf['a']});"]
    if law == "improved":
        lines += ["    /* integral action, held while the previous command saturated a valve (anti-windup) */",
                  f"    if (!{s}->{sf['saturated']}) {{",
                  f"        {s}->{sf['integral_y']} += {pv['Ts']}*{pv['e_y']};",
                  f"        {s}->{sf['integral_K']} += {pv['Ts']}*{pv['e_K']};", "    }",
                  f"    {pv['w_y']} -= {gain_names['lambda_i']}*{s}->{sf['integral_y']};",
                  f"    {pv['w_K']} -= {gain_names['lambda_Ki']}*{s}->{sf['integral_K']};"]
    lines += ["    /* linearising law (19)-(22): the mass flows that give d3y/dt3 = w_y, dK/dt = w_K */",
              *late_lines,
              f"    const double {pv['q_P']} = {printer.code(q_P, 'law q_P')};",
              f"    const double {pv['q_N']} = {printer.code(q_N, 'law q_N')};",
              "    /* valve voltages */",
              f"    const double {pv['u_P']} = {pv['voltage']}({pv['q_P']}, {arg['P_P']});",
              f"    const double {pv['u_N']} = {pv['voltage']}({pv['q_N']}, {arg['P_N']});"]
    if law == "improved":
        lines.append(f"    {s}->{sf['saturated']} = fabs({pv['u_P']}) >= {pv['u_max']} || "
                     f"fabs({pv['u_N']}) >= {pv['u_max']};")
    values = {"u_P": pv["u_P"], "u_N": pv["u_N"], "q_P": pv["q_P"], "q_N": pv["q_N"], "K_hat": pv["K_hat"],
              "v_hat": pv["v"], "a_hat": pv["a_hat"]}
    lines += [f"    {o}->{of[k]} = {values[k]};" for k in OUTPUTS]
    lines += [f"    if (!isfinite({o}->{of[k]})) return {i};" for i, k in enumerate(OUTPUTS, start=1)]
    lines += ["    return 0;", "}", ""]
    module = CModule(stem, header, "\n".join(lines), {}, ())
    return ControllerModule(module, {"init": init_proto + ";", "step": step_proto + ";"},
                            dict(api, fields=fields), order, law)


class CompiledController:
    """The flatness controller compiled from C, with the call signature of :class:`FlatnessController`.

    Parameters
    ----------
    scenario, params, law, gains, valve_model, derivative_cutoff, friction_compensation
        As for :class:`~pneumatic_case.control.controller.FlatnessController`
        (which is built first: its gains, filter and valve model are the
        ones compiled in; it is kept as ``python_controller``).
    directory : path, optional
        Where the C files and the library go: a directory only its owner
        can write to (default: a private temporary directory, removed with
        the object).
    compiler : str, optional
        Default ``cc``.

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> ctrl = CompiledController(figure7(), law="paper")
    >>> ctrl.reset(-0.15)
    >>> d = {"y": -0.15, "v": 0.0, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    >>> u_P, u_N, info = ctrl(d, -0.15, 2.43e5, 2.66e5)
    >>> sorted(info)
    ['K_hat', 'a_hat', 'q_N', 'q_P', 'v_hat']
    """

    def __init__(self, scenario, params=None, *, law="paper", gains=None, valve_model=None, derivative_cutoff=60.0,
                 friction_compensation=None, directory=None, compiler=None):
        self.python_controller = FlatnessController(scenario, params, law=law, gains=gains, valve_model=valve_model,
                                                    derivative_cutoff=derivative_cutoff,
                                                    friction_compensation=friction_compensation)
        self.scenario = scenario
        self.params = self.python_controller.params
        self.law = law
        self.gains = dict(self.python_controller.gains)
        self.exported = controller_to_c(self.python_controller)
        self._temporary = None
        if directory is None:
            self._temporary = tempfile.TemporaryDirectory(prefix="bgi-controller-")
            directory = self._temporary.name
        self.compiled = build_shared_library(self.exported.module, directory, compiler=compiler)
        fields = self.exported.names["fields"]
        state_fields = [(fields["state"]["filter"], ctypes.c_double * self.exported.filter_order)]
        if law == "improved":
            state_fields += [(fields["state"]["integral_y"], ctypes.c_double),
                             (fields["state"]["integral_K"], ctypes.c_double),
                             (fields["state"]["saturated"], ctypes.c_int)]
        self._State = type("ControllerState", (ctypes.Structure,), {"_fields_": state_fields})
        self._Reference = type("ControllerReference", (ctypes.Structure,),
                               {"_fields_": [(fields["reference"][k], ctypes.c_double) for k in REFERENCE]})
        self._Output = type("ControllerOutput", (ctypes.Structure,),
                            {"_fields_": [(fields["output"][k], ctypes.c_double) for k in OUTPUTS]})
        lib = self.compiled.library
        self._init = getattr(lib, self.exported.names["init"])
        self._init.argtypes = [ctypes.POINTER(self._State), ctypes.c_double]
        self._init.restype = None
        self._step = getattr(lib, self.exported.names["step"])
        self._step.argtypes = [ctypes.POINTER(self._State), ctypes.POINTER(self._Reference), ctypes.c_double,
                               ctypes.c_double, ctypes.c_double, ctypes.POINTER(self._Output)]
        self._step.restype = ctypes.c_int
        self._state = self._State()
        self._reference = self._Reference()
        self._output = self._Output()
        self._ref_names = [fields["reference"][k] for k in REFERENCE]
        self._out_names = [fields["output"][k] for k in OUTPUTS]
        self._started = False

    def reset(self, y0):
        """Start the velocity filter at rest at *y0* and empty the integrators (``<prefix>_init``)."""
        self._init(ctypes.byref(self._state), float(y0))
        self._started = True

    def __call__(self, d, y, P_P, P_N):
        """Voltages ``(u_P, u_N)`` and the estimates used, like :meth:`FlatnessController.__call__`.

        Raises
        ------
        ModelError
            Before :meth:`reset`.
        NonFiniteResult
            When the C step reports a non-finite output.
        """
        if not self._started:
            raise ModelError("CompiledController: call reset(y0) before the first sample")
        ref = self._reference
        for key, name in zip(REFERENCE, self._ref_names):
            setattr(ref, name, d[key])
        status = self._step(ctypes.byref(self._state), ctypes.byref(ref), y, P_P, P_N, ctypes.byref(self._output))
        out = [getattr(self._output, name) for name in self._out_names]
        if status:
            raise NonFiniteResult(f"compiled controller: output {OUTPUTS[status - 1]!r} is not finite "
                                  f"(y = {y!r}, P_P = {P_P!r}, P_N = {P_N!r})")
        return out[0], out[1], dict(zip(OUTPUTS[2:], out[2:]))


def compare(scenario, *, law="paper", duration=0.5, directory=None, plant_params=None):
    """Closed-loop runs with the compiled and the Python controllers.

    Returns
    -------
    dict
        ``python`` and ``compiled`` (the metrics of each run), ``max_voltage_difference_V``,
        ``max_position_difference_m``, ``runs`` (both runs).
    """
    from ..bench.simulation import metrics, simulate

    compiled = CompiledController(scenario, law=law, directory=directory)
    common = {"duration": duration, "plant_params": plant_params}
    run_c = simulate(scenario, controller=compiled, **common)
    run_py = simulate(scenario, controller=law, **common)
    du = max(float(np.max(np.abs(run_c[k] - run_py[k]))) for k in ("u_P", "u_N"))
    dy = float(np.max(np.abs(run_c["y"] - run_py["y"])))
    # the maximum errors leave out the convergence from the initial state, when the run is long enough
    window = {} if duration is None or duration > 0.6 else {"transient": 0.0}
    return {"python": metrics(run_py, **window), "compiled": metrics(run_c, **window), "max_voltage_difference_V": du,
            "max_position_difference_m": dy, "runs": (run_py, run_c), "controller": compiled}


def _run(args, out):
    from ..bench.scenarios import figure7, figure8

    scenario = {"fig7": figure7, "fig8": figure8}[args.scenario]()
    from ..bench.simulation import check_duration

    check_duration(args.duration, what="--duration")  # finite, > 0, a run that fits in memory
    # before the runs: the directory and both files it receives (no link followed, nothing special replaced)
    check_output_path(args.out, directory=True, files=[f"{DEFAULT_PREFIX}.h", f"{DEFAULT_PREFIX}.c"],
                      what="--out")
    os.makedirs(args.out, exist_ok=True)
    result = compare(scenario, law=args.law, duration=args.duration)  # built in a private temporary directory
    header, source = result["controller"].exported.write(args.out)
    out.write(f"wrote {header} and {source} ({args.law} law)\n")
    out.write(f"closed loop, {args.scenario}, {args.duration:g} s: compiled vs Python controller\n")
    out.write("| metric | Python | compiled C |\n|---|---|---|\n")
    for key, value in result["python"].items():
        out.write(f"| {key} | {value} | {result['compiled'][key]} |\n")
    out.write(f"max |u_C - u_Python| = {result['max_voltage_difference_V']:.3g} V, "
              f"max |y_C - y_Python| = {result['max_position_difference_m']:.3g} m\n")
    return 0 if result["max_voltage_difference_V"] <= 1e-9 else 1


def build_parser():
    """The ``python -m pneumatic_case.control.c_controller`` command line."""
    parser = CommandParser(prog="python -m pneumatic_case.control.c_controller",
                           description="Write the case study's flatness controller as C99 and run the closed "
                                       "loop with the compiled controller beside the Python one.",
                           epilog="Exit status: 0 when the recorded voltages agree to 1e-9 V, 1 when they do "
                                  "not, 2 on an error (one line on standard error).")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory receiving the .h and .c files")
    parser.add_argument("--law", choices=("paper", "improved"), default="paper",
                        help="the paper's law (23) (default) or the improved law (integral action, friction "
                             "feedforward)")
    parser.add_argument("--scenario", choices=("fig7", "fig8"), default="fig7",
                        help="the scenario of the paper's figure 7 (default) or 8")
    parser.add_argument("--duration", type=float, default=1.0, metavar="S", help="simulated seconds (default 1)")
    return parser


def main(argv=None):
    """Run the command; 0 when the compiled controller matches the Python one (1e-9 V), 1 if not, 2 on error."""
    return run_command(build_parser(), argv, lambda args: _run(args, sys.stdout))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
