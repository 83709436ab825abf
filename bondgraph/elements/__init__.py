"""Bond-graph elements and their constitutive laws, one module per family.

==========================================  =========================================
module                                      elements
==========================================  =========================================
:mod:`~bondgraph.elements.base`             :class:`Element` (the protocol every element
                                            follows), names, laws, :func:`to_expression`
:mod:`~bondgraph.elements.sources`          Se, Sf, MSe, MSf, SeSf
:mod:`~bondgraph.elements.detectors`        De, Df, Dq, Dp, DeDf, SignalDetector
:mod:`~bondgraph.elements.junctions`        0, 1
:mod:`~bondgraph.elements.two_ports`        TF, MTF, GY, MGY
:mod:`~bondgraph.elements.resistors`        R, MR, RField
:mod:`~bondgraph.elements.storage`          C, I, CField, IField
==========================================  =========================================

Every name is importable from here, and :func:`make_element` builds an
element from its type name in model files (:data:`ELEMENT_TYPES`).

Each element owns its *local* names: ``e`` and ``f`` for the effort and flow
of a one-port, ``e1, f1, e2, f2`` for the two ports of a TF or GY (port 1
takes power in, port 2 gives it out; by default the bond pointing into the
element is port 1),
``e_<port>, f_<port>`` for a named port of a field, the energy variable ``q``
(C) or ``p`` (I) of a linear or energy-form storage element, or the state
names a user chose for a storage field in rate form.  Laws are sympy
expressions of these local names, of parameters, of signals (detector
outputs and external inputs) and of the shared time symbol ``t``.

Each element type is the one home of its behaviour: its sign convention
(:attr:`Element.power_in`, :meth:`Element.port_sign`), what SCAP does at it
(:attr:`Element.causal_rule`, :meth:`Element.fixed_strokes`), its relations
given the strokes (:meth:`Element.relations`), its laws in acausal form
(``residuals``) and its model-file keys (:meth:`Element.file_keys`).

Conventions of the linear laws (one parameter each):

==========  ==========================================
C           ``e = q / c``  (``dq/dt = f``)
I           ``f = p / i``  (``dp/dt = e``)
R           ``e = r f``
TF          ``e1 = m e2``, ``f2 = m f1``
GY          ``e1 = r f2``, ``e2 = r f1``
==========  ==========================================

Examples
--------
>>> from bondgraph.elements import C, Se
>>> C("C1", parameter="c1").outputs
{'': q/c1}
>>> Se("u").inputs
('u',)
"""

from __future__ import annotations

from typing import Any

from ..exceptions import ModelError
from .base import Element, ExpressionLike, LawLike, local_symbols, t, to_expression
from .detectors import De, DeDf, Detector, Df, Dp, Dq, SignalDetector
from .junctions import Junction, OneJunction, ZeroJunction
from .resistors import MR, R, RField
from .sources import MSe, MSf, Se, SeSf, Sf, Source
from .storage import C, CField, I, IField, Storage
from .two_ports import GY, MGY, MTF, TF, TwoPort

__all__ = [
    "t",
    "Element",
    "Source",
    "Se",
    "Sf",
    "MSe",
    "MSf",
    "SeSf",
    "Detector",
    "De",
    "Df",
    "Dq",
    "Dp",
    "DeDf",
    "SignalDetector",
    "Junction",
    "ZeroJunction",
    "OneJunction",
    "TwoPort",
    "TF",
    "MTF",
    "GY",
    "MGY",
    "R",
    "MR",
    "RField",
    "Storage",
    "C",
    "I",
    "CField",
    "IField",
    "ELEMENT_TYPES",
    "make_element",
    "to_expression",
]

#: Every element type by its name in model files.
ELEMENT_TYPES = {
    cls.kind: cls
    for cls in (
        Se, Sf, MSe, MSf, SeSf, De, Df, Dq, Dp, DeDf, SignalDetector, ZeroJunction, OneJunction,
        TF, MTF, GY, MGY, R, MR, RField, C, I, CField, IField,
    )
}


def make_element(kind: str, name: str, **attributes: Any) -> Element:
    """Build an element from its type name (as used in model files).

    Examples
    --------
    >>> make_element("R", "R1", parameter="r1")
    R('R1', parameter=r1)
    """
    try:
        cls = ELEMENT_TYPES[str(kind)]
    except KeyError:
        raise ModelError(
            f"element '{name}': unknown type {kind!r} (known: {', '.join(ELEMENT_TYPES)})"
        ) from None
    try:
        return cls(name, **attributes)
    except TypeError as exc:
        raise ModelError(f"element '{name}' of type {kind}: {exc}") from None
