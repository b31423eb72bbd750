"""Reading YAML from files that someone else wrote: bounded, strict, with clear messages.

:func:`load_yaml` is ``yaml.safe_load`` (no Python tags, no code) with limits
that keep a hostile or broken file from hanging medvs or ending in a traceback:

- aliases are expanded at most up to :data:`MAX_NODES` values in all, so that a
  "billion laughs" file (anchors that alias each other ten times per level) is
  refused while it is read, in milliseconds; an alias inside its own anchor (a
  recursive structure) is refused;
- collections nest at most :data:`MAX_DEPTH` levels deep;
- a key given twice in one mapping is refused with both lines (plain
  ``yaml.safe_load`` silently keeps the last one);
- keys are strings: YAML 1.1 reads ``no``, ``1`` or ``null`` as a boolean, a
  number or null, which no medvs field is named; a plain ``on`` key (which
  YAML 1.1 reads as true) is the string ``"on"``, the devices form's field;
- an unknown tag (``!!python/object``...) or a value that its tag cannot hold
  (``2024-13-45``, an integer of 5000 digits) is named with its line.

Every problem is a :class:`~medvs.errors.ConfigError` naming the file and the
line and column.
"""
from __future__ import annotations

import re

import yaml

from ..errors import ConfigError
from ..files import MAX_YAML_BYTES, read_text

__all__ = ["MAX_DEPTH", "MAX_NODES", "load_yaml", "read_yaml_mapping"]

#: Deepest nesting of lists and mappings. Scenarios need 5 levels (``features.0.pose.t.0``).
MAX_DEPTH = 50
#: Most values (scalars, lists and mappings, counted after alias expansion) in one
#: document. The shipped files hold at most 136; a patch marker of the largest size
#: the phantom schema allows (1024 vertices) about 4 100. The bound also caps the
#: time that the pure-Python parser spends on a file: about 2 s on a slow machine.
MAX_NODES = 50_000


_BOOL, _STR = "tag:yaml.org,2002:bool", "tag:yaml.org,2002:str"


def _where(mark) -> str:
    """``'line L, column C'`` of a PyYAML mark (both counted from 1)."""
    return f"line {mark.line + 1}, column {mark.column + 1}"


class _BoundedLoader(yaml.SafeLoader):
    """A ``SafeLoader`` that counts and bounds what it composes and checks mapping keys.

    ``_sizes`` holds the expanded size (values counted with aliases resolved) of
    every finished node, ``_heights`` its expanded nesting (lists and mappings
    inside it, aliases resolved); an alias to an anchor that is not finished yet
    is a recursive alias.
    """

    def __init__(self, text: str, file: str):
        super().__init__(text)
        self.file = file
        self._depth = 0
        self._nodes = 0
        self._sizes = {}
        self._heights = {}

    def _count(self, n, mark):
        self._nodes += n
        if self._nodes > MAX_NODES:
            raise ConfigError(self.file, _where(mark),
                              f"at most {MAX_NODES} values once aliases are expanded",
                              "more (aliases that multiply, a 'billion laughs' file?)")

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            target = self.anchors.get(event.anchor)
            if target is not None and id(target) not in self._sizes:
                raise ConfigError(self.file, _where(event.start_mark),
                                  "no alias inside its own anchor (a recursive alias)", f"*{event.anchor}")
            node = super().compose_node(parent, index)
            self._count(self._sizes[id(node)], event.start_mark)
            self._nest(self._depth + self._heights[id(node)], event.start_mark)  # anchors in anchors nest
            return node
        nested = isinstance(event, yaml.CollectionStartEvent)
        self._depth += nested
        self._nest(self._depth, event.start_mark)
        self._count(1, event.start_mark)
        node = super().compose_node(parent, index)
        self._depth -= nested
        children = _children(node)
        self._sizes[id(node)] = 1 + sum(self._sizes[id(c)] for c in children)
        self._heights[id(node)] = nested + max((self._heights[id(c)] for c in children), default=0)
        return node

    def _nest(self, depth, mark):
        if depth > MAX_DEPTH:
            raise ConfigError(self.file, _where(mark),
                              f"lists and mappings nested at most {MAX_DEPTH} levels deep, aliases expanded",
                              "deeper nesting")

    def construct_object(self, node, deep=False):
        # Constructors of standard tags raise ValueError for values that match a
        # tag's pattern but not its range (month 13, an int above Python's digit limit).
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as exc:
            kind = node.tag.rsplit(":", 1)[-1]
            raise ConfigError(self.file, _where(node.start_mark), f"a valid YAML {kind}", str(exc)) from None

    def construct_mapping(self, node, deep=False):
        first_line = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # '<<: *base' merges, it is no key
                continue
            if key_node.tag == _BOOL and key_node.style is None and key_node.value.lower() == "on":
                key_node.tag = _STR  # 'on: arm' places a device or the phantom: the key is "on", not true
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            if not isinstance(key, str):
                raise ConfigError(self.file, _where(key_node.start_mark),
                                  "a string key (quote keys such as no, 1 or null)", key)
            if key in first_line:
                raise ConfigError(self.file, f"lines {first_line[key]} and {line}",
                                  "each key once per mapping", f"the key {key!r} twice")
            first_line[key] = line
        return super().construct_mapping(node, deep)

    def construct_undefined(self, node):
        raise ConfigError(self.file, _where(node.start_mark),
                          "plain YAML values, without tags such as !!python/object", node.tag)


_BoundedLoader.add_constructor(None, _BoundedLoader.construct_undefined)
# YAML 1.2 floats: PyYAML (YAML 1.1) reads ``1e-4`` (no dot) as a string, and the
# models take no string for a number; a user who writes 1e-4 means a number.
_BoundedLoader.add_implicit_resolver("tag:yaml.org,2002:float",
                                     re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                                     list("-+0123456789"))


def _children(node):
    """The child nodes of a composed node (keys and values of a mapping)."""
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return node.value
    return ()


def _syntax_error(exc: yaml.YAMLError, text: str, file) -> ConfigError:
    """The :class:`ConfigError` for a YAML syntax error: where, and PyYAML's own words."""
    if isinstance(exc, yaml.reader.ReaderError):  # a control character: it has an offset, no mark
        line = text.count("\n", 0, exc.position) + 1
        return ConfigError(file, f"line {line}", "valid YAML", f"a control character (#x{exc.character:02x})")
    mark = getattr(exc, "problem_mark", None)
    where = _where(mark) if mark else ""
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return ConfigError(file, where, "valid YAML", problem)


def load_yaml(text: str, file="<yaml>"):
    """Parse one YAML document with the bounds of this module.

    Parameters
    ----------
    text : str
    file : str
        Where the text comes from, for messages.

    Returns
    -------
    The parsed value (mappings, lists, strings, numbers, booleans, None), each
    alias a copy of its anchor: an override of one place never changes another
    (``controllers.vs: *vs`` stays the anchor's value when ``controller`` is set).

    Raises
    ------
    ConfigError
        Naming ``file`` and the line: invalid YAML, too many values or too deep,
        a recursive alias, a duplicate or non-string key, an unknown tag.

    Examples
    --------
    >>> load_yaml("controller: {type: p, lambda: 0.5}")
    {'controller': {'type': 'p', 'lambda': 0.5}}
    >>> load_yaml("a: 1\\nb: 2\\na: 3\\n", "s.yaml")
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: s.yaml: lines 1 and 3: expected each key once per mapping, found "the key 'a' twice"
    """
    try:
        loader = _BoundedLoader(text, str(file))  # already checks for control characters
        try:
            return _unshared(loader.get_single_data())
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        raise _syntax_error(exc, text, file) from None


def _unshared(value):
    """``value`` with every mapping and list its own object: PyYAML returns one object for an anchor and
    its aliases. Bounded by :data:`MAX_NODES` and :data:`MAX_DEPTH`, as the expansion was counted while
    reading."""
    if isinstance(value, dict):
        return {k: _unshared(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_unshared(v) for v in value]
    return value


def _what(value) -> str:
    """What a parsed YAML document is, for messages: ``'an empty file'``, ``'a list'``."""
    if value is None:
        return "an empty file"
    return {list: "a list", str: "a single string"}.get(type(value), f"a single {type(value).__name__}")


def read_yaml_mapping(path, what: str = "scenario file") -> dict:
    """Read and parse a YAML file that holds a mapping.

    At most :data:`medvs.files.MAX_YAML_BYTES` bytes of UTF-8 text are read
    (:func:`medvs.files.read_text`), then parsed with :func:`load_yaml`.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages: ``"scenario file"``, ``"phantom file"``.

    Raises
    ------
    ConfigError
        Naming ``path``: unreadable, not UTF-8, invalid or unbounded YAML, not a mapping.

    Examples
    --------
    >>> read_yaml_mapping("scenarios/quickstart.yaml")["controller"]["type"]
    'p'
    """
    raw = load_yaml(read_text(path, MAX_YAML_BYTES, what), path)
    if not isinstance(raw, dict):
        raise ConfigError(path, "", f"a mapping of {what.removesuffix(' file')} fields", _what(raw))
    return raw
