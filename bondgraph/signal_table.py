"""Named signals over a time grid: plotting, pandas export and identifier keys.

Simulation results (:class:`bondgraph.SimulationResult`) and inverse-model
evaluations (:class:`inversion.InverseEvaluation`) are both tables of named
signals sampled on one time grid.  :class:`SignalTable` gives them the same
conveniences: ``plot()`` (matplotlib, one panel per signal, axes labelled
with units where the model knows them), ``to_pandas()`` (pandas is
optional, imported only when called), and keys that are valid Python
identifiers beside the toolkit's own (``Q_effort`` for ``Q.effort``).

Examples
--------
>>> import numpy as np
>>> class Table(SignalTable):
...     def __init__(self):
...         self.t = np.array([0.0, 1.0])
...     def signal_columns(self):
...         return {"Q.effort": np.array([1.0, 2.0])}
>>> Table()["Q_effort"]
array([1., 2.])
>>> Table().identifier_keys()
{'Q_effort': 'Q.effort'}
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .exceptions import ModelError

if TYPE_CHECKING:
    import pandas
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["SignalTable", "identifier_for"]

_NOT_IDENTIFIER = re.compile(r"\W")


def identifier_for(name: str) -> str:
    """A valid Python identifier for a result key (``"Q.effort"`` -> ``"Q_effort"``).

    Examples
    --------
    >>> identifier_for("Q.effort"), identifier_for("sd1.spring.flow"), identifier_for("lambda")
    ('Q_effort', 'sd1_spring_flow', 'lambda_')
    """
    text = _NOT_IDENTIFIER.sub("_", str(name))
    if not text or text[0].isdigit():
        text = "_" + text
    if keyword.iskeyword(text):
        text += "_"
    return text


class SignalTable:
    """Mixin for results holding named signals on the time grid ``self.t``.

    A subclass defines :meth:`signal_columns` (name -> array, in display
    order) and may set ``units`` (name -> unit text) and ``time_unit``.
    """

    units: dict[str, str] | None = None
    time_unit = "s"
    t: np.ndarray

    def signal_columns(self) -> dict[str, np.ndarray]:  # pragma: no cover - every subclass defines it
        """Every named signal: name -> array of ``len(self.t)`` samples."""
        raise NotImplementedError

    def identifier_keys(self) -> dict[str, str]:
        """Identifier aliases of the keys that are not identifiers: alias -> key."""
        out = {}
        for name in self.signal_columns():
            alias = identifier_for(name)
            if alias != name and alias not in out:
                out[alias] = name
        return out

    def __getitem__(self, name):
        return self.signal_columns()[self._resolve(name)]

    def _resolve(self, name):
        columns = self.signal_columns()
        if name in columns:
            return name
        alias = self.identifier_keys().get(name)
        if alias is not None:
            return alias
        raise KeyError(f"{name!r} (known: {', '.join(columns)})")

    def _unit_of(self, name, units=None):
        for table in (units, self.units):
            if table and name in table:
                return table[name]
        return None

    def plot(self, names: Sequence[str] | None = None, *, units: Mapping[str, str] | None = None,
             axes: Sequence[Axes] | Axes | None = None, title: str | None = None) -> Figure:
        """One panel per signal against time (matplotlib).

        Parameters
        ----------
        names : list of str, optional
            Signals to draw (default: all), by key or identifier alias.
        units : mapping name -> str, optional
            Units for the axis labels, over those the model knows.
        axes : sequence of matplotlib Axes, optional
            Where to draw (one per name); default: a new figure.
        title : str, optional

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import matplotlib; matplotlib.use("Agg")
        >>> import numpy as np
        >>> class Table(SignalTable):
        ...     t = np.linspace(0, 1, 5)
        ...     units = {"v": "m/s"}
        ...     def signal_columns(self):
        ...         return {"v": self.t ** 2}
        >>> fig = Table().plot()
        >>> fig.axes[0].get_ylabel()
        'v (m/s)'
        """
        import matplotlib.pyplot as plt

        columns = self.signal_columns()
        keys = list(columns) if names is None else [self._resolve(n) for n in _name_list(names)]
        if not keys:
            raise ModelError("plot: no signal to draw")
        if axes is None:
            fig, grid = plt.subplots(len(keys), 1, sharex=True, squeeze=False,
                                     figsize=(6.4, max(2.0, 1.6 * len(keys))))
            axes = list(grid[:, 0])
        else:
            axes = list(np.atleast_1d(axes))  # type: ignore[arg-type]  # numpy's stubs want arrays; Axes objects are fine
            if len(axes) != len(keys):
                raise ModelError(f"plot: {len(axes)} axes for {len(keys)} signals")
            fig = axes[0].figure  # type: ignore[assignment]  # given axes are on a Figure: a SubFigure has no tight_layout
        for ax, key in zip(axes, keys):
            ax.plot(self.t, np.broadcast_to(columns[key], np.shape(self.t)))
            unit = self._unit_of(key, units)
            ax.set_ylabel(f"{key} ({unit})" if unit else key)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel(f"t ({self.time_unit})")
        if title:
            axes[0].set_title(title)
        fig.tight_layout()
        return fig

    def to_pandas(self, *, identifiers: bool = False) -> pandas.DataFrame:
        """A pandas DataFrame indexed by time, one column per signal.

        Parameters
        ----------
        identifiers : bool
            Name the columns with identifier aliases (``Q_effort``).

        Raises
        ------
        ModelError
            If pandas is not installed (it is optional).

        Examples
        --------
        >>> import numpy as np
        >>> class Table(SignalTable):
        ...     t = np.array([0.0, 0.5])
        ...     def signal_columns(self):
        ...         return {"Q.flow": np.array([1.0, 3.0])}
        >>> Table().to_pandas(identifiers=True).columns.tolist()
        ['Q_flow']
        """
        try:
            import pandas
        except ImportError:
            raise ModelError("to_pandas needs pandas (pip install pandas)") from None
        columns = self.signal_columns()
        data = {(identifier_for(k) if identifiers else k): np.broadcast_to(v, np.shape(self.t))
                for k, v in columns.items()}
        return pandas.DataFrame(data, index=pandas.Index(np.asarray(self.t), name="t"))


def _name_list(names):
    if isinstance(names, str):
        raise ModelError(f"plot: names must be a list of signal names, not the string {names!r}")
    return list(names)
