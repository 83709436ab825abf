"""Code generation (numpy, standalone module, C, CLI) of inverses that carry named intermediate values.

A chain of transformers keeps named intermediates in its inverse above
``bondgraph.derivation.CHAIN_FLAT_LIMIT`` (a chain of 400 with the default
limit, a chain of 30 with the limit lowered); the derivative of the output
then sits inside the definition of an intermediate (``_v4_dt``).  Three
routes that share no code must agree: the generated code, the same chain
inverted with the default limit (written flat, ordinary code generation),
and the closed form of the chain (products of the ratios).
"""

import math
import pathlib
import re
import sys

import numpy as np
import pytest
import sympy

import bondgraph.derivation
import inversion
from bondgraph.intermediates import Intermediate, atoms_within
from inversion.ccodegen import CompiledModule, build_shared_library, inverse_to_c
from inversion.codegen import inverse_to_numpy, inverse_to_source

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
from algebraic_loops import transformer_chain  # noqa: E402


def ratio(k):
    """``T<k>`` of :func:`transformer_chain`."""
    return 1.0 + (k % 3) / 10


def closed_form(n, v, v_d1, m0=1.0, rl=1.0):
    """The chain's inverse by hand: the load force ``Rl v`` scaled up by every ratio, the inertia's
    force ``m0 v'`` down by every ratio (the inertia sits at the far end, moving at ``v / prod T``)."""
    product = math.prod(ratio(k) for k in range(1, n + 1))
    u = rl * product * v + m0 * v_d1 / product
    return {"u": u, "u.effort": u, "u.flow": v / product, "p_m0": m0 * v / product}


def chain_inverse(n, flat_limit=None):
    if flat_limit is None:
        return inversion.invert(transformer_chain(n), ["u"], ["v"])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", flat_limit)
        return inversion.invert(transformer_chain(n), ["u"], ["v"])


@pytest.fixture(scope="module")
def named30():
    inverse = chain_inverse(30, flat_limit=10)
    # the case in point: intermediates, the output's derivative only inside their definitions
    assert inverse.intermediates
    assert not any(e.atoms(sympy.Derivative) for e in inverse.expressions().values())
    assert atoms_within(list(inverse.expressions().values()), sympy.Derivative)
    return inverse


@pytest.fixture(scope="module")
def flat30():
    inverse = chain_inverse(30)
    assert not inverse.intermediates
    return inverse


@pytest.fixture(scope="module")
def named400():
    inverse = chain_inverse(400)
    assert len(inverse.intermediates) > 50
    return inverse


POINTS = np.random.default_rng(20).uniform(-2.0, 2.0, size=(2, 25))


def test_orders_see_the_derivative_inside_intermediates(named30):
    assert named30.orders == {"v": 1}
    assert [key for key, _ in named30.ordered_derivative_symbols()] == [("v", 0), ("v", 1)]


@pytest.mark.parametrize("bind", [True, False])
def test_numpy_equals_flat_inverse_and_closed_form(named30, flat30, bind):
    got = inverse_to_numpy(named30, bind_parameters=bind)
    reference = inverse_to_numpy(flat30, bind_parameters=bind)
    assert got.arguments == reference.arguments
    parameters = [flat30.parameter_values()[sympy.Symbol(name)] for name in reference.arguments[2:]]
    values = got(*POINTS, *parameters)
    expected = reference(*POINTS, *parameters)
    exact = closed_form(30, *POINTS)
    assert set(values) == set(exact)
    for key in exact:
        np.testing.assert_allclose(values[key], expected[key], rtol=1e-12, err_msg=key)
        np.testing.assert_allclose(values[key], exact[key], rtol=1e-12, err_msg=key)
    if not bind:
        # the intermediates are local assignments, each once: the source stays linear in the chain
        source = got.source
        assert "Derivative" not in source
        assignments = [line for line in source.splitlines() if re.match(r"\s+_w\d+ = ", line)]
        assert len(assignments) == len(named30.intermediates)


def test_standalone_module_runs(named30, tmp_path):
    path = tmp_path / "chain.py"
    inverse_to_source(named30, path)
    namespace = {}
    exec(compile(path.read_text(), str(path), "exec"), namespace)  # noqa: S102 - our own generated module
    values = namespace["inverse_transformers_30"](*POINTS)
    exact = closed_form(30, *POINTS)
    for key in exact:
        np.testing.assert_allclose(values[key], exact[key], rtol=1e-12, err_msg=key)


def test_results_share_one_copy_of_the_intermediates(named400):
    # the four results are made plain in one pass: they refer to the same intermediates, and the
    # generated C assigns each once
    plain = named400.to_plain_all(list(named400.expressions().values()))
    names = [w for e in plain for w in e.atoms(Intermediate)]
    from bondgraph.intermediates import definitions

    assert len(definitions(plain)) == len(named400.intermediates)
    assert names and not atoms_within(plain, sympy.Derivative)


def test_c_equals_numpy_and_closed_form(named30, named400, tmp_path):
    """One compile (strict flags): the chain of 400 (default limit) and of 30 (limit lowered)."""
    modules = {30: inverse_to_c(named30, prefix="chain30"),
               400: inverse_to_c(named400, prefix="chain400", parameters="struct")}
    for module in modules.values():
        assert "Derivative" not in module.source
        module.write(tmp_path)
    # linear size: each intermediate is one local assignment
    body = modules[400].source
    assert body.count("const double bgi_w") == len(named400.intermediates)
    built = build_shared_library(modules[30], tmp_path, extra_sources=[("chain400.c", modules[400].source)])
    for n, inverse in ((30, named30), (400, named400)):
        compiled = CompiledModule(modules[n], built.path).function("inverse")
        python = inverse_to_numpy(inverse)(*POINTS)
        exact = closed_form(n, *POINTS)
        rows = [compiled(*column) for column in POINTS.T]
        for key in exact:
            c_values = np.array([row[key] for row in rows])
            np.testing.assert_allclose(c_values, python[key], rtol=1e-11, err_msg=f"{n}: {key}")
            np.testing.assert_allclose(c_values, exact[key], rtol=1e-11, err_msg=f"{n}: {key}")


def test_cli_codegen_python_and_c(named30, tmp_path, monkeypatch, capsys):
    from inversion.cli import main

    model = tmp_path / "chain.toml"
    transformer_chain(30).save(model)
    monkeypatch.setattr(bondgraph.derivation, "CHAIN_FLAT_LIMIT", 10)
    target = tmp_path / "chain_inverse.py"
    assert main(["codegen", str(model), "--inputs", "u", "--outputs", "v", "-o", str(target)]) == 0
    namespace = {}
    exec(compile(target.read_text(), str(target), "exec"), namespace)  # noqa: S102 - our own generated module
    assert namespace["ARGUMENTS"] == ("v", "v_d1")
    values = namespace["inverse_transformers_30"](*POINTS)
    exact = closed_form(30, *POINTS)
    for key in exact:
        np.testing.assert_allclose(values[key], exact[key], rtol=1e-12, err_msg=key)
    folder = tmp_path / "c"
    folder.mkdir()
    assert main(["codegen", str(model), "--inputs", "u", "--outputs", "v", "--lang", "c", "-o", str(folder)]) == 0
    source = (folder / "transformers_30.c").read_text()
    assert "Derivative" not in source and "v_d1" in source
    # the same module as the API writes for the same (fresh) inverse
    assert source == inverse_to_c(inversion.invert(transformer_chain(30), ["u"], ["v"])).source
    capsys.readouterr()


def test_a_ratio_of_zero_inside_an_intermediate_is_named(named30):
    from bondgraph.exceptions import ModelError

    with pytest.raises(ModelError, match=r"parameter 'T25' = 0 makes a result infinite"):
        inverse_to_numpy(named30, parameters={"T25": 0.0})
