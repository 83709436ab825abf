"""Command line: check a model file, print its state equations, draw it.

::

    python -m bondgraph check MODEL [--json] [--units]
    python -m bondgraph library
    python -m bondgraph equations MODEL [--latex | --json]
    python -m bondgraph draw MODEL -o FILE.dot|.svg|.png|.pdf [--no-causality] [--dpi N]

Exit status: 0 on success; 1 when ``check`` finds causal conflicts; 2 when
the command line is wrong, the model file cannot be read, the model is
invalid or any other error of the toolkit occurs.  Errors are reported as
one line on standard error, prefixed ``error:``.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
bondgraph ...
0
"""

import json
import sys

from . import __version__
from .causality import assign_causality
from .equations import state_equations
from .commands import CommandParser, command_name, run_command
from .files import check_output_path

__all__ = ["main", "build_parser", "format_check"]

_STATUS_OK = 0
_STATUS_CONFLICTS = 1
_STATUS_ERROR = 2


def _load_model(path):
    from .io import load

    return load(path)


def format_check(ca):
    """The human-readable report of ``check`` for a causal assignment.

    Parameters
    ----------
    ca : CausalAssignment

    Returns
    -------
    str

    Examples
    --------
    >>> from bondgraph import BondGraph, Se, R, C, OneJunction, assign_causality
    >>> bg = BondGraph("rc"); bg.add(Se("u"), OneJunction("J"), R("R1"), C("C1"))
    >>> for a, b in [("u", "J"), ("J", "R1"), ("J", "C1")]: _ = bg.connect(a, b)
    >>> print(format_check(assign_causality(bg)))
    model 'rc': 4 elements, 3 bonds
      states (1): q_C1
      integral causality: C1
      derivative causality: none
      algebraic loops: none
      conflicts: none
    """
    s = ca.summary()
    bg = ca.graph
    lines = [f"model {bg.name!r}: {len(bg)} elements, {len(bg.bonds)} bonds"]
    if bg.instances:
        lines.append("  instances: " + ", ".join(f"{i.name} ({i.part.name})" for i in bg.instances.values()))
    if bg.units:
        shown = [f"{name} [{unit}]" for name, unit in bg.units.items()]
        lines.append(f"  units: {', '.join(shown)}")
    lines.append(f"  states ({len(s['states'])}): {', '.join(s['states']) or 'none'}")
    lines.append(f"  integral causality: {', '.join(s['integral']) or 'none'}")
    lines.append(f"  derivative causality: {', '.join(s['derivative']) or 'none'}")
    if s["dependent_states"]:
        lines.append(f"  dependent states: {', '.join(s['dependent_states'])}")
    if s["bicausal_bonds"]:
        lines.append(f"  bicausal bonds: {', '.join(s['bicausal_bonds'])}")
    if s["algebraic_loops"]:
        lines.append(f"  algebraic loops ({len(s['algebraic_loops'])}):")
        lines.extend(f"    {', '.join(loop)}" for loop in s["algebraic_loops"])
    else:
        lines.append("  algebraic loops: none")
    if s["conflicts"]:
        lines.append(f"  conflicts ({len(s['conflicts'])}):")
        lines.extend(f"    {c}" for c in s["conflicts"])
    else:
        lines.append("  conflicts: none")
    return "\n".join(lines)


def _check(args, out):
    bg = _load_model(args.model)
    if getattr(args, "units", False):
        from .units import check_units

        problems = check_units(bg)
        if args.json:
            out.write(json.dumps({"model": bg.name, "units": problems, "ok": not problems}, indent=2) + "\n")
        else:
            out.write(f"model {bg.name!r}: units of {len(bg.units)} parameter(s) given\n")
            out.write("".join(f"  {p}\n" for p in problems) or "  every law is dimensionally consistent\n")
        return _STATUS_CONFLICTS if problems else _STATUS_OK
    ca = assign_causality(bg, on_conflict="report")
    if args.json:
        data = {"model": bg.name}
        data.update(ca.summary())
        # as the command's contract says: "states" names the storage elements in
        # integral causality; their state variables are under "state_variables"
        data["state_variables"] = data["states"]
        data["states"] = list(ca.integral)
        data["ok"] = not ca.conflicts
        if bg.instances:
            data["instances"] = {i.name: i.part.name for i in bg.instances.values()}
        if bg.units:
            data["units"] = dict(bg.units)
        out.write(json.dumps(data, indent=2) + "\n")
    else:
        out.write(format_check(ca) + "\n")
    return _STATUS_CONFLICTS if ca.conflicts else _STATUS_OK


def _equations(args, out):
    bg = _load_model(args.model)
    eqs = state_equations(bg)
    if args.json:
        out.write(json.dumps(eqs.as_dict(), indent=2) + "\n")
    elif args.latex:
        out.write(eqs.latex() + "\n")
    else:
        out.write(str(eqs) + "\n")
    return _STATUS_OK


def _draw(args, out):
    from .draw import render

    check_output_path(args.output, inputs=[args.model], what="-o")
    bg = _load_model(args.model)
    render(bg, args.output, not args.no_causality, args.format, rankdir=args.rankdir,
           show_variables=args.show_variables, dpi=args.dpi)
    return _STATUS_OK


def _library(args, out):
    from .library import listing

    out.write(listing() + "\n")
    return _STATUS_OK


def build_parser():
    """The :mod:`argparse` parser of the ``bondgraph`` command."""
    parser = CommandParser(
        prog=command_name("bondgraph"),
        description="Check bond-graph model files, derive their state equations, draw them.",
        epilog="Exit status: 0 success, 1 causal conflicts found by 'check', "
               "2 usage error, unreadable file or invalid model.",
    )
    parser.add_argument("--version", action="version", version=f"bondgraph {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     title="commands")

    check = commands.add_parser(
        "check",
        help="validate a model and summarise its causality",
        description="Validate MODEL, assign causality (SCAP) and list the states, the storage "
                    "elements in derivative causality, the algebraic loops and the causal "
                    "conflicts.  Exit status 1 if there are conflicts.",
    )
    check.add_argument("model", metavar="MODEL", help="model file (TOML)")
    check.add_argument("--json", action="store_true",
                       help="print a JSON object: states (storage elements in integral causality), "
                            "state_variables, derivative (storage elements in derivative "
                            "causality), dependent_states, algebraic_loops, conflicts, ...")
    check.add_argument("--units", action="store_true",
                       help="check instead that every law is dimensionally consistent with the "
                            "units of the parameters (needs pint: the [units] extra); exit status 1 "
                            "names the laws that are not")
    check.set_defaults(run=_check)

    library = commands.add_parser(
        "library",
        help="list the parts of the component library",
        description="List every part of bondgraph.library with a one-line description, its ports "
                    "and its parameters with their defaults and units.",
    )
    library.set_defaults(run=_library)

    equations = commands.add_parser(
        "equations",
        help="print the state equations of a model",
        description="Derive the state equations dx/dt = f(x, u) and the detector outputs of MODEL.",
    )
    equations.add_argument("model", metavar="MODEL", help="model file (TOML)")
    style = equations.add_mutually_exclusive_group()
    style.add_argument("--latex", action="store_true", help="print a LaTeX 'aligned' block")
    style.add_argument("--json", action="store_true",
                       help="print a JSON object (keys states, inputs, parameters, rhs, outputs, "
                            "...; expressions as sympy-parsable strings)")
    equations.set_defaults(run=_equations)

    draw = commands.add_parser(
        "draw",
        help="draw a model with its causal strokes",
        description="Draw MODEL with Graphviz.  A '.dot' file needs nothing else; SVG, PNG and "
                    "PDF need the Graphviz 'dot' program on PATH.",
    )
    draw.add_argument("model", metavar="MODEL", help="model file (TOML)")
    draw.add_argument("-o", "--output", required=True, metavar="FILE",
                      help="output file; its suffix (.dot, .gv, .svg, .png, .pdf) gives the format")
    draw.add_argument("--format", choices=("dot", "svg", "png", "pdf"), default=None,
                      help="output format, overriding the suffix of FILE")
    draw.add_argument("--no-causality", action="store_true",
                      help="draw the bonds without causal strokes (no causality is assigned)")
    draw.add_argument("--dpi", type=float, default=None, metavar="N",
                      help="resolution of a PNG drawing in dots per inch (Graphviz's default: 96)")
    draw.add_argument("--rankdir", choices=("LR", "RL", "TB", "BT"), default="LR",
                      help="layout direction (default: LR)")
    draw.add_argument("--show-variables", action="store_true",
                      help="label bonds with their effort and flow, storage elements with their states")
    draw.set_defaults(run=_draw)
    return parser


def main(argv=None):
    """Run the ``bondgraph`` command; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 success, 1 conflicts found by ``check``, 2 any error.
    """
    return run_command(build_parser(), argv, lambda args: args.run(args, sys.stdout))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
