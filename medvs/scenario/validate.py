"""Turning pydantic validation errors into one clear :class:`ConfigError`."""
from __future__ import annotations

from ..errors import ConfigError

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


def _first(errors):
    """The first error, or, when a union's members all failed on a number (``stiffness: ideal | N/m``),
    the member that wanted a number: its bound says more than "expected one of 'ideal'"."""
    err = errors[0]
    if err["type"] == "literal_error" and isinstance(err.get("input"), (int, float)):
        same = [e for e in errors[1:] if _path(e["loc"]) == _path(err["loc"]) and e["type"] != "literal_error"]
        return same[0] if same else err
    return err


def raise_first_error(exc, file: str):
    """Raise a :class:`ConfigError` for the first error of a pydantic ``ValidationError``."""
    err = _first(exc.errors(include_url=False))
    kind = err["type"]
    ctx = err.get("ctx") or {}
    path = _path(err["loc"])
    if kind == "union_tag_invalid":
        # The component's type names an unknown component: say which field, what it was, what is close.
        import difflib

        tags = [t.strip().strip("'") for t in str(ctx.get("expected_tags", "")).split(",")]
        close = difflib.get_close_matches(str(ctx.get("tag")), tags, n=1)
        path = f"{path}.{str(ctx.get('discriminator', 'type')).strip(chr(39))}"
        expected = (f"a registered type{f' (did you mean {close[0]!r}?)' if close else ''}, one of "
                    + ", ".join(repr(t) for t in tags))
        raise ConfigError(file, path, expected, ctx.get("tag")) from None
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
    if kind in ("extra_forbidden", "value_error"):  # the message says it all
        found = None
    if isinstance(found, dict):
        found = "a mapping"
    raise ConfigError(file, path, expected, found) from None
