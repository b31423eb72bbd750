"""docs/first-scenario.md, executed: its YAML blocks make the file, its commands run, its quotes hold.

The page marks each fenced block with an HTML comment before it:

- ``<!-- first.yaml -->``: appended to ``first.yaml``; ``<!-- whole first.yaml -->``: the result;
- ``<!-- command -->``: ``medvs`` command lines, run in order in an empty folder (in-process);
- ``<!-- output -->`` / ``<!-- error -->``: lines of the last command's stdout / stderr, in
  order (an error block also means exit code 2, any other command must exit 0);
- ``<!-- files DIR -->``: a tree of DIR, which must hold exactly the files it names.

A quoted line with numbers is compared number by number, within the tolerances of
:data:`TOLERANCES` for its label, each from a bound of the scenario, not from a run.
"""
import contextlib
import io
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from medvs.cli import main

PAGE = Path(__file__).resolve().parents[1] / "docs" / "first-scenario.md"
BLOCK = re.compile(r"<!-- (.+?) -->\n```\w*\n(.*?)```", re.S)
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")

#: The run's control period (s): the us2d default of 30 Hz, which sets the control rate.
TICK = 1 / 30
#: Pixel of the us2d image (m): its default.
PIXEL = 0.2e-3
#: stop_error (m) and λ (1/s) of the page's scenario.
STOP, LAMBDA = 1e-5, 2.0
#: How far the icosphere mesh of the sphere (subdivision 3, 7 mm radius) is from the
#: sphere it stands for: its facets' sagitta R (1 − cos(θ/2)), θ ≈ 0.16 rad between
#: neighbour vertices, is 0.02 mm; the section's centroid and √a move by at most
#: about twice that. A quarter pixel covers it.
FACETS = PIXEL / 4

#: label of a summary line -> absolute tolerance of each of its numbers, in order.
TOLERANCES = {
    # final ‖e‖: below the stop error on both sides; the stop error itself; the time: 2 ticks
    "status": (STOP, 0.0, 2 * TICK),
    # initial ‖e‖: the mesh's facets (m); final: below the stop error
    "feature error ‖e‖ initial → final": (FACETS, STOP),
    # mm and deg: half a pixel, and a tenth of a degree
    "final pose error": (PIXEL / 2 * 1e3, 0.1),
}


def _blocks():
    return [(kind, text) for kind, text in BLOCK.findall(PAGE.read_text())]


def _run(line):
    """One command line of the page: (exit code, stdout, stderr)."""
    argv = shlex.split(line)
    assert argv[0] == "medvs", line
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv[1:])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The page run in an empty folder: (folder, [(command, code, stdout, stderr, quotes)])."""
    folder = tmp_path_factory.mktemp("first_scenario")
    blocks = _blocks()
    (folder / "first.yaml").write_text("".join(t for k, t in blocks if k == "first.yaml"))
    runs = []
    with contextlib.chdir(folder):
        for kind, text in blocks:
            if kind == "command":
                runs += [[line, *_run(line), []] for line in text.splitlines() if line.strip()]
            elif kind in ("output", "error"):
                runs[-1][4].append((kind, text))
    return folder, runs


def _label(line):
    return re.split(r"\s{2,}", line.strip())[0]


def _agree(quoted, actual):
    """Whether the quoted line is the actual one, its numbers within their label's tolerances."""
    tolerances = TOLERANCES.get(_label(quoted))
    if tolerances is None:
        return quoted == actual
    q, a = NUMBER.findall(quoted), NUMBER.findall(actual)
    return (NUMBER.sub("#", quoted) == NUMBER.sub("#", actual) and len(q) == len(tolerances)
            and all(abs(float(x) - float(y)) <= tol for x, y, tol in zip(q, a, tolerances)))


def _quoted_in(quoted, printed):
    """Whether every quoted line is printed, in the page's order."""
    lines = iter(printed.splitlines())
    return all(any(_agree(q, line) for line in lines) for q in quoted.splitlines())


def test_the_yaml_blocks_make_the_whole_file_the_page_shows():
    blocks = _blocks()
    parts = "".join(t for k, t in blocks if k == "first.yaml")
    assert [t for k, t in blocks if k == "whole first.yaml"] == [parts]
    assert sum(k == "first.yaml" for k, _ in blocks) >= 5  # a step at a time


def test_every_command_runs_and_prints_what_the_page_quotes(page):
    _, runs = page
    assert [r[0].split()[:2] for r in runs][:4] == [["medvs", "list"], ["medvs", "validate"],
                                                    ["medvs", "snapshot"], ["medvs", "run"]]
    for line, code, out, err, quotes in runs:
        errors = [text for kind, text in quotes if kind == "error"]
        assert code == (2 if errors else 0), (line, err)
        for kind, text in quotes:
            printed = err if kind == "error" else out
            assert _quoted_in(text, printed), f"{line}: quoted\n{text}\nprinted\n{printed}"


def test_the_quotes_are_checked_within_their_tolerances_only():
    line = "  status                             converged (‖e‖ = 9.8e-06 < 1e-05 at t = 3.000 s)"
    assert _agree(line, line.replace("3.000", "3.033"))  # one tick
    assert not _agree(line, line.replace("3.000", "3.100"))  # three ticks
    assert not _agree(line, line.replace("converged", "diverged"))
    assert not _agree(line.replace("status", "statut"), line.replace("status", "statut").replace("3.0", "3.01"))
    assert not _quoted_in("a\nb", "b\na")


def _files(tree):
    """The files a tree block names, relative to its root (folders end with '/')."""
    paths, stack = [], []
    for line in tree.splitlines()[1:]:
        m = re.match(r"^([│ ]*)[├└]── (\S+)", line)
        depth = len(m.group(1)) // 4
        stack[depth:] = [m.group(2)]
        paths.append("".join(stack))
    return sorted(p for p in paths if not p.endswith("/"))


def test_the_results_folder_holds_the_files_the_page_lists(page):
    folder, _ = page
    trees = [(k.split()[1], t) for k, t in _blocks() if k.startswith("files ")]
    assert trees
    for root, tree in trees:
        assert tree.splitlines()[0] == f"{root}/"
        found = sorted(str(p.relative_to(folder / root)) for p in (folder / root).rglob("*")
                       if p.is_file() and not p.name.startswith("."))
        assert _files(tree) == found


def test_the_run_behaves_as_the_page_explains(page):
    folder, _ = page
    import json

    metrics = json.loads((folder / "results/first_us/metrics.json").read_text())
    csv = np.genfromtxt(folder / "results/first_us/timeseries.csv", delimiter=",", names=True)
    # The initial error from the geometry: sphere R = 7 mm, planes 5 and 3 mm from its centre.
    sqrt_a = math.sqrt(math.pi * (7**2 - 5**2)) - math.sqrt(math.pi * (7**2 - 3**2))
    e0 = np.array([4.0, -1.0, sqrt_a]) * 1e-3
    first = csv[0]
    assert np.allclose([first["e_sphere_xg"], first["e_sphere_yg"], first["e_sphere_sqrt_a"]], e0,
                       rtol=0, atol=FACETS)
    # e shrinks by (1 − λT) a tick: the tick at which ‖e‖ passes the stop error, within one.
    rate = -math.log(1 - LAMBDA * TICK)
    ticks = math.ceil(math.log(first["e_norm"] / STOP) / rate)
    assert metrics["status"] == "converged"
    assert abs(metrics["convergence_time_s"] - ticks * TICK) <= TICK + 1e-9
    # ‖e‖ is a straight line on the log plot, of slope −rate/T (2.07 /s; 2.00 would be λ itself).
    slope = np.polyfit(csv["t"], np.log(csv["e_norm"]), 1)[0]
    assert abs(slope + rate / TICK) < 0.01 * rate / TICK
    # The first command is λ e on the translations (the rotation columns, ≤ 0.02 m, shift it < 0.1 %).
    assert np.allclose([first["v_x"], first["v_y"]], LAMBDA * e0[:2], rtol=0.01, atol=0)
    assert first["v_z"] > 0  # the plane slides towards the sphere's centre
    # Rotations: at most λ ‖e‖ times the sphere's distance (≤ 0.021 m), 0.012 °/s.
    assert metrics["max_angular_velocity_deg_s"] < math.degrees(LAMBDA * first["e_norm"] * 0.021)
    assert abs(metrics["max_retreat_mm"] - 1.0) < FACETS * 1e3  # the probe backs off 1 mm
    assert metrics["path_ratio"] < 1.05  # close to the straight line
    assert metrics["final_pose_error_mm"] < PIXEL / 2 * 1e3
