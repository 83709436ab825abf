"""The case study's whole sampled controller as one symbolic description.

:func:`controller_law` writes one sampling step of the flatness controller
(:class:`~pneumatic_case.control.controller.FlatnessController`,
``feedback=True``) as an :class:`inversion.sampled_law.SampledLaw`, from which
both the Python controller (:func:`inversion.sampled_law.sampled_law_to_python`)
and the C controller (:func:`inversion.sampled_law.sampled_law_to_c`) are
generated:

1. the velocity estimate: one step of the filtered derivative of the
   measured position (transposed direct form II, the coefficients of the
   controller's :class:`~pneumatic_case.bench.sensors.DerivativeFilter` as
   parameters, its state as states, at rest at ``y0`` after ``reset``);
2. the estimates from the measured state: the stiffness (5) and the model's
   acceleration (the control model's state equations);
3. the friction feedforward along the desired motion: none, the Coulomb
   level ``F_c tanh(v_d / v_st)`` or the smooth Coulomb/Stribeck law of the
   control model (``F_f(v_d)`` and ``F_f'(v_d) a_d``);
4. the feedback (23), and for the improved law the integrators of the
   position and stiffness errors, frozen at a sample whose previous command
   saturated a valve (conditional integration: the ``saturated`` state);
5. the linearising law (19)-(22) in the flows, the servovalve model (16)
   inverted (``route="flows"``: the measured pressure clamped to the fitted
   range, ``psi`` of the flow's sign, floored at its fitted lower bound), or
   the law derived in the voltages (``route="voltages"``: ``phi``, ``psi`` at
   the clamped pressure, the branch of ``psi`` consistent with the sign of
   each voltage);
6. the voltages clipped to ``+-u_max``.

Inputs: the struct ``reference`` (desired ``y, v, a, j, K, dK``) and the
readings ``y, P_P, P_N``; ``reset`` takes ``y0``.  Outputs :data:`OUTPUTS`.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7
>>> from pneumatic_case.control.controller import FlatnessController
>>> law = controller_law(FlatnessController(figure7(), law="improved"))
>>> [label for label, _, _ in law.states]
['filter_0', 'filter_1', 'integral_y', 'integral_K', 'saturated']
>>> [label for label, _ in law.outputs]
['u_P', 'u_N', 'q_P', 'q_N', 'K_hat', 'v_hat', 'a_hat']
"""

import scipy.signal
import sympy

from bondgraph.exceptions import CodegenError
from inversion.sampled_law import InputStruct, SampledLaw

__all__ = ["REFERENCE", "OUTPUTS", "controller_law"]

#: Fields of the reference struct: the desired trajectory at the sample (the keys of ``d``).
REFERENCE = ("y", "v", "a", "j", "K", "dK")
#: The step's outputs, in order (the C status order).
OUTPUTS = ("u_P", "u_N", "q_P", "q_N", "K_hat", "v_hat", "a_hat")


class _Step:
    """Collects parameters and assignments in order (one symbol per name)."""

    def __init__(self):
        self.parameters = {}
        self.assignments = []

    def parameter(self, name, value):
        sym = sympy.Symbol(name)
        self.parameters[sym] = float(value)
        return sym

    def let(self, name, expr):
        """Assign *expr* to a new symbol of that name (or to the symbol *name* itself)."""
        sym = name if isinstance(name, sympy.Symbol) else sympy.Symbol(name)
        self.assignments.append((sym, expr))
        return sym


def _clamp(x, low, high):
    """``low if x < low else (high if x > high else x)``, as the Python controller writes it."""
    return sympy.Piecewise((low, x < low), (high, x > high), (x, True))


def _polynomial(step, name, poly, x):
    """Horner's rule on a numpy Polynomial at *x* (its mapped domain), coefficients as parameters."""
    offset, scale = (float(v) for v in poly.mapparms())
    z = step.let(f"{name}_z", step.parameter(f"{name}_offset", offset) + step.parameter(f"{name}_scale", scale) * x)
    coefficients = [float(c) for c in reversed(poly.coef)]
    acc = step.parameter(f"{name}_c{len(coefficients) - 1}", coefficients[0])
    for k, c in enumerate(coefficients[1:], start=2):
        acc = acc * z + step.parameter(f"{name}_c{len(coefficients) - k}", c)
    return step.let(name, acc)


def _bound_law(params):
    """The law (19)-(22), the stiffness (5) and the model's acceleration bound to *params*."""
    from ..cylinder.models import stiffness_expression
    from .controller import control_analysis, flatness_law

    eqs, _ = control_analysis()
    law = flatness_law()
    values = {sympy.Symbol(k): v for k, v in eqs.graph.parameters.items() if v is not None}
    values.update({sympy.Symbol(k): float(getattr(params, k)) for k in ("S_P", "S_N", "V_Pd", "V_Nd", "l", "k", "r",
                                                                       "T_S", "M", "b")})
    values[sympy.Symbol("F_ext")] = float(params.F_ext)
    accel = eqs.rhs[[s.name for s in eqs.states].index("p_M")] / sympy.Symbol("M")
    exprs = [law[sympy.Symbol("q_P")], law[sympy.Symbol("q_N")], stiffness_expression(), accel]
    return [e.xreplace(values) for e in exprs], values, list(eqs.states)


def controller_law(controller):
    """The sampled step of a :class:`~pneumatic_case.control.controller.FlatnessController` as a SampledLaw.

    Parameters
    ----------
    controller : FlatnessController
        With ``feedback=True``: its law, route, gains, parameters, velocity
        filter, valve model and friction compensation are bound in.

    Returns
    -------
    inversion.sampled_law.SampledLaw

    Raises
    ------
    CodegenError
        An open-loop (``feedback=False``) controller.
    """
    from .controller import W_K, W_Y, _smooth_friction_expressions, voltage_analysis, voltage_law

    if not controller.feedback:
        raise CodegenError("the open-loop (feedback=False) controller is the generated inverse, not a sampled law")
    p, g, valve, filt = controller.params, controller.gains, controller.valve, controller.velocity
    step = _Step()
    (q_P_law, q_N_law, K_law, accel_law), values, states = _bound_law(p)
    names = [s.name for s in states]
    if names != ["p_M", "y", "P_P", "P_N"] and sorted(names) != ["P_N", "P_P", "p_M", "y"]:
        raise CodegenError(f"the control model's states are {names}, not p_M, y, P_P, P_N")
    by_name = {s.name: s for s in states}
    y, P_P, P_N = by_name["y"], by_name["P_P"], by_name["P_N"]
    ref = {k: sympy.Symbol(f"{k}_d") for k in REFERENCE}
    y0 = sympy.Symbol("y0")

    # 1. the velocity filter, one step of the transposed direct form II
    b = [step.parameter(f"filter_b{i}", v) for i, v in enumerate(filt.b)]
    a = [step.parameter(f"filter_a{i}", v) for i, v in enumerate(filt.a)]
    rest = [step.parameter(f"filter_rest{i}", v) for i, v in enumerate(scipy.signal.lfilter_zi(filt.b, filt.a))]
    z = [sympy.Symbol(f"filter_{i}") for i in range(len(rest))]
    state_list = [(f"filter_{i}", zi, rest[i] * y0) for i, zi in enumerate(z)]
    v = step.let("v_hat", b[0] * y + z[0])
    updates = {zi: b[i + 1] * y - a[i + 1] * v + (z[i + 1] if i + 1 < len(z) else 0) for i, zi in enumerate(z)}

    # 2. estimates from the measured state
    M = step.parameter("M", p.M)
    step.let(by_name["p_M"], M * v)
    K_hat = step.let("K_hat", K_law)
    a_model = step.let("a_model", accel_law)

    # 3. friction feedforward along the desired motion
    mode = controller.friction_compensation
    if mode == "smooth":
        F, dF = _smooth_friction_expressions(p, controller.friction_smoothing, ref["v"], ref["a"])
        F_hat, dF_hat = step.let("F_hat", F), step.let("dF_hat", dF)
    elif mode:
        F_c = step.parameter("F_coulomb", p.F_coulomb)
        v0 = step.parameter("v_stribeck", p.v_stribeck if p.v_stribeck > 0 else 0.01)
        th = step.let("friction_tanh", sympy.tanh(ref["v"] / v0))
        F_hat = step.let("F_hat", F_c * th)
        dF_hat = step.let("dF_hat", F_c * (1 - th * th) / v0 * ref["a"])
    if mode:
        a_hat = step.let("a_hat", a_model - F_hat / M)
        jerk = step.let("w_y_feedforward", ref["j"] + dF_hat / M)
    else:
        a_hat, jerk = a_model, ref["j"]

    # 4. feedback (23), integral action with conditional integration
    gain = {k: step.parameter(k, v) for k, v in g.items()}
    e_y = step.let("e_y", y - ref["y"])
    e_K = step.let("e_K", K_hat - ref["K"])
    w_K = ref["dK"] - gain["lambda_K"] * e_K
    w_y = (jerk - gain["lambda_y"] * e_y - gain["lambda_v"] * (v - ref["v"])
           - gain["lambda_a"] * (a_hat - ref["a"]))
    if controller.law == "improved":
        Ts = step.parameter("Ts", p.Ts)
        integral_y, integral_K, saturated = sympy.symbols("integral_y integral_K saturated")
        state_list += [("integral_y", integral_y, 0), ("integral_K", integral_K, 0), ("saturated", saturated, 0)]
        free = sympy.Eq(saturated, 0)
        new_y = step.let("integral_y_next", sympy.Piecewise((integral_y + Ts * e_y, free), (integral_y, True)))
        new_K = step.let("integral_K_next", sympy.Piecewise((integral_K + Ts * e_K, free), (integral_K, True)))
        updates |= {integral_y: new_y, integral_K: new_K}
        w_y = step.let("w_y_feedback", w_y) - gain["lambda_i"] * new_y
        w_K = step.let("w_K_feedback", w_K) - gain["lambda_Ki"] * new_K
    w_y, w_K = step.let(W_Y, w_y), step.let(W_K, w_K)

    # 5. the law in the flows, then the valves
    q_P = step.let("q_P", q_P_law)
    q_N = step.let("q_N", q_N_law)
    u_max = step.parameter("u_max", valve.u_max)
    P_low = step.parameter("P_low", valve.pressure_range[0])
    P_high = step.parameter("P_high", valve.pressure_range[1])
    psi_min = step.parameter("psi_minimum", valve.psi_minimum)

    def floored(psi):
        return sympy.Piecewise((psi, psi > psi_min), (psi_min, True))

    raw = {}
    if controller.route == "flows":
        for side, q, P in (("P", q_P, P_P), ("N", q_N, P_N)):
            Pc = step.let(f"P_{side}_clamped", _clamp(P, P_low, P_high))
            excess = step.let(f"excess_{side}", q - _polynomial(step, f"phi_{side}", valve.phi_polynomial, Pc))
            pos = _polynomial(step, f"psi_positive_{side}", valve.psi_positive, Pc)
            neg = _polynomial(step, f"psi_negative_{side}", valve.psi_negative, Pc)
            psi = step.let(f"psi_{side}", sympy.Piecewise((pos, excess >= 0), (neg, True)))
            divisor = step.let(f"psi_{side}_floored", floored(psi))
            raw[side] = step.let(f"u_{side}_unclipped", excess / divisor)
    else:
        veqs, _ = voltage_analysis()
        if [s.name for s in veqs.states] != names:
            raise CodegenError("the voltage model's states differ from the flow model's")
        vvals = dict(values)
        vvals[sympy.Symbol("P_S")] = float(p.P_S)
        vlaw = voltage_law()
        exprs = [vlaw[sympy.Symbol("u_P")].xreplace(vvals), vlaw[sympy.Symbol("u_N")].xreplace(vvals)]
        calls = {f.func.__name__: f for e in exprs for f in e.atoms(sympy.core.function.AppliedUndef)}
        valve_values = {}
        for side, P in (("P", P_P), ("N", P_N)):
            Pc = step.let(f"P_{side}_clamped", _clamp(P, P_low, P_high))
            valve_values[side] = {
                "phi": _polynomial(step, f"phi_{side}", valve.phi_polynomial, Pc),
                "pos": step.let(f"psi_positive_{side}_floored",
                                floored(_polynomial(step, f"psi_positive_{side}", valve.psi_positive, Pc))),
                "neg": step.let(f"psi_negative_{side}_floored",
                                floored(_polynomial(step, f"psi_negative_{side}", valve.psi_negative, Pc)))}
        unknown = sorted(set(calls) - {"phi_P", "phi_N", "psi_P", "psi_N"})
        if unknown:
            raise CodegenError(f"the voltage law calls {', '.join(unknown)}: not a function of the valve model")

        def voltages(branch_P, branch_N, tag):
            rep = {}
            for side, branch in (("P", branch_P), ("N", branch_N)):
                if f"phi_{side}" in calls:
                    rep[calls[f"phi_{side}"]] = valve_values[side]["phi"]
                if f"psi_{side}" in calls:
                    rep[calls[f"psi_{side}"]] = valve_values[side][branch]
            return [step.let(f"u_{side}_{tag}", e.xreplace(rep)) for side, e in zip("PN", exprs)]

        # the positive branches first; a valve whose voltage is negative takes its negative branch
        uP0, uN0 = voltages("pos", "pos", "positive_branches")
        negative_P, negative_N = uP0 < 0, uN0 < 0
        both_P, both_N = voltages("neg", "neg", "negative_branches")
        only_P, _ = voltages("neg", "pos", "negative_P_branch")
        _, only_N = voltages("pos", "neg", "negative_N_branch")
        raw["P"] = step.let("u_P_unclipped", sympy.Piecewise((both_P, negative_P & negative_N), (only_P, negative_P),
                                                             (uP0, True)))
        raw["N"] = step.let("u_N_unclipped", sympy.Piecewise((both_N, negative_P & negative_N), (only_N, negative_N),
                                                             (uN0, True)))

    # 6. clipping to what the DAC can output
    u_P = step.let("u_P", _clamp(raw["P"], -u_max, u_max))
    u_N = step.let("u_N", _clamp(raw["N"], -u_max, u_max))
    if controller.law == "improved":
        updates[saturated] = sympy.Piecewise((1, (abs(u_P) >= u_max) | (abs(u_N) >= u_max)), (0, True))
    outputs = [("u_P", u_P), ("u_N", u_N), ("q_P", q_P), ("q_N", q_N), ("K_hat", K_hat), ("v_hat", v),
               ("a_hat", a_hat)]
    reference = InputStruct("reference", [(k, ref[k]) for k in REFERENCE])
    return SampledLaw(f"flatness controller of the electropneumatic cylinder ({controller.law} law, "
                      f"{controller.route} route)", inputs=[reference, y, P_P, P_N], parameters=step.parameters,
                      states=state_list, assignments=step.assignments, updates=updates, outputs=outputs,
                      init_inputs=[y0])
