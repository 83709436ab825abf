"""Laws inverted for a signal or a variable never lose a branch (issue 20, section 3).

A law with the unknown under a square root (an orifice ``f = sqrt(u)*a*sqrt(e)``)
is solved by squaring, which is right only on one branch.  The solution
carries the condition where it holds (``InverseModel.conditions``, the
report, the JSON), or is refused.  The check is independent of the solver:
the *original* law is evaluated numerically at the returned solution, at
random points, and the condition must be true exactly where the law holds.
"""

import json

import numpy as np
import pytest
import sympy

import inversion
from bondgraph import MR, BondGraph, C, Df, OneJunction, R, Sf, ZeroJunction, load
from bondgraph.exceptions import BondGraphError, LawInversionError
from bondgraph.relations import solve_one, solve_with_condition
from inversion.inverse import condition_text

e, f, a, u, k = sympy.symbols("e f a u k")

#: (law residual, unknown): each solved by removing a root
BRANCH_LAWS = [
    (f - sympy.sqrt(u) * a * sympy.sqrt(e), u),
    (f - k * sympy.sqrt(u * e), u),
    (f - a * u ** sympy.Rational(3, 2) * e, u),
    (f - a * sympy.sqrt(e), e),
    (f - a * (u + e) ** sympy.Rational(1, 4), u),
    (e - k * sympy.sqrt(f) - a * f**0, f),
]


def law_holds(residual, unknown, solution, point):
    """The original law, evaluated numerically at the solution: a real value, |residual| small."""
    value = complex(solution.xreplace(point).evalf(30))
    if abs(value.imag) > 1e-12 * (1 + abs(value.real)):
        return False  # a signal or a port variable is a real number
    at = {**{s: sympy.Float(v, 30) for s, v in point.items()}, unknown: sympy.Float(value.real, 30)}
    value = complex(residual.xreplace(at).evalf(30))
    scale = 1.0 + sum(abs(complex(term.xreplace(at).evalf(30))) for term in sympy.Add.make_args(residual))
    return abs(value) <= 1e-12 * scale


def condition_holds(condition, point):
    return bool(condition.xreplace(point))


@pytest.mark.parametrize("residual, unknown", BRANCH_LAWS, ids=[str(r) for r, _ in BRANCH_LAWS])
def test_the_condition_is_true_exactly_where_the_solution_satisfies_the_law(residual, unknown):
    solution, condition = solve_with_condition(residual, unknown, "test law")
    assert condition is not None
    rng = np.random.default_rng(abs(hash(str(residual))) % 2**32)
    held = failed = 0
    for _ in range(60):
        # e > 0 (the law's own roots of e are real); f, a and k of either sign
        point = {s: sympy.Float(rng.uniform(0.2, 3.0) * (1 if s == e else rng.choice([-1, 1])))
                 for s in residual.free_symbols - {unknown}}
        holds = law_holds(residual, unknown, solution, point)
        assert condition_holds(condition, point) == holds, (point, solution, condition)
        held += holds
        failed += not holds
    assert held >= 5 and failed >= 5  # both branches were visited


def test_a_law_the_solver_cannot_place_on_a_branch_is_refused_not_solved():
    with pytest.raises(LawInversionError, match="satisfies the law only where"):
        solve_one(f - sympy.sqrt(u), u, "element 'V'")
    with pytest.raises(LawInversionError, match=r"inside sqrt\(u\), sqrt\(u \+ 1\)|2 solutions|cannot"):
        solve_with_condition(f - sympy.sqrt(u) - sympy.sqrt(u + 1), u, "element 'V2'")
    with pytest.raises(LawInversionError, match="cannot solve the law for u|Abs"):
        solve_with_condition(f - a * sympy.Abs(u) * e, u, "element 'V3'")
    with pytest.raises(LawInversionError, match="2 solutions"):
        solve_with_condition(f - a * u**2 * e, u, "element 'V4'")


def test_laws_without_a_branch_carry_no_condition():
    for residual, unknown in [(e - k * f, f), (f - u * e, u), (f - a * sympy.exp(u), u), (f - sympy.atan(u), u)]:
        solution, condition = solve_with_condition(residual, unknown, "test law")
        assert condition is None
        assert law_holds(residual, unknown, solution, {e: 0.7, f: 0.3, a: 1.3, k: 2.0})


# ------------------------------------------------------------------ through the inverse, report and JSON


def orifice_tanks():
    """examples/tanks_valve.toml with the orifice law f = sqrt(u)*a*sqrt(e)."""
    bg = load("examples/tanks_valve.toml")
    bg.replace("valve", MR("valve", law="f = sqrt(u)*a*sqrt(e)", inputs=["u"]))
    return bg


def test_the_inverse_to_an_orifice_opening_carries_its_branch():
    bg = orifice_tanks()
    inv = inversion.invert(bg, ["u"], ["h2"])
    assert "u" in inv.conditions
    params = {sympy.Symbol(n): v for n, v in bg.parameters.items()}
    A1, A2, R2, a_ = (params[sympy.Symbol(n)] for n in ("A1", "A2", "R2", "a"))
    h2f = inv.output_functions["h2"]
    t = sympy.Symbol("t")
    rng = np.random.default_rng(3)
    held = failed = 0
    for _ in range(40):
        h2, dh2 = rng.uniform(0.1, 1.0), rng.uniform(-1.0, 1.0)
        q1 = A1 * (h2 + rng.uniform(0.1, 2.0))  # a head across the valve: sqrt(e) real
        sub = {sympy.Derivative(h2f, t): dh2}
        values = {h2f: h2, sympy.Symbol("q_tank1"): q1, **params}
        u_value = float(inv.inputs["u"].xreplace(sub).xreplace(values))
        cond = bool(inv.conditions["u"].xreplace(sub).xreplace(values))
        # independent route: the valve's own law at that opening, against the flow tank 2 needs
        head = q1 / A1 - h2
        needed = A2 * dh2 + h2 / R2
        delivered = np.sqrt(u_value) * a_ * np.sqrt(head)
        satisfied = abs(delivered - needed) <= 1e-9 * (1 + abs(needed))
        assert cond == satisfied == (needed >= 0), (h2, dh2, q1)
        held += satisfied
        failed += not satisfied
    assert held and failed
    text = condition_text(inv.conditions["u"])
    assert ">= 0" in text and "!= 0" in text
    assert inv.as_dict()["conditions"]["u"] == text


def test_the_report_and_the_json_state_the_branch(tmp_path, capsys):
    from inversion.cli import main

    path = tmp_path / "orifice.toml"
    text = open("examples/tanks_valve.toml").read().replace('law = "f = u*a*sqrt(e)"', 'law = "f = sqrt(u)*a*sqrt(e)"')
    assert "sqrt(u)" in text
    path.write_text(text)
    assert main(["report", str(path), "--inputs", "u", "--outputs", "h2"]) == 0
    report = capsys.readouterr().out
    assert "exists where" in report and ">= 0" in report
    assert main(["report", str(path), "--inputs", "u", "--outputs", "h2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    found = json.dumps(data)
    assert ">= 0" in found and "a*sqrt(-h2(t) + q_tank1/A1) != 0" in found


def test_a_law_solved_for_a_variable_carries_its_branch():
    # the flow Q is imposed on an orifice f = a*sqrt(e): its effort e = (Q/a)**2 only where Q/a >= 0
    bg = BondGraph("rv", parameters={"m": 1.0, "a": 0.5})
    bg.add(Sf("Q"), ZeroJunction("J0"), C("tank", parameter="m"), OneJunction("J"),
           R("valve", law="f = a*sqrt(e)"), Df("v"))
    for x, y in [("Q", "J0"), ("J0", "tank"), ("J0", "J"), ("J", "valve"), ("J", "v")]:
        bg.connect(x, y)
    inv = inversion.invert(bg, ["Q"], ["v"])
    ((key, condition),) = [(k, c) for k, c in inv.conditions.items() if k.startswith("law of 'valve'")]
    v = inv.output_functions["v"]
    for value in (-1.5, -0.2, 0.3, 2.0):
        at = {v: value, sympy.Symbol("a"): 0.5}
        effort = inv.variables[sympy.Symbol(key.split(" for ")[1])].xreplace(at)
        satisfied = abs(0.5 * np.sqrt(float(effort)) - value) <= 1e-12
        assert bool(condition.xreplace(at)) == satisfied == (value >= 0)
    report = str(inversion.analyze(bg, inputs=["Q"], outputs=["v"]))
    assert "law of 'valve'" in report and ">= 0" in report


def test_refusals_name_the_element():
    bg = orifice_tanks()
    bg.replace("valve", MR("valve", law="f = abs(u)*a*sqrt(e)", inputs=["u"]))
    with pytest.raises(BondGraphError, match="valve"):
        inversion.invert(bg, ["u"], ["h2"])
