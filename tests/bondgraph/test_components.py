"""Components with ports: flattening, files, errors naming the instance, the two-mass chain."""

import pathlib
import textwrap

import numpy as np
import pytest
import sympy

import bondgraph
import bondgraph.library
from bondgraph import BondGraph, C, Df, I, OneJunction, R, Se, ZeroJunction, state_equations
from bondgraph.components import MAX_COMPONENT_DEPTH, ComponentError, path_of
from bondgraph.exceptions import ModelError, ModelFileError
from bondgraph.io import dumps, load, loads, save

SPRING_DAMPER = bondgraph.library.path_of("mechanical/spring_damper")


def spring_damper_part():
    """The spring-damper built in Python: the same part as the library's."""
    part = BondGraph("spring_damper", parameters={"k": 1000.0, "b": 10.0})
    part.add(ZeroJunction("Z"), OneJunction("J"), C("spring", parameter="1/k"), R("damper", parameter="b"))
    part.connect("Z", "J")
    part.connect("J", "spring")
    part.connect("J", "damper")
    part.add_port("a", "Z")
    part.add_port("b", "Z")
    part.set_unit("k", "N/m")
    part.set_unit("b", "N*s/m")
    return part


def chain_in_python(part):
    """Force on mass 1, tied to ground by sd1 and to mass 2 by sd2 (k of sd1, b of sd2 overridden)."""
    bg = BondGraph("chain", parameters={"m1": 1.0, "m2": 2.0, "b0": 0.5})
    bg.add(Se("F"), OneJunction("J1"), I("mass1", parameter="m1"))
    bg.add_instance("sd1", part, parameters={"k": 400.0})
    bg.add_instance("sd2", part, parameters={"b": "2*b0"})
    bg.add(OneJunction("J2"), I("mass2", parameter="m2"), Df("v2"))
    bg.connect("F", "J1")
    bg.connect("J1", "mass1")
    bg.connect("J1", "sd1.a")
    bg.connect("J1", "sd2.a")
    bg.connect("sd2.b", "J2")
    bg.connect("J2", "mass2")
    bg.connect("J2", "v2")
    return bg


CHAIN_FILE = """
name = "chain"

[parameters]
m1 = 1.0
m2 = 2.0
b0 = 0.5

[[element]]
name = "F"
type = "Se"

[[element]]
name = "J1"
type = "1"

[[element]]
name = "mass1"
type = "I"
parameter = "m1"

[[component]]
name = "sd1"
file = "spring_damper.toml"

[component.parameters]
k = 400.0

[[component]]
name = "sd2"
library = "mechanical/spring_damper"

[component.parameters]
b = "2*b0"

[[element]]
name = "J2"
type = "1"

[[element]]
name = "mass2"
type = "I"
parameter = "m2"

[[element]]
name = "v2"
type = "Df"

[[bond]]
from = "F"
to = "J1"

[[bond]]
from = "J1"
to = "mass1"

[[bond]]
from = "J1"
to = "sd1.a"

[[bond]]
from = "J1"
to = "sd2.a"

[[bond]]
from = "sd2.b"
to = "J2"

[[bond]]
from = "J2"
to = "mass2"

[[bond]]
from = "J2"
to = "v2"
"""


def hand_state_matrix(m1=1.0, m2=2.0, k1=400.0, b1=10.0, k2=1000.0, b2=1.0):
    """x = (x1, v1, x2, v2): x1 the elongation of sd1 (ground), x2 of sd2 (between the masses).

    m1 v1' = F - k1 x1 - b1 v1 - k2 x2 - b2 (v1 - v2),  x1' = v1,
    m2 v2' = k2 x2 + b2 (v1 - v2),                      x2' = v1 - v2.
    """
    return np.array([
        [0, 1, 0, 0],
        [-k1 / m1, -(b1 + b2) / m1, -k2 / m1, b2 / m1],
        [0, 1, 0, -1],
        [0, b2 / m2, k2 / m2, -b2 / m2],
    ])


def state_matrix(bg):
    eqs = state_equations(bg)
    values = {sympy.Symbol(k): v for k, v in bg.parameters.items()}
    jacobian = sympy.Matrix(eqs.rhs).jacobian(eqs.states).subs(values)
    return np.array(jacobian.tolist(), dtype=float)


def sorted_eigenvalues(matrix):
    values = np.linalg.eigvals(matrix)
    return values[np.lexsort((values.imag, values.real))]


def assert_hand_eigenvalues(bg):
    np.testing.assert_allclose(sorted_eigenvalues(state_matrix(bg)),
                               sorted_eigenvalues(hand_state_matrix()), rtol=1e-10)


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "spring_damper.toml").write_text(pathlib.Path(SPRING_DAMPER).read_text())
    return tmp_path


# ------------------------------------------------------------- the done-when example


def test_two_mass_chain_in_python_has_the_hand_derived_eigenvalues():
    bg = chain_in_python(spring_damper_part())
    assert_hand_eigenvalues(bg)
    assert bg.parameters["sd1__k"] == 400.0 and bg.parameters["sd2__k"] == 1000.0
    assert "sd2__b" not in bg.parameters  # taken from the outer b0
    assert bg.element("sd2__damper").parameter == 2 * sympy.Symbol("b0")


def test_two_mass_chain_from_files_has_the_hand_derived_eigenvalues(folder):
    (folder / "chain.toml").write_text(CHAIN_FILE)
    bg = load(folder / "chain.toml")
    assert_hand_eigenvalues(bg)
    assert dumps(bg, flat=True) == dumps(chain_in_python(spring_damper_part()), flat=True)


def test_two_mass_chain_survives_save_and_load(folder, tmp_path_factory):
    from_file = load(folder / "chain.toml") if (folder / "chain.toml").write_text(CHAIN_FILE) else None
    in_python = chain_in_python(spring_damper_part())
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    for bg in (from_file, in_python):
        for target in (folder / "copy.toml", elsewhere / "copy.toml"):
            save(bg, target)
            again = load(target)
            assert dumps(again, flat=True) == dumps(bg, flat=True)
            assert_hand_eigenvalues(again)
            assert sorted(again.instances) == ["sd1", "sd2"]
        save(bg, elsewhere / "flat.toml", flat=True)
        flat = load(elsewhere / "flat.toml")
        assert not flat.instances and dumps(flat) == dumps(bg, flat=True)
    # the Python part was written beside the model, the library part is named
    text = (elsewhere / "copy.toml").read_text()
    assert 'file = "spring_damper' in text and 'library = "mechanical/spring_damper"' not in text


def test_composite_text_names_library_and_file_parts(folder):
    (folder / "chain.toml").write_text(CHAIN_FILE)
    text = dumps(load(folder / "chain.toml"))
    assert 'library = "mechanical/spring_damper"' in text and 'file = "spring_damper.toml"' in text
    assert 'to = "sd1.a"' in text and "sd1__" not in text
    assert dumps(loads(text, folder=folder)) == text


# ------------------------------------------------------------- semantics


def test_instances_are_independent_and_keep_defaults():
    part = spring_damper_part()
    bg = chain_in_python(part)
    assert bg.parameters["sd1__b"] == 10.0  # the part's default, per instance
    bg.add_parameter("sd1__b", 3.0)
    assert bg.parameters["sd2__k"] == 1000.0
    part.add_parameter("k", 5.0)  # the part was copied: the model does not change
    assert bg.parameters["sd2__k"] == 1000.0
    # a changed flat parameter is written back as an override
    assert "b = 3.0" in dumps(bg, _sources={"sd1": ("file", "x.toml"), "sd2": ("file", "x.toml")})


def test_nested_components_and_path_names():
    inner = spring_damper_part()
    suspension = BondGraph("suspension", parameters={"mw": 30.0})
    suspension.add(OneJunction("wheel"), I("mass", parameter="mw"))
    suspension.add_instance("tyre", inner, parameters={"k": 2e5})
    suspension.connect("wheel", "mass")
    suspension.connect("wheel", "tyre.a")
    suspension.add_port("hub", "wheel")
    car = BondGraph("car")
    car.add(Se("F"))
    car.add_instance("front", suspension)
    car.add_instance("rear", suspension, parameters={"mw": 35.0})
    car.connect("F", "front.hub")
    # rear is driven by nothing: a second source keeps it a valid model
    car.add(Se("G"))
    car.connect("G", "rear.hub")
    names = [s.name for s in state_equations(car).states]
    assert "q_front__tyre__spring" in names and "p_rear__mass" in names
    assert path_of("q_front__tyre__spring") == "q_front.tyre.spring"
    assert car.parameters["front__tyre__k"] == 2e5 and car.parameters["rear__mw"] == 35.0


def test_several_ports_may_name_one_element():
    part = spring_damper_part()
    assert part.ports == {"a": "Z", "b": "Z"}


# ------------------------------------------------------------- errors naming the instance


def test_python_errors_name_the_instance():
    part = spring_damper_part()
    bg = BondGraph("m", parameters={"b0": 1.0})
    bg.add(Se("F"))
    bg.add_instance("sd1", part)
    with pytest.raises(ComponentError, match=r"instance 'sd1' has no port 'c' \(ports: a, b\)"):
        bg.connect("F", "sd1.c")
    with pytest.raises(ComponentError, match=r"no instance named 'sdx'"):
        bg.connect("F", "sdx.a")
    with pytest.raises(ComponentError, match=r"instance 'sd2': component 'spring_damper' has no "
                                             r"parameter 'kk'"):
        bg.add_instance("sd2", part, parameters={"kk": 1.0})
    with pytest.raises(ComponentError, match=r"instance 'sd2' parameter 'k': unknown name 'zz'"):
        bg.add_instance("sd2", part, parameters={"k": "2*zz"})
    with pytest.raises(ComponentError, match=r"instance 'sd1': the name is already used"):
        bg.add_instance("sd1", part)
    with pytest.raises(ComponentError, match=r"instance name 'a__b' is not valid"):
        bg.add_instance("a__b", part)
    with pytest.raises(ComponentError, match=r"cannot be used inside itself"):
        bg.add_instance("me", bg)
    assert "sd2__k" not in bg.parameters  # a refused instance adds nothing


def test_python_nesting_depth_is_bounded():
    part = spring_damper_part()
    for level in range(MAX_COMPONENT_DEPTH):
        outer = BondGraph(f"level{level}")
        outer.add_instance("inner", part)
        outer.add_port("a", "inner.a")
        part = outer
    top = BondGraph("top")
    with pytest.raises(ComponentError, match=rf"instance 'x': components are nested more than "
                                             rf"{MAX_COMPONENT_DEPTH} levels deep"):
        top.add_instance("x", part)


def write(folder, name, text):
    (folder / name).write_text(textwrap.dedent(text))
    return folder / name


USER = """
[[element]]
name = "F"
type = "Se"

[[component]]
name = "sd1"
{where}

[[bond]]
from = "F"
to = "{end}"
"""


@pytest.mark.parametrize("where, end, message", [
    ('file = "spring_damper.toml"', "sd1.c", r"instance 'sd1' has no port 'c' \(ports: a, b\)"),
    ('file = "nothing.toml"', "sd1.a", r"m.toml, line \d+, instance 'sd1': component file 'nothing.toml' does not exist"),
    ('file = "../spring_damper.toml"', "sd1.a", r"instance 'sd1': component file '../spring_damper.toml' "
                                                r"is outside the model's folder"),
    ('file = "/etc/passwd"', "sd1.a", r"instance 'sd1': component file '/etc/passwd' must be a path relative"),
    ('library = "mechanical/nothing"', "sd1.a", r"instance 'sd1': no library part 'mechanical/nothing'"),
    ('file = "spring_damper.toml"\n[component.parameters]\nkk = 1.0', "sd1.a",
     r"instance 'sd1': component 'spring_damper' has no parameter 'kk' \(parameters: k, b\)"),
    ('file = "spring_damper.toml"\nlibrary = "mechanical/spring_damper"', "sd1.a", r"exactly one of 'file'"),
])
def test_file_errors_name_the_instance(folder, where, end, message):
    path = write(folder / "sub" if (folder / "sub").mkdir() is None else folder, "m.toml",
                 USER.format(where=where, end=end))
    if "../spring_damper" not in where:
        (folder / "sub" / "spring_damper.toml").write_text(pathlib.Path(SPRING_DAMPER).read_text())
    with pytest.raises(ModelFileError, match=message) as info:
        load(path)
    assert "\n" not in str(info.value)


def test_components_including_each_other_are_refused(folder):
    write(folder, "a.toml", '[[element]]\nname = "J"\ntype = "0"\n[[port]]\nname = "p"\nelement = "J"\n'
                            '[[component]]\nname = "inner"\nfile = "b.toml"\n'
                            '[[bond]]\nfrom = "J"\nto = "inner.p"\n')
    write(folder, "b.toml", '[[element]]\nname = "J"\ntype = "0"\n[[port]]\nname = "p"\nelement = "J"\n'
                            '[[component]]\nname = "back"\nfile = "a.toml"\n'
                            '[[bond]]\nfrom = "J"\nto = "back.p"\n')
    with pytest.raises(ModelFileError, match=r"instance 'back'.*components include each other: "
                                             r"a.toml -> b.toml -> a.toml"):
        load(folder / "a.toml")


def test_file_nesting_depth_is_bounded(folder):
    for level in range(MAX_COMPONENT_DEPTH + 2):
        inner = (f'[[component]]\nname = "c"\nfile = "p{level + 1}.toml"\n'
                 '[[port]]\nname = "a"\nelement = "c.a"\n') if level <= MAX_COMPONENT_DEPTH else \
            '[[element]]\nname = "Z"\ntype = "0"\n[[port]]\nname = "a"\nelement = "Z"\n'
        write(folder, f"p{level}.toml", inner)
    with pytest.raises(ModelFileError, match=rf"nested more than {MAX_COMPONENT_DEPTH} levels deep"):
        load(folder / "p0.toml")


def test_text_without_folder_refuses_component_files():
    with pytest.raises(ModelFileError, match=r"instance 'sd1'.*no folder to read component files"):
        loads(USER.format(where='file = "x.toml"', end="sd1.a"))


def test_a_python_part_cannot_be_written_without_a_file():
    bg = chain_in_python(spring_damper_part())
    with pytest.raises(ModelFileError, match=r"instance 'sd1'.*built in Python and has no file"):
        dumps(bg)
    assert "sd1__spring" in dumps(bg, flat=True)


def test_a_changed_instance_is_saved_flat_only():
    bg = chain_in_python(spring_damper_part())
    bg.replace("sd1__damper", R("sd1__damper", parameter=2.0))
    with pytest.raises(ModelFileError, match=r"instance 'sd1'.*'sd1__damper' was changed"):
        dumps(bg, _sources={"sd1": ("file", "x.toml"), "sd2": ("file", "x.toml")})


def test_port_errors_name_the_model():
    part = spring_damper_part()
    with pytest.raises(ComponentError, match=r"duplicate port name 'a'"):
        part.add_port("a", "J")
    with pytest.raises(ComponentError, match=r"port 'c' names no element 'nothing'"):
        part.add_port("c", "nothing")
    with pytest.raises(ModelError):
        loads('[[element]]\nname = "Z"\ntype = "0"\n[[port]]\nname = "a"\nelement = "Y"\n')


# ------------------------------------------------------------- hostile composites


def test_exponential_nesting_is_refused_by_the_size_limit(folder, monkeypatch):
    # each level uses the one below 20 times: 20**8 elements if nothing stopped it; the limit
    # on the elements made while reading is lowered so that the test takes no time
    import bondgraph.components

    monkeypatch.setattr(bondgraph.components, "MAX_COMPONENT_ELEMENTS", 2000)
    write(folder, "p0.toml", '[[element]]\nname = "Z"\ntype = "0"\n[[element]]\nname = "r"\ntype = "R"\n'
                             '[[port]]\nname = "a"\nelement = "Z"\n[[bond]]\nfrom = "Z"\nto = "r"\n')
    for level in range(1, 8):
        uses = "".join(f'[[component]]\nname = "c{k}"\nfile = "p{level - 1}.toml"\n' for k in range(20))
        bonds = "".join(f'[[bond]]\nfrom = "Z"\nto = "c{k}.a"\n' for k in range(20))
        write(folder, f"p{level}.toml", '[[element]]\nname = "Z"\ntype = "0"\n'
                                        '[[port]]\nname = "a"\nelement = "Z"\n' + uses + bonds)
    with pytest.raises(ModelFileError, match=r"instance 'c\d+': the components of this model make "
                                             r"more than 2000 elements in all") as info:
        load(folder / "p7.toml")
    assert len(str(info.value)) < 2000  # the nested refusal is summarised, not repeated


def test_a_symbolic_link_out_of_the_folder_is_refused(folder, tmp_path_factory):
    outside = tmp_path_factory.mktemp("outside") / "part.toml"
    outside.write_text(pathlib.Path(SPRING_DAMPER).read_text())
    (folder / "link.toml").symlink_to(outside)
    path = write(folder, "m.toml", USER.format(where='file = "link.toml"', end="sd1.a"))
    with pytest.raises(ModelFileError, match=r"instance 'sd1': component file 'link.toml' is outside"):
        load(path)


def test_a_fifo_as_component_file_is_refused_without_blocking(folder):
    import os

    os.mkfifo(folder / "pipe.toml")
    path = write(folder, "m.toml", USER.format(where='file = "pipe.toml"', end="sd1.a"))
    with pytest.raises(ModelFileError, match=r"instance 'sd1'.*is a FIFO"):
        load(path)


def test_check_reports_instances_and_units(folder, capsys):
    import json

    from bondgraph.cli import main

    (folder / "chain.toml").write_text(CHAIN_FILE)
    assert main(["check", str(folder / "chain.toml")]) == 0
    out = capsys.readouterr().out
    assert "instances: sd1 (spring_damper), sd2 (spring_damper)" in out
    assert "sd1__k [N/m]" in out and "q_sd1__spring" in out
    assert main(["check", "--json", str(folder / "chain.toml")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["instances"] == {"sd1": "spring_damper", "sd2": "spring_damper"}
    assert data["units"]["sd2__k"] == "N/m"
    assert main(["check", "--units", str(folder / "chain.toml")]) == 0
    assert "every law is dimensionally consistent" in capsys.readouterr().out


def test_path_names_are_valid_in_generated_python_and_c():
    import inversion

    bg = chain_in_python(spring_damper_part())
    inv = inversion.invert(bg, ["F"], ["v2"])
    f = inv.to_numpy()
    assert "q_sd1_spring" in f.arguments  # the C/Python identifier of q_sd1__spring
    module = inversion.inverse_to_c(inv)
    assert "double q_sd2_spring" in module.header
    # the generated function gives the symbolic inverse at a point
    point = {"v2": 0.3, "v2_d1": -0.2, "v2_d2": 0.7, "q_sd1_spring": 0.01, "q_sd2_spring": -0.02}
    got = f(**point)
    values = {sympy.Symbol(k): v for k, v in bg.parameters.items()}
    t = sympy.Symbol("t")
    v2 = sympy.Function("v2")(t)
    expr = inv.inputs["F"].subs({sympy.Derivative(v2, (t, 2)): 0.7}).subs({sympy.Derivative(v2, t): -0.2})
    expr = expr.subs({v2: 0.3, sympy.Symbol("q_sd1__spring"): 0.01, sympy.Symbol("q_sd2__spring"): -0.02})
    want = float(expr.subs(values))
    value = got["F"] if isinstance(got, dict) else got[0]
    assert np.isclose(float(np.asarray(value)), want, rtol=1e-12)
