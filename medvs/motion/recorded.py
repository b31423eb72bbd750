"""A recorded trajectory played back from a CSV file."""
from __future__ import annotations

import bisect
import csv
import io
import math
import os
import pathlib
from typing import Literal

import numpy as np
from pydantic import Field

from ..errors import ConfigError, FileNotFound
from ..files import MAX_RECORDING_BYTES, read_text
from ..registry import register
from ..scenario.base import PositiveFloat, Vec3
from .base import Motion, MotionParams, displacement

__all__ = ["RecordedParams", "RecordedMotion", "read_trajectory"]

REQUIRED = ("t", "x", "y", "z")
ROTATION = ("tux", "tuy", "tuz")


def _number(text, file, line, column):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ConfigError(file, f"line {line}, column '{column}'", "a finite number", text)
    return value


def _rows(text, file):
    """``(line number, fields)`` of the rows of ``text`` that are neither blank nor ``#`` comments.

    Examples
    --------
    >>> _rows("# a recording\\nt,x,y,z\\n\\n0,1,2,3\\n", "r.csv")
    [(2, ['t', 'x', 'y', 'z']), (4, ['0', '1', '2', '3'])]
    """
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        return [(reader.line_num, row) for row in reader
                if any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    except csv.Error as exc:  # e.g. a field over the csv module's size limit; its words quote nothing
        raise ConfigError(file, f"line {reader.line_num}", "a CSV file", str(exc)) from None


def read_trajectory(path):
    """Read a ``t,x,y,z[,tux,tuy,tuz]`` CSV file.

    The first non-blank line that is not a ``#`` comment is the header; column
    order is free and other columns are ignored. ``t`` (s) must be strictly
    increasing. The file is UTF-8 text of at most
    :data:`medvs.files.MAX_RECORDING_BYTES` bytes.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    t : ndarray, shape (N,)
        Times (s).
    values : ndarray, shape (N, 3) or (N, 6)
        ``x, y, z`` as written, then ``tux, tuy, tuz`` (rad) when present.

    Raises
    ------
    ConfigError
        Naming the file, the line and column, and what was expected. A header
        without the columns is described by its column count only: the file
        may be something else than a recording, whose contents are not shown.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
    ...     _ = f.write("t,x,y,z\\n0,0,0,0\\n1,2,0,0\\n")
    >>> t, v = read_trajectory(f.name); os.unlink(f.name)
    >>> t.tolist(), v[:, 0].tolist()
    ([0.0, 1.0], [0.0, 2.0])
    """
    file = str(path)
    rows = _rows(read_text(path, MAX_RECORDING_BYTES, "CSV file"), file)
    if not rows:
        raise ConfigError(file, "header", "a header row with columns t,x,y,z", "an empty file")
    header_line, header = rows[0]
    names = [c.strip().lower() for c in header]
    wanted = list(REQUIRED)
    present = [c for c in ROTATION if c in names]
    if present:
        wanted += ROTATION
    for c in wanted:
        if c not in names:
            # Counts, not the header's text: the file may be any file, not a recording.
            raise ConfigError(file, f"line {header_line} (header)",
                              f"a column '{c}' (columns t,x,y,z, optionally all of tux,tuy,tuz)",
                              f"{len(names)} column{'s' * (len(names) != 1)}, none named {c}")
    index = [names.index(c) for c in wanted]
    if len(rows) < 2:
        raise ConfigError(file, f"line {header_line}", "at least one data row after the header", "none")
    data = np.empty((len(rows) - 1, len(wanted)))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != len(names):
            raise ConfigError(file, f"line {line}", f"{len(names)} fields like the header", f"{len(row)} fields")
        data[r] = [_number(row[i], file, line, c) for i, c in zip(index, wanted)]
        if r > 0 and data[r, 0] <= data[r - 1, 0]:
            raise ConfigError(file, f"line {line}, column 't'",
                              f"a time greater than the previous one ({data[r - 1, 0]!r})", row[index[0]])
    return data[:, 0], data[:, 1:]


class RecordedParams(MotionParams):
    type: Literal["recorded"] = "recorded"
    file: str = Field(description="CSV with a header row and columns t (s), x, y, z (m, times scale), "
                                  "optionally tux, tuy, tuz (rad); relative to the scenario file")
    scale: PositiveFloat = Field(1.0, le=1000.0,
                                 description="factor applied to x, y, z (0.001 if the file is in mm), ≤ 1000")
    loop: bool = Field(False, description="repeat the recording with period t_last − t_first; "
                                          "false holds the first/last sample outside the recorded span")
    rotation_center: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                                  description="point the recorded θu rotations are about (world frame, m)")

    def relative_to(self, folder) -> "RecordedParams":
        """The recording's file found from ``folder``, the scenario file's folder (an absolute file stays).

        Examples
        --------
        >>> RecordedParams(file="breath.csv").relative_to("/data").file
        '/data/breath.csv'
        """
        return self.model_copy(update={"file": str(pathlib.Path(folder) / self.file)})


@register("motion", "recorded")
class RecordedMotion(Motion):
    """A recorded trajectory (CSV), linearly interpolated in time, held or looped outside its span.

    Translation and θu components are interpolated independently (fine for the
    small rotations of physiological recordings). ``params.file`` is used as
    given: resolve a path relative to the scenario before building.

    Parameters
    ----------
    params : RecordedParams
    rng : numpy.random.Generator
        Unused (playback is deterministic).

    Raises
    ------
    ConfigError
        The file is missing (``motion.file``) or malformed (see :func:`read_trajectory`).

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
    ...     _ = f.write("t,x,y,z\\n0,0,0,0\\n2,0,0,10\\n")
    >>> m = RecordedMotion(RecordedParams(file=f.name, scale=0.001), None); os.unlink(f.name)
    >>> [round(float(m.pose_at(t)[2, 3]), 12) for t in (-1.0, 0.5, 3.0)]
    [0.0, 0.0025, 0.01]
    """

    Params = RecordedParams

    def __init__(self, params: RecordedParams, rng):
        super().__init__(params, rng)
        path = pathlib.Path(params.file)
        try:
            os.lstat(path)
        except FileNotFoundError:  # said by its field; any other problem of the path is read_text's to name
            raise FileNotFound(params.file, "motion.file", "recording file", path) from None
        except (OSError, ValueError):
            pass
        t, values = read_trajectory(path)
        values[:, :3] *= params.scale
        self._t = t.tolist()
        self._values = values
        self._span = t[-1] - t[0]
        self._rotates = values.shape[1] == 6
        self._center = np.asarray(params.rotation_center, dtype=float)

    def sample(self, t):
        """Interpolated ``(x, y, z[, tux, tuy, tuz])`` at ``t`` (s): m (scaled) and rad, shape (3,) or (6,)."""
        # Hand-written for speed, run every tick: np.interp adds 11-20 µs and Slerp 115-160 µs to a 100 µs step.
        times = self._t
        if self.params.loop and self._span > 0.0:
            t = times[0] + (t - times[0]) % self._span
        if t <= times[0]:
            return self._values[0]
        if t >= times[-1]:
            return self._values[-1]
        k = bisect.bisect_right(times, t) - 1
        a = (t - times[k]) / (times[k + 1] - times[k])
        return (1.0 - a) * self._values[k] + a * self._values[k + 1]

    def pose_at(self, t):
        v = self.sample(t)
        if not self._rotates:
            return displacement(v)
        return displacement(v[:3], v[3:], self._center)
