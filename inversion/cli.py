"""Command line: structural report and inverse-model code of a model file.

::

    python -m inversion report MODEL --inputs A,B --outputs C,D [--json]
                               [--output-expr [DETECTOR:]NAME=EXPR ...] [--at NAME=VALUE ...]
    python -m inversion codegen MODEL --inputs A,B --outputs C,D -o FILE.py
                                [--output-expr DETECTOR:NAME=EXPR ...] [--parameter NAME=VALUE ...]
                                [--free-parameters] [--no-check-finite]
    python -m inversion codegen MODEL --inputs A,B --outputs C,D --lang c -o DIR
                                [--c-arguments scalars|struct] [--forward] [--free-parameters]

``report`` prints the :class:`~inversion.analysis.StructuralReport` of the
request (or its JSON).  A request that is not invertible is an ordinary
answer: the report says ``invertible: false`` and why, with exit status 0.
``codegen`` derives the inverse model and writes it, atomically, as a
Python module that needs only numpy (:func:`inversion.codegen.inverse_to_source`):
``inverse_<model>``, ``zero_dynamics_<model>`` when the inverse is not flat
(same arguments), and model functions (``functions = ["phi"]``) as keyword
callables of both.

Exit status: 0 on success (whatever the verdict of ``report``); 2 when the
command line is wrong, the model file cannot be read, the model is invalid,
the inverse cannot be derived or the output file cannot be written.  Every
error is reported as one line on standard error, prefixed ``error:``.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
bondgraph-inversion ...
0
"""

import json
import math
import sys

from bondgraph import __version__
from bondgraph.commands import CommandParser, UsageError, command_name, one_line, run_command
from bondgraph.files import check_output_path

__all__ = ["main", "build_parser", "parse_names", "parse_assignment", "output_expressions"]

_STATUS_OK = 0
_STATUS_ERROR = 2


# the shared one-line usage errors of every command of the project
_UsageError = UsageError
_Parser = CommandParser


def parse_names(text, option):
    """A comma-separated list of names.

    Parameters
    ----------
    text : str
        E.g. ``"q_P, q_N"``.
    option : str
        The option the text came from, for messages.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        If a name is empty or repeated.

    Examples
    --------
    >>> parse_names("q_P, q_N", "--inputs")
    ['q_P', 'q_N']
    >>> parse_names("y,,K", "--outputs")
    Traceback (most recent call last):
    ...
    ValueError: --outputs: empty name in 'y,,K' (write names separated by commas)
    """
    names = [part.strip() for part in text.split(",")]
    if any(not name for name in names):
        raise ValueError(f"{option}: empty name in {text!r} (write names separated by commas)")
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ValueError(f"{option}: {', '.join(repeated)} given more than once")
    return names


def parse_assignment(text, option):
    """Split ``NAME=VALUE`` at its first ``=``.

    Examples
    --------
    >>> parse_assignment("K = k*(P_P + P_N)", "--output-expr")
    ('K', 'k*(P_P + P_N)')
    >>> parse_assignment("K", "--output-expr")
    Traceback (most recent call last):
    ...
    ValueError: --output-expr: expected NAME=VALUE (got 'K')
    """
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise ValueError(f"{option}: expected NAME=VALUE (got {text!r})")
    if not name.isidentifier():
        raise ValueError(f"{option}: {name!r} is not a valid name")
    return name, value


def _load_model(path):
    from bondgraph.io import load

    return load(path)


def _names(args):
    try:
        return parse_names(args.inputs, "--inputs"), parse_names(args.outputs, "--outputs")
    except ValueError as exc:
        raise _UsageError(str(exc)) from None


def output_expressions(texts, outputs, option="--output-expr"):
    """The ``--output-expr [DETECTOR:]NAME=EXPR`` options of ``report`` and ``codegen``, checked.

    One syntax and one meaning in both commands: the output *NAME* is the
    function *EXPR* of the model's states, signals and parameters.  With
    ``DETECTOR:``, the detector *DETECTOR* of ``--outputs`` is imposed on
    the bicausal graph and then replaced by *NAME* (as the case study
    imposes a chamber pressure, then the stiffness); without it, *NAME* is
    itself one of ``--outputs``.

    Returns
    -------
    list of (str or None, str, str)
        ``(detector, name, expression)`` in the order given.

    Examples
    --------
    >>> output_expressions(["P_N:K = k*P_N", "y=x"], ["P_N", "y"])
    [('P_N', 'K', 'k*P_N'), (None, 'y', 'x')]
    >>> output_expressions(["K=1"], ["y"])
    Traceback (most recent call last):
    ...
    bondgraph.commands.UsageError: --output-expr: 'K' is not one of --outputs (y); write DETECTOR:K=EXPR to replace a detector of --outputs
    """
    found, names, replaced = [], set(), set()
    for text in texts:
        head, sep, expr = text.partition("=")
        detector, colon, name = head.rpartition(":") if ":" in head else ("", "", head)
        detector, name, expr = detector.strip(), name.strip(), expr.strip()
        if not (sep and name and expr) or (colon and not detector):
            raise _UsageError(f"{option}: expected [DETECTOR:]NAME=EXPR (got {text!r})")
        if not name.isidentifier():
            raise _UsageError(f"{option}: {name!r} is not a valid name")
        if name in names:
            raise _UsageError(f"{option}: '{name}' defined more than once")
        if colon:
            if detector not in outputs:
                raise _UsageError(f"{option}: '{detector}' is not one of --outputs ({', '.join(outputs)})")
            if detector in replaced:
                raise _UsageError(f"{option}: '{detector}' replaced more than once")
            replaced.add(detector)
        elif name not in outputs:
            raise _UsageError(f"{option}: '{name}' is not one of --outputs ({', '.join(outputs)}); "
                              f"write DETECTOR:{name}=EXPR to replace a detector of --outputs")
        names.add(name)
        found.append((detector or None, name, expr))
    return found


def _report(args, out):
    from .analysis import analyze

    inputs, outputs = _names(args)
    expressions = {}
    for detector, name, value in output_expressions(args.output_expr, outputs):
        if detector is not None:  # analysed as the expression output in the detector's place
            outputs = [name if o == detector else o for o in outputs]
        expressions[name] = value
    bg = _load_model(args.model)
    parsed = {name: bg.expression(value, f"output '{name}'") for name, value in expressions.items()}
    at = {}
    for text in args.at:
        try:
            name, value = parse_assignment(text, "--at")
            at[name] = float(value)
        except ValueError as exc:
            message = str(exc) if str(exc).startswith("--at") else \
                f"--at: the value of '{name}' must be a number (got {value!r})"
            raise _UsageError(message) from None
    report = analyze(bg, inputs, outputs, expression_outputs=parsed, at=at if args.at else None)
    if args.json:
        out.write(json.dumps(report.as_dict(), indent=2) + "\n")
    else:
        out.write(str(report) + "\n")
    return _STATUS_OK


def _signals(inverse):
    """``F from Fs (order 2), known input v_b (order 1)``: what the generated code computes and takes."""
    text = (f"{', '.join(inverse.inputs)} from "
            f"{', '.join(f'{o} (order {k})' for o, k in inverse.orders.items())}")
    known = [f"{d} (order {k})" for d, k in inverse.known_input_orders.items() if k >= 0]
    if known:
        text += f", known input{'s' if len(known) > 1 else ''} {', '.join(known)}"
    return text


def _codegen(args, out):
    from .codegen import inverse_to_source
    from .inverse import invert

    inputs, outputs = _names(args)
    _check_language_options(args)
    for text in args.with_output:  # the older spelling of --output-expr DETECTOR:NAME=EXPR
        if "=" in text and ":" not in text.partition("=")[0]:
            raise _UsageError(f"--with-output: expected OLD:NEW=EXPR (got {text!r})")
    changes = output_expressions(args.output_expr + args.with_output, outputs)
    plain = [name for detector, name, _ in changes if detector is None]
    if plain:
        raise _UsageError(f"--output-expr: codegen derives the inverse through a detector: name the "
                          f"detector of --outputs that {plain[0]} replaces (DETECTOR:{plain[0]}=EXPR)")
    parameters = {}
    for text in args.parameter:
        try:
            name, value = parse_assignment(text, "--parameter")
            parameters[name] = float(value)
            if not math.isfinite(parameters[name]):
                raise _UsageError(f"--parameter: the value of '{name}' must be a finite number (got {value!r})")
        except ValueError as exc:
            message = str(exc) if str(exc).startswith("--parameter") else \
                f"--parameter: the value of '{name}' must be a number (got {value!r})"
            raise _UsageError(message) from None
    if args.output != "-":  # before any work; never onto the model file
        check_output_path(args.output, inputs=[args.model], directory=args.lang == "c", what="-o")
    bg = _load_model(args.model)
    if args.lang == "c" and args.output != "-":  # each file it receives, before the inversion
        from .ccodegen import c_file_names

        check_output_path(args.output, inputs=[args.model], directory=True, files=c_file_names(bg.name),
                          what="-o")
    inverse = invert(bg, inputs, outputs)
    for old, new, expr in changes:
        inverse = inverse.with_output(old, expr, new)
    if args.lang == "c":
        return _codegen_c(args, bg, inverse, parameters, out)
    target = None if args.output == "-" else args.output
    try:
        text = inverse_to_source(inverse, target, parameters=parameters or None,
                                 bind_parameters=not args.free_parameters,
                                 check_finite=not args.no_check_finite)
    except OSError as exc:  # name the file asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror or one_line(exc), target) from None
    if target is None:
        out.write(text)
    else:
        zero_dynamics = (f"; zero dynamics of {', '.join(map(str, inverse.zero_dynamics))} beside it"
                         if inverse.zero_dynamics else "")
        out.write(f"wrote {target}: inverse of {bg.name!r}, {_signals(inverse)}{zero_dynamics}\n")
    return _STATUS_OK


def _check_language_options(args):
    """Options that belong to the other language, refused before any work (never silently ignored)."""
    if args.lang == "c":
        if args.output == "-":
            raise _UsageError("--lang c: -o must name a directory (it receives a .h and a .c file)")
        if args.no_check_finite:
            raise _UsageError("--lang c: the C functions always report non-finite results in their status; "
                              "--no-check-finite applies to --lang python")
        return
    for given, option in ((args.forward, "--forward"), (args.c_arguments != "scalars", "--c-arguments")):
        if given:
            raise _UsageError(f"{option} applies to --lang c only")


def _codegen_c(args, bg, inverse, parameters, out):
    """``codegen --lang c``: ``<stem>.h`` and ``<stem>.c`` into the directory ``-o``."""
    import os

    from .ccodegen import inverse_to_c

    module = inverse_to_c(inverse, parameters="struct" if args.free_parameters else "compiled",
                          arguments=args.c_arguments, include_forward=args.forward,
                          parameter_values=parameters or None)
    if os.path.exists(args.output) and not os.path.isdir(args.output):
        raise _UsageError(f"--lang c: -o {args.output!r} is a file, not a directory")
    os.makedirs(args.output, exist_ok=True)
    header, source = module.write(args.output)
    out.write(f"wrote {header} and {source}: inverse of {bg.name!r}, {_signals(inverse)}\n")
    return _STATUS_OK


_OUTPUT_EXPR_HELP = (
    "an output NAME that is a function EXPR of the states, signals and parameters rather than a "
    "detector, e.g. 'K=k*(S_P**2*P_P/V_P + ...)'; NAME is one of --outputs, or with 'DETECTOR:' it "
    "replaces that detector of --outputs (e.g. 'pressure_N:K=...', as the case study imposes the "
    "stiffness); the same syntax in report and codegen; repeat for several")


def _request_arguments(command):
    command.add_argument("model", metavar="MODEL", help="model file (TOML, see docs/model_format.md)")
    command.add_argument("--inputs", required=True, metavar="A,B",
                         help="inputs to determine: sources, by element or input-signal name, "
                              "separated by commas")
    command.add_argument("--outputs", required=True, metavar="C,D",
                         help="outputs to impose: detectors (or names given by --output-expr), "
                              "separated by commas, as many as inputs")


def build_parser():
    """The :mod:`argparse` parser of the ``python -m inversion`` command."""
    parser = _Parser(
        prog=command_name("inversion"),
        description="Structural analysis and bicausal inversion of bond-graph model files.",
        epilog="Exit status: 0 success (a request that is not invertible is a normal answer of "
               "'report'), 2 usage error, unreadable file, invalid model or any other error; "
               "errors are one line on standard error, prefixed 'error:'.",
    )
    parser.add_argument("--version", action="version", version=f"bondgraph-inversion {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     title="commands")

    report = commands.add_parser(
        "report",
        help="can these inputs track these outputs? paths, orders, flatness, inverse",
        description="Analyse whether the --outputs of MODEL can be tracked with its --inputs: "
                    "least-order causal paths, a set of disjoint paths of least total order, "
                    "structural invertibility (with the bottleneck when there is none), "
                    "flatness and zero dynamics, relative degrees by Lie derivatives, the "
                    "valid pairings, and the inverse model when the outputs are detectors.",
    )
    _request_arguments(report)
    report.add_argument("--json", action="store_true",
                        help="print the report as a JSON object (keys n_states, inputs, outputs, "
                             "paths, total_order, invertible, flat, zero_dynamics_dimension, "
                             "zero_dynamics_storage, pairings, reason, lie, inverse, units (name -> unit), "
                             "intermediates ([name, definition] of the named values the expressions "
                             "use, in causal order; empty for most models), ...)")
    report.add_argument("--output-expr", action="append", default=[], metavar="[DETECTOR:]NAME=EXPR",
                        help=_OUTPUT_EXPR_HELP)
    report.add_argument("--at", action="append", default=[], metavar="NAME=VALUE",
                        help="an operating point: a constant value for an output, a known input, a "
                             "parameter (override) or a free zero-dynamics state; repeat for each. "
                             "The report then gives the equilibrium (inputs, every state), the "
                             "zero-dynamics eigenvalues and the minimum-phase verdict (JSON key "
                             "operating_point)")
    report.set_defaults(run=_report)

    codegen = commands.add_parser(
        "codegen",
        help="write the inverse model as a numpy-only Python module",
        description="Derive the inverse model of MODEL (the --inputs as functions of the "
                    "--outputs and their derivatives) and write it as a standalone Python "
                    "module that needs only numpy.  The file is written atomically: a "
                    "temporary file renamed over FILE, so FILE is never half written.",
    )
    _request_arguments(codegen)
    codegen.add_argument("-o", "--output", required=True, metavar="FILE.py",
                         help="the module to write ('-' prints it on standard output)")
    codegen.add_argument("--output-expr", action="append", default=[], metavar="DETECTOR:NAME=EXPR",
                         help=_OUTPUT_EXPR_HELP + " (codegen: DETECTOR: is required, the inverse is "
                              "derived with it imposed, then NAME replaces it)")
    codegen.add_argument("--with-output", action="append", default=[], metavar="OLD:NEW=EXPR",
                         help="the older spelling of --output-expr OLD:NEW=EXPR")
    codegen.add_argument("--parameter", action="append", default=[], metavar="NAME=VALUE",
                         help="numeric value of a model parameter, overriding the model file's "
                              "default; repeat for several")
    codegen.add_argument("--free-parameters", action="store_true",
                         help="leave the parameters as trailing arguments of the generated "
                              "function instead of binding their values")
    codegen.add_argument("--no-check-finite", action="store_true",
                         help="do not check the results for NaN and infinity (by default the "
                              "generated function raises FloatingPointError on them)")
    codegen.add_argument("--lang", choices=("python", "c"), default="python",
                         help="python (default): a numpy module; c: a C99 header and source, "
                              "-o naming the directory that receives MODEL.h and MODEL.c "
                              "(--free-parameters: parameters passed in a struct)")
    codegen.add_argument("--c-arguments", choices=("scalars", "struct"), default="scalars",
                         help="--lang c: the C functions take double arguments (default) or one "
                              "const struct with named fields")
    codegen.add_argument("--forward", action="store_true",
                         help="--lang c: also write the forward state equations (state rates, "
                              "detector outputs)")
    codegen.set_defaults(run=_codegen)
    return parser


def main(argv=None):
    """Run the ``python -m inversion`` command; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 success, 2 any error.
    """
    return run_command(build_parser(), argv, lambda args: args.run(args, sys.stdout))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
