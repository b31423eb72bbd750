"""Unit suffixes in scenario and phantom files.

Files may write ``t_mm: [0, 0, 300]`` or ``thetau_deg: [180, 0, 0]``; code works
in SI units. :func:`to_si` renames such keys (``t``, ``thetau``) and converts
their values before validation, so every model sees metres and radians.
"""
from __future__ import annotations

import math

from ..errors import ConfigError

__all__ = ["to_si", "SUFFIXES"]

#: suffix → factor to SI
SUFFIXES = {"_mm": 1e-3, "_deg": math.pi / 180.0}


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
