"""Results that refuse to be read once their model changed.

A result computed from a model (state equations, an inverse model)
remembers the model's :attr:`~bondgraph.BondGraph.version`; its methods
call ``check_fresh()`` first, and its data attributes are
:class:`FreshAttribute` descriptors that do the same on every read, so that
``eqs.rhs`` or ``inverse.inputs`` of a model changed since raise
:class:`~bondgraph.exceptions.StaleResultError` as ``eqs.simulate(...)``
does.  ``graph`` and ``version`` stay readable (they say what the result
was computed from).

Examples
--------
>>> from bondgraph import BondGraph, Se, R, OneJunction, state_equations
>>> bg = BondGraph("r", parameters={"r": 1.0})
>>> bg.add(Se("u"), OneJunction("J"), R("res", parameter="r"))
>>> for a, b in [("u", "J"), ("J", "res")]: _ = bg.connect(a, b)
>>> eqs = state_equations(bg); eqs.rhs
[]
>>> bg.add_parameter("k", 2.0)
>>> eqs.rhs
Traceback (most recent call last):
...
bondgraph.exceptions.StaleResultError: model 'r' changed after its state equations were derived: compute them again
"""

from typing import Any

__all__ = ["FreshAttribute"]


class FreshAttribute:
    """A data attribute that calls its owner's ``check_fresh()`` before every read.

    The value is kept in the instance's ``__dict__`` under ``_fresh_<name>``;
    setting it goes through the descriptor (so a frozen class sets it with
    ``object.__setattr__``).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.slot = f"_fresh_{name}"

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        instance.check_fresh()
        try:
            return instance.__dict__[self.slot]
        except KeyError:
            raise AttributeError(self.name) from None

    def __set__(self, instance: Any, value: Any) -> None:
        instance.__dict__[self.slot] = value
