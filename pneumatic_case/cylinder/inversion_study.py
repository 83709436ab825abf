"""The case study's inversion, done by the toolkit.

Examples
--------
>>> inv = inverse_model()
>>> inv.orders
{'y': 3, 'K': 1}
"""

import functools

import inversion

from .models import control_model, stiffness_expression, thermal_model

__all__ = ["inverse_model", "structural_reports"]


@functools.lru_cache(maxsize=4)
def inverse_model(servo="flow", friction=None):
    """Inverse of the control model for outputs (y, K), as the paper does it.

    The bicausal graph imposes ``y`` (SeSf on the load) and ``P_N`` (SeSf on
    chamber N's mass port), the servo sources become DeDf; ``P_N`` is then
    exchanged for the stiffness ``K`` (5).

    Parameters
    ----------
    servo : {"flow", "polynomial"}
        ``"polynomial"`` also inverts the static servovalve model (16) for
        the voltages ``u_P``, ``u_N``.
    friction : {None, "smooth"}, optional
        ``"smooth"`` inverts the control model with its smooth dry friction
        (``control_model(friction="smooth")``): the pressures (7) and flows
        (14)-(15) then carry ``F_f(v)`` and ``dF_f/dt``, and the inverse has
        the extra parameters ``F_c, F_s, v_s, v_st``.

    Returns
    -------
    inversion.InverseModel

    Examples
    --------
    >>> inverse_model(friction="smooth").orders
    {'y': 3, 'K': 1}
    """
    bg = control_model(servo=servo, friction=friction)
    inputs = ["q_P", "q_N"] if servo == "flow" else ["u_P", "u_N"]
    inv = inversion.invert(bg, inputs, ["y", "pressure_N"])
    return inv.with_output("pressure_N", stiffness_expression(), "K")


def structural_reports():
    """Structural reports for inputs (q_P, q_N) and outputs (y, K) on both models.

    Returns
    -------
    dict name -> inversion.StructuralReport
        ``"control"`` and ``"thermal"``.
    """
    K = stiffness_expression()
    control = inversion.analyze(control_model(), inputs=["q_P", "q_N"], outputs=["y", "K"],
                                expression_outputs={"K": K})
    thermal_bg = thermal_model(enthalpy="supply")
    # in the thermal model the pressures are functions of the internal energies
    import sympy

    U_P, U_N, y = sympy.symbols("U_P U_N y")
    r, c_v, V_Pd, V_Nd, S_P, S_N, l, k = sympy.symbols("r c_v V_Pd V_Nd S_P S_N l k")
    V_P = V_Pd + S_P * (l / 2 + y)
    V_N = V_Nd + S_N * (l / 2 - y)
    K_th = K.xreplace({sympy.Symbol("P_P"): r * U_P / (c_v * V_P), sympy.Symbol("P_N"): r * U_N / (c_v * V_N)})
    thermal_bg.add_parameter("k", 1.2)
    thermal = inversion.analyze(thermal_bg, inputs=["q_P", "q_N"], outputs=["y", "K"],
                                expression_outputs={"K": K_th})
    return {"control": control, "thermal": thermal}
