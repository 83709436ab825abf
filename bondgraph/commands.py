"""What every command line of the project shares: one-line errors, exit status 2.

Examples
--------
>>> import argparse
>>> parser = argparse.ArgumentParser(prog="demo")
>>> _ = parser.add_argument("n", type=int)
>>> run_command(parser, ["3"], lambda args: args.n - 3)
0
"""

import argparse
import os
import sys

from .exceptions import BondGraphError

__all__ = ["STATUS_ERROR", "CONSOLE_SCRIPTS", "UsageError", "CommandParser", "command_name", "one_line",
           "run_command"]

#: Exit status of every error (bad input, unreadable file, usage).
STATUS_ERROR = 2


#: The console scripts of ``pyproject.toml``: script name -> the module it runs.
CONSOLE_SCRIPTS = {"bondgraph": "bondgraph", "bondgraph-inversion": "inversion"}


def command_name(module, argv0=None):
    """The command as the user ran it, for usage lines and error hints.

    A console script is named as typed (``bondgraph-inversion``); anything
    else (``python -m inversion``, a test runner, an embedding program) is
    ``python -m <module>``.

    Examples
    --------
    >>> command_name("inversion", "/venv/bin/bondgraph-inversion")
    'bondgraph-inversion'
    >>> command_name("inversion", "/venv/lib/python3.11/site-packages/inversion/__main__.py")
    'python -m inversion'
    >>> command_name("pneumatic_case", "bondgraph")
    'python -m pneumatic_case'
    """
    if argv0 is None:
        argv0 = sys.argv[0] if sys.argv and sys.argv[0] else ""
    name = os.path.basename(argv0)
    if CONSOLE_SCRIPTS.get(name) == module:
        return name
    return f"python -m {module}"


class UsageError(BondGraphError, ValueError):
    """A command line that cannot be understood (bad option, missing argument)."""


class CommandParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (:class:`UsageError`)."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def one_line(exc):
    """The message of *exc* on one line.

    Examples
    --------
    >>> one_line(ValueError("two\\nlines"))
    'two; lines'
    """
    text = str(exc).strip() or type(exc).__name__
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def run_command(parser, argv, run, *, errors=()):
    """Parse *argv* with *parser*, call ``run(args)`` and return the exit status.

    The project's own exceptions, ``OSError`` and the extra *errors* become
    one line on standard error, prefixed ``error:``, and status 2; argparse's
    own exits (``--help``, usage errors) keep their status.
    """
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else STATUS_ERROR
        return run(args)
    except (BondGraphError, *errors) as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
    except OSError as exc:
        where = f"'{exc.filename}': " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{exc.strerror or one_line(exc)}", file=sys.stderr)
    return STATUS_ERROR
