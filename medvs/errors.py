"""Errors that the CLI turns into a clear message and exit code 2."""
from __future__ import annotations

import reprlib

__all__ = ["ConfigError", "StopRun", "Interrupted", "QUOTE_LIMIT", "shorten", "describe"]

#: At most this many characters of a file name, a field path or a found value are
#: quoted in a message, so that a hostile file cannot flood the terminal.
QUOTE_LIMIT = 200

# repr() of a huge nested value costs time and memory before it could be cut;
# reprlib stops early. Its list and dict sizes are generous enough that the
# short values of ordinary messages print exactly as repr() prints them, and its
# string limit is above QUOTE_LIMIT so that shorten() makes the one visible cut.
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 4, 20, 20, 10
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = 2 * QUOTE_LIMIT


def shorten(text: str, limit: int = QUOTE_LIMIT) -> str:
    """``text`` cut to at most ``limit`` characters, its middle replaced by an ellipsis.

    The middle goes, not the end, so that a long file name keeps its suffix.

    Examples
    --------
    >>> shorten("short")
    'short'
    >>> s = shorten("a" * 300 + ".stl"); len(s), s[-6:]
    (200, 'aa.stl')
    """
    if len(text) <= limit:
        return text
    head = (limit - 1) * 2 // 3
    return text[:head] + "…" + text[len(text) - (limit - 1 - head):]


def describe(exc: BaseException) -> str:
    """``"Type: message"`` of an exception on one line, at most :data:`QUOTE_LIMIT` characters.

    How a component's failure is reported in a status detail, a warning or an
    internal-error line: never a traceback, never a page of text.

    Examples
    --------
    >>> describe(ValueError("bad\\n   value"))
    'ValueError: bad value'
    """
    return shorten(" ".join(f"{type(exc).__name__}: {exc}".split()))


def _printable(text: str) -> str:
    """``text`` with control characters escaped, so that a file name cannot drive the terminal.

    Examples
    --------
    >>> _printable("a\\x1b[2Jb\\nc é")
    'a\\\\x1b[2Jb\\\\nc é'
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _quote(text, limit: int = QUOTE_LIMIT) -> str:
    """``str(text)`` shortened to ``limit`` characters and made printable, for a message."""
    return _printable(shorten(str(text), limit))


class ConfigError(Exception):
    """Bad input: names the file, the field path, what was expected and what was found.

    The message quotes at most :data:`QUOTE_LIMIT` characters of the file name,
    of the path and of what was found (and twice that of the expectation, which
    is medvs's own wording), with control characters escaped; the attributes
    keep the full values.

    Examples
    --------
    >>> str(ConfigError("s.yaml", "controller.lambda", "a number > 0", "-1"))
    "s.yaml: controller.lambda: expected a number > 0, found '-1'"
    >>> len(str(ConfigError("s.yaml", "name", "a short name", "x" * 10**6))) < 300
    True
    """

    def __init__(self, file, path, expected, found=None):
        self.file, self.path, self.expected, self.found = str(file), path, expected, found
        msg = f"{_quote(self.file)}: {_quote(path or '(top level)')}: expected {_quote(expected, 2 * QUOTE_LIMIT)}"
        if found is not None:
            msg += f", found {shorten(_REPR.repr(found))}"
        super().__init__(msg)

    def __reduce__(self):  # picklable, so that errors cross process pools intact
        return (type(self), (self.file, self.path, self.expected, self.found))


class StopRun(Exception):
    """Raised by a component during the loop to end the run with a named status.

    Parameters
    ----------
    status : str
        The status, e.g. ``"contact_lost"`` (a probe lifted off the tissue).
    detail : str
        Why, in a few words; the loop adds the time.

    Examples
    --------
    >>> str(StopRun("contact_lost", "probe 2 mm above the skin"))
    'contact_lost: probe 2 mm above the skin'
    """

    def __init__(self, status: str, detail: str):
        super().__init__(f"{status}: {detail}")
        self.status, self.detail = status, detail


class Interrupted(KeyboardInterrupt):
    """A command stopped by a signal: the CLI cleans up as for Ctrl-C and exits ``128 + signum``.

    Shells, job schedulers and container runtimes read the exit code
    ``128 + n`` as "killed by signal n": 130 for SIGINT (Ctrl-C), 143 for SIGTERM.

    Parameters
    ----------
    signum : int
        The signal that stopped the command.

    Examples
    --------
    >>> import signal
    >>> e = Interrupted(signal.SIGTERM); isinstance(e, KeyboardInterrupt), e.exit_code
    (True, 143)
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
