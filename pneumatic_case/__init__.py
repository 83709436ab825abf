"""The electropneumatic case study: a cylinder driven by two three-way servovalves.

Position ``y`` and pneumatic stiffness ``K`` are controlled independently,
after Bideaux, Smaoui, Brun and Thomasset (Bath PTMC 2003): the cylinder is
built as bond graphs with :mod:`bondgraph`, inverted with :mod:`inversion`
(equations 7, 14, 15 of the paper), controlled by the flatness-based law and
simulated against a thermal plant.  ``python -m pneumatic_case`` runs it all.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import sympy

__all__ = ["inverse_mass_flows"]


def inverse_mass_flows(*, friction: bool = False) -> dict[str, sympy.Expr]:
    """The servo mass flows ``{"q_P": ..., "q_N": ...}`` derived by the toolkit.

    The control model is inverted through its bicausal bond graph with the
    position ``y`` and the pressure ``P_N`` imposed, then ``P_N`` is replaced
    by the stiffness ``K``: the results are (14) and (15) of the paper (with
    the sign of (15) corrected), in ``y(t)``, ``K(t)`` and the parameters
    ``S_P, S_N, V_Pd, V_Nd, l, k, r, T_S, M, b, F_ext``.  Dry friction is
    omitted by default; ``friction=True`` inverts the control model with its
    smooth Coulomb/Stribeck friction (``control_model(friction="smooth")``):
    ``F`` then holds ``F_f(y')`` and ``M j + b a`` becomes
    ``M j + b a + dF_f/dt``, with the parameters ``F_c, F_s, v_s, v_st``.

    Examples
    --------
    >>> flows = inverse_mass_flows()
    >>> sorted(flows)
    ['q_N', 'q_P']
    >>> import sympy
    >>> inverse_mass_flows(friction=True)["q_P"].has(sympy.Symbol("F_s"))
    True
    """
    from .cylinder.inversion_study import inverse_model

    inv = inverse_model(friction="smooth" if friction else None)
    return {"q_P": inv.inputs["q_P"], "q_N": inv.inputs["q_N"]}
