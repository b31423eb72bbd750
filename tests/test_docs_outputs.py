"""Every results file that a scenario's header or docs name exists in that scenario's run.

The names are parsed, not listed: a results file is ``plots/<x>.png``, a bare
``<x>.png``, or one of the folder's own files (``metrics.json``,
``timeseries.csv``, ``scenario.resolved.yaml``), wherever it appears in

- the scenario's header (the YAML comments above its first key),
- its page, docs/scenarios/<name>.md,
- every section (text between two headings) of docs/*.md and docs/labs/*.md
  that names scenarios (``scenarios/<name>.yaml`` or ``scenarios/<name>.md``):
  there a file must be written by one of the scenarios it names at least.

A renamed plot then fails here until the docs follow. The files of the other
verbs (:data:`OTHER_VERBS`: snapshot, compare, analyze, calibrate) are no run's and are left out, as are pictures
under docs/images/ (the doc's own, checked by the second test).
"""
import re

import pytest

from shipped import SCENARIOS, shipped

ROOT = SCENARIOS.parent
DOCS = ROOT / "docs"
NAMES = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))

#: A results file's name: not part of a longer path (../images/x.png, scenarios/x.yaml) unless under plots/.
RESULT = re.compile(r"(?<![\w./-])(?:plots/)?(?:scenario\.resolved|\w+)\.(?:png|json|csv|yaml)\b")
#: Written by another verb, not by ``medvs run``: snapshot (its view, a 3D probe's three slices, the
#: frame's arrays and facts), compare, analyze; and the scenario files a text points to.
OTHER_VERBS = re.compile(r"(view|slice_xy|slice_zy|slice_xz)\.png|frame\.json|comparison\.(png|csv)"
                         r"|sensitivity\w*\.png|lyapunov\.png|views\.png|(?!scenario\.resolved)\w+\.yaml")
SCENARIO_REF = re.compile(r"scenarios/(\w+)\.(?:yaml|md)")


def header(name):
    """The comment lines above a scenario file's first key."""
    lines = (SCENARIOS / f"{name}.yaml").read_text().splitlines()
    return "\n".join(line for line in lines[:next(i for i, l in enumerate(lines) if not l.startswith("#"))])


def sections(text):
    """The text between Markdown headings (a '#' line inside a code fence is a shell comment)."""
    out, cur, fenced = [], [], False
    for line in text.splitlines():
        fenced ^= line.startswith("```")
        if not fenced and re.match(r"#+ ", line):
            out.append("\n".join(cur))
            cur = []
        cur.append(line)
    return [*out, "\n".join(cur)]


def own_texts(name):
    """(where, text) of the texts about one scenario alone: its header and its page."""
    yield f"scenarios/{name}.yaml header", header(name)
    page = DOCS / "scenarios" / f"{name}.md"
    if page.exists():
        yield str(page.relative_to(ROOT)), page.read_text()


def shared_sections():
    """(where, names, text) of every docs section that names shipped scenarios."""
    for md in sorted([*DOCS.glob("*.md"), *DOCS.glob("labs/*.md")]):
        for sec in sections(md.read_text()):
            names = sorted(set(SCENARIO_REF.findall(sec)) & set(NAMES))
            if names and result_files(sec):
                yield f"{md.relative_to(ROOT)} section '{sec.splitlines()[0][:50]}'", names, sec


def result_files(text):
    """The results files a text names, as written (``plots/bmode.png``, ``needle.png``, ``metrics.json``)."""
    return sorted({f for f in RESULT.findall(text) if not OTHER_VERBS.fullmatch(f.rsplit("/", 1)[-1])})


def test_names_are_parsed_as_a_reader_reads_them():
    text = ("see plots/bmode.png and needle.png, metrics.json, ../images/x/error_norm.png, "
            "scenarios/pbvs.yaml, view.png of the snapshot, and scenario.resolved.yaml")
    assert result_files(text) == ["metrics.json", "needle.png", "plots/bmode.png", "scenario.resolved.yaml"]
    assert sections("a\n## B\n```sh\n# a comment\n```\n## C\nc") == ["a", "## B\n```sh\n# a comment\n```", "## C\nc"]


def _written(folder, f):
    return (folder / f).is_file() or (folder / "plots" / f).is_file()


@pytest.mark.parametrize("name", NAMES)
def test_every_results_file_a_header_or_page_names_is_written(name):
    folder = shipped(name).folder
    missing = [f"{where}: {f}" for where, text in own_texts(name) for f in result_files(text)
               if not _written(folder, f)]
    written = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    assert not missing, f"named but not written: {missing}; the run wrote {written}"


@pytest.mark.parametrize("where, names, text", list(shared_sections()), ids=lambda x: str(x)[:40])
def test_every_results_file_a_docs_section_names_is_written_by_a_scenario_it_names(where, names, text):
    # A section comparing scenarios names each one's files: a file must be one of them at least.
    folders = [shipped(n).folder for n in names]
    missing = [f for f in result_files(text) if not any(_written(d, f) for d in folders)]
    assert not missing, f"{where}: {missing} written by none of {names}"


def test_every_picture_the_docs_show_exists():
    link = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")
    missing = [f"{md.relative_to(ROOT)}: {ref}" for md in sorted(DOCS.rglob("*.md"))
               for ref in link.findall(md.read_text()) if not (md.parent / ref).is_file()]
    assert not missing
