"""Model files: bond graphs read from and written to TOML (the public entry points).

The work is done by three modules, one job each: :mod:`bondgraph.file_limits`
(the ``MAX_*`` limits and the scan that enforces them before TOML is parsed),
:mod:`bondgraph.reading` (:func:`load`, :func:`loads`) and
:mod:`bondgraph.writing` (:func:`dumps`, :func:`save`); components are
flattened by :mod:`bondgraph.components`.  Every name is importable from here.

A model file lists parameters, elements and bonds (the format is described
in ``docs/model_format.md``).  Reading a file never executes anything from
it: TOML is read by :mod:`tomllib`, and every expression is parsed by
:func:`~bondgraph.expressions.parse_expression` against a table of exactly
the names that element may use.  Every problem found is reported at once in
a :class:`~bondgraph.exceptions.ModelFileError` whose message names the file,
the element or bond, and the line.  Hostile files are bounded: the path must
be a regular file, and one linear scan enforces the ``MAX_*`` limits on the
text before tomllib reads it (``docs/security.md``).

Examples
--------
>>> from bondgraph.io import loads, dumps
>>> bg = loads('''
... [parameters]
... R1 = 100.0
... C1 = 1e-3
...
... [[element]]
... name = "u"
... type = "Se"
...
... [[element]]
... name = "J"
... type = "1"
...
... [[element]]
... name = "R1"
... type = "R"
...
... [[element]]
... name = "C1"
... type = "C"
...
... [[bond]]
... from = "u"
... to = "J"
...
... [[bond]]
... from = "J"
... to = "R1"
...
... [[bond]]
... from = "J"
... to = "C1"
... ''', source="rc.toml")
>>> sorted(bg.elements), bg.parameters
(['C1', 'J', 'R1', 'u'], {'R1': 100.0, 'C1': 0.001})
>>> loads(dumps(bg)).bonds
{'b1': Bond('b1': u -> J), 'b2': Bond('b2': J -> R1), 'b3': Bond('b3': J -> C1)}
"""

import tomllib  # noqa: F401 - the parser the reading uses, for tests that look inside it

from . import file_limits as _file_limits
from .file_limits import (
    MAX_BONDS,
    MAX_ELEMENTS,
    MAX_FILE_SIZE,
    MAX_KEY_PARTS,
    MAX_LINES,
    MAX_NESTING,
    MAX_NUMBER_DIGITS,
    MAX_TABLES,
    MAX_TOKENS,
)
from .reading import load, loads
from .writing import dumps, save

_LineMap = _file_limits._LineMap  # the scan, for tests that look inside the reading

__all__ = [
    "MAX_FILE_SIZE", "MAX_LINES", "MAX_TOKENS", "MAX_KEY_PARTS", "MAX_NESTING", "MAX_TABLES",
    "MAX_ELEMENTS", "MAX_BONDS", "MAX_NUMBER_DIGITS", "load", "loads", "dumps", "save",
]
