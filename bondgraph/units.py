"""Units of parameters and signals, and the dimensional check of laws.

A unit is text such as ``"kg"``, ``"N*m/rad"`` or ``"m^3/s"``: kept with the
model (``BondGraph.units``), written and read by model files
(``M = {value = 2.3, unit = "kg"}``) and shown by reports.  Checking the
laws needs the optional extra ``[units]`` (pint).

Examples
--------
>>> check_unit_text("N*m/rad", "unit of 'K'")
'N*m/rad'
"""

import re

from .exceptions import ModelError

__all__ = ["MAX_UNIT_LENGTH", "DOMAINS", "check_unit_text"]

#: Units of the effort and the flow of each energy domain (pseudo bond graphs
#: for pneumatic and thermal: mass flow and heat flow, whose products with the
#: effort are not powers).  A port declared with a domain gives its bonds
#: these units in the dimensional check.
DOMAINS = {
    "electrical": ("V", "A"),
    "translation": ("N", "m/s"),
    "rotation": ("N*m", "rad/s"),
    "hydraulic": ("Pa", "m^3/s"),
    "pneumatic": ("Pa", "kg/s"),
    "thermal": ("K", "W"),
}

#: Longest unit text accepted.
MAX_UNIT_LENGTH = 60

_UNIT_RE = re.compile(r"^[A-Za-z0-9_ *./^()+-]*$")


def check_unit_text(unit, where):
    """*unit* if it is acceptable unit text, else a :class:`ModelError` naming *where*.

    Examples
    --------
    >>> check_unit_text("kg; rm -rf", "unit of 'M'")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: unit of 'M': 'kg; rm -rf' is not a unit (ASCII letters, digits, spaces and * / ^ . ( ) + - _, at most 60 characters)
    """
    if not isinstance(unit, str):
        raise ModelError(f"{where}: a unit must be a string (got {type(unit).__name__})")
    if len(unit) > MAX_UNIT_LENGTH or not _UNIT_RE.fullmatch(unit) or not unit.strip():
        from .expressions import quote

        raise ModelError(f"{where}: {quote(unit)} is not a unit (ASCII letters, digits, spaces and "
                         f"* / ^ . ( ) + - _, at most {MAX_UNIT_LENGTH} characters)")
    return unit.strip()


# ------------------------------------------------------------ the dimensional check
#
# Every law is read as constraints between the dimensions of its variables:
# the effort and flow of each bond, each state, signal and input, and each
# parameter without a unit are unknowns (vectors of base-dimension
# exponents); a parameter with a unit and the time t are known.  A product
# adds dimensions, a numeric power multiplies them, the terms of a sum must
# agree, the argument of exp, log, sin, ... is dimensionless.  The
# constraints are linear in the unknowns and are eliminated exactly (with
# fractions) law by law: a law whose constraints contradict the others is not
# dimensionally consistent, and of the laws whose removal would restore
# consistency, all are named.

from fractions import Fraction  # noqa: E402

import sympy  # noqa: E402

__all__ += ["UnitsError", "dimension_of_unit", "check_units"]

_TRANSCENDENTAL = (sympy.exp, sympy.log, sympy.sin, sympy.cos, sympy.tan, sympy.asin, sympy.acos,
                   sympy.atan, sympy.sinh, sympy.cosh, sympy.tanh, sympy.asinh, sympy.acosh,
                   sympy.atanh)


class UnitsError(ModelError):
    """A law that is not dimensionally consistent, or a unit that cannot be read."""


def _registry():
    try:
        import pint
    except ImportError:
        raise UnitsError("checking units needs pint: pip install 'bondgraph-inversion[units]'") from None
    global _REGISTRY
    try:
        return _REGISTRY
    except NameError:
        _REGISTRY = pint.UnitRegistry()
        return _REGISTRY


def dimension_of_unit(unit, where="unit"):
    """The base dimensions of *unit* as ``{"[length]": Fraction(1), ...}`` (pint).

    Examples
    --------
    >>> dimension_of_unit("N*s/m")
    {'[mass]': Fraction(1, 1), '[time]': Fraction(-1, 1)}
    """
    registry = _registry()
    try:
        quantity = registry.parse_expression(check_unit_text(unit, where))
    except ModelError:
        raise
    except Exception as error:  # pint's many parse errors
        raise UnitsError(f"{where}: cannot read the unit {unit!r}: {type(error).__name__}") from None
    dims = getattr(quantity, "dimensionality", {})
    return {str(k): Fraction(v).limit_denominator(1000) for k, v in dict(dims).items() if v}


class _System:
    """Linear constraints on dimension vectors, eliminated exactly as they arrive."""

    def __init__(self):
        self.pivots = {}  # unknown -> (row: {unknown: Fraction}, rhs: {dim: Fraction})

    def reduce(self, row, rhs):
        row, rhs = dict(row), dict(rhs)
        changed = True
        while changed:
            changed = False
            for var in list(row):
                if var in self.pivots and row.get(var):
                    factor = row[var]
                    prow, prhs = self.pivots[var]
                    _add_multiple(row, prow, -factor)
                    _add_multiple(rhs, prhs, -factor)
                    changed = True
        return row, rhs

    def add(self, row, rhs):
        """Add ``sum(row[u] * u) = rhs``; return the contradiction (a dimension dict) or None."""
        row, rhs = self.reduce(row, rhs)
        if not row:
            return rhs or None
        var = next(iter(row))
        factor = row[var]
        row = {k: v / factor for k, v in row.items()}
        rhs = {k: v / factor for k, v in rhs.items()}
        for pvar, (prow, prhs) in self.pivots.items():  # keep every pivot row reduced
            if prow.get(var):
                f = prow[var]
                _add_multiple(prow, row, -f)
                _add_multiple(prhs, rhs, -f)
        self.pivots[var] = (row, rhs)
        return None


def _add_multiple(target, vector, scale):
    """``target += scale * vector`` in place, for sparse vectors (dicts; zero entries dropped)."""
    for k, v in vector.items():
        target[k] = target.get(k, 0) + scale * v
        if not target[k]:
            del target[k]


def _plus(a, b, scale=1):
    """``a + scale * b``, a new sparse vector."""
    out = dict(a)
    _add_multiple(out, b, scale)
    return out


class _Law:
    def __init__(self, label):
        self.label = label
        self.constraints = []  # (row, rhs)
        self.fresh = 0

    def equal(self, a, b):
        """Constrain dimension a = dimension b (each (row, const))."""
        row = _plus(a[0], b[0], -1)
        const = _plus(b[1], a[1], -1)  # row . u = b.const - a.const
        if row or const:
            self.constraints.append((row, const))


def _dim(expr, law, names):
    """The dimension of *expr* as (row over unknowns, known part); constraints added to *law*."""
    if expr.is_Number or expr in (sympy.pi, sympy.E):
        return ({}, {})
    if expr.is_Symbol:
        return names(expr.name)
    if isinstance(expr, sympy.Mul):
        row, const = {}, {}
        for arg in expr.args:
            r, c = _dim(arg, law, names)
            row, const = _plus(row, r), _plus(const, c)
        return row, const
    if isinstance(expr, sympy.Pow):
        base, exponent = expr.args
        if exponent.is_Rational:
            r, c = _dim(base, law, names)
            n = Fraction(int(exponent.p), int(exponent.q))
            return ({k: n * v for k, v in r.items()}, {k: n * v for k, v in c.items()})
        law.equal(_dim(base, law, names), ({}, {}))
        law.equal(_dim(exponent, law, names), ({}, {}))
        return ({}, {})
    if isinstance(expr, (sympy.Add, sympy.Min, sympy.Max)):
        first = _dim(expr.args[0], law, names)
        for arg in expr.args[1:]:
            law.equal(_dim(arg, law, names), first)
        return first
    if isinstance(expr, sympy.Abs):
        return _dim(expr.args[0], law, names)
    if isinstance(expr, (sympy.sign, sympy.Heaviside)):
        for arg in expr.args:
            _dim(arg, law, names)
        return ({}, {})
    if isinstance(expr, _TRANSCENDENTAL) or isinstance(expr, sympy.atan2):
        for arg in expr.args:
            law.equal(_dim(arg, law, names), ({}, {}))
        return ({}, {})
    # a model function phi(P): its value has a dimension of its own
    for arg in expr.args:
        _dim(arg, law, names)
    law.fresh += 1
    return ({f"{law.label}#{law.fresh}": Fraction(1)}, {})


_SECOND = {"[time]": Fraction(1)}


def _laws(bg):
    """Every law of *bg* as (label, function(law, names))."""
    out = []
    for element in bg:
        bonds = bg.bonds_of(element.name)
        kind = element.kind
        label = f"element '{element.name}' ({kind})"
        if kind in ("0", "1"):
            def junction(law, names, bonds=bonds):
                for bond in bonds[1:]:
                    law.equal(names(f"e_{bond.name}"), names(f"e_{bonds[0].name}"))
                    law.equal(names(f"f_{bond.name}"), names(f"f_{bonds[0].name}"))
            out.append((f"junction '{element.name}' (efforts and flows of its bonds)", junction))
            continue

        def local(element=element, bonds=bonds):
            """Local variable name -> global unknown name."""
            table = {}
            if len(bonds) == 1:
                table.update(e=f"e_{bonds[0].name}", f=f"f_{bonds[0].name}")
            for bond in bonds:
                port = bond.port_at(element.name)
                if port:
                    table[f"e_{port}"] = f"e_{bond.name}"
                    table[f"f_{port}"] = f"f_{bond.name}"
                    table[f"e{port}"] = f"e_{bond.name}"
                    table[f"f{port}"] = f"f_{bond.name}"
            for mine, state in zip(getattr(element, "local_states", ()), element.states):
                table[mine] = state
            return table

        def element_law(law, names, element=element, local=local):
            table = local()

            def named(name):
                return names(table.get(name, name))

            kind = element.kind
            if kind in ("Se", "MSe"):
                law.equal(named("e"), _dim(element.value, law, named))
            elif kind in ("Sf", "MSf"):
                law.equal(named("f"), _dim(element.value, law, named))
            elif kind in ("De", "Df", "Dq", "Dp"):
                variable = named("e" if kind in ("De", "Dp") else "f")
                if kind in ("Dq", "Dp"):
                    variable = (variable[0], _plus(variable[1], _SECOND))
                law.equal(names(element.name), variable)
            elif kind in ("R", "MR"):
                lhs, rhs = element.law
                law.equal(named(lhs), _dim(rhs, law, named))
            elif kind in ("TF", "MTF", "GY", "MGY"):
                m = _dim(element.parameter, law, named)
                if kind in ("TF", "MTF"):
                    law.equal(named("e1"), (_plus(m[0], named("e2")[0]), _plus(m[1], named("e2")[1])))
                    law.equal(named("f2"), (_plus(m[0], named("f1")[0]), _plus(m[1], named("f1")[1])))
                else:
                    law.equal(named("e1"), (_plus(m[0], named("f2")[0]), _plus(m[1], named("f2")[1])))
                    law.equal(named("e2"), (_plus(m[0], named("f1")[0]), _plus(m[1], named("f1")[1])))
            elif kind == "RField":
                for lhs, rhs in element.laws.items():
                    law.equal(named(lhs), _dim(rhs, law, named))
            elif kind in ("C", "I", "CField", "IField"):
                out_var = "e" if element.input_variable == "f" else "f"
                for state, rate in element.rates.items():
                    rate_dim = _dim(rate, law, named)
                    state_dim = named(state)
                    law.equal(state_dim, (rate_dim[0], _plus(rate_dim[1], _SECOND)))
                for port, output in element.outputs.items():
                    variable = out_var if not port else f"{out_var}_{port}"
                    law.equal(named(variable), _dim(output, law, named))

        out.append((f"{label} law", element_law))
    return out


def check_units(bg):
    """Check that every law of *bg* is dimensionally consistent with the units of its parameters.

    Parameters with a unit (``bg.units``) and the time ``t`` (seconds) are
    known; every effort, flow, state, signal and parameter without a unit is
    inferred.  Needs pint (the ``[units]`` extra).

    Returns
    -------
    list of str
        One message per inconsistent law (empty when all are consistent).

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, OneJunction, I, R, C
    >>> bg = BondGraph("msd", parameters={"m": 1.0, "b": 0.5, "c": 0.1})
    >>> bg.add(Se("F"), OneJunction("J"), I("mass", parameter="m"), R("damper", parameter="b"),
    ...        C("spring", parameter="c"))
    >>> for x in ("mass", "damper", "spring"): _ = bg.connect("J", x)
    >>> _ = bg.connect("F", "J")
    >>> bg.set_unit("m", "kg"); bg.set_unit("c", "m/N"); bg.set_unit("b", "N*s/m")
    >>> check_units(bg)
    []
    >>> bg.set_unit("b", "N/m")
    >>> check_units(bg)
    ["element 'damper' (R) law e = b*f is not dimensionally consistent with the other laws (its two sides differ by [time]^-1)"]
    """
    known = {name: dimension_of_unit(unit, f"unit of '{name}'") for name, unit in bg.units.items()}

    def names(name):
        if name == "t":
            return ({}, dict(_SECOND))
        if name in known:
            return ({}, dict(known[name]))
        return ({name: Fraction(1)}, {})

    laws = []
    for label, build in _laws(bg) + _port_anchors(bg):
        law = _Law(label)
        build(law, names)
        laws.append(law)

    def contradiction(skip=None):
        system = _System()
        for index, law in enumerate(laws):
            if index == skip:
                continue
            for row, rhs in law.constraints:
                found = system.add(row, rhs)
                if found:
                    return index, found
        return None

    first = contradiction()
    if first is None:
        return []
    culprits = [i for i, law in enumerate(laws)
                if law.constraints and "junction" not in law.label and contradiction(skip=i) is None]
    if not culprits:
        culprits = [first[0]]
    out = []
    for index in culprits:
        law = laws[index]
        text = _law_text(bg, law.label)
        rest = contradiction(skip=None) if index == first[0] else None
        difference = _dimension_text(first[1] if rest is None or rest[0] == index else rest[1])
        out.append(f"{text} is not dimensionally consistent with the other laws "
                   f"(its two sides differ by {difference})")
    return out


def _port_anchors(bg):
    """The efforts and flows at ports declared with a domain, as laws fixing their units."""
    out = []
    declared = [(f"port '{port}'", bg.ports[port], domain) for port, domain in bg.port_domains.items()]
    for instance in bg.instances.values():
        declared += [(f"port '{instance.name}.{port}'", instance.ports[port], domain)
                     for port, domain in instance.port_domains.items()]
    for label, element, domain in declared:
        effort, flow = (dimension_of_unit(unit) for unit in DOMAINS[domain])

        def anchor(law, names, element=element, effort=effort, flow=flow):
            for bond in bg.bonds_of(element):
                law.equal(names(f"e_{bond.name}"), ({}, effort))
                law.equal(names(f"f_{bond.name}"), ({}, flow))
        out.append((f"{label} ({domain}: effort {DOMAINS[domain][0]}, flow {DOMAINS[domain][1]})",
                    anchor))
    return out


def _law_text(bg, label):
    """The label of a law with its formula, for messages."""
    import re

    match = re.match(r"^element '([^']*)' \((\w+)\) law$", label)
    if not match:
        return label
    element = bg.element(match.group(1))
    if element.kind in ("R", "MR"):
        from .expressions import expression_to_text

        lhs, rhs = element.law
        return f"{label} {lhs} = {expression_to_text(rhs)}"
    return label


def _dimension_text(dims):
    parts = []
    for name, power in sorted(dims.items()):
        parts.append(name if power == 1 else f"{name}^{power}")
    return "*".join(parts) or "nothing"
