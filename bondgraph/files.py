"""Files: the output policy (checked paths, atomic writing) and regular-file reading.

Shared by every command and library call that reads or writes a file, so
that there is one output policy:

* an output is written only inside the folder the user named: a symbolic
  link at the output's name (dangling or not) is **replaced** by the new
  file, never followed, so nothing outside the folder is created or
  overwritten;
* a directory, FIFO, socket or device is never written over (refused);
* no output is one of the inputs of the same command (``codegen -o .`` with
  a model file named like its own output), nor another output;
* every output is checked before any work (:func:`check_output_path`,
  :func:`check_distinct_outputs`), and written by :func:`write_atomic`.

The functions:

* :func:`write_atomic`: a file is written to a new temporary name in the
  same directory (``O_CREAT | O_EXCL | O_NOFOLLOW``), flushed to disk, then
  renamed over the target with :func:`os.replace`: readers see the old file
  or the new one, never a half-written one, and a failure leaves the old
  file intact and no temporary file behind.
* :func:`check_output_path`: before any work, a command checks that each
  output can be written and is none of its inputs (``codegen -o
  model.toml`` must not replace the model with Python).
* :func:`read_regular_file`: an input that is not a regular file (a FIFO,
  a device, a directory, a socket) is refused before it is read, so that
  reading can never block.

Examples
--------
>>> import os, tempfile
>>> path = os.path.join(tempfile.mkdtemp(), "out.txt")
>>> write_atomic(path, "hello\\n")
>>> open(path).read()
'hello\\n'
"""

import contextlib
import os
import secrets
import stat

from .arguments import require_path
from .exceptions import BondGraphError

__all__ = ["OutputPathError", "check_output_path", "check_output_option", "check_distinct_outputs",
           "read_regular_file", "write_atomic"]


class OutputPathError(BondGraphError, ValueError):
    """An output path that cannot or must not be written (checked before any work)."""


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"))


def _kind(mode):
    """What a file of *mode* is, in words, when it is not a regular file."""
    return next((what for test, what in _KINDS if test(mode)), "not a regular file")


def _same_file(a, b):
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _lstat(path):
    """``os.lstat(path)``, or None when nothing is there."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def _refuse_special(text, info, what):
    """Refuse an existing entry that is neither a regular file nor a symbolic link."""
    if info is not None and not (stat.S_ISREG(info.st_mode) or stat.S_ISLNK(info.st_mode)):
        raise OutputPathError(f"{what} {text!r} is {_kind(info.st_mode)}, not a regular file: "
                              "refusing to replace it")


def _plain_name(name, what):
    text = os.fsdecode(os.fspath(name))
    if not text or os.path.basename(text) != text or text in (".", ".."):
        raise OutputPathError(f"{what}: {text!r} is not a plain file name")
    return text


def check_output_path(path, *, inputs=(), directory=False, files=(), what="output"):
    """Check, before any work, that *path* can be written and is no input.

    This is the first half of the output policy (the second is
    :func:`write_atomic`): an output is written only inside the folder the
    user named, never through a symbolic link (a link at the output's name
    is replaced by the new file; what it points to is left alone), never
    over a directory, FIFO, socket or device, never over one of the
    command's inputs.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or, with *directory*, the directory) to be written.
    inputs : iterable of str or os.PathLike
        Files the command reads: no output may be one of them (the same file
        by :func:`os.path.samefile`: a symbolic or hard link counts).
    directory : bool
        *path* is a directory that will be created if needed (its nearest
        existing ancestor must be a writable directory).  The directory
        itself may be a symbolic link: the user named it.
    files : iterable of str
        With *directory*: the plain file names the command will write in it,
        each checked as an output file.
    what : str
        How messages name *path*, e.g. ``"-o"`` or ``"--json"``.

    Raises
    ------
    OutputPathError
        Naming *what* and *path*: empty, one of the inputs, an existing
        directory (for a file) or a non-directory (for a directory), a
        FIFO, device or socket, or in a missing or read-only directory.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> model = os.path.join(folder, "model.toml"); _ = open(model, "w").write("x")
    >>> check_output_path(os.path.join(folder, "inverse.py"), inputs=[model])
    >>> check_output_path(model, inputs=[model], what="-o")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondgraph.files.OutputPathError: -o '...model.toml' is the input file '...model.toml': refusing to overwrite it
    >>> check_output_path(folder, directory=True, files=["model.toml"], inputs=[model], what="-o")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    bondgraph.files.OutputPathError: -o '...model.toml' is the input file '...model.toml': refusing to overwrite it
    """
    text = require_path(path, what, error=OutputPathError)
    inputs = [os.fspath(source) for source in inputs]
    names = [_plain_name(name, what) for name in files]
    if not directory:
        if names:
            raise OutputPathError(f"{what}: file names are given only for an output directory")
        for source in inputs:
            if _same_file(text, source):
                raise OutputPathError(f"{what} {text!r} is the input file {os.fsdecode(source)!r}: "
                                      "refusing to overwrite it")
    try:
        info = os.stat(text) if directory else _lstat(text)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OutputPathError(f"{what} {text!r}: {exc.strerror or exc}") from None
    mode = info.st_mode if info is not None else None
    if mode is not None:
        if directory and not stat.S_ISDIR(mode):
            kind = "a file" if stat.S_ISREG(mode) else _kind(mode)
            raise OutputPathError(f"{what} {text!r} is {kind}, not a directory")
        if not directory:
            _refuse_special(text, info, what)
        parent = text if directory else os.path.dirname(os.path.abspath(text))
    else:
        parent = os.path.dirname(os.path.abspath(text))
        if directory:  # created with its missing parents: find what exists
            while parent and not os.path.exists(parent) and os.path.dirname(parent) != parent:
                parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        missing = "is not a directory" if os.path.exists(parent) else "does not exist"
        raise OutputPathError(f"{what} {text!r}: {parent!r} {missing}")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {text!r}: the directory {parent!r} is not writable")
    if directory and mode is not None:
        for name in names:
            check_output_path(os.path.join(text, name), inputs=inputs, what=what)


def check_output_option(parser, path, what="--json"):
    """Check, before any work, the output file a command-line option names; refuse it as a usage error.

    :func:`check_output_path` for a script's own option (the benchmarks'
    ``--json``): an output it must not write ends the script through
    ``parser.error`` (the message on standard error, exit status 2), like
    any other bad option.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The script's parser, which reports the refusal.
    path : str, os.PathLike or None
        The option's value; None or empty (the option not given): nothing to check.
    what : str
        The option, as messages name it.

    Examples
    --------
    >>> import argparse, tempfile
    >>> parser = argparse.ArgumentParser(prog="bench")
    >>> check_output_option(parser, None)              # no --json: nothing to check
    >>> check_output_option(parser, tempfile.mkdtemp())  # a directory is never written over
    Traceback (most recent call last):
    ...
    SystemExit: 2
    """
    if not path:
        return
    try:
        check_output_path(path, what=what)
    except OutputPathError as exc:
        parser.error(str(exc))


def check_distinct_outputs(outputs):
    """Refuse two outputs of one command that are the same file.

    Parameters
    ----------
    outputs : iterable of (str, path)
        ``(what, path)`` for each output file (how messages name it, and
        where it goes).

    Raises
    ------
    OutputPathError
        Naming both outputs.

    Examples
    --------
    >>> check_distinct_outputs([("--json", "out/a.json"), ("figure", "out/a.png")])
    >>> check_distinct_outputs([("--json", "out/a.png"), ("figure", "out/./a.png")])
    Traceback (most recent call last):
    ...
    bondgraph.files.OutputPathError: figure 'out/./a.png' is also the --json 'out/a.png': two outputs cannot be one file
    """
    seen = []
    for what, path in outputs:
        text = os.fsdecode(os.fspath(path))
        key = os.path.normcase(os.path.abspath(text))
        for other_what, other, other_key in seen:
            if key == other_key or _same_file(text, other):
                raise OutputPathError(f"{what} {text!r} is also the {other_what} {other!r}: "
                                      "two outputs cannot be one file")
        seen.append((what, text, key))


def read_regular_file(path, *, max_size, error=OSError):
    """The bytes of the regular file *path*, at most *max_size* of them.

    The file is checked with :func:`os.stat` before it is opened, opened
    with ``O_NONBLOCK`` (a FIFO put in its place meanwhile cannot block the
    open) and checked again on the open descriptor.

    Parameters
    ----------
    path : str or os.PathLike
    max_size : int
        At most this many bytes are read (read one more to detect a file
        that is too large).
    error : type
        Exception class raised, with a message naming *path*, for a path
        that is not a regular file.

    Raises
    ------
    error
        If *path* is a directory, FIFO, socket or device.
    OSError
        If it does not exist or cannot be read.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> read_regular_file(folder, max_size=10, error=ValueError)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: '...' is a directory, not a regular file
    """
    name = os.fsdecode(os.fspath(path))
    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):
        raise error(f"{name!r} is {_kind(mode)}, not a regular file")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    flags |= getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    descriptor = os.open(path, flags)
    with os.fdopen(descriptor, "rb") as handle:
        mode = os.fstat(handle.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise error(f"{name!r} is {_kind(mode)}, not a regular file")
        return handle.read(max_size)


def _write_all(handle, data):
    handle.write(data)


#: Flags of the temporary file: a new file (never an existing one, never through a link).
_CREATE_FLAGS = (os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
                 | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0))


def _temporary_name(directory, base):
    return os.path.join(directory, f".{base[:180]}.{secrets.token_hex(6)}.tmp")


def write_atomic(path, data, *, write=None):
    """Write *data* (str or bytes) to *path* atomically, never through a link.

    The bytes go to a new temporary file in the directory of *path*
    (created with ``O_CREAT | O_EXCL | O_NOFOLLOW``), are flushed to disk,
    and the file is renamed over *path* with :func:`os.replace`: readers see
    the old file or the new one, never a half-written one, and a failure
    leaves the old file intact and no temporary file behind.

    Parameters
    ----------
    path : str or os.PathLike
        The target.  A symbolic link there (dangling or not) is replaced by
        the new file; what it pointed to is not touched.  An existing regular
        file keeps its permissions.  A directory, FIFO, socket or device is
        refused, also when one appears while the data is written.
    data : str or bytes
        Text is encoded as UTF-8.
    write : callable(handle, bytes), optional
        The function that writes the bytes (a seam for tests).

    Raises
    ------
    OutputPathError
        If *path* is a directory, FIFO, socket or device.
    OSError
        Naming *path* (not the temporary file) when it cannot be written.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> outside = os.path.join(tempfile.mkdtemp(), "precious.txt")
    >>> _ = open(outside, "w").write("keep me")
    >>> os.symlink(outside, os.path.join(folder, "out.txt"))
    >>> write_atomic(os.path.join(folder, "out.txt"), "new")
    >>> open(outside).read(), os.path.islink(os.path.join(folder, "out.txt"))
    ('keep me', False)
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    write = _write_all if write is None else write
    text = require_path(path, "output", error=OutputPathError)
    target = os.path.abspath(text)
    directory, base = os.path.split(target)
    if not base:
        raise OutputPathError(f"output {text!r}: not a file name")
    existing = _lstat(target)
    _refuse_special(text, existing, "output")
    regular = existing is not None and stat.S_ISREG(existing.st_mode)
    temporary = _temporary_name(directory, base)
    try:
        descriptor = os.open(temporary, _CREATE_FLAGS, 0o666)
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, text) from None
    try:
        with os.fdopen(descriptor, "wb") as handle:
            write(handle, data)
            handle.flush()
            os.fsync(handle.fileno())
            if regular and hasattr(os, "fchmod"):
                os.fchmod(handle.fileno(), stat.S_IMODE(existing.st_mode))
        _refuse_special(text, _lstat(target), "output")  # nothing special swapped in meanwhile
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
