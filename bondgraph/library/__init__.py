"""The component library: ready-made parts, one model file with ``[[port]]`` tables each.

Parts live in one folder per domain (``electrical``, ``mechanical``,
``hydraulic``, ``pneumatic``, ``thermal``) inside the package, and are named
``domain/part``.  Each file's ``description`` states the part's laws and
the sign convention at its ports; its parameters carry units.  A model file
uses one with ``[[component]]`` ``library = "mechanical/spring_damper"``,
Python with ``bg.add_instance("sd1", bondgraph.library.load("mechanical/spring_damper"))``.
A part loaded by :func:`load` remembers its name while it is unchanged
(:func:`name_of`), so that an instance of it is saved as ``library = "..."``
like one read from a file.

Examples
--------
>>> "mechanical/spring_damper" in names()
True
>>> part = load("mechanical/spring_damper")
>>> part.ports, part.parameters
({'a': 'Z', 'b': 'Z'}, {'k': 1000.0, 'b': 10.0})
>>> part.units
{'k': 'N/m', 'b': 'N*s/m'}
"""

from __future__ import annotations

import os
import re
import weakref
from typing import TYPE_CHECKING, Any

from ..exceptions import ModelError

if TYPE_CHECKING:
    from ..graph import BondGraph

__all__ = ["FOLDER", "names", "load", "name_of", "path_of", "describe", "listing"]

#: The folder holding the parts.
FOLDER = os.path.dirname(os.path.abspath(__file__))

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*/[a-z][a-z0-9_]*$")


def names() -> list[str]:
    """The names of every part, ``domain/part``, sorted.

    Examples
    --------
    >>> len(names()) >= 15
    True
    """
    out = []
    for domain in sorted(os.listdir(FOLDER)):
        folder = os.path.join(FOLDER, domain)
        if os.path.isdir(folder) and not domain.startswith(("_", ".")):
            out += [f"{domain}/{f[:-5]}" for f in sorted(os.listdir(folder)) if f.endswith(".toml")]
    return out


def path_of(name: str) -> str:
    """The file of part *name*.

    Raises
    ------
    ModelError
        For a name that is not ``domain/part`` or no such part.

    Examples
    --------
    >>> path_of("mechanical/nothing")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: no library part 'mechanical/nothing' (see 'python -m bondgraph library')
    """
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ModelError(f"library part name {name!r:.100} is not valid: 'domain/part', lower-case "
                         "letters, digits and '_'")
    path = os.path.join(FOLDER, *name.split("/")) + ".toml"
    if not os.path.isfile(path):
        raise ModelError(f"no library part '{name}' (see 'python -m bondgraph library')")
    return path


def load(name: str) -> BondGraph:
    """The part *name* as a :class:`~bondgraph.BondGraph` with ports.

    Examples
    --------
    >>> load("electrical/resistor").ports
    {'p': 'J'}
    """
    from ..io import load as load_file

    part = load_file(path_of(name))
    _LOADED[part] = (name, _fingerprint(part))
    return part


#: part loaded by :func:`load` -> (its name, its fingerprint then); parts are not kept alive
_LOADED: weakref.WeakKeyDictionary[BondGraph, tuple[str, tuple[Any, ...]]] = weakref.WeakKeyDictionary()


def _fingerprint(part):
    """What a change of *part* changes: its version and the tables changed without it."""
    return (part.version, part.name, part.description, tuple(part.parameters.items()),
            tuple(sorted(part.units.items())), tuple(sorted(part.functions)),
            tuple(part.ports.items()), tuple(sorted(part.port_domains.items())))


def name_of(part: BondGraph) -> str | None:
    """The library name of *part* if :func:`load` gave it and it is unchanged since, else None.

    Examples
    --------
    >>> part = load("mechanical/mass"); name_of(part)
    'mechanical/mass'
    >>> part.add_parameter("g", 9.81); name_of(part) is None
    True
    """
    loaded = _LOADED.get(part)
    if loaded is None or loaded[1] != _fingerprint(part):
        return None
    return loaded[0]


def describe(name: str) -> dict[str, Any]:
    """One part as a dict: name, description (first line), ports, parameters with units, functions.

    The functions are those the part's laws call (an instance may bind each
    to a function of its own, like a parameter override: ``parameters={"phi":
    "phi_P"}``).

    Examples
    --------
    >>> d = describe("mechanical/mass"); d["ports"], d["parameters"], d["functions"]
    (['a'], [('m', 1.0, 'kg')], [])
    >>> describe("pneumatic/servovalve")["functions"]
    ['phi', 'psi']
    """
    part = load(name)
    first = part.description.strip().splitlines()[0] if part.description.strip() else ""
    return {
        "name": name,
        "description": first,
        "ports": list(part.ports),
        "parameters": [(p, v, part.units.get(p, "")) for p, v in part.parameters.items()],
        "functions": sorted(part.functions),
    }


def listing() -> str:
    """The text of ``python -m bondgraph library``: each part on a few lines.

    Examples
    --------
    >>> print(listing().splitlines()[0])  # doctest: +ELLIPSIS
    electrical/capacitor: ...
    """
    lines = []
    for name in names():
        d = describe(name)
        lines.append(f"{name}: {d['description']}")
        lines.append(f"    ports: {', '.join(d['ports'])}")
        shown = [f"{p} = {'no default' if v is None else f'{v:g}'}{f' {u}' if u else ''}"
                 for p, v, u in d["parameters"]]
        lines.append(f"    parameters: {', '.join(shown) or 'none'}")
        if d["functions"]:
            lines.append(f"    functions: {', '.join(d['functions'])} (each instance may bind its own)")
    return "\n".join(lines)
