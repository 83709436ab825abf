"""Checks of the names and mappings of names users give to the inversion entry points.

A string where a list of names is expected would be read as its characters
(``invert(bg, "u", "h2")`` looking for a detector ``h``); a string or a
list where a mapping is expected would fail deep inside.  Every entry point
(:func:`~inversion.invert`, :func:`~inversion.analyze`, the code generators'
options, :meth:`~inversion.InverseModel.evaluate`, ``to_flatsys``) passes its
arguments through these first, so the error names the argument.

Examples
--------
>>> name_list(["u"], "inputs", "invert")
['u']
"""

from __future__ import annotations

from typing import Any

from bondgraph.exceptions import InversionError

__all__ = ["name_list", "name_mapping"]


def name_mapping(value: Any, argument: str, where: str, *,
                 error: type[Exception] = InversionError) -> dict[str, Any]:
    """*value* as a dict keyed by names; a string or anything but a mapping is refused.

    Parameters
    ----------
    value : mapping str -> object or None
        None gives an empty dict.
    argument, where : str
        The argument's name and the function taking it, for the message.
    error : type
        The project exception raised.

    Examples
    --------
    >>> name_mapping({"m": 2.0}, "parameters", "evaluate"), name_mapping(None, "parameters", "evaluate")
    ({'m': 2.0}, {})
    >>> name_mapping("m=2", "parameters", "evaluate")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.InversionError: evaluate: parameters must be a mapping name -> value (got the string 'm=2')
    """
    if value is None:
        return {}
    if isinstance(value, (str, bytes)):
        text = value.decode("utf-8", "replace") if isinstance(value, bytes) else value
        raise error(f"{where}: {argument} must be a mapping name -> value (got the string {text[:80]!r})")
    if not hasattr(value, "keys") or not hasattr(value, "__getitem__"):
        raise error(f"{where}: {argument} must be a mapping name -> value (got {type(value).__name__})")
    out = {}
    for key in value.keys():
        if not isinstance(key, str):
            raise error(f"{where}: {argument} must be keyed by names (strings); got the key "
                        f"{str(key)[:80]!r} ({type(key).__name__})")
        out[key] = value[key]
    return out


def name_list(names, argument, where):
    """*names* as a list of names; a single string is refused (it is not a list of names).

    Parameters
    ----------
    names : iterable of str
    argument : str
        The argument's name, for the error message.
    where : str
        The function taking it, for the error message.

    Examples
    --------
    >>> name_list(("F",), "inputs", "invert")
    ['F']
    >>> name_list("F", "inputs", "invert")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.InversionError: invert: inputs must be a list of names, not the string 'F' (write ['F'])
    """
    if isinstance(names, (str, bytes)):
        text = names.decode("utf-8", "replace") if isinstance(names, bytes) else names
        raise InversionError(f"{where}: {argument} must be a list of names, not the string {text[:80]!r} "
                             f"(write [{text[:80]!r}])")
    try:
        out = list(names)
    except TypeError:
        raise InversionError(f"{where}: {argument} must be a list of names (got {type(names).__name__})") from None
    for name in out:
        if not isinstance(name, str):
            raise InversionError(f"{where}: {argument} must be names (strings); got {str(name)[:80]!r} "
                                 f"({type(name).__name__})")
    return out
