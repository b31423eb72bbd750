"""Reading input files (scenarios, phantoms, meshes, recordings) without trusting them.

Every reader of medvs goes through :func:`read_bytes` or :func:`read_text`, so
that a file from someone else can neither hang medvs nor exhaust its memory,
and every failure is a :class:`~medvs.errors.ConfigError` naming the file:

- only regular files are opened: a FIFO would block ``open``, a device such as
  ``/dev/zero`` never ends, and opening some devices has side effects, so the
  kind of file is checked with ``stat`` *before* opening it;
- at most a documented number of bytes is read (the ``MAX_*_BYTES`` limits
  below): a file that is larger, or that grows while read (``/proc`` files
  report a size of 0), is refused;
- text is UTF-8 (a byte-order mark is allowed) without NUL bytes; UTF-16,
  Latin-1 and binary files are refused with the position of the first bad byte,
  never with the contents.
"""
from __future__ import annotations

import codecs
import errno
import os
import stat

from .errors import ConfigError, FileNotFound

__all__ = ["MAX_YAML_BYTES", "MAX_MESH_BYTES", "MAX_RECORDING_BYTES", "read_bytes", "decode_text",
           "read_text"]

#: Scenario and phantom YAML files. The shipped ones are below 2 KB; the pure-Python
#: YAML parser needs seconds per MiB, so a larger file is more likely a mistake.
MAX_YAML_BYTES = 1 << 20
#: Mesh files (STL, OBJ, PLY): about 1.3 million triangles in binary STL.
MAX_MESH_BYTES = 64 << 20
#: Recorded trajectories (CSV): about a million rows of ``t,x,y,z,tux,tuy,tuz``.
MAX_RECORDING_BYTES = 64 << 20

_KINDS = [(stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket")]

_BOMS = [(codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
         (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16")]


def _size(n: int) -> str:
    """A byte count for messages.

    Examples
    --------
    >>> _size(64 << 20), _size(12345), _size(80)
    ('64 MiB', '12.1 KiB', '80 bytes')
    """
    for unit, shift in (("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.3g} {unit}"
    return f"{n} bytes"


def _os_problem(exc: OSError) -> str:
    """What an ``OSError`` says about a file, in words.

    Examples
    --------
    >>> _os_problem(OSError(errno.ENAMETOOLONG, "File name too long"))
    'file name too long'
    """
    return os.strerror(exc.errno).lower() if exc.errno else type(exc).__name__


def _refuse_special(mode: int, path, what: str):
    """Raise :class:`ConfigError` unless ``mode`` (an ``st_mode``) is that of a regular file.

    Examples
    --------
    >>> _refuse_special(stat.S_IFIFO, "p.yaml", "scenario file")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: p.yaml: (top level): expected a regular scenario file, found 'a named pipe (FIFO)'
    """
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
        raise ConfigError(path, "", f"a regular {what}", kind)


def read_bytes(path, limit: int, what: str) -> bytes:
    """The contents of the regular file ``path``, at most ``limit`` bytes.

    Parameters
    ----------
    path : str or Path
    limit : int
        Largest accepted size (bytes).
    what : str
        What the file should be, for messages: ``"scenario file"``.

    Returns
    -------
    bytes

    Raises
    ------
    FileNotFound
        When ``path`` does not exist (a :class:`ConfigError` that says so, with the path).
    ConfigError
        Naming ``path``: another OS error (permission denied, name too long, a
        path under a file...), not a regular file, or larger than ``limit``.

    Examples
    --------
    >>> read_bytes("/dev/zero", 10, "mesh file")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: /dev/zero: (top level): expected a regular mesh file, found 'a character device'
    """
    try:
        # stat first: a FIFO would block open() and a device must not be opened at all.
        st = os.stat(path)
        _refuse_special(st.st_mode, path, what)
        if st.st_size > limit:
            raise ConfigError(path, "", f"a {what} of at most {_size(limit)}", _size(st.st_size))
        # O_NONBLOCK (POSIX): should the file be swapped for a FIFO after stat, open does not block.
        with os.fdopen(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as f:
            _refuse_special(os.fstat(f.fileno()).st_mode, path, what)
            data = f.read(limit + 1)  # one byte more tells a file that grew (or a /proc file, size 0)
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            raise FileNotFound(path, "", what, path) from None
        raise ConfigError(path, "", f"a readable {what}", _os_problem(exc)) from None
    except ValueError:  # a NUL character in the name itself
        raise ConfigError(path, "", f"a {what} name", "a NUL character in the name") from None
    if len(data) > limit:
        raise ConfigError(path, "", f"a {what} of at most {_size(limit)}", f"more than {_size(limit)}")
    return data


def _line_column(data: bytes, offset: int) -> str:
    """``'line L, column C'`` of the byte at ``offset`` (both counted from 1)."""
    line = data.count(b"\n", 0, offset) + 1
    column = offset - (data.rfind(b"\n", 0, offset) + 1) + 1
    return f"line {line}, column {column}"


def decode_text(data: bytes, file, what: str) -> str:
    """``data`` decoded as UTF-8 text (an optional byte-order mark dropped).

    Raises
    ------
    ConfigError
        Naming ``file``, for UTF-16/UTF-32 text, a NUL byte or a byte sequence
        that is not UTF-8, with its line and column (never the contents).

    Examples
    --------
    >>> decode_text(b"name: x\\n", "s.yaml", "scenario file")
    'name: x\\n'
    >>> decode_text("café".encode("latin-1"), "s.yaml", "scenario file")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: s.yaml: line 1, column 4: expected a UTF-8 text scenario file, found 'a byte that is not UTF-8 (Latin-1 or binary?)'
    """
    for bom, name in _BOMS:  # UTF-32-LE starts like UTF-16-LE: the longer marks come first
        if data.startswith(bom):
            raise ConfigError(file, "", f"a UTF-8 text {what}", f"{name} text (save it as UTF-8)")
    nul = data.find(b"\0")
    if nul >= 0:
        raise ConfigError(file, _line_column(data, nul), f"a UTF-8 text {what}",
                          "a NUL byte (a binary or UTF-16 file?)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(file, _line_column(data, exc.start), f"a UTF-8 text {what}",
                          "a byte that is not UTF-8 (Latin-1 or binary?)") from None


def read_text(path, limit: int, what: str) -> str:
    """The UTF-8 text of the regular file ``path``: :func:`read_bytes` then :func:`decode_text`.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("wb", suffix=".yaml", delete=False) as f:
    ...     _ = f.write(b"\\xef\\xbb\\xbfname: x\\n")
    >>> read_text(f.name, MAX_YAML_BYTES, "scenario file"); os.unlink(f.name)
    'name: x\\n'
    """
    return decode_text(read_bytes(path, limit, what), path, what)
