"""Turning pydantic validation errors into one clear :class:`ConfigError`, with the fix when there is one.

An unknown key or component type is answered with the nearest valid one
(:func:`medvs.errors.closest`), in the unit of its field, and an angle beyond a
turn written in radians with its ``_deg`` form. A unit suffix that does not fit
its field's unit (``thetau_mm``) is refused before validation
(:func:`check_suffixes`). Other errors name the field in SI, as the value found
is converted (``start.cMo.t``, found in metres, for ``t_mm``).
"""
from __future__ import annotations

import math
import typing

from pydantic import BaseModel, ValidationError

from ..errors import ConfigError, did_you_mean
from .base import ANGLE_BOUND
from .units import SI_UNITS, SUFFIXES, field_suffixes, respelled, to_si, units_in

__all__ = ["raise_first_error", "check_suffixes", "validate_si"]

_EXPECTED = {
    "extra_forbidden": "a known key",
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
def _seam_at(prefix):
    """The seam whose tagged union is at the error location ``prefix``, or None.

    Pydantic puts a component's ``type`` tag after the field that holds it
    (``device``), the list index (``features.0``) or the mapping key (``devices.cam``).
    """
    from .model import COMPONENT_FIELDS

    seam, shape = COMPONENT_FIELDS.get(prefix[0], (None, None)) if prefix else (None, None)
    if len(prefix) == 1 and shape == "one":
        return seam
    if len(prefix) == 2 and shape == ("list" if isinstance(prefix[1], int) else "dict"):
        return seam
    return None


def _is_tag(prefix, part) -> bool:
    from .. import registry

    seam = _seam_at(tuple(prefix))
    return seam is not None and part in registry.names(seam)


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


def _suffix_at(path: str, units: dict) -> str:
    """The unit suffix the file wrote for ``path`` or the field holding it (``''`` for none).

    Examples
    --------
    >>> _suffix_at("start.cMo.t.2", {"start.cMo.t": "_mm"}), _suffix_at("seed", {})
    ('_mm', '')
    """
    parts = path.split(".")
    return next((units[".".join(parts[:i])] for i in range(len(parts), 0, -1) if ".".join(parts[:i]) in units), "")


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


def _tagged(ann, part) -> bool:
    """Whether ``ann`` is a component's model whose ``type`` tag is ``part``."""
    tag = getattr(ann, "model_fields", {}).get("type")
    return tag is not None and part in typing.get_args(tag.annotation)


def _step(ann, part):
    """The annotation inside ``ann`` at one part of a pydantic error location, or None."""
    ann = _unwrap(ann)
    args = typing.get_args(ann)
    if typing.get_origin(ann) is typing.Union:
        # A member named by its type tag (a component) or its label (PhantomPlacement, str).
        return next((a for a in args if getattr(a, "__name__", None) == part or _tagged(a, part)), None)
    if _tagged(ann, part):  # a tagged union of one component is that component
        return ann
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        field = next((f for k, f in ann.model_fields.items() if part in (k, f.alias)), None)
        return None if field is None else field.annotation
    if typing.get_origin(ann) in (list, tuple, dict) and args:
        return args[-1]
    return None


def _keys_at(model, loc) -> dict:
    """The keys of the mapping at ``loc`` in ``model``, each with the unit suffixes its field takes.

    Examples
    --------
    >>> from medvs.scenario.layout import PhantomPlacement
    >>> _keys_at(PhantomPlacement, ("pose",))
    {'t': ('_mm',), 'thetau': ('_deg',), 'rpy': ('_deg',)}
    """
    ann = model
    for part in loc:
        ann = _step(ann, part)
    ann = _unwrap(ann)
    if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
        return {}
    return {f.alias or k: field_suffixes(f) for k, f in ann.model_fields.items()}


def _key_hint(name: str, suffix: str, keys: dict):
    """The hint for the unknown key ``name`` (SI, written with ``suffix``) among ``keys`` (:func:`_keys_at`).

    A key's name followed by a wrong unit (``t_dg``, ``thetau_rad``) is that key in
    its own unit; any other name gets the nearest key, in the unit it was written in.

    Examples
    --------
    >>> keys = {"t": ("_mm",), "thetau": ("_deg",), "rpy": ("_deg",)}
    >>> _key_hint("t_dg", "", keys), _key_hint("thetau_rad", "", keys), _key_hint("tt", "_mm", keys)
    ("did you mean 't_mm'?", "did you mean 'thetau'?", "did you mean 't_mm'?")
    """
    if not suffix:
        base = next((name[:i] for i in range(len(name) - 1, 0, -1) if name[i] == "_" and name[:i] in keys), None)
        if base is not None:
            name, suffix = base, name[len(base):]
    return did_you_mean(name, keys, lambda key: respelled(key, keys[key], suffix))


def _field_at(model, data, path: str):
    """The model field at the dotted SI ``path`` of the mapping ``data`` that ``model`` validates, or None.

    A union is resolved by the ``type`` of the data there; a path that no field
    holds gives None (validation then names the unknown key or type).

    Examples
    --------
    >>> from medvs.scenario.model import scenario_model
    >>> _field_at(scenario_model(), {"start": {"cMo": {"t": [0, 0, 1]}}}, "start.cMo.t").description
    'translation (m), each component within ±10 m'
    >>> _field_at(scenario_model(), {"controller": {"type": "p", "lambda": 1}}, "controller.lambda").description
    'proportional gain λ (1/s)'
    """
    ann, field = model, None
    for part in path.split("."):
        ann = _unwrap(ann)
        if typing.get_origin(ann) is typing.Union:
            models = [a for a in typing.get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]
            ann = models[0] if len(models) == 1 else _step(ann, data.get("type") if isinstance(data, dict) else None)
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            field = next((f for k, f in ann.model_fields.items() if part in (k, f.alias)), None)
            if field is None:
                return None
            ann = field.annotation
        elif typing.get_origin(ann) in (list, tuple, dict) and typing.get_args(ann):
            field, ann = None, typing.get_args(ann)[-1]
        else:
            return None
        data = data[int(part)] if isinstance(data, list) else data.get(part) if isinstance(data, dict) else None
    return field


def check_suffixes(model, data, units: dict, file: str):
    """Raise a :class:`ConfigError` for the first unit suffix that does not fit its field's unit.

    Parameters
    ----------
    model : pydantic model class
        The model that will validate ``data``.
    data : dict
        The file's mapping, converted by :func:`~medvs.scenario.units.to_si`.
    units : dict
        The suffixes it converted, dotted SI path → suffix.
    file : str
        The file, for the message.

    Examples
    --------
    >>> from medvs.scenario.base import Pose
    >>> check_suffixes(Pose, {"t": [0, 0, 0.3]}, {"t": "_mm"}, "s.yaml")
    >>> check_suffixes(Pose, {"t": [0, 0, 0.3]}, {"t": "_deg"}, "s.yaml")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: s.yaml: t_deg: expected t in m or t_mm in mm, found '_deg, an angle suffix'; did you mean 't_mm'?
    """
    for path, suffix in units.items():
        field = _field_at(model, data, path)
        if field is None or suffix in field_suffixes(field):
            continue
        key, allowed = path.rsplit(".", 1)[-1], field_suffixes(field)
        if allowed:  # one: a field taking both suffixes takes every suffix
            si, scaled, _ = SI_UNITS[allowed[0]]
            unit = next(u for u in units_in(field.description) if u.split("/")[0] == si)
            expected = f"{key} in {unit} or {key}{allowed[0]} in {scaled}{unit[len(si):]}"
        else:
            expected = f"{key} without a unit suffix (its unit is not m or rad)"
        raise ConfigError(file, _written(path, units), expected, f"{suffix}, {SI_UNITS[suffix][2]} suffix",
                          f"did you mean {respelled(key, allowed, suffix)!r}?")


def validate_si(model, raw: dict, file: str):
    """``raw`` converted to SI (:func:`~medvs.scenario.units.to_si`), its suffixes checked and validated by ``model``.

    Returns
    -------
    obj : model instance
    units : dict
        The suffixes converted, dotted SI path → suffix.

    Raises
    ------
    ConfigError
        The first error, as :func:`raise_first_error` words it.

    Examples
    --------
    >>> from medvs.scenario.base import Pose
    >>> pose, units = validate_si(Pose, {"t_mm": [0, 0, 300]}, "s.yaml"); pose.t, units
    ([0.0, 0.0, 0.3], {'t': '_mm'})
    """
    units = {}
    data = to_si(raw, file, units=units)
    check_suffixes(model, data, units, file)
    try:
        return model.model_validate(data), units
    except ValidationError as exc:
        raise_first_error(exc, file, model, units)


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
        from .. import registry

        seam = _seam_at(tuple(err["loc"]))
        if seam is None:  # a model's own tagged union, its tags 'field-type' (a controller's secondary task)
            tags = [t.strip(" '").split("-", 1)[-1] for t in str(ctx.get("expected_tags", "")).split(",")]
            found = str(ctx.get("tag", "")).split("-", 1)[-1]
            raise ConfigError(file, f"{path}.type", "one of " + ", ".join(repr(t) for t in tags), found,
                              did_you_mean(found, tags)) from None
        # Every name of the seam: the schema validated holds only the named components.
        tags = registry.names(seam)
        path = f"{path}.{str(ctx.get('discriminator', 'type')).strip(chr(39))}"
        raise ConfigError(file, path, "a registered type, one of " + ", ".join(repr(t) for t in tags),
                          ctx.get("tag"), did_you_mean(ctx.get("tag"), tags)) from None
    if kind == "angle_beyond_turn":
        raise _angle_error(file, path, ctx["angle"], units) from None
    if kind == "extra_forbidden":
        keys = _keys_at(model, err["loc"][:-1]) if model is not None else {}
        raise ConfigError(file, _written(path, units), _EXPECTED[kind], None,
                          _key_hint(err["loc"][-1], units.get(path, ""), keys)) from None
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
    suffix = _suffix_at(path, units)
    if suffix and kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal") \
            and isinstance(found, (int, float)):
        # A bound on a field the file wrote with a unit suffix: said in that unit, at the key as written.
        factor = SUFFIXES[suffix]
        raise ConfigError(file, _written(path, units), f"a number {op} {bound / factor:.6g}",
                          float(f"{found / factor:.6g}")) from None
    if suffix:  # the key as written, and a finite number in its unit (nan and inf have none)
        path = _written(path, units)
        if isinstance(found, (int, float)) and math.isfinite(found):
            found = float(f"{found / SUFFIXES[suffix]:.6g}")
    raise ConfigError(file, path, expected, found) from None  # SI path: found is in SI units
