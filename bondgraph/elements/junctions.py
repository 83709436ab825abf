"""Junctions: the 0 and 1 junctions, any number of bonds (at least two).

A 0-junction (:class:`ZeroJunction`) has one effort common to its bonds and
its flows sum to zero; a 1-junction (:class:`OneJunction`) has one common
flow and its efforts sum to zero.  In the sums, a bond pointing into the
junction counts positive, one pointing out negative.  In a causal graph one
bond (the strong bond) imposes the common variable and one (the weak bond)
receives the sum.

Examples
--------
>>> ZeroJunction("J0").common, OneJunction("J1").common
('effort', 'flow')
"""

from __future__ import annotations

import sympy

from .base import Element

__all__ = ["Junction", "ZeroJunction", "OneJunction"]


class Junction(Element):
    """Base of the 0 and 1 junctions (any number of bonds, at least two)."""

    n_bonds = None

    def local_names(self):
        return set()

    @property
    def ports(self):
        return ()

    #: the variable common to every bond and the one that sums to zero
    common: str | None = None
    summed: str | None = None

    def relations(self, ports):
        # bond signs: +1 for a bond into the junction
        strong = [p for p in ports if p.receives(self.common)]
        weak = [p for p in ports if not p.receives(self.summed)]
        if len(strong) != 1 or len(weak) != 1:
            from ..exceptions import CausalityError

            raise CausalityError(f"junction '{self.name}' has no valid causality (assignment incomplete)")
        s, w = strong[0], weak[0]

        def common(p):
            return p.bond.effort if self.common == "effort" else p.bond.flow

        def summed(p):
            return p.bond.flow if self.common == "effort" else p.bond.effort

        def sign(p):
            return 1 if p.bond.head == self.name else -1

        from ..relations import Relation

        out = [Relation(common(p), common(s), "alg", self.name) for p in ports if p is not s]
        # sum of the signed variables is zero: the weak bond's is minus the others' (one Add, no Mul)
        sw = sign(w)
        terms = [summed(p) if sign(p) != sw else -summed(p) for p in ports if p is not w]
        out.append(Relation(summed(w), sympy.Add(*terms), "alg", self.name))
        return out


class ZeroJunction(Junction):
    """0-junction: common effort, flows sum to zero.

    Examples
    --------
    >>> ZeroJunction("J0").kind
    '0'
    """

    kind = "0"
    causal_rule = "0"
    common, summed = "effort", "flow"


class OneJunction(Junction):
    """1-junction: common flow, efforts sum to zero.

    Examples
    --------
    >>> OneJunction("J1").kind
    '1'
    """

    kind = "1"
    causal_rule = "1"
    common, summed = "flow", "effort"
