"""Turning pydantic validation errors into one clear :class:`ConfigError`, with the fix when there is one.

An unknown key or component type is answered with the nearest valid one
(:func:`medvs.errors.closest`), and an angle beyond a turn written in radians
with its ``_deg`` form. Other errors name the field in SI, as the value found is
converted (``start.cMo.t``, found in metres, for ``t_mm``).
"""
from __future__ import annotations

import math
import typing

from pydantic import BaseModel

from ..errors import ConfigError, did_you_mean
from .base import ANGLE_BOUND, _numeric_keys
from .units import SUFFIXES

__all__ = ["raise_first_error"]

_EXPECTED = {
    "extra_forbidden": "no such key (unknown field)",
    "missing": "this required field",
    "float_parsing": "a number",
    "float_type": "a number",
    "finite_number": "a finite number",
    "int_parsing": "an integer",
    "int_type": "an integer",
    "int_from_float": "an integer",
    "bool_parsing": "true or false",
    "bool_type": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "too_short": "a longer list",
    "too_long": "a shorter list",
}


#: Member labels that pydantic puts in the location of a plain union (``lead: int | "auto"``).
_TYPE_LABELS = {"int", "float", "str", "bool", "list", "dict", "none"}
#: Fields holding a discriminated union of a seam's components: pydantic puts the
#: ``type`` tag after them (when the seam has more than one component).
_TAGGED = {("device",): "modality", ("robot",): "robot", ("controller",): "controller",
           ("features", 0): "feature", ("motion", 0): "motion", ("controllers", ""): "controller",
           ("devices", ""): "modality", ("robots", ""): "robot"}


def _is_tag(prefix, part) -> bool:
    from .. import registry

    if len(prefix) == 1:
        seam = _TAGGED.get(tuple(prefix))
    elif len(prefix) == 2:
        seam = _TAGGED.get((prefix[0], 0 if isinstance(prefix[1], int) else ""))
    else:
        seam = None
    if seam is None:
        return False
    names = [e.name for e in registry.entries(seam)]
    return len(names) > 1 and part in names


def _path(loc):
    """The dotted field path of a pydantic error location, as the user wrote it.

    Union tags (``features.0.point.markers``) and member labels
    (``lead.constrained-int``) are pydantic's, not the file's: they are dropped.

    Examples
    --------
    >>> _path(("features", 0, "point", "markers", 2))
    'features.0.markers.2'
    >>> _path(("controller", "repetitive", "lead", "constrained-int"))
    'controller.lead'
    """
    kept = []
    for i, part in enumerate(loc):
        if isinstance(part, int):
            kept.append(str(part))
        elif not (part.startswith(("function-", "tagged-union")) or not part.isidentifier()
                  or part in _TYPE_LABELS or _is_tag(loc[:i], part)):
            kept.append(part)
    return ".".join(kept)


def _written(path: str, units: dict) -> str:
    """``path`` as the file wrote it: each key converted from a unit suffix (:func:`to_si`) gets it back.

    Examples
    --------
    >>> _written("start.cMo.t.2", {"start.cMo.t": "_mm"})
    'start.cMo.t_mm.2'
    """
    parts = path.split(".")
    for i in range(len(parts), 0, -1):  # longest prefix first: a suffix added is in no shorter prefix
        parts[i - 1] += units.get(".".join(parts[:i]), "")
    return ".".join(parts)


def _unwrap(ann):
    """``ann`` without ``Annotated`` and ``Optional``."""
    while True:
        members = [a for a in typing.get_args(ann) if a is not type(None)]
        if typing.get_origin(ann) is typing.Annotated or (typing.get_origin(ann) is typing.Union
                                                          and len(members) == 1):
            ann = members[0]
        else:
            return ann


def _step(ann, part):
    """The annotation inside ``ann`` at one part of a pydantic error location, or None."""
    ann = _unwrap(ann)
    args = typing.get_args(ann)
    if typing.get_origin(ann) is typing.Union:
        # A member named by its type tag (a component) or its label (PhantomPlacement, str).
        for a in args:
            tag = getattr(a, "model_fields", {}).get("type")
            if getattr(a, "__name__", None) == part or (tag and part in typing.get_args(tag.annotation)):
                return a
        return None
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        field = next((f for k, f in ann.model_fields.items() if part in (k, f.alias)), None)
        return None if field is None else field.annotation
    if typing.get_origin(ann) in (list, tuple, dict) and args:
        return args[-1]
    return None


def _keys_at(model, loc) -> list:
    """The keys of the mapping at ``loc`` in ``model`` (numeric ones also with each unit suffix).

    Examples
    --------
    >>> from medvs.scenario.layout import PhantomPlacement
    >>> _keys_at(PhantomPlacement, ("pose",))
    ['t', 'thetau', 'rpy', 't_mm', 't_deg', 'thetau_mm', 'thetau_deg', 'rpy_mm', 'rpy_deg']
    """
    ann = model
    for part in loc:
        ann = _step(ann, part)
    ann = _unwrap(ann)
    if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
        return []
    keys = [f.alias or k for k, f in ann.model_fields.items()]
    return keys + [k + suffix for k in keys if k in _numeric_keys(ann) for suffix in SUFFIXES]


def _angle_error(file, path, angle, units):
    """The error of an angle beyond a turn: in degrees as written, or in radians with its ``_deg`` fix."""
    written = _written(path, units)
    if written != path:  # a _deg key: the user meant degrees, and wrote more than a turn
        return ConfigError(file, written, "an angle within ±360° (one turn)", f"{math.degrees(angle):g}°")
    key = next(p for p in reversed(path.split(".")) if not p.isdigit())
    return ConfigError(file, path, f"an angle {ANGLE_BOUND}, in radians as the key has no _deg suffix",
                       f"{angle:g} rad = {math.degrees(angle):.0f}°", f"did you mean '{key}_deg'?")


def _first(errors):
    """The first error, with two exceptions that say more.

    When a union's members all failed on a number (``stiffness: ideal | N/m``),
    the member that wanted a number: its bound says more than "expected one of
    'ideal'". When a required key is missing beside an unknown one, the unknown
    one: it is likely the required key mistyped (``markerz``).
    """
    err = errors[0]
    if err["type"] == "missing":
        typo = [e for e in errors if e["type"] == "extra_forbidden" and e["loc"][:-1] == err["loc"][:-1]]
        return typo[0] if typo else err
    if err["type"] == "literal_error" and isinstance(err.get("input"), (int, float)):
        same = [e for e in errors[1:] if _path(e["loc"]) == _path(err["loc"]) and e["type"] != "literal_error"]
        return same[0] if same else err
    return err


def raise_first_error(exc, file: str, model=None, units=None):
    """Raise a :class:`ConfigError` for the first error of a pydantic ``ValidationError``.

    Parameters
    ----------
    exc : pydantic.ValidationError
    file : str
        The file validated, for the message.
    model : pydantic model class, optional
        The model validated: an unknown key is then answered with the nearest key of its mapping.
    units : dict, optional
        The unit suffixes :func:`~medvs.scenario.units.to_si` converted (path → suffix): an
        unknown key and an angle are quoted as written.

    Examples
    --------
    >>> from pydantic import ValidationError
    >>> from medvs.scenario.layout import PhantomPlacement
    >>> try:
    ...     PhantomPlacement.model_validate({"name": "liver", "pose": {"thetau": [90, 0, 0]}})
    ... except ValidationError as exc:
    ...     raise_first_error(exc, "s.yaml", PhantomPlacement)
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: s.yaml: pose.thetau: expected an angle within ±2π rad (±360°), in radians as the key has no _deg suffix, found '90 rad = 5157°'; did you mean 'thetau_deg'?
    """
    units = units or {}
    err = _first(exc.errors(include_url=False))
    kind = err["type"]
    ctx = err.get("ctx") or {}
    path = _path(err["loc"])
    if kind == "union_tag_invalid":
        # The component's type names an unknown component: say which field, what it was, what is close.
        tags = [t.strip().strip("'") for t in str(ctx.get("expected_tags", "")).split(",")]
        path = f"{path}.{str(ctx.get('discriminator', 'type')).strip(chr(39))}"
        raise ConfigError(file, path, "a registered type, one of " + ", ".join(repr(t) for t in tags),
                          ctx.get("tag"), did_you_mean(ctx.get("tag"), tags)) from None
    if kind == "angle_beyond_turn":
        raise _angle_error(file, path, ctx["angle"], units) from None
    if kind == "extra_forbidden":
        keys = _keys_at(model, err["loc"][:-1]) if model is not None else []
        raise ConfigError(file, _written(path, units), _EXPECTED[kind], None,
                          did_you_mean(err["loc"][-1], keys, units.get(path, ""))) from None
    if kind == "literal_error":
        expected = "one of " + str(ctx.get("expected", ""))
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": "≥", "less_than": "<",
              "less_than_equal": "≤"}[kind]
        bound = next(iter(ctx.values()))
        expected = f"a number {op} {bound}"
    elif kind in ("too_short", "too_long"):
        expected = (err["msg"].replace("List should have", "a list with").replace("Value should have", "a value with")
                    .replace("Dictionary should have", "a mapping with"))
    elif kind == "value_error":
        expected = err["msg"].removeprefix("Value error, ")
    elif kind == "union_tag_not_found":
        expected = "a 'type' field naming the component (medvs list shows them)"
    else:
        expected = _EXPECTED.get(kind, err["msg"][0].lower() + err["msg"][1:])
    found = err.get("input") if kind not in ("missing",) else None
    if kind == "value_error":  # the message says it all
        found = None
    if isinstance(found, dict):
        found = "a mapping"
    raise ConfigError(file, path, expected, found) from None  # SI path: found is in SI units
