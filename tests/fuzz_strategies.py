"""Hypothesis strategies for the fuzz suite (tests/test_fuzz.py): broken and hostile scenario files.

Each strategy draws a :class:`Case`: the files to lay out in a sandbox (a scenario and
whatever it points at), the command-line details, and what an error message must name.
There are two sources:

- files generated from the JSON Schema of scenarios (and of phantoms), valid as far as
  the schema can tell, so that what the schema lets through is tried too;
- the shipped scenarios and phantoms, mutated by category (issue 6): missing keys, wrong
  types, non-finite and huge numbers, broken encodings, YAML tricks, odd paths, wrong
  shapes, broken meshes and broken recordings.

Paths in file contents and arguments may hold :data:`SANDBOX`, replaced by the sandbox's
absolute path when the case is laid out, so that nothing a case names is outside it.
"""
from __future__ import annotations

import copy
import datetime
import functools
import json
import math
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]

#: Stands for the sandbox's absolute path in file contents and arguments.
SANDBOX = "@SANDBOX@"
#: File contents that mean "make a FIFO here" and "make a directory here".
FIFO = "<fifo>"
DIRECTORY = "<directory>"


@dataclass(frozen=True)
class Symlink:
    """File contents that mean "make a symbolic link to ``target`` here"."""

    target: str


#: A token planted in files that are no medvs format: an error message must never show it.
SECRET = "SECRET-7f3a9c-do-not-print"
SECRET_TEXT = f"-----BEGIN PRIVATE KEY-----\n{SECRET}\nMIIEvQIBADANBgkqhkiG9w0BAQEFAASC\n-----END PRIVATE KEY-----\n"
#: Where the secret file is laid out, relative to the scenario folder.
SECRET_FILE = "private/id_key"
#: Read-only system files that are no medvs format (their contents must not be echoed either).
SYSTEM_FILES = ("/etc/hostname", "/etc/passwd")


def _first_line(path):
    try:
        return Path(path).read_text().splitlines()[0].strip()
    except (OSError, IndexError, UnicodeDecodeError):
        return ""


#: What must not be printed about each system file: its first line, when long enough to be telling.
SYSTEM_SECRETS = {p: tuple(s for s in [_first_line(p)] if len(s) >= 6) for p in SYSTEM_FILES}


@dataclass(frozen=True)
class Case:
    """One generated input and how to judge what medvs does with it.

    Attributes
    ----------
    category, kind : str
        The issue's category and a finer label (counted, so the suite can report both).
    scenario : str
        The scenario path given to medvs, relative to the scenario folder (or absolute).
    files : tuple of (path, content)
        Files to lay out, relative to the scenario folder; ``content`` is bytes,
        :data:`FIFO`, :data:`DIRECTORY` or a :class:`Symlink`.
    expect : tuple of (file needles, field needles)
        Alternatives for an exit-2 message: it must name one of the files of some
        alternative and, if that alternative has fields, one of its fields.
    secrets : tuple of str
        Strings that must never be printed.
    run : bool
        Also ``medvs run`` the file (``validate`` always runs).
    out : str or None
        ``--out`` (relative to the working folder, or absolute); None for the default
        ``results/<name>``.
    touches : tuple of str
        Dotted paths the mutation changed: the harness does not shorten the run through
        a ``--set`` on them.
    plots : bool
        Keep the plots on (the mutation is about something that the plots print).
    summary : str
        One line on what was changed, for the report of a failing example.
    """

    category: str
    kind: str
    scenario: str
    files: tuple = ()
    expect: tuple = ()
    secrets: tuple = ()
    run: bool = False
    out: str | None = f"{SANDBOX}/out"
    touches: tuple = ()
    plots: bool = False
    summary: str = field(default="", compare=False)

    def __repr__(self):  # what a failing example prints: short and telling, not the file contents
        return (f"Case({self.category}/{self.kind}: {self.summary or self.scenario}, run={self.run}, "
                f"out={self.out!r})")

    def _repr_pretty_(self, printer, cycle):  # Hypothesis's printer would list every field
        printer.text(repr(self))


# ---------------------------------------------------------------------------------------------
# The shipped files

class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 booleans: a key such as ``on:`` stays the string 'on'."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))


def _read_dir(folder):
    return {p.stem: (p.read_bytes(), yaml.load(p.read_text(), Loader=_Loader)) for p in sorted(folder.glob("*.yaml"))}


SCENARIOS = _read_dir(ROOT / "scenarios")
PHANTOMS = _read_dir(ROOT / "phantoms")
PHANTOM_FILES = tuple((f"phantoms/{p.name}", p.read_bytes()) for p in sorted((ROOT / "phantoms").iterdir())
                      if p.suffix in (".yaml", ".stl", ".obj", ".ply"))
LIVER_STL = (ROOT / "phantoms" / "liver.stl").read_bytes()
MAKE_LIVER = (ROOT / "phantoms" / "make_liver.py").read_bytes()


def phantom_of(scenario: str) -> str | None:
    """The shipped phantom a shipped scenario uses (by name, or by its file ``../phantoms/<name>.yaml``), or None."""
    ref = SCENARIOS[scenario][1].get("phantom")
    ref = ref.get("name") if isinstance(ref, dict) else ref  # {name: ..., on: ..., pose: ...}
    if not isinstance(ref, str):
        return None
    name = Path(ref).stem if ref.startswith("../phantoms/") else ref
    return name if name in PHANTOMS else None


def reading_sandbox_phantom(scenario: str) -> dict:
    """The tree of a shipped scenario with its phantom named by the sandbox's file ``../phantoms/<name>.yaml``.

    A shipped scenario names its phantom by name, which resolves to the installed
    file: a case that changes the sandbox's copy of the phantom needs the scenario to read that copy.
    """
    data = copy.deepcopy(SCENARIOS[scenario][1])
    ref = f"../phantoms/{phantom_of(scenario)}.yaml"
    if isinstance(data["phantom"], dict):
        data["phantom"]["name"] = ref
    else:
        data["phantom"] = ref
    return data


#: The shipped scenarios whose phantom is a shipped phantom file, which a case may replace.
WITH_PHANTOM = sorted(s for s in SCENARIOS if phantom_of(s))


def marker_names(phantom: str) -> list[str]:
    """What a feature's ``marker(s)`` may name: the phantom's markers, and its meshes (rods, jaws, strings)."""
    spec = PHANTOMS[phantom][1]
    markers = spec.get("markers", {})
    return [m["name"] for kind in ("points", "lines", "patches") for m in markers.get(kind, [])] + \
        [m["name"] for m in spec.get("meshes", []) if "name" in m]


def _dump(data) -> bytes:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=4096).encode()


def _scenario_file(name: str) -> str:
    return f"scenarios/{name}.yaml"


def _base_files(extra=()):
    """The shipped phantoms and the secret file, then ``extra`` (later entries win)."""
    return PHANTOM_FILES + ((SECRET_FILE, SECRET_TEXT.encode()),) + tuple(extra)


def prefixes(path: str) -> tuple[str, ...]:
    """``a.b_mm.2`` → the dotted prefixes, also with unit suffixes dropped (``a.b.2``).

    Examples
    --------
    >>> prefixes("start.cMo.t_mm")
    ('start', 'start.cMo', 'start.cMo.t_mm', 'start.cMo.t')
    """
    parts = path.split(".")
    out = []
    for i in range(1, len(parts) + 1):
        head = ".".join(parts[:i])
        si = ".".join(re.sub(r"_(mm|deg)$", "", p) for p in parts[:i])
        out += [head] + ([si] if si != head else [])
    return tuple(dict.fromkeys(out))


def _dotted(path) -> str:
    return ".".join(str(p) for p in path)


def _nodes(data, path=()):
    """Every (path, value) of a parsed YAML tree, the root excluded, containers included."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        yield path + (k,), v
        yield from _nodes(v, path + (k,))


def _replace(data, path, value=None, delete=False):
    out = copy.deepcopy(data)
    node = out
    for p in path[:-1]:
        node = node[p]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


# A target of a field mutation: the scenario itself, or the phantom that it uses.
_TARGETS = [("scenario", s) for s in SCENARIOS] + [("phantom", s) for s in WITH_PHANTOM]


def _seen_in_scenario(scen_file):
    """The alternative for a phantom change that shows in the scenario instead: a marker that
    is gone, no longer visible from the desired or start pose, or lost by the exploratory
    motions of the Jacobian estimation (a mesh that now hides it)."""
    return (Path(scen_file).name,), ("phantom", "features", "desired", "start", "jacobian")


def _field_case(category, kind, target, scenario, path, data, run, plots=False):
    """A case whose mutated tree ``data`` replaces the target file (scenario or its phantom)."""
    dotted = _dotted(path)
    scen_file = _scenario_file(scenario)
    if target == "scenario":
        files = _base_files([(scen_file, _dump(data))])
        # A value the model accepts (a principal point at -1 px, a focal of 1e16 px) may leave
        # the markers out of view: then the message names the pose that shows no marker.
        expect = (((Path(scen_file).name,), prefixes(dotted)),
                  ((Path(scen_file).name,), ("desired.cMo", "start.cMo")))
        touches = (dotted,)
    else:
        ph = phantom_of(scenario)
        files = _base_files([(scen_file, _dump(reading_sandbox_phantom(scenario))),
                             (f"phantoms/{ph}.yaml", _dump(data))])
        expect = (((f"{ph}.yaml",), prefixes(dotted)), _seen_in_scenario(scen_file))
        touches = ()
    return Case(category, kind, scen_file, files, expect, run=run, touches=touches, plots=plots,
                summary=f"{target} of {scenario}: {dotted}")


def _tree(target, scenario):
    return SCENARIOS[scenario][1] if target == "scenario" else PHANTOMS[phantom_of(scenario)][1]


@st.composite
def _mutation(draw, category, pick, values):
    """Pick a node of a shipped tree with ``pick(path, value)`` and replace it by one of ``values(value)``."""
    target, scenario = draw(st.sampled_from(_TARGETS))
    tree = _tree(target, scenario)
    nodes = [(p, v) for p, v in _nodes(tree) if pick(p, v)] or list(_nodes(tree))
    path, old = draw(st.sampled_from(nodes))
    kind, new = draw(values(old))
    return _field_case(category, kind, target, scenario, path, _replace(tree, path, new),
                       run=draw(st.booleans()))


# ---------------------------------------------------------------------------------------------
# Category: missing keys

@st.composite
def missing_keys(draw):
    """A key (or a list entry) of a shipped scenario or phantom deleted."""
    target, scenario = draw(st.sampled_from(_TARGETS))
    tree = _tree(target, scenario)
    path, _ = draw(st.sampled_from(list(_nodes(tree))))
    kind = "list entry" if isinstance(path[-1], int) else "key"
    return _field_case("missing_key", kind, target, scenario, path, _replace(tree, path, delete=True),
                       run=draw(st.booleans()))


# ---------------------------------------------------------------------------------------------
# Category: wrong types

_WRONG_TYPES = [
    ("string", "soon"), ("empty string", ""), ("numeric string", "1e3"), ("hex string", "0x10"),
    ("true", True), ("false", False), ("null", None), ("int", 7), ("float", 0.5), ("empty list", []),
    ("list of str", ["a"]), ("empty mapping", {}), ("mapping", {"a": 1}),
    ("date", datetime.date(2020, 1, 1)), ("bytes", b"\xff\x00binary"),
]


def wrong_types():
    """A node of a shipped scenario or phantom replaced by a value of another type."""
    values = lambda old: st.sampled_from(_WRONG_TYPES).map(lambda kv: (kv[0], copy.deepcopy(kv[1])))
    return _mutation("wrong_type", lambda p, v: True, values)


# ---------------------------------------------------------------------------------------------
# Category: huge and non-finite numbers

_NUMBERS = [
    ("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("1e308", 1e308), ("-1e308", -1e308),
    ("-1", -1), ("0", 0), ("-0.0", -0.0), ("subnormal", 5e-324), ("1e-300", 1e-300), ("2^53+1", 2**53 + 1),
    ("2^63", 2**63), ("2^64+1", 2**64 + 1), ("-2^63-1", -2**63 - 1), ("10^400", 10**400), ("1e16", 1e16),
]


def bad_numbers():
    """A number of a shipped scenario or phantom (or any leaf) replaced by a huge or non-finite one."""
    numeric = lambda p, v: isinstance(v, (int, float)) and not isinstance(v, bool)
    return _mutation("bad_number", numeric, lambda old: st.sampled_from(_NUMBERS))


# ---------------------------------------------------------------------------------------------
# Category: wrong shapes

def _reshapes(old):
    if isinstance(old, list):
        first = old[0] if old else 0
        options = [("shorter list", old[:-1]), ("longer list", old + [copy.deepcopy(first)]),
                   ("empty list", []), ("scalar for list", first if not isinstance(first, (list, dict)) else 5),
                   ("mapping for list", {"items": old}), ("nested list", [old])]
    elif isinstance(old, dict):
        options = [("list for mapping", list(old.values())), ("list of mapping", [old]),
                   ("scalar for mapping", "x"), ("empty mapping", {})]
    else:
        options = [("list for scalar", [old]), ("pair for scalar", [old, old]),
                   ("mapping for scalar", {"value": old})]
    return st.sampled_from(options).map(lambda kv: (kv[0], copy.deepcopy(kv[1])))


def wrong_shapes():
    """A list of the wrong length, a scalar for a list, a mapping for a list and the like."""
    return _mutation("wrong_shape", lambda p, v: isinstance(v, (list, dict)), _reshapes)


# ---------------------------------------------------------------------------------------------
# Category: broken encodings (file level)

def _nul_inside(text: bytes, at: int) -> bytes:
    i = at % max(len(text), 1)
    return text[:i] + b"\x00" + text[i:]


_ENCODINGS = [
    ("utf-16 with BOM", lambda t, r: t.decode().encode("utf-16")),
    ("utf-16-be without BOM", lambda t, r: t.decode().encode("utf-16-be")),
    ("utf-32", lambda t, r: t.decode().encode("utf-32")),
    ("latin-1", lambda t, r: t.decode().replace("description: ", "description: Lésion hépatique ", 1)
     .encode("latin-1", "replace") + "# façade\n".encode("latin-1")),
    ("utf-8 BOM", lambda t, r: b"\xef\xbb\xbf" + t),
    ("double BOM", lambda t, r: b"\xef\xbb\xbf\xef\xbb\xbf" + t),
    ("utf-16 BOM on utf-8", lambda t, r: b"\xff\xfe" + t),
    ("NUL byte", lambda t, r: _nul_inside(t, r)),
    ("NUL bytes everywhere", lambda t, r: t.replace(b"\n", b"\x00\n")),
    ("truncated multibyte", lambda t, r: t + "# é".encode()[:-1]),
    ("lone surrogate", lambda t, r: t + b"# \xed\xa0\x80\n"),
    ("overlong utf-8", lambda t, r: t + b"# \xc0\xaf\n"),
    ("CRLF", lambda t, r: t.replace(b"\n", b"\r\n")),
    ("CR only", lambda t, r: t.replace(b"\n", b"\r")),
    ("terminal escapes", lambda t, r: t.replace(b"description: ", b"description: \x1b[2J\x1b[31m\x07", 1)),
    ("C1 controls", lambda t, r: t + "# \x85\x9b\n".encode()),
    ("truncated", lambda t, r: t[: r % max(len(t), 1)]),
]


@st.composite
def encodings(draw):
    """A shipped scenario, phantom or recording with its bytes re-encoded or corrupted."""
    kind, transform = draw(st.sampled_from(_ENCODINGS))
    where = draw(st.sampled_from(["scenario", "phantom", "recording"]))
    scenario = draw(st.sampled_from(WITH_PHANTOM if where == "phantom" else sorted(SCENARIOS)))
    r = draw(st.integers(0, 10_000))
    scen_file = _scenario_file(scenario)
    if where == "scenario":
        name, files = Path(scen_file).name, [(scen_file, transform(SCENARIOS[scenario][0], r))]
    elif where == "phantom":
        ph = phantom_of(scenario)
        name = f"{ph}.yaml"
        files = [(scen_file, _dump(reading_sandbox_phantom(scenario))),
                 (f"phantoms/{name}", transform(PHANTOMS[ph][0], r))]
    else:
        name = "breath.csv"
        csv = b"# a recorded breathing trace\nt,x,y,z\n0,0,0,0\n1,0.001,0,0\n2,0,0,0\n"
        files = [(scen_file, _dump(_with_recording(scenario, name))), (f"scenarios/{name}", transform(csv, r))]
    expect = (((name,), ()),) + ((_seen_in_scenario(scen_file),) if where == "phantom" else ())
    return Case("encoding", f"{kind} ({where})", scen_file, _base_files(files), expect,
                run=draw(st.booleans()), summary=f"{where} of {scenario}")


@st.composite
def garbage_files(draw):
    """A scenario that is binary garbage, random text or a file of another format."""
    scenario = _scenario_file(draw(st.sampled_from(sorted(SCENARIOS))))
    kind, content = draw(st.one_of(
        st.binary(max_size=3000).map(lambda b: ("random bytes", b)),
        st.text(max_size=500).map(lambda t: ("random text", t.encode())),
        st.just(("STL mesh", LIVER_STL[:5000])),
        st.just(("JSON", json.dumps({"name": "x", "phantom": 3}).encode())),
        st.just(("private key", SECRET_TEXT.encode())),
        st.just(("empty", b"")),
    ))
    secrets = (SECRET,) if kind == "private key" else ()
    return Case("encoding", kind, scenario, _base_files([(scenario, content)]),
                (((Path(scenario).name,), ()),), secrets=secrets, run=draw(st.booleans()))


# ---------------------------------------------------------------------------------------------
# Category: YAML tricks (file level, or the key they sit on)

def _laughs(levels=9, width=9):
    lines = ["description:", "  l0: &l0 lol"]
    for i in range(1, levels):
        lines.append(f"  l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def _nest(depth, kind):
    return ("[" * depth + "]" * depth) if kind == "list" else ("{a: " * depth + "1" + "}" * depth)


_HUGE_INT = "1" + "0" * 5000

# (kind, text to append to the scenario, keys it sits on: dropped from the scenario first).
# Sizes stay small enough to parse in well under the hang limit on a loaded machine.
_TRICKS = [
    ("recursive list alias", "description: &a [*a]\n", ("description",)),
    ("recursive mapping alias", "run: &r {duration: 1, x: *r}\n", ("run",)),
    ("recursive alias in features", "features: &f [{type: point, markers: *f}]\n", ("features",)),
    ("billion laughs", _laughs(), ("description",)),
    ("wide alias bomb", _laughs(5, 60), ("description",)),
    ("undefined alias", "description: *nowhere\n", ("description",)),
    ("deep list nesting 100", f"description: {_nest(100, 'list')}\n", ("description",)),
    ("deep list nesting 5000", f"description: {_nest(5000, 'list')}\n", ("description",)),
    ("deep mapping nesting 5000", f"description: {_nest(5000, 'map')}\n", ("description",)),
    ("deep block nesting", "description:\n" + "".join(" " * (i + 1) + f"k{i}:\n" for i in range(800)) + " " * 801
     + "v: 1\n", ("description",)),
    ("python object tag", f"description: !!python/object/apply:os.system ['touch {SANDBOX}/pwned']\n",
     ("description",)),
    ("python name tag", "description: !!python/name:os.system\n", ("description",)),
    ("python module tag", "description: !!python/module:os\n", ("description",)),
    ("unknown local tag", "description: !include /etc/passwd\n", ("description",)),
    ("binary tag", "name: !!binary /w==\n", ("name",)),
    ("set tag", "description: !!set {a, b}\n", ("description",)),
    ("timestamp", "name: 2001-12-14t21:59:43.10-05:00\n", ("name",)),
    ("str tag on number", "seed: !!str 5\n", ("seed",)),
    ("float tag on text", "seed: !!float abc\n", ("seed",)),
    ("huge int", f"seed: {_HUGE_INT}\n", ("seed",)),
    ("huge int duration", f"run: {{duration: {_HUGE_INT}}}\n", ("run",)),
    ("float literal overflowing to inf", "run: {duration: 1.0e+400}\n", ("run",)),
    ("nan literal", "run: {duration: .NaN}\n", ("run",)),
    ("octal and sexagesimal", "seed: 0o17\nrun: {duration: 1:30}\n", ("seed", "run")),
    ("yes/no booleans", "output: {plots: no, timeseries: yes}\n", ("output",)),
    ("complex key", "? [a, b]\n: 1\n", ()),
    ("mapping key", "? {a: 1}\n: 1\n", ()),
    ("int key", "1: x\n", ()),
    ("null key", "~: x\n", ()),
    ("merge key", "controllers: {base: &b {type: p, lambda: 0.5}}\ncontroller: {<<: *b, lambda: 0.7}\n",
     ("controller", "controllers")),
    ("tab indentation", "run:\n\tduration: 1\n", ("run",)),
    ("second document", "---\nname: other\n", ()),
    ("document end and junk", "...\n%%% junk\n", ()),
    ("directive", "%YAML 1.1\n%TAG ! tag:x,2000:\n", ()),
    ("very long line", "description: " + "x" * 200_000 + "\n", ("description",)),
    ("very long key", "k" * 200_000 + ": 1\n", ()),
    ("many keys", "".join(f"x{i}: {i}\n" for i in range(5_000)), ()),
]


@st.composite
def yaml_tricks(draw):
    """A shipped scenario with a YAML trick: aliases, bombs, tags, nesting, duplicate keys, tabs."""
    scenario = draw(st.sampled_from(sorted(SCENARIOS)))
    scen_file = _scenario_file(scenario)
    text, data = SCENARIOS[scenario]
    if draw(st.integers(0, len(_TRICKS))) == len(_TRICKS):  # duplicate key: a key's line written twice
        lines = text.decode().splitlines(keepends=True)
        keyed = [i for i, ln in enumerate(lines) if re.match(r"\s*[A-Za-z_]+:", ln)]
        i = draw(st.sampled_from(keyed))
        key = lines[i].split(":")[0].strip()
        body = "".join(lines[: i + 1] + [lines[i]] + lines[i + 1:])
        return Case("yaml_trick", "duplicate key", scen_file,
                    _base_files([(scen_file, body.encode())]), (((Path(scen_file).name,), (key,)),),
                    run=draw(st.booleans()), touches=(key,), summary=f"{scenario}: {key!r} at line {i + 1}")
    kind, trick, keys = draw(st.sampled_from(_TRICKS))
    kept = {k: v for k, v in data.items() if k not in keys}
    body = _dump(kept) + trick.encode()
    fields = tuple(f for k in keys for f in prefixes(k))
    expect = (((Path(scen_file).name,), ()),) if not fields else (((Path(scen_file).name,), fields),
                                                                 ((Path(scen_file).name,), ("line",)))
    return Case("yaml_trick", kind, scen_file, _base_files([(scen_file, body)]), expect,
                run=draw(st.booleans()), touches=keys, summary=scenario)


# ---------------------------------------------------------------------------------------------
# Category: odd paths

# Names as a scenario gives them. Run without --out, they decide where results go, so
# every one of them stays inside the sandbox: the working folder is 3 levels deep in it.
_NAMES = [
    "", ".", "..", "../x", "../../x", "../../../x", "./../x", "a/b/c", "results", "previous", "/",
    f"{SANDBOX}/victim", f"{SANDBOX}/newdir", f"{SANDBOX}/home/user/work/user_files", "x" * 300, "y" * 5000,
    "-rf", "~", "$HOME", "$x^$", r"\frac{1}{0}$", "%(name)s {0}", "nul\x00byte", "名前", "with space", " ",
    "\n", "\t", "con", ".hidden", "...", "a\\b", "*", "_", "-", "é",
]


@st.composite
def odd_names(draw):
    """A scenario ``name`` that is a path, empty, huge or full of markup, run without --out."""
    scenario = draw(st.sampled_from(["quickstart", "ibvs_4points", "pbvs"]))
    name = draw(st.sampled_from(_NAMES))
    if name == "/":  # never handed to medvs run: a name used as a path would replace '/' itself
        name = f"{SANDBOX}/"
    data = dict(SCENARIOS[scenario][1], name=name)
    scen_file = _scenario_file(scenario)
    return Case("odd_path", f"name {name.replace(SANDBOX, '<sandbox>')[:20]!r}", scen_file,
                _base_files([(scen_file, _dump(data))]), (((Path(scen_file).name,), ("name",)),),
                run=True, out=None, touches=("name",), plots="$" in name or "%" in name,
                summary=f"name: {name[:40]!r}")


# (kind, phantom reference, extra files); a reference is relative to the scenario's folder.
_PHANTOM_PATHS = [
    ("/dev/zero", "/dev/zero", ()), ("/dev/null", "/dev/null", ()), ("directory", "../phantoms", ()),
    ("directory named .yaml", "../phantoms/dir.yaml", (("phantoms/dir.yaml", DIRECTORY),)),
    ("FIFO", "../phantoms/fifo.yaml", (("phantoms/fifo.yaml", FIFO),)),
    ("missing file", "../phantoms/nowhere.yaml", ()), ("empty reference", "", ()),
    ("mesh as phantom", "../phantoms/liver.stl", ()),
    ("script as phantom", "../phantoms/make_liver.py", (("phantoms/make_liver.py", MAKE_LIVER),)),
    ("over-long name", "../phantoms/" + "p" * 300 + ".yaml", ()),
    ("over-long path", "/".join(["d" * 200] * 30) + ".yaml", ()),
    ("path under a file", "../phantoms/liver.yaml/x.yaml", ()),
    ("private key", f"../{SECRET_FILE}", ()), ("system file", SYSTEM_FILES[0], ()),
    ("another system file", SYSTEM_FILES[1], ()), ("NUL in path", "liver\x00.yaml", ()),
    ("symlink loop", "../phantoms/loop.yaml", (("phantoms/loop.yaml", Symlink("loop.yaml")),)),
    ("scenario as phantom", "quickstart.yaml", ()), ("url", "http://example.invalid/liver.yaml", ()),
]


@st.composite
def odd_phantom_paths(draw):
    """A phantom reference to /dev/zero, a directory, a FIFO, a missing or over-long file, a non-phantom."""
    scenario = draw(st.sampled_from(["quickstart", "ibvs_4points", "servo_2_5d"]))
    kind, ref, extra = draw(st.sampled_from(_PHANTOM_PATHS))
    scen_file = _scenario_file(scenario)
    data = dict(SCENARIOS[scenario][1], phantom=ref)
    secrets = (SECRET,) if kind == "private key" else SYSTEM_SECRETS.get(ref, ())
    files = [(scen_file, _dump(data))] + list(extra) + [("scenarios/quickstart.yaml", SCENARIOS["quickstart"][0])]
    tail = Path(ref.replace("\x00", "")).name[:60] or "phantom"
    return Case("odd_path", f"phantom {kind}", scen_file, _base_files(files),
                (((Path(scen_file).name,), ("phantom",)), ((tail,), ())), secrets=secrets,
                run=draw(st.booleans()), summary=f"phantom: {ref[:60]!r}")


# (kind, scenario argument, extra files)
_SCENARIO_ARGS = [
    ("directory", "scenarios", ()), ("FIFO", "scenarios/fifo.yaml", (("scenarios/fifo.yaml", FIFO),)),
    ("/dev/zero", "/dev/zero", ()), ("/dev/null", "/dev/null", ()), ("missing", "scenarios/nowhere.yaml", ()),
    ("over-long name", "scenarios/" + "s" * 300 + ".yaml", ()),
    ("path under a file", "scenarios/quickstart.yaml/x.yaml", ()),
    ("private key", SECRET_FILE, ()), ("system file", SYSTEM_FILES[0], ()),
    ("symlink loop", "scenarios/loop.yaml", (("scenarios/loop.yaml", Symlink("loop.yaml")),)),
]


@st.composite
def odd_scenario_paths(draw):
    """The scenario argument itself: a directory, a FIFO, a device, a missing or over-long file."""
    kind, arg, extra = draw(st.sampled_from(_SCENARIO_ARGS))
    files = [("scenarios/quickstart.yaml", SCENARIOS["quickstart"][0])] + list(extra)
    secrets = (SECRET,) if kind == "private key" else SYSTEM_SECRETS.get(arg, ())
    return Case("odd_path", f"scenario argument {kind}", arg, _base_files(files),
                (((Path(arg).name[:60],), ()),), secrets=secrets, run=draw(st.booleans()))


# --out as a user gives it (relative to the working folder, 3 levels inside the sandbox).
_OUTS = [
    "user_files", "user_files/keep.txt", "user_files/keep.txt/sub", ".", "", "..", "results",
    "results/previous", f"{SANDBOX}/victim", f"{SANDBOX}/scen/scenarios", "new/deeper/out", "o" * 300,
]


@st.composite
def odd_outs(draw):
    """``--out`` at a user's folder, a file, a path under a file, the working folder and the like."""
    name = draw(st.sampled_from(["quickstart", "ibvs_4points"]))
    scenario = _scenario_file(name)
    out = draw(st.sampled_from(_OUTS))
    return Case("odd_path", f"--out {out.replace(SANDBOX, '<sandbox>')[:20]!r}", scenario,
                _base_files([(scenario, SCENARIOS[name][0])]),
                (((Path(out).name[:60] or ".",), ()), (("--out",), ())), run=True, out=out)


def odd_paths():
    """Odd names (which decide the results folder), phantom references, scenario arguments and --out."""
    return st.one_of(odd_names(), odd_phantom_paths(), odd_scenario_paths(), odd_outs())


# ---------------------------------------------------------------------------------------------
# Category: broken meshes

def _stl(triangles, count=None) -> bytes:
    """A binary STL of ``triangles`` (each 12 floats: normal then 3 vertices), with ``count`` in its header."""
    body = b"".join(struct.pack("<12fH", *t, 0) for t in triangles)
    return b"medvs fuzz".ljust(80, b" ") + struct.pack("<I", len(triangles) if count is None else count) + body


_TRIANGLE = (0, 0, 1, 0, 0, 0, 0.01, 0, 0, 0, 0.01, 0)
_finite = st.floats(-1.0, 1.0, allow_nan=False, width=32)
_any32 = st.floats(width=32)


def _mesh_content():
    return st.one_of(
        st.just(("empty", b"")),
        st.binary(min_size=1, max_size=4000).map(lambda b: ("random bytes", b)),
        st.text(min_size=1, max_size=400).map(lambda t: ("random text", t.encode())),
        st.lists(st.tuples(*[_any32] * 12), min_size=1, max_size=40).map(lambda t: ("random STL", _stl(t))),
        st.lists(st.tuples(*[_finite] * 12), min_size=1, max_size=40).map(lambda t: ("finite random STL", _stl(t))),
        st.just(("STL count lies", _stl([_TRIANGLE], count=2**32 - 1))),
        st.just(("STL count zero", _stl([], count=0))),
        st.just(("STL NaN vertices", _stl([(math.nan,) * 12] * 4))),
        st.just(("STL degenerate", _stl([(0.0,) * 12] * 8))),
        st.just(("STL one triangle", _stl([_TRIANGLE]))),
        st.just(("STL truncated", LIVER_STL[:1000])),
        st.just(("ASCII STL junk", b"solid x\n facet normal a b c\n  outer loop\n   vertex 1 2\nendsolid\n")),
        st.just(("OBJ junk", b"v 1 2\nv nan inf 0\nf 1 2 3 4 99\n")),
        st.just(("PLY huge count", b"ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\n"
                                   b"end_header\n1\n")),
        st.just(("private key", SECRET_TEXT.encode())),
    )


# Mostly formats that medvs reads, so that the contents are what gets checked.
_MESH_EXTS = ["stl"] * 4 + ["STL", "obj", "obj", "ply", "ply", "off", "glb", "gltf", "dae", "3mf", "xyz", ""]


@st.composite
def meshes(draw):
    """A phantom whose mesh file is empty, garbage, random STL bytes, a special file or missing."""
    scenario = draw(st.sampled_from(["quickstart", "ibvs_4points", "flexible_endoscope"]))
    ph = phantom_of(scenario)
    special = draw(st.sampled_from([None, None, None, None, "directory", "FIFO", "/dev/zero", "missing",
                                    "over-long name", "system file", "phantom file"]))
    ext = draw(st.sampled_from(_MESH_EXTS))
    name = "organ" + (f".{ext}" if ext else "")
    extra = []
    if special is None:
        kind, content = draw(_mesh_content())
        extra.append((f"phantoms/{name}", content))
        ref = name
    else:
        kind, content = special, None
        ref = {"directory": name, "FIFO": name, "/dev/zero": "/dev/zero", "missing": "nowhere.stl",
               "over-long name": "m" * 300 + ".stl", "system file": SYSTEM_FILES[0],
               "phantom file": f"{ph}.yaml"}[special]
        if special in ("directory", "FIFO"):
            extra.append((f"phantoms/{name}", DIRECTORY if special == "directory" else FIFO))
    data = copy.deepcopy(PHANTOMS[ph][1])
    data["meshes"] = [{"name": "organ", "file": ref, "tissue": {"name": "liver", "color": [150, 60, 50]}}]
    scen_file = _scenario_file(scenario)
    files = [(scen_file, _dump(reading_sandbox_phantom(scenario))), (f"phantoms/{ph}.yaml", _dump(data))] + extra
    mesh_name = Path(ref).name[:60]
    return Case("mesh", f"{kind} .{ext}" if special is None else kind, scen_file, _base_files(files),
                (((mesh_name,), ()), ((f"{ph}.yaml",), prefixes("meshes.0.file")), _seen_in_scenario(scen_file)),
                secrets=(SECRET,) if kind == "private key" else SYSTEM_SECRETS.get(ref, ()), run=True,
                summary=f"{ph}: {ref[:60]}")


# ---------------------------------------------------------------------------------------------
# Category: broken recordings

def _with_recording(scenario, ref):
    data = copy.deepcopy(SCENARIOS[scenario][1])
    data["motion"] = [{"type": "recorded", "file": ref, "scale": 0.001}]
    return data


_GOOD_ROWS = "".join(f"{i * 0.1:.1f},{math.sin(i / 5):.4f},0,0\n" for i in range(50))
_CSVS = [
    ("empty", b""), ("header only", b"t,x,y,z\n"), ("comments only", b"# nothing\n# here\n"),
    ("no header", _GOOD_ROWS.encode()), ("missing column", b"t,x,y\n0,0,0\n1,1,1\n"),
    ("NaN value", b"t,x,y,z\n0,0,0,0\n1,nan,0,0\n"), ("inf value", b"t,x,y,z\n0,0,0,0\n1,inf,0,0\n"),
    ("1e308 values", b"t,x,y,z\n0,1e308,1e308,1e308\n1,-1e308,0,0\n"),
    ("huge time", b"t,x,y,z\n0,0,0,0\n1e308,1,0,0\n"),
    ("decreasing time", b"t,x,y,z\n0,0,0,0\n1,0,0,0\n0.5,0,0,0\n"),
    ("repeated time", b"t,x,y,z\n0,0,0,0\n0,1,0,0\n"),
    ("ragged rows", b"t,x,y,z\n0,0,0,0\n1,0,0\n"), ("words", b"t,x,y,z\n0,zero,0,0\n"),
    ("semicolons", b"t;x;y;z\n0;0;0;0\n1;1;0;0\n"), ("quoted newline", b't,x,y,z\n0,"0\n1",0,0\n'),
    ("huge field", b"t,x,y,z\n0," + b"9" * 200_000 + b",0,0\n"),
    ("huge header", b"t,x,y," + b"z" * 300_000 + b"\n0,0,0,0\n"),
    ("half rotation", b"t,x,y,z,tux\n0,0,0,0,0\n1,0,0,0,1\n"),
    ("huge rotation", b"t,x,y,z,tux,tuy,tuz\n0,0,0,0,0,0,0\n1,0,0,0,1e300,0,0\n"),
    ("valid", b"t,x,y,z\n" + _GOOD_ROWS.encode()),
    ("many rows", b"t,x,y,z\n" + "".join(f"{i * 1e-3},0,0,0\n" for i in range(100_000)).encode()),
]


@st.composite
def recordings(draw):
    """A recorded motion whose CSV is garbage, or that points at a file which is no CSV."""
    scenario = draw(st.sampled_from(["quickstart", "constant_velocity", "ibvs_4points"]))
    extra, secrets = [], ()
    choice = draw(st.sampled_from(["content"] * 3 + ["random", "phantom", "private key", "system file",
                                                     "/dev/zero", "directory", "FIFO", "missing", "over-long"]))
    if choice == "content":
        kind, content = draw(st.sampled_from(_CSVS))
        ref, extra = "breath.csv", [("scenarios/breath.csv", content)]
    elif choice == "random":
        kind, content = draw(st.one_of(
            st.binary(max_size=2000).map(lambda b: ("random bytes", b)),
            st.text(max_size=400).map(lambda t: ("random text", t.encode()))))
        ref, extra = "breath.csv", [("scenarios/breath.csv", content)]
    else:
        kind = choice
        ref = {"phantom": f"../phantoms/{phantom_of(scenario)}.yaml", "private key": f"../{SECRET_FILE}",
               "system file": draw(st.sampled_from(SYSTEM_FILES)), "/dev/zero": "/dev/zero",
               "directory": "../phantoms", "FIFO": "fifo.csv", "missing": "nowhere.csv",
               "over-long": "r" * 300 + ".csv"}[choice]
        if choice == "FIFO":
            extra = [("scenarios/fifo.csv", FIFO)]
        if choice == "private key":
            secrets = (SECRET,)
        if choice == "phantom":
            first = PHANTOMS[phantom_of(scenario)][0].decode().splitlines()[0]
            secrets = (first,)
        if choice == "system file":
            secrets = SYSTEM_SECRETS[ref]
    scen_file = _scenario_file(scenario)
    files = [(scen_file, _dump(_with_recording(scenario, ref)))] + extra
    csv_name = Path(ref).name[:60] or "."
    return Case("recording", kind, scen_file, _base_files(files),
                (((csv_name,), ()), ((Path(scen_file).name,), prefixes("motion.0.file"))),
                secrets=secrets, run=draw(st.booleans()), summary=f"motion.0.file: {ref[:60]!r}")


# ---------------------------------------------------------------------------------------------
# Category: generated from the JSON Schema

def _resolve(root, ref):
    node = root
    for part in ref.removeprefix("#/").split("/"):
        node = node[part]
    return node


def from_schema(schema, root=None, hints=None, key=None, tag=None):
    """A strategy for values valid under a JSON Schema (the subset pydantic emits).

    ``hints`` maps a property name to a strategy used for the strings found under it
    (marker names, phantom references), so that generated files reach past the lookups.
    ``tag`` is the discriminator property of the union being generated: always written,
    since a tagged union needs it even where the branch gives it a default.
    """
    root = root if root is not None else schema
    hints = hints or {}
    if "$ref" in schema:
        target = _resolve(root, schema["$ref"])
        return st.deferred(lambda: from_schema(target, root, hints, key, tag))
    for combo in ("oneOf", "anyOf"):
        if combo in schema:
            tag = schema.get("discriminator", {}).get("propertyName", tag)
            return st.one_of([from_schema(s, root, hints, key, tag) for s in schema[combo]])
    if "const" in schema:
        return st.just(schema["const"])
    if "enum" in schema:
        return st.sampled_from(schema["enum"])
    kind = schema.get("type")
    if kind == "object":
        props = schema.get("properties", {})
        required = set(schema.get("required", ())) | ({tag} & set(props))
        strategies = {k: from_schema(v, root, hints, k) for k, v in props.items()}
        return st.fixed_dictionaries({k: s for k, s in strategies.items() if k in required},
                                     optional={k: s for k, s in strategies.items() if k not in required})
    if kind == "array":
        lo = schema.get("minItems", 0)
        hi = schema.get("maxItems", lo + 3)
        return st.lists(from_schema(schema.get("items", {}), root, hints, key), min_size=lo, max_size=hi)
    if kind == "number":
        lo = schema.get("minimum", schema.get("exclusiveMinimum"))
        hi = schema.get("maximum", schema.get("exclusiveMaximum"))
        numbers = st.floats(lo, hi, exclude_min="exclusiveMinimum" in schema,
                            exclude_max="exclusiveMaximum" in schema, allow_nan=False, allow_infinity=False)
        return st.one_of(st.just(schema["default"]), numbers) if "default" in schema else numbers
    if kind == "integer":
        lo = schema.get("minimum", schema.get("exclusiveMinimum", None))
        lo = lo + 1 if "exclusiveMinimum" in schema else lo
        hi = schema.get("maximum", schema.get("exclusiveMaximum", None))
        hi = hi - 1 if "exclusiveMaximum" in schema else hi
        return st.integers(lo, hi)
    if kind == "boolean":
        return st.booleans()
    if kind == "null":
        return st.none()
    if kind == "string":
        return hints.get(key, st.text(max_size=12))
    return st.one_of(st.none(), st.integers(), st.text(max_size=8))


@functools.lru_cache(maxsize=None)
def _schemas():
    from medvs.phantom.phantom import PhantomSpec
    from medvs.scenario.model import scenario_model

    return (scenario_model().model_json_schema(by_alias=True), PhantomSpec.model_json_schema(by_alias=True))


def _hints(phantom):
    names = marker_names(phantom)
    markers = st.sampled_from(names + ["nowhere"])
    return {"marker": markers, "markers": markers, "file": st.sampled_from(["breath.csv", "nowhere.csv"]),
            "phantom": st.just(f"../phantoms/{phantom}.yaml"), "name": st.text(max_size=12)}


_RECORDING = ("scenarios/breath.csv", b"t,x,y,z\n" + _GOOD_ROWS.encode())


@st.composite
def schema_scenarios(draw):
    """A scenario generated from the JSON Schema: whole, or sections of a shipped one replaced."""
    scenario_schema, phantom_schema = _schemas()
    base = draw(st.sampled_from(WITH_PHANTOM))
    ph = phantom_of(base)
    hints = _hints(ph)
    how = draw(st.sampled_from(["whole", "sections", "sections", "phantom"]))
    data = reading_sandbox_phantom(base)
    files = [_RECORDING]
    if how == "whole":
        data = draw(from_schema(scenario_schema, hints=hints))
    elif how == "sections":
        keys = draw(st.lists(st.sampled_from(sorted(scenario_schema["properties"])), min_size=1, max_size=3,
                             unique=True))
        for k in keys:
            data[k] = draw(from_schema(scenario_schema["properties"][k], scenario_schema, hints, k))
        how = f"sections {','.join(keys)}"
    else:
        names = {"file": st.sampled_from(["liver.stl", "nowhere.stl"]),
                 "name": st.sampled_from(marker_names(ph))}  # the markers that the scenario uses
        generated = draw(from_schema(phantom_schema, hints=dict(hints, **names)))
        files.append((f"phantoms/{ph}.yaml", _dump(generated)))
    scen_file = _scenario_file(base)
    files.append((scen_file, _dump(data)))
    return Case("schema", how.split(" ")[0], scen_file, _base_files(files),
                (((Path(scen_file).name, f"{ph}.yaml", "breath.csv"), ()),), run=draw(st.booleans()),
                summary=f"{base}: {how}")


#: The categories of issue 6, each a strategy of :class:`Case`.
CATEGORIES = {
    "schema": schema_scenarios(),
    "missing_key": missing_keys(),
    "wrong_type": wrong_types(),
    "bad_number": bad_numbers(),
    "encoding": st.one_of(encodings(), garbage_files()),
    "yaml_trick": yaml_tricks(),
    "odd_path": odd_paths(),
    "wrong_shape": wrong_shapes(),
    "mesh": meshes(),
    "recording": recordings(),
}
