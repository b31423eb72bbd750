"""Errors that the CLI turns into a clear message and exit code 2."""
from __future__ import annotations

import copy
import os
import reprlib

__all__ = ["ConfigError", "FileNotFound", "StopRun", "FeatureLost", "Interrupted", "QUOTE_LIMIT", "shorten", "describe", "closest",
           "did_you_mean"]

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


def closest(name, candidates):
    """The valid name nearest to the mistyped ``name``, or None when none is near.

    A candidate that is ``name`` with a unit suffix (``f0`` → ``f0_mhz``) comes
    first, the shortest such; otherwise the closest by :mod:`difflib`'s ratio
    (at least 0.6: one wrong, missing or extra letter in a short word).

    Parameters
    ----------
    name : str
        What was written.
    candidates : iterable of str
        The valid names there.

    Returns
    -------
    str or None

    Examples
    --------
    >>> closest("f0", ["f0_mhz", "fov_deg", "depth"]), closest("controler", ["controller", "controllers"])
    ('f0_mhz', 'controller')
    >>> closest("predictve", ["p", "pi", "predictive"]), closest("zzz", ["p", "pi"]) is None
    ('predictive', True)
    """
    import difflib

    name, candidates = str(name), [str(c) for c in candidates]
    suffixed = sorted((c for c in candidates if c.startswith(name + "_")), key=len)
    if name and suffixed:
        return suffixed[0]
    close = difflib.get_close_matches(name, candidates, n=1)
    return close[0] if close else None


def did_you_mean(name, candidates, respell=None):
    """``"did you mean 'x'?"`` for the :func:`closest` candidate, or None: the hint of a :class:`ConfigError`.

    ``respell`` maps the candidate to the form offered, e.g. a key to its unit-suffixed form.

    Examples
    --------
    >>> did_you_mean("gel_boxx", ["gel_box", "liver"]), did_you_mean("tt", ["t", "rpy"], lambda k: k + "_mm")
    ("did you mean 'gel_box'?", "did you mean 't_mm'?")
    """
    best = closest(name, candidates)
    return None if best is None else f"did you mean {_quote(respell(best) if respell else best)!r}?"


class ConfigError(Exception):
    """Bad input: names the file, the field path, what was expected and what was found.

    The message quotes at most :data:`QUOTE_LIMIT` characters of the file name,
    of the path and of what was found (and twice that of the expectation, which
    is medvs's own wording), with control characters escaped; the attributes
    keep the full values. A ``hint`` (the fix, e.g. :func:`did_you_mean`) ends
    the message.

    Examples
    --------
    >>> str(ConfigError("s.yaml", "controller.lambda", "a number > 0", "-1"))
    "s.yaml: controller.lambda: expected a number > 0, found '-1'"
    >>> str(ConfigError("s.yaml", "controler", "a known key", hint="did you mean 'controller'?"))
    "s.yaml: controler: expected a known key; did you mean 'controller'?"
    >>> len(str(ConfigError("s.yaml", "name", "a short name", "x" * 10**6))) < 300
    True
    >>> str(ConfigError("--seeds", "", "a whole number ≥ 1", 0))
    '--seeds: expected a whole number ≥ 1, found 0'
    """

    def __init__(self, file, path, expected, found=None, hint=None):
        self.file, self.path, self.expected, self.found, self.hint = str(file), path, expected, found, hint
        super().__init__(self._message())

    def _message(self) -> str:
        # A command-line option is its own field: '--seeds: expected …', not '--seeds: (top level): …'.
        where = "" if self.file.startswith("--") and not self.path else f" {_quote(self.path or '(top level)')}:"
        msg = f"{_quote(self.file)}:{where} expected {_quote(self.expected, 2 * QUOTE_LIMIT)}"
        if self.found is not None:
            msg += f", found {shorten(_REPR.repr(self.found))}"
        return msg + self._hint()

    def _hint(self) -> str:
        return f"; {_quote(self.hint, 2 * QUOTE_LIMIT)}" if self.hint else ""

    def moved(self, file, path):
        """The same error (its kind and hint kept) reported at another file and field path.

        Examples
        --------
        >>> str(ConfigError("f.yaml", "markers.1", "a marker", "F9").moved("s.yaml", "features.0.markers.1"))
        "s.yaml: features.0.markers.1: expected a marker, found 'F9'"
        """
        out = copy.copy(self)
        out.file, out.path = str(file), path
        out.args = (out._message(),)
        return out

    def __reduce__(self):  # picklable, so that errors cross process pools intact
        return (type(self), (self.file, self.path, self.expected, self.found, self.hint))


class FileNotFound(ConfigError):
    """A file that does not exist: the scenario itself, or one that a scenario or a phantom names.

    Parameters
    ----------
    file, path : str
        The file and the field that name the missing file (``path`` empty when
        the missing file is ``file`` itself, e.g. the scenario of the command line).
    what : str
        What it should be: ``"scenario file"``, ``"mesh file"``.
    missing : str or Path
        The path that was looked for; a relative one is also given absolute.

    Examples
    --------
    >>> str(FileNotFound("/s/scn.yaml", "phantom", "phantom file", "/s/ph.yaml"))
    '/s/scn.yaml: phantom: phantom file not found: /s/ph.yaml'
    >>> str(FileNotFound("/s/scn.yaml", "", "scenario file", "/s/scn.yaml"))
    '/s/scn.yaml: scenario file not found'
    """

    def __init__(self, file, path, what, missing, hint=None):
        self.what, self.missing = what, str(missing)
        super().__init__(file, path, f"an existing {what}", self.missing, hint)

    def _message(self) -> str:
        absolute = os.path.abspath(self.missing)
        where = "" if absolute == self.missing else f" (looked for {_quote(absolute)})"
        if not self.path and self.missing == self.file:
            return f"{_quote(self.file)}: {self.what} not found{where}{self._hint()}"
        return f"{_quote(self.file)}: {_quote(self.path or '(top level)')}: {self.what} not found: " \
               f"{_quote(self.missing)}{where}{self._hint()}"

    def __reduce__(self):
        return (type(self), (self.file, self.path, self.what, self.missing, self.hint))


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


class FeatureLost(Exception):
    """Raised by a feature's ``measure`` when the feature cannot be measured in a frame.

    The loop ends the run as ``target_lost``; a view draws nothing for the lost feature.

    Parameters
    ----------
    what : str
        The marker or quantity that was lost, e.g. ``"point P3"``.
    reason : str
        ``"outside the image"``, ``"occluded or not detected"``, ``"pose not estimable"``.

    Examples
    --------
    >>> str(FeatureLost("point P3", "outside the image"))
    'point P3: outside the image'
    """

    def __init__(self, what: str, reason: str):
        super().__init__(f"{what}: {reason}")
        self.what, self.reason = what, reason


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
