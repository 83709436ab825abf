"""Checks of the kind of an argument at a public entry point, before any work.

A wrong kind of argument (a string where a model is expected, a list where
a mapping of parameter values is, ``"no"`` for a flag, ``None`` for a file
path) is refused where it enters, with the project's exception naming the
function, the argument and what was expected, instead of an
``AttributeError`` from deep inside or, worse, a silent acceptance (the
string ``"no"`` is true).

The names users give the inversion entry points (:func:`~inversion.invert`,
:func:`~inversion.analyze`, the code generators' options,
:meth:`~inversion.InverseModel.evaluate`, ``to_flatsys``) pass through
:func:`name_list` and :func:`name_mapping`: a string where a list of names
is expected would be read as its characters (``invert(bg, "u", "h2")``
looking for a detector ``h``), a string or a list where a mapping is
expected would fail deep inside.

Examples
--------
>>> require_mapping({"m": 2.0}, "parameters")
{'m': 2.0}
>>> require_mapping("m=2", "parameters")
Traceback (most recent call last):
...
bondgraph.exceptions.ModelError: parameters: expected a mapping of names to values (got str 'm=2')
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from .exceptions import InversionError, ModelError

__all__ = ["describe", "require_graph", "require_mapping", "require_flag", "require_path", "require_instance",
           "name_list", "name_mapping"]


def describe(value):
    """A short description of *value* for messages: its type and, for short texts and numbers, itself.

    Examples
    --------
    >>> describe("R1"), describe(3), describe(object())[:6]
    ("str 'R1'", 'int 3', 'object')
    """
    name = type(value).__name__
    if isinstance(value, (str, bytes, int, float)) and len(repr(value)) <= 40:
        return f"{name} {value!r}"
    return name


def require_instance(value, kind, where, *, expected=None, error=ModelError):
    """*value* itself, when it is an instance of *kind*; else *error* naming *where*.

    Examples
    --------
    >>> require_instance(3, int, "f: count")
    3
    >>> require_instance("3", int, "f: count", expected="an integer")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: f: count: expected an integer (got str '3')
    """
    if not isinstance(value, kind):
        expected = expected or f"a {kind.__name__}"
        raise error(f"{where}: expected {expected} (got {describe(value)})")
    return value


def require_graph(value, where, *, error=ModelError):
    """*value*, checked to be a :class:`~bondgraph.BondGraph`.

    Examples
    --------
    >>> require_graph("model.toml", "invert: bg")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: invert: bg: expected a BondGraph (load a file with bondgraph.load) (got str 'model.toml')
    """
    from .graph import BondGraph

    return require_instance(value, BondGraph, where, error=error,
                            expected="a BondGraph (load a file with bondgraph.load)")


def require_mapping(value, what, *, allow_none=True, error=ModelError):
    """*value* as a dict (None: empty), checked to be a mapping.

    Examples
    --------
    >>> require_mapping(None, "parameters")
    {}
    """
    if value is None and allow_none:
        return {}
    if not isinstance(value, Mapping):
        raise error(f"{what}: expected a mapping of names to values (got {describe(value)})")
    return dict(value)


def require_flag(value, what, *, error=ModelError):
    """*value*, checked to be a bool (numpy's included): ``"no"`` or 0.5 is not a flag.

    Examples
    --------
    >>> require_flag("no", "include_forward")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: include_forward: expected True or False (got str 'no')
    """
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return bool(value)
    raise error(f"{what}: expected True or False (got {describe(value)})")


def require_path(value, what, *, error=ModelError):
    """*value* as a non-empty path text, checked to be a ``str`` or ``os.PathLike`` (bytes decoded).

    Examples
    --------
    >>> require_path(None, "load: path")
    Traceback (most recent call last):
    ...
    bondgraph.exceptions.ModelError: load: path: expected a file path (str or os.PathLike) (got NoneType)
    """
    if not isinstance(value, (str, bytes, os.PathLike)):
        raise error(f"{what}: expected a file path (str or os.PathLike) (got {describe(value)})")
    try:
        text = os.fsdecode(os.fspath(value))
    except (TypeError, ValueError):
        raise error(f"{what}: expected a file path (str or os.PathLike) (got {describe(value)})") from None
    if not text:
        raise error(f"{what}: the path is empty")
    if "\0" in text:
        raise error(f"{what}: a path cannot contain NUL characters")
    return text


def _text(value):
    """*value*, a str or bytes, as text of at most 80 characters, for messages."""
    text = value.decode("utf-8", "replace") if isinstance(value, bytes) else value
    return text[:80]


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
        raise error(f"{where}: {argument} must be a mapping name -> value (got the string {_text(value)!r})")
    if not hasattr(value, "keys") or not hasattr(value, "__getitem__"):
        raise error(f"{where}: {argument} must be a mapping name -> value (got {type(value).__name__})")
    out = {}
    for key in value.keys():
        if not isinstance(key, str):
            raise error(f"{where}: {argument} must be keyed by names (strings); got the key "
                        f"{str(key)[:80]!r} ({type(key).__name__})")
        out[key] = value[key]
    return out


def name_list(names: Any, argument: str, where: str, *,
              error: type[Exception] = InversionError) -> list[str]:
    """*names* as a list of names; a single string is refused (it is not a list of names).

    Parameters
    ----------
    names : iterable of str
    argument : str
        The argument's name, for the error message.
    where : str
        The function taking it, for the error message.
    error : type
        The project exception raised.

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
        text = _text(names)
        raise error(f"{where}: {argument} must be a list of names, not the string {text!r} (write [{text!r}])")
    try:
        out = list(names)
    except TypeError:
        raise error(f"{where}: {argument} must be a list of names (got {type(names).__name__})") from None
    for name in out:
        if not isinstance(name, str):
            raise error(f"{where}: {argument} must be names (strings); got {str(name)[:80]!r} "
                        f"({type(name).__name__})")
    return out
