"""Unit suffixes in scenario and phantom files.

Files may write ``t_mm: [0, 0, 300]`` or ``thetau_deg: [180, 0, 0]``; code works
in SI units. :func:`to_si` renames such keys (``t``, ``thetau``) and converts
their values before validation, so every model sees metres and radians.

A suffix fits a field only when the field is in the SI unit it scales: ``_mm``
a field in m (or m/s, …), ``_deg`` one in rad (or rad/s). The field's unit is
the one its description gives in parentheses, as docs/scenario-format.md shows
it: ``translation (m)``, ``rotation vector θu (rad)`` (:func:`suffixes_for`).
So ``thetau_mm`` is refused, not scaled as a length.
"""
from __future__ import annotations

import math
import re

from ..errors import ConfigError
from .base import _numeric

__all__ = ["to_si", "units_in", "suffixes_for", "field_suffixes", "respelled", "SUFFIXES", "SI_UNITS"]

#: suffix → factor to SI
SUFFIXES = {"_mm": 1e-3, "_deg": math.pi / 180.0}
#: suffix → the SI unit it replaces (also in a ratio: mm/s for m/s), and what that unit measures
SI_UNITS = {"_mm": ("m", "mm", "a length"), "_deg": ("rad", "deg", "an angle")}


def units_in(description) -> list:
    """The SI units of lengths and angles that ``description`` gives in parentheses, in order.

    A parenthesised group is read as a list (``,``, ``;``, ``:``, ``or``); an
    item whose first word is ``m``, ``rad`` or a ratio of them (``m/s``) is a unit.

    Examples
    --------
    >>> units_in("translation (world frame, m)"), units_in("command (m/s, rad/s, or rad/s per joint)")
    (['m'], ['m/s', 'rad/s'])
    >>> units_in("focal length (px)"), units_in(None)
    ([], [])
    """
    found = []
    for group in re.findall(r"\(([^()]*)\)", description or ""):
        for item in re.split(r"[,;:]|\bor\b", group):
            words = item.split()
            if words and words[0].split("/")[0] in ("m", "rad") and words[0] not in found:
                found.append(words[0])
    return found


def suffixes_for(description) -> tuple:
    """The unit suffixes that a field of this description takes: those of the SI units it gives.

    Examples
    --------
    >>> suffixes_for("translation (m)"), suffixes_for("θu (rad)"), suffixes_for("gain λ (1/s)")
    (('_mm',), ('_deg',), ())
    >>> suffixes_for("θt: angle (rad, `target_deg` allowed) for a convex probe, position (m) for a linear one")
    ('_mm', '_deg')
    """
    bases = {u.split("/")[0] for u in units_in(description)}
    return tuple(s for s, (si, _, _) in SI_UNITS.items() if si in bases)


def field_suffixes(field) -> tuple:
    """The unit suffixes that a pydantic model field takes (none when it holds no numbers).

    Examples
    --------
    >>> from medvs.scenario.base import Pose
    >>> field_suffixes(Pose.model_fields["t"]), field_suffixes(Pose.model_fields["thetau"])
    (('_mm',), ('_deg',))
    """
    return suffixes_for(field.description) if _numeric(field.annotation) else ()


def respelled(key: str, suffixes, tail: str = "") -> str:
    """``key`` in its own unit, for a hint: the user wrote it with the unit ``tail`` (a suffix or a misspelling).

    A suffix the field takes is kept; the name of its SI unit (``_rad``) or another
    word gives the bare key, unless the field takes exactly one suffix, which is then the one meant.

    Examples
    --------
    >>> respelled("t", ("_mm",), "_dg"), respelled("thetau", ("_deg",), "_rad"), respelled("thetau", ("_deg",), "_mm")
    ('t_mm', 'thetau', 'thetau_deg')
    >>> respelled("lambda", (), "_mm"), respelled("depth", ("_mm",), ""), respelled("t", ("_mm",), "_m")
    ('lambda', 'depth', 't')
    """
    if not tail or tail in suffixes:
        return key + tail
    if len(suffixes) != 1 or tail[1:] == SI_UNITS[suffixes[0]][0]:
        return key
    return key + suffixes[0]


def _scale(value, factor, file, path):
    if isinstance(value, bool) or value is None:
        raise ConfigError(file, path, "a number or a list of numbers", value)
    if isinstance(value, (int, float)):
        try:
            return value * factor
        except OverflowError:  # an int beyond any float (10**400): no number of this unit
            raise ConfigError(file, path, "a finite number", value) from None
    if isinstance(value, list):
        return [_scale(v, factor, file, f"{path}.{i}") for i, v in enumerate(value)]
    raise ConfigError(file, path, "a number or a list of numbers", value)


def to_si(data, file="<scenario>", path="", units=None):
    """Return a copy of ``data`` with ``*_mm`` and ``*_deg`` keys converted to SI.

    Parameters
    ----------
    data : dict, list or scalar
        Parsed YAML.
    file : str
        File name, for error messages.
    path : str
        Dotted path of ``data`` inside the file.
    units : dict, optional
        Filled with the dotted path of each converted key → the suffix it was
        written with (``{"pose.t": "_mm"}``), so that messages can quote the
        key as written.

    Returns
    -------
    The converted structure.

    Raises
    ------
    ConfigError
        When a suffixed key holds something other than numbers, or when both
        ``t`` and ``t_mm`` are given.

    Examples
    --------
    >>> units = {}
    >>> to_si({"pose": {"t_mm": [0, 0, 300], "thetau_deg": [180, 0, 0]}}, units=units)
    {'pose': {'t': [0.0, 0.0, 0.3], 'thetau': [3.141592653589793, 0.0, 0.0]}}
    >>> units
    {'pose.t': '_mm', 'pose.thetau': '_deg'}
    """
    if isinstance(data, list):
        return [to_si(v, file, f"{path}.{i}" if path else str(i), units) for i, v in enumerate(data)]
    if not isinstance(data, dict):
        return data
    out = {}
    for key, value in data.items():
        sub = f"{path}.{key}" if path else str(key)
        for suffix, factor in SUFFIXES.items():
            if isinstance(key, str) and key.endswith(suffix) and len(key) > len(suffix):
                base = key[: -len(suffix)]
                if base in data:
                    raise ConfigError(file, sub, f"either '{base}' or '{key}', not both", "both")
                out[base] = _scale(value, factor, file, sub)
                if units is not None:
                    units[f"{path}.{base}" if path else base] = suffix
                break
        else:
            out[key] = to_si(value, file, sub, units)
    return out
