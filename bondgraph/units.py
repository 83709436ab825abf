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

__all__ = ["MAX_UNIT_LENGTH", "check_unit_text"]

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
