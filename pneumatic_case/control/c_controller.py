"""The case study's flatness controller exported as C99, and run in the loop from Python.

:func:`controller_to_c` writes the complete sampled controller of
:class:`~pneumatic_case.control.controller.FlatnessController` (trajectory
derivatives and sensor readings in, valve voltages out) as a C99 module,
generated from the same symbolic description as the Python controller
(:func:`pneumatic_case.control.law_description.controller_law`: the velocity
filter, the estimates, the friction feedforward of every
``friction_compensation``, the feedback (23), the improved law's
integrators with conditional integration, the valve inversion (16) with its
guards or the law in the voltages, the clipping) by
:func:`inversion.sampled_law.sampled_law_to_c`; no part of the step is
written by hand here:

* a ``struct <prefix>_state`` (velocity-filter state, and for the improved
  law the integrators and the saturation flag of the anti-windup), an
  ``<prefix>_init(state, y0)`` and an ``int <prefix>_step(state, reference,
  y, P_P, P_N, out)``; no globals, no allocation; the status is 0 when every
  output is finite, else the 1-based index of the first that is not, in the
  order of ``struct <prefix>_output``;
* both routes (``route="flows"``: the law in the flows and (16) inverted;
  ``"voltages"``: the law derived in the voltages).

:class:`CompiledController` builds and loads it (system ``cc``, strict
flags) and has the Python controller's call signature, so
``simulate(scenario, controller=CompiledController(scenario))`` runs the C
code in the loop.  The command::

    python -m pneumatic_case.control.c_controller --out DIR [--law paper|improved] [--route flows|voltages]
        [--friction default|none|coulomb|smooth] [--duration S]

writes the C files and compares a closed-loop run of the compiled and the
Python controllers.

Examples
--------
>>> from pneumatic_case.bench.scenarios import figure7
>>> from pneumatic_case.control.controller import FlatnessController
>>> module = controller_to_c(FlatnessController(figure7(), law="paper"))
>>> print(module.prototypes["step"])  # doctest: +NORMALIZE_WHITESPACE
int pneumatic_controller_step(struct pneumatic_controller_state *state,
    const struct pneumatic_controller_reference *reference, double y, double P_P, double P_N,
    struct pneumatic_controller_output *out);
"""

import dataclasses
import os
import sys
import tempfile

import numpy as np

from bondgraph.commands import CommandParser, run_command
from bondgraph.exceptions import CodegenError, ModelError
from bondgraph.files import check_output_path
from inversion.ccodegen import CModule
from inversion.sampled_law import CompiledStep, sampled_law_to_c

from .controller import FlatnessController
from .law_description import OUTPUTS, REFERENCE, _bound_law

__all__ = ["ControllerModule", "controller_to_c", "CompiledController", "main"]


@dataclasses.dataclass(frozen=True)
class ControllerModule:
    """The generated controller: a :class:`~inversion.ccodegen.CModule` and its C API.

    Attributes
    ----------
    module : CModule
    prototypes : dict
        ``"init"`` and ``"step"``.
    names : dict
        C identifiers: ``state``, ``reference``, ``output`` (struct tags),
        ``init``, ``step`` (functions), and ``fields``: for each struct a
        dict label -> field identifier.
    filter_order : int
        Number of velocity-filter states.
    law : str
    generated : inversion.sampled_law.SampledLawModule
        The module as the sampled-law generator returned it (with the law's description).
    """

    module: CModule
    prototypes: dict
    names: dict
    filter_order: int
    law: str
    generated: object = None

    def write(self, directory):
        """Write ``<prefix>.h`` and ``<prefix>.c`` into *directory*; return both paths."""
        return self.module.write(directory)


def _law_expressions(params):
    """The controller's four expressions (q_P, q_N, K, acceleration) bound to *params*, and their arguments."""
    exprs, _, states = _bound_law(params)
    return exprs, states


#: Prefix of the C names and stem of the files by default.
DEFAULT_PREFIX = "pneumatic_controller"


def controller_to_c(controller, *, prefix=DEFAULT_PREFIX):
    """C99 module of a :class:`~pneumatic_case.control.controller.FlatnessController`.

    Parameters
    ----------
    controller : FlatnessController
        Its law (``"paper"`` or ``"improved"``), route, gains, parameters,
        velocity filter, friction compensation and valve model are compiled
        in: the C is generated from the description its Python step is
        generated from (``controller.step_law``).
    prefix : str
        Prefix of the C names and stem of the files.

    Returns
    -------
    ControllerModule

    Raises
    ------
    CodegenError
        An open-loop (feedforward) controller, a bad prefix.
    """
    if not isinstance(controller, FlatnessController):
        raise CodegenError(f"controller_to_c: expected a FlatnessController (got {type(controller).__name__})")
    if not controller.feedback:
        raise CodegenError("controller_to_c: the open-loop (feedback=False) controller has no C export")
    p, g = controller.params, controller.gains
    gains_text = ", ".join(f"{k} = {v!r}" for k, v in g.items())
    title = [f"Flatness-based position and stiffness controller of the electropneumatic cylinder ({controller.law} "
             f"law, {controller.route} route, friction compensation {controller.friction_compensation}).",
             "Inputs: the desired trajectory at the sample and the sensor readings (m, Pa).",
             f"Sampling period {p.Ts!r} s; gains {gains_text}."]
    generated = sampled_law_to_c(controller.step_law, prefix=prefix, title=title)
    order = sum(label.startswith("filter_") for label, _, _ in controller.step_law.states)
    return ControllerModule(generated.module, generated.prototypes, generated.names, order, controller.law,
                            generated)


class CompiledController:
    """The flatness controller compiled from C, with the call signature of :class:`FlatnessController`.

    Parameters
    ----------
    scenario, params, law, gains, valve_model, derivative_cutoff, friction_compensation, route, friction_smoothing
        As for :class:`~pneumatic_case.control.controller.FlatnessController`
        (which is built first: its description is the one compiled; it is
        kept as ``python_controller``).
    directory : path, optional
        Where the C files and the library go: a directory only its owner
        can write to (default: a private temporary directory, removed with
        the object).
    compiler : str, optional
        Default ``cc``.

    Examples
    --------
    >>> from pneumatic_case.bench.scenarios import figure7
    >>> ctrl = CompiledController(figure7(), law="paper")
    >>> ctrl.reset(-0.15)
    >>> d = {"y": -0.15, "v": 0.0, "a": 0.0, "j": 0.0, "K": 2500.0, "dK": 0.0}
    >>> u_P, u_N, info = ctrl(d, -0.15, 2.43e5, 2.66e5)
    >>> sorted(info)
    ['K_hat', 'a_hat', 'q_N', 'q_P', 'v_hat']
    """

    def __init__(self, scenario, params=None, *, law="paper", gains=None, valve_model=None, derivative_cutoff=60.0,
                 friction_compensation=None, directory=None, compiler=None, route="flows", friction_smoothing=None):
        options = {} if friction_smoothing is None else {"friction_smoothing": friction_smoothing}
        self.python_controller = FlatnessController(scenario, params, law=law, gains=gains, valve_model=valve_model,
                                                    derivative_cutoff=derivative_cutoff,
                                                    friction_compensation=friction_compensation, route=route,
                                                    **options)
        self.scenario = scenario
        self.params = self.python_controller.params
        self.law = law
        self.route = route
        self.gains = dict(self.python_controller.gains)
        self.exported = controller_to_c(self.python_controller)
        self._temporary = None
        if directory is None:
            self._temporary = tempfile.TemporaryDirectory(prefix="bgi-controller-")
            directory = self._temporary.name
        self.step = CompiledStep(self.exported.generated, directory, compiler=compiler)
        self.compiled = self.step.compiled
        self._started = False

    def reset(self, y0):
        """Start the velocity filter at rest at *y0* and empty the integrators (``<prefix>_init``)."""
        self.step.reset(float(y0))
        self._started = True

    def __call__(self, d, y, P_P, P_N):
        """Voltages ``(u_P, u_N)`` and the estimates used, like :meth:`FlatnessController.__call__`.

        Raises
        ------
        ModelError
            Before :meth:`reset`.
        NonFiniteResult
            When the C step reports a non-finite output.
        """
        if not self._started:
            raise ModelError("CompiledController: call reset(y0) before the first sample")
        uP, uN, qP, qN, K, v, a = self.step.step(d["y"], d["v"], d["a"], d["j"], d["K"], d["dK"], float(y),
                                                 float(P_P), float(P_N))
        return uP, uN, {"q_P": qP, "q_N": qN, "K_hat": K, "v_hat": v, "a_hat": a}


def compare(scenario, *, law="paper", duration=0.5, directory=None, plant_params=None, route="flows",
            friction_compensation=None, params=None):
    """Closed-loop runs with the compiled and the Python controllers.

    *law*, *route*, *friction_compensation* and *params* (the controller's
    knowledge) are those of both controllers.

    Returns
    -------
    dict
        ``python`` and ``compiled`` (the metrics of each run), ``max_voltage_difference_V``,
        ``max_position_difference_m``, ``runs`` (both runs).
    """
    from ..bench.simulation import metrics, simulate

    options = {"law": law, "route": route, "friction_compensation": friction_compensation}
    compiled = CompiledController(scenario, params, directory=directory, **options)
    common = {"duration": duration, "plant_params": plant_params, "params": params}
    run_c = simulate(scenario, controller=compiled, **common)
    run_py = simulate(scenario, controller=FlatnessController(scenario, params, **options), **common)
    du = max(float(np.max(np.abs(run_c[k] - run_py[k]))) for k in ("u_P", "u_N"))
    dy = float(np.max(np.abs(run_c["y"] - run_py["y"])))
    # the maximum errors leave out the convergence from the initial state, when the run is long enough
    window = {} if duration is None or duration > 0.6 else {"transient": 0.0}
    return {"python": metrics(run_py, **window), "compiled": metrics(run_c, **window), "max_voltage_difference_V": du,
            "max_position_difference_m": dy, "runs": (run_py, run_c), "controller": compiled}


def _run(args, out):
    from ..bench.scenarios import figure7, figure8

    scenario = {"fig7": figure7, "fig8": figure8}[args.scenario]()
    from ..bench.simulation import check_duration

    check_duration(args.duration, what="--duration")  # finite, > 0, a run that fits in memory
    # before the runs: the directory and both files it receives (no link followed, nothing special replaced)
    check_output_path(args.out, directory=True, files=[f"{DEFAULT_PREFIX}.h", f"{DEFAULT_PREFIX}.c"],
                      what="--out")
    os.makedirs(args.out, exist_ok=True)
    friction = {"default": None, "none": False, "coulomb": True, "smooth": "smooth"}[args.friction]
    # built in a private temporary directory
    result = compare(scenario, law=args.law, duration=args.duration, route=args.route, friction_compensation=friction)
    header, source = result["controller"].exported.write(args.out)
    out.write(f"wrote {header} and {source} ({args.law} law, {args.route} route, friction {args.friction})\n")
    out.write(f"closed loop, {args.scenario}, {args.duration:g} s: compiled vs Python controller\n")
    out.write("| metric | Python | compiled C |\n|---|---|---|\n")
    for key, value in result["python"].items():
        out.write(f"| {key} | {value} | {result['compiled'][key]} |\n")
    out.write(f"max |u_C - u_Python| = {result['max_voltage_difference_V']:.3g} V, "
              f"max |y_C - y_Python| = {result['max_position_difference_m']:.3g} m\n")
    return 0 if result["max_voltage_difference_V"] <= 1e-9 else 1


def build_parser():
    """The ``python -m pneumatic_case.control.c_controller`` command line."""
    parser = CommandParser(prog="python -m pneumatic_case.control.c_controller",
                           description="Write the case study's flatness controller as C99 and run the closed "
                                       "loop with the compiled controller beside the Python one.",
                           epilog="Exit status: 0 when the recorded voltages agree to 1e-9 V, 1 when they do "
                                  "not, 2 on an error (one line on standard error).")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory receiving the .h and .c files")
    parser.add_argument("--law", choices=("paper", "improved"), default="paper",
                        help="the paper's law (23) (default) or the improved law (integral action, friction "
                             "feedforward)")
    parser.add_argument("--route", choices=("flows", "voltages"), default="flows",
                        help="decouple in the mass flows then invert the valve model (default), or in the voltages")
    parser.add_argument("--friction", choices=("default", "none", "coulomb", "smooth"), default="default",
                        help="friction feedforward: the law's default (Coulomb for the improved law, none for the "
                             "paper's), none, the Coulomb level, or the smooth Coulomb/Stribeck law")
    parser.add_argument("--scenario", choices=("fig7", "fig8"), default="fig7",
                        help="the scenario of the paper's figure 7 (default) or 8")
    parser.add_argument("--duration", type=float, default=1.0, metavar="S", help="simulated seconds (default 1)")
    return parser


def main(argv=None):
    """Run the command; 0 when the compiled controller matches the Python one (1e-9 V), 1 if not, 2 on error."""
    return run_command(build_parser(), argv, lambda args: _run(args, sys.stdout))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
