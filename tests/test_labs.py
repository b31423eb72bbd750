"""Every ``medvs`` command of the labs runs as written, and the numbers the labs quote come from it.

The commands are read from the ```sh blocks of docs/labs/*.md (a ``\\`` ends a
continued line) and given to ``medvs`` in this process, from the repository
root so that ``scenarios/…`` resolves, each into a temporary ``--out``; that
is the only change made to them.

Cost: the labs hold about 110 commands. Run in full they take 10 to 15
minutes on two cores (lab 1's 52 runs alone about 2.5 min at 2–5 s each, lab
2's beating-heart comparisons about 15 s each), far over the ~90 s this suite
allows them. So every command is *validated* (the file and its ``--set``
overrides are read and the world built, ``medvs validate``; a compare's or an
analysis' controller names are resolved too), and the commands whose results
the labs quote and :data:`CHECKS` verifies are *run*: measured, the 131
validations take ≈ 13 s and the 10 runs ≈ 30 s.
Each check compares the quoted number with the run, within a tolerance from
a bound that does not come from this machine's figures: a closed form, a
stability bound, the resolution of an estimator.
"""
import contextlib
import functools
import hashlib
import io
import json
import math
import os
import re
import shlex
from pathlib import Path

import pytest

from medvs.cli import main
from shipped import made_once

ROOT = Path(__file__).resolve().parents[1]
LABS = sorted((ROOT / "docs" / "labs").glob("*.md"))
#: Options that decide where or how a verb writes, not what it checks: not given to validate.
NOT_VALIDATED = {"--out": 1, "--controllers": 1, "--seeds": 1, "--jobs": 1, "--at": 1, "--max-memory": 1,
                 "--video": 0, "--check": 0, "--force": 0, "--quiet": 0, "-q": 0}


def lab_commands(md):
    """The ``medvs …`` lines of a lab's ```sh blocks, continuations joined, as written."""
    out, fenced, cur = [], False, ""
    for line in md.read_text().splitlines():
        s = line.strip()
        if s.startswith("```"):
            fenced = s == "```sh"
            continue
        if s.startswith("$ medvs "):  # a command shown with its output
            out.append(s[2:])
            continue
        if not fenced:
            continue
        cur += s[:-1] + " " if s.endswith("\\") else s
        if not s.endswith("\\"):
            if cur.startswith("medvs "):
                out.append(cur)
            cur = ""
    return out


COMMANDS = [(md.name, c) for md in LABS for c in lab_commands(md)]


def medvs(argv):
    """``medvs ARGV`` in this process: (exit code, stdout)."""
    text = io.StringIO()
    with contextlib.redirect_stdout(text), contextlib.redirect_stderr(io.StringIO()):
        code = main(argv)
    return code, text.getvalue()


def with_out(argv, folder):
    """The command with its output folder (if its verb writes one) in ``folder``."""
    argv = list(argv)
    if "--out" in argv:
        argv[argv.index("--out") + 1] = str(folder)
    elif argv[0] in ("run", "compare", "analyze", "snapshot"):
        argv += ["--out", str(folder)]
    return argv


def validation(argv):
    """``medvs validate`` of a command's scenario and overrides, and the controller names it names."""
    v, i = ["validate"], 1
    while i < len(argv):
        skip = NOT_VALIDATED.get(argv[i])
        if skip is None:
            v.append(argv[i])
        i += 1 + (skip or 0)
    return v, (argv[argv.index("--controllers") + 1].split(",") if "--controllers" in argv else [])


def test_commands_are_read_as_written():
    assert len(COMMANDS) > 100
    assert ("lab1_ltm_pbvs_ibvs.md", "medvs run scenarios/pbvs.yaml --out results/lab1/pbvs_base") in COMMANDS
    argv = shlex.split('run s.yaml --set "a=[1, 2]" --out x --video')
    assert with_out(argv, "T") == ["run", "s.yaml", "--set", "a=[1, 2]", "--out", "T", "--video"]
    assert validation(argv) == (["validate", "s.yaml", "--set", "a=[1, 2]"], [])
    # Nothing a reader would have to fill in: no placeholder, no shell variable.
    assert not [c for _, c in COMMANDS if "$" in c or re.search(r"=[A-Z]+\b", c)]
    assert not [(md.name, v) for md in LABS for v in re.findall(r"\$[A-Z]\w*", md.read_text())]


@pytest.mark.parametrize("lab, command", COMMANDS, ids=[f"{lab[:4]}:{c[6:70]}" for lab, c in COMMANDS])
def test_every_lab_command_is_valid_as_written(lab, command, monkeypatch):
    from medvs.comparison import controller_variants
    from medvs.scenario.load import load_scenario

    monkeypatch.chdir(ROOT)
    argv, names = validation(shlex.split(command)[1:])
    code, out = medvs(argv)
    assert code == 0, f"{lab}: {command}"
    if names:  # a bad name fails here as it would before the first run
        overrides = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        controller_variants(load_scenario(argv[1], overrides), names, argv[1])


def _metrics(folder):
    return json.loads((folder / "metrics.json").read_text())


# command (exactly as in the lab) → check of its results folder, with the number the lab quotes.
CHECKS = {
    # Lab 1: focal +10 %, Euclidean reference: the loop stops where the target looks 300 mm away,
    # at 300 / 1.1 mm; quoted 27.3 mm. 0.3 mm covers the stop threshold and the rotation's share.
    "medvs run scenarios/pbvs.yaml --out results/lab1/pbvs_focal_pose --set device.calibration_error.focal_scale=0.1 "
    "--set desired.source=pose":
        lambda d: abs(_metrics(d)["final_pose_error_mm"] - 300 * (1 - 1 / 1.1)) < 0.3,
    # … and with the reference taught in the image none of it is left (quoted 5.0e-05 mm): far under 1 % of it.
    "medvs run scenarios/pbvs.yaml --out results/lab1/pbvs_focal_teach --set device.calibration_error.focal_scale=0.1 "
    "--set desired.source=teach":
        lambda d: _metrics(d)["final_pose_error_mm"] < 0.27,
    # Lab 1, exercise 2: without noise, 60 s at λ = 0.2 leave 221 mm · e^(−12) ≈ 0.0014 mm of the start
    # (first-order decay, the discrete pole (1 − λ/30)^1800 is e^(−12.04)); 3× that for the stop-free
    # tail of the pose estimate.
    "medvs run scenarios/pbvs.yaml --out results/lab1/ex2_l02_quiet --set controller.lambda=0.2 "
    "--set run.stop_error=0 --set run.duration=60":
        lambda d: _metrics(d)["final_pose_error_mm"] < 3 * 221 * math.exp(-12),
    # … so the noisy run's final error is the noise's: 1 px on 4 dots at 300 mm is ~1 mm, ≥ 100× the rest.
    "medvs run scenarios/pbvs.yaml --out results/lab1/ex2_l02_s0 --set controller.lambda=0.2 "
    "--set device.pixel_noise=1.0 --set run.stop_error=0 --set run.duration=60 --set seed=0":
        lambda d: _metrics(d)["final_pose_error_mm"] > 100 * 221 * math.exp(-12),
    # Lab 2 (a): d = 1 frame at 30 Hz, stable for λ < 30 /s; below it the ramp's lag is ṡ/λ per
    # coordinate, ‖e‖ = 0.0333/λ = 0.00123 as quoted (5 %: the transient in the steady window).
    "medvs run scenarios/constant_velocity.yaml --set timing.delay_frames=1 --set controller.lambda=27":
        lambda d: (_metrics(d)["status"] == "completed"
                   and abs(_metrics(d)["tracking_rms_error"] - (0.1 / 3) / 27) < 0.05 * (0.1 / 3) / 27),
    "medvs run scenarios/constant_velocity.yaml --set timing.delay_frames=1 --set controller.lambda=33":
        lambda d: _metrics(d)["status"] == "diverged",
    # Lab 2 (c): the period each law estimates online, in metrics.json, within one tick (the
    # estimator's resolution, 1/30 s) of the true 4 s; the lab's quoted value is checked by QUOTES.
    'medvs run scenarios/endoscope_breathing.yaml --set "controller={type: repetitive, lambda: 4.0, period: null}"':
        lambda d: abs(_metrics(d)["controller_info"]["period_s"] - 4) <= 1 / 30 + 1e-9,
    'medvs run scenarios/endoscope_breathing.yaml --set "controller={type: predictive, lambda: 4.0, period: null, '
    'harmonics: 3, measurement_noise: 1.0e-7}"':
        lambda d: abs(_metrics(d)["controller_info"]["period_s"] - 4) <= 1 / 30 + 1e-9,
    # Lab 3 (c): the force loop's pole 1 − λf Te k/k̂ (Te = 10 ms, k = k̂) leaves the unit circle at
    # λf = 200: 190 converges (quoted), 210 loses the contact (quoted).
    "medvs run scenarios/us_force_pressing.yaml --set controller.lambda_f=190":
        lambda d: _metrics(d)["status"] == "converged",
    "medvs run scenarios/us_force_pressing.yaml --set controller.lambda_f=210":
        lambda d: _metrics(d)["status"] == "contact_lost",
}


def test_every_checked_command_is_in_a_lab():
    assert set(CHECKS) <= {c for _, c in COMMANDS}


@functools.cache
def ran(command):
    """The results folder of a lab command run once for the session (QUOTES and CHECKS share it, on
    whichever xdist worker they run: tests/shipped.py's made_once)."""
    def run(folder):
        cwd = os.getcwd()
        os.chdir(ROOT)
        try:
            code, out = medvs(with_out(shlex.split(command)[1:], folder))
        finally:
            os.chdir(cwd)
        return {"code": code, "out": out}

    folder, r = made_once("lab-" + hashlib.sha256(command.encode()).hexdigest()[:16], run)
    assert r["code"] == 0, r["out"]
    return folder


@pytest.mark.parametrize("command", list(CHECKS), ids=[c[6:80] for c in CHECKS])
def test_the_runs_a_lab_quotes_obey_their_bounds(command):
    assert CHECKS[command](ran(command)), _metrics(ran(command))


# The numbers a lab quotes, read from its page. Before a table, a comment
#     <!-- quotes
#     row 3: medvs run …                  (the command of the table's 3rd data row)
#     column status: status               (the cell's first word is metrics["status"])
#     column ticks: iterations ± 1 (why)  (each number of the cell within ± of the key's value)
#     -->
# and before a sentence, <!-- quote: medvs run … => key ± tol (why) --> (its first number).
# A key is a dotted path into metrics.json; several keys, comma-separated, for a cell of several
# numbers, each with its own tolerance or sharing the next one's; a tolerance "5 %" is relative.
# Each tolerance's reason is written beside it.
NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?(?:e[-+−]?\d+)?")


def _tolerance(spec):
    """Keys and their (tolerance, relative) of ``key ± tol (why)``; ``a ± t1, b ± t2`` gives each its
    own, ``a, b ± t`` both the same."""
    keys, tols = [], []
    for item in re.sub(r"\s*\(.*\)\s*$", "", spec).split(","):
        m = re.fullmatch(r"\s*(?P<key>[\w.]+)(?:\s*±\s*(?P<tol>[\d.e/+-]+)\s*(?P<rel>%)?)?\s*", item)
        num = float(eval(m["tol"], {})) if m["tol"] else None  # "1/30" reads as one tick
        keys.append(m["key"])
        tols.append(None if num is None else (num / 100 if m["rel"] else num, bool(m["rel"])))
    last = (0.0, False)
    for i in reversed(range(len(tols))):  # a key without its own tolerance takes the next one's
        tols[i] = last = tols[i] or last
    return keys, tols


def _cells(row):
    return [c.strip() for c in row.strip().strip("|").split("|")]


def lab_quotes(md):
    """(lab, command, keys, tolerance, relative, quoted text) of every quoted number on a lab page."""
    text, out = md.read_text(), []
    for block in re.finditer(r"<!-- quotes\n(.*?)-->\n((?:\|[^\n]*\n)+)", text, re.S):
        spec, table = block.group(1), block.group(2).splitlines()
        header, rows = _cells(table[0]), [_cells(r) for r in table[2:]]
        commands = {int(n): c.strip() for n, c in re.findall(r"^row (\d+): (medvs .*)$", spec, re.M)}
        for name, rest in re.findall(r"^column (.+?): (.*)$", spec, re.M):
            keys, tols = _tolerance(rest)
            for n, command in commands.items():
                out.append((md.name, command, keys, tols, rows[n - 1][header.index(name)]))
    for q in re.finditer(r"<!-- quote: (medvs .*?) => (.*?) -->\n+(.*)", text):
        keys, tols = _tolerance(q.group(2))
        out.append((md.name, q.group(1), keys, tols, NUMBER.search(q.group(3)).group(0)))
    return out


QUOTES = [q for md in LABS for q in lab_quotes(md)]


def _value(metrics, key):
    for part in key.split("."):
        metrics = metrics[part]
    return metrics


def test_the_quotes_are_read_from_the_pages():
    assert _tolerance("a ± 0.05, b ± 5 % (why, and how)") == (["a", "b"], [(0.05, False), (0.05, True)])
    assert _tolerance("a, b ± 1/30") == (["a", "b"], [(1 / 30, False)] * 2)
    by = {(lab, c, tuple(k)) for lab, c, k, *_ in QUOTES}
    assert ("lab3_ultrasound.md", "medvs run scenarios/us_lesion_positioning.yaml",
            ("final_pose_error_mm", "final_pose_error_deg")) in by
    assert len(QUOTES) > 50
    assert {c for _, c, *_ in QUOTES} <= {c for _, c in COMMANDS}  # every quoted run is a lab command


@pytest.mark.parametrize("lab, command, keys, tols, quoted", QUOTES,
                         ids=[f"{q[0][:4]}:{q[1][6:60]}:{q[2][0]}" for q in QUOTES])
def test_the_numbers_a_lab_quotes_come_from_its_command(lab, command, keys, tols, quoted):
    m = _metrics(ran(command))
    if keys == ["status"]:
        assert quoted.split()[0] == m["status"], (lab, command)
        return
    if quoted == "—":  # the table gives no number (a diverged run's steady error): nothing quoted
        return
    numbers = NUMBER.findall(quoted)
    assert len(numbers) == len(keys), (lab, command, quoted)
    for text, key, (tol, rel) in zip(numbers, keys, tols):
        q, v = float(text.replace("−", "-")), _value(m, key)
        assert abs(q - v) <= tol * (abs(v) if rel else 1.0), f"{lab}: {command}: {key} quoted {text}, ran {v}"
