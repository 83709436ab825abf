"""Exact constants printed as doubles by every code generator, or refused.

An inverse model keeps its numbers exact (a chain of transformers of
modulus ``10**60`` gives a coefficient ``10**360``), but generated code
computes in IEEE doubles.  A constant of magnitude above ``DBL_MAX``
(about 1.8e308) cannot be written as a literal (C refuses "floating
constant exceeds range", Python reads it as ``inf``), and one below the
smallest normal double (about 2.2e-308) rounds to zero or loses digits.

:func:`double_parts` splits such a constant into a mantissa and a power of
two, ``c = m * 2**k`` with ``0.5 <= |m| < 1``.  The generators print a
product ``c*rest`` as ``ldexp(m*rest, k)``: ``ldexp`` scales by a power of
two exactly, so the product is right whenever *it* is representable, even
though ``c`` is not.  A constant standing alone (not multiplying anything)
and too large is refused by :func:`check_constant`: its value in double is
infinite at every point.

Examples
--------
>>> import fractions, sympy
>>> double_parts(sympy.Integer(3)) is None     # an ordinary double
True
>>> m, k = double_parts(sympy.Integer(10)**400); m, k
(0.8533668389533203, 1329)
>>> abs(fractions.Fraction(m) * 2**k / 10**400 - 1) < 2**-53
True
>>> double_parts(sympy.Rational(-1, 10**400))
(-0.5859144944198497, -1328)
"""

import fractions
import math

import mpmath
import sympy

from bondgraph.exceptions import CodegenError

__all__ = ["double_parts", "check_constant", "MIN_NORMAL_EXPONENT", "MAX_EXPONENT"]

#: ``m * 2**k`` with ``0.5 <= |m| < 1`` is a normal double exactly when
#: ``MIN_NORMAL_EXPONENT <= k <= MAX_EXPONENT`` (``DBL_MIN = 0.5 * 2**-1021``).
MIN_NORMAL_EXPONENT = -1021
MAX_EXPONENT = 1024

#: Largest |k| printed in ``ldexp(m*rest, k)`` (C's ``int`` holds it everywhere).
_MAX_SCALE = 2**30


def _mantissa_exponent(number):
    """(m, k) with number == m * 2**k to double precision, 0.5 <= |m| < 1; None for 0 / non-finite."""
    if number.is_Rational:
        p, q = int(number.p), int(number.q)
        if p == 0:
            return None
        shift = abs(p).bit_length() - q.bit_length()
        scaled = fractions.Fraction(p, q) / fractions.Fraction(2) ** shift  # |scaled| in (1/2, 2)
        m, k = math.frexp(float(scaled))
        return m, k + shift
    if number.is_Float:
        value = mpmath.mpf(number._mpf_)
        if not mpmath.isfinite(value) or value == 0:
            return None
        mantissa, k = mpmath.frexp(value)
        m, extra = math.frexp(float(mantissa))  # rounding to 53 bits may reach 1.0
        return m, int(k) + extra
    return None


def double_parts(number):
    """``(m, k)`` with ``number ~ m * 2**k`` when *number* is outside the normal doubles, else None.

    Parameters
    ----------
    number : sympy.Number
        An exact integer or rational, or a sympy ``Float`` (whose exponent
        may exceed a double's).

    Returns
    -------
    tuple (float, int) or None
        None when *number* is zero, not a finite real number, or a normal
        double already (print it as a plain literal); else the mantissa
        ``0.5 <= |m| < 1`` (rounded to 53 bits) and the power of two.

    Examples
    --------
    >>> double_parts(sympy.Float("1e-400"))
    (0.5859144944198497, -1328)
    >>> double_parts(sympy.Float(1.5)) is None
    True
    """
    parts = _mantissa_exponent(number)
    if parts is None or MIN_NORMAL_EXPONENT <= parts[1] <= MAX_EXPONENT:
        return None
    if abs(parts[1]) > _MAX_SCALE:
        raise CodegenError(f"constant of about 2**{parts[1]} is beyond any scaled form (|exponent| at most "
                           f"2**30)")
    return parts


def check_constant(number, where):
    """Refuse a constant standing alone whose magnitude is beyond the largest double.

    Returns the ``(m, k)`` of :func:`double_parts` for a tiny constant
    (printed as ``ldexp(m, k)``: the nearest subnormal or zero), None for an
    ordinary one.

    Raises
    ------
    CodegenError
        Naming *where* and the constant's magnitude.

    Examples
    --------
    >>> check_constant(sympy.Integer(10)**400, "result 'F'")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.CodegenError: result 'F': the constant 1.0E+400 is beyond the range of a double (at most about 1.8e308)
    """
    parts = double_parts(number)
    if parts is not None and parts[1] > MAX_EXPONENT:
        raise CodegenError(f"{where}: the constant {sympy.Float(number, 2)} is beyond the range of a double "
                           "(at most about 1.8e308)")
    return parts
