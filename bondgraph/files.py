"""Files: atomic writing, checked output paths and regular-file reading.

Shared by every command and library call that reads or writes a file.

* :func:`write_atomic`: a file is written to a temporary name in the same
  directory, flushed to disk, then renamed over the target: readers see the
  old file or the new one, never a half-written one, and a failure leaves
  the old file intact and no temporary file behind.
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

from .exceptions import BondGraphError

__all__ = ["OutputPathError", "check_output_path", "read_regular_file", "write_atomic"]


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


def check_output_path(path, *, inputs=(), directory=False, what="output"):
    """Check, before any work, that *path* can be written and is no input.

    Parameters
    ----------
    path : str or os.PathLike
        The file (or, with *directory*, the directory) to be written.
    inputs : iterable of str or os.PathLike
        Files the command reads: *path* may be none of them (the same file
        by :func:`os.path.samefile`: a symbolic or hard link counts).
    directory : bool
        *path* is a directory that will be created if needed (its nearest
        existing ancestor must be a writable directory).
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
    """
    text = os.fsdecode(os.fspath(path)) if path is not None else ""
    if not text:
        raise OutputPathError(f"{what}: the output path is empty")
    for source in inputs:
        if _same_file(text, source):
            raise OutputPathError(f"{what} {text!r} is the input file {os.fsdecode(source)!r}: "
                                  "refusing to overwrite it")
    try:
        mode = os.stat(text).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise OutputPathError(f"{what} {text!r}: {exc.strerror or exc}") from None
    if mode is not None:
        if directory and not stat.S_ISDIR(mode):
            kind = "a file" if stat.S_ISREG(mode) else _kind(mode)
            raise OutputPathError(f"{what} {text!r} is {kind}, not a directory")
        if not directory and not stat.S_ISREG(mode):
            raise OutputPathError(f"{what} {text!r} is {_kind(mode)}, not a regular file")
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


def write_atomic(path, data, *, write=None):
    """Write *data* (str or bytes) to *path* atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The target; a symbolic link is followed, an existing file keeps its
        permissions.
    data : str or bytes
        Text is encoded as UTF-8.
    write : callable(handle, bytes), optional
        The function that writes the bytes (a seam for tests).

    Raises
    ------
    OSError
        Naming *path* (not the temporary file) when it cannot be written.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    write = _write_all if write is None else write
    target = os.path.realpath(os.fspath(path))
    directory, base = os.path.split(target)
    temporary = os.path.join(directory, f".{base}.{secrets.token_hex(6)}.tmp")
    try:
        handle = open(temporary, "xb")
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, os.fspath(path)) from None
    try:
        with handle:
            write(handle, data)
            handle.flush()
            os.fsync(handle.fileno())
        with contextlib.suppress(FileNotFoundError):
            os.chmod(temporary, stat.S_IMODE(os.stat(target).st_mode))
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
