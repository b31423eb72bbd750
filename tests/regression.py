"""Regression fixtures whose tolerances come from each scenario's own numerical sensitivity.

A fixture (tests/fixtures/regression/<name>.json) holds a shipped scenario's
metrics.json, and for every number in it a tolerance measured when the fixture
was written, from runs that differ from the nominal one only at rounding level:

- :data:`DRAWS` runs with the start and desired poses moved by :data:`NUDGE`
  (about 1e-10 m and 1e-10 rad, a million times what a CPU's rounding moves
  them), with random signs: this bounds how rounding grows through the loop;
- one run per entry of :data:`ARITHMETICS`, the same scenario computed with
  other rounding: OpenCV without its SIMD code, on one thread, and OpenBLAS on
  one thread; and OpenBLAS's Sandybridge kernel (what an older CPU computes).
  A pose nudge does not reach what follows a quantisation (a rendered image's
  pixels), and OpenCV's float32 image arithmetic rounds far above float64.
  The other OpenBLAS kernels (e.g. Prescott, Nehalem) are left to check the
  fixtures with; fixtures written before the Sandybridge entry list only
  ``opencv-plain`` in their ``sensitivity``.

The tolerance of a number is :data:`SAFETY` times the largest change seen, but
at least :data:`FLOOR` relative (or absolute, at zero). A change of the physics
(a gain 1 % off, one more tick of latency) moves the numbers by far more.
Strings (status, details) and the keys must match exactly, but for the numbers
printed in a string, each compared as a number, a computed one (three
significant digits or more) within one unit of its last digit.

Write or refresh the fixtures with::

    python tests/regression.py NAME ...              # NAME: a shipped scenario, or --all
    python tests/regression.py NAME --changed "why"  # its metrics changed on purpose

A fixture whose metrics no longer match is refused unless ``--changed`` gives
the reason, which the fixture keeps in its ``history``.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "regression"

#: Metrics keys that describe the machine or the build, not the run.
NOT_COMPARED = {"wall_time_s", "medvs_version", "seed", "warnings"}
#: How far the start and desired poses are moved: millimetres and degrees.
NUDGE = {"t_mm": 1e-7, "deg": 6e-9}
DRAWS = 6
#: Other rounding: environment variables of the run's process, and whether OpenCV runs without SIMD on one thread.
#: No other OpenBLAS kernel is used, so that every kernel but the machine's own is left for checking the fixtures.
ARITHMETICS = {"opencv-plain": ({"OPENBLAS_NUM_THREADS": "1"}, True),
               "openblas-sandybridge": ({"OPENBLAS_CORETYPE": "Sandybridge"}, False)}
SAFETY = 10.0
FLOOR = 1e-12


def flatten(value, path=""):
    """``{dotted path: leaf}`` of a JSON value (lists indexed by position).

    Examples
    --------
    >>> flatten({"a": [1, {"b": "x"}], "c": None})
    {'a.0': 1, 'a.1.b': 'x', 'c': None}
    """
    if isinstance(value, dict):
        return {k: v for key, item in value.items() for k, v in flatten(item, f"{path}{key}.").items()}
    if isinstance(value, list):
        return {k: v for i, item in enumerate(value) for k, v in flatten(item, f"{path}{i}.").items()}
    return {path[:-1]: value}


def is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _printed_unit(text):
    """One unit of the last digit of a computed printed number: '9.57e-07' → 1e-09, '19.467' → 0.001.

    A number of one or two significant digits ('1e-06', '0.5', the 3 of 'P3')
    is a setting or a name, not a computed value rounded for print: 0.

    Examples
    --------
    >>> _printed_unit("9.57e-07"), _printed_unit("19.467"), _printed_unit("1e-06"), _printed_unit("3")
    (1e-09, 0.001, 0.0, 0.0)
    """
    mantissa, _, exponent = text.lower().partition("e")
    if len(mantissa.lstrip("+-").replace(".", "").lstrip("0")) < 3:
        return 0.0
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def comparable(metrics):
    """The flattened metrics that a fixture compares.

    A string's numbers (a status detail's time and ‖e‖) become numbers of their
    own, ``key#0``, ``key#1``…, and the string keeps its words with ``#`` for
    them: the words must match exactly, the numbers within their tolerance.

    Examples
    --------
    >>> comparable({"status_detail": "‖e‖ = 9.57e-07 at t = 19.467 s", "seed": 0})
    {'status_detail': '‖e‖ = # at t = # s', 'status_detail#0': 9.57e-07, 'status_detail#1': 19.467}
    """
    out = {}
    for k, v in flatten(metrics).items():
        if k.split(".")[0] in NOT_COMPARED:
            continue
        if isinstance(v, str):
            numbers = _NUMBER.findall(v)
            out[k] = _NUMBER.sub("#", v)
            out |= {f"{k}#{i}": float(x) for i, x in enumerate(numbers)}
        else:
            out[k] = v
    return out


def printed_units(metrics):
    """``{key#i: unit of its last printed digit}`` for the numbers inside strings."""
    return {f"{k}#{i}": _printed_unit(x) for k, v in flatten(metrics).items() if isinstance(v, str)
            for i, x in enumerate(_NUMBER.findall(v))}


def tolerances(nominal, nudged, printed=None):
    """Per-number tolerance from the nominal metrics and the nudged runs' metrics (flattened).

    ``printed`` gives the numbers printed inside strings one unit of their last
    digit at least: a nudge too small to show may still round a digit the other way.

    Examples
    --------
    >>> tolerances({"x": 1.0, "s": "ok"}, [{"x": 1.0 + 2**-30, "s": "ok"}]) == {"x": 10 * 2**-30}
    True
    """
    printed = printed or {}
    out = {}
    for k, v in nominal.items():
        if not is_number(v):
            continue
        spread = max((abs(r[k] - v) for r in nudged if is_number(r.get(k))), default=0.0)
        out[k] = max(SAFETY * spread, FLOOR * max(abs(v), 1.0), printed.get(k, 0.0))
    return out


def differences(got, fixture):
    """Where ``got`` (a metrics dict) leaves ``fixture``: a list of readable lines, empty when it matches."""
    want, tol, have = fixture["metrics"], fixture["tolerance"], comparable(got)
    out = [f"{k}: missing" for k in want if k not in have] + [f"{k}: not in the fixture" for k in have if k not in want]
    for k, w in want.items():
        if k not in have:
            continue
        g = have[k]
        if is_number(w) and is_number(g) and k in tol:
            if not (math.isfinite(g) and abs(g - w) <= tol[k]):
                out.append(f"{k}: {g!r} differs from {w!r} by {abs(g - w):.3g} > tolerance {tol[k]:.3g}")
        elif g != w:
            out.append(f"{k}: {g!r} != {w!r}")
    return out


def _pose_keys(raw):
    """The (block, key) of the start and desired poses' translation and angles in a raw scenario."""
    for block in ("start", "desired"):
        cMo = (raw.get(block) or {}).get("cMo") or {}
        for key in cMo:
            if key == "t_mm" or key.endswith("_deg"):
                yield block, key, cMo[key]


def nudges(name, rng):
    """``--set`` overrides that move the start and desired poses of scenario ``name`` by :data:`NUDGE`."""
    raw = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    out = []
    for block, key, value in _pose_keys(raw):
        step = NUDGE["t_mm"] if key == "t_mm" else NUDGE["deg"]
        moved = [float(x) + step * float(s) for x, s in zip(value, rng.choice([-1.0, 1.0], len(value)))]
        out.append(f"{block}.cMo.{key}=[{', '.join(repr(x) for x in moved)}]")
    return out


def _metrics_elsewhere(name, env, opencv_plain):
    """:func:`run_metrics` of ``name`` in a new process with ``env`` added (BLAS picks its kernel at load)."""
    import os
    import subprocess

    argv = [sys.executable, __file__, "--metrics-of", name] + (["--opencv-plain"] if opencv_plain else [])
    done = subprocess.run(argv, env=os.environ | env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def run_metrics(name, overrides=()):
    """The metrics of one run of a shipped scenario, as metrics.json holds them."""
    from medvs.api import metrics_inputs
    from medvs.metrics.summary import summarize
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build
    from medvs.sim.loop import run

    path = SCENARIOS / f"{name}.yaml"
    sim = build(load_scenario(path, list(overrides)), path.parent, str(path))
    return json.loads(json.dumps(summarize(run(sim), **metrics_inputs(sim))))


def measure(name, draws=DRAWS, seed=0):
    """A fixture for scenario ``name``: its metrics and their tolerances from ``draws`` nudged runs."""
    rng = np.random.default_rng(seed)
    raw = run_metrics(name)
    nominal = comparable(raw)
    nudged = [comparable(run_metrics(name, nudges(name, rng))) for _ in range(draws)]
    nudged += [comparable(_metrics_elsewhere(name, env, plain)) for env, plain in ARITHMETICS.values()]
    changed = sorted({k for r in nudged for k in set(r) ^ set(nominal)}
                     | {k for r in nudged for k, v in nominal.items() if not is_number(v) and r.get(k) != v})
    if changed:
        raise SystemExit(f"{name}: a change at rounding level changes {changed}, so no tolerance can be derived")
    return {"scenario": name, "metrics": nominal, "tolerance": tolerances(nominal, nudged, printed_units(raw)),
            "sensitivity": {"nudge": NUDGE, "draws": draws, "arithmetics": sorted(ARITHMETICS),
                            "safety": SAFETY, "floor": FLOOR}}


def planted_changes(name):
    """``{what: overrides}``: a 1 % larger gain and one more tick of latency.

    These are the smallest changes of the physics the fixtures must still catch
    (:func:`differences` not empty). The gain is every ``lambda*`` of the
    controller; a law without one (look-then-move, needle steering) gets its
    first numeric parameter 1 % larger instead (a move time, an insertion speed).
    """
    raw = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    numeric = {k: v for k, v in raw["controller"].items() if is_number(v)}
    gains = {k: v for k, v in numeric.items() if k.startswith("lambda")} or dict(list(numeric.items())[:1])
    what = "gain +1 %" if any(k.startswith("lambda") for k in gains) else f"{next(iter(gains), '-')} +1 %"
    delay = (raw.get("timing") or {}).get("delay_frames", 0)
    return ({what: [f"controller.{k}={1.01 * v!r}" for k, v in gains.items()]} if gains else {}) | {
        "latency +1 tick": [f"timing.delay_frames={delay + 1}"]}


def write(name, changed=None):
    path = FIXTURES / f"{name}.json"
    old = json.loads(path.read_text()) if path.is_file() else None
    new = measure(name)
    history = list(old.get("history", [])) if old else []
    diff = differences(new["metrics"], old) if old is not None else []
    if diff:
        if not changed:
            raise SystemExit(f"{name}: the metrics changed; give --changed 'why' to accept:\n  " + "\n  ".join(diff))
        history.append({"why": changed, "changed": diff})
    new["history"] = history
    path.write_text(json.dumps(new, indent=1, sort_keys=True, ensure_ascii=False) + "\n")
    worst = max(new["tolerance"].items(), key=lambda kv: kv[1] / max(abs(new["metrics"][kv[0]]), 1e-300))
    print(f"{name}: written; loosest relative tolerance {worst[0]} ± {worst[1]:.3g} "
          f"(value {new['metrics'][worst[0]]:.6g})")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description="Write regression fixtures with measured tolerances.")
    p.add_argument("names", nargs="*")
    p.add_argument("--all", action="store_true", help="every shipped scenario")
    p.add_argument("--changed", help="why the metrics changed on purpose (kept in the fixture)")
    p.add_argument("--planted", action="store_true",
                   help="check instead that each fixture catches a 1 %% gain change and one more tick of latency")
    p.add_argument("--metrics-of", help=argparse.SUPPRESS)  # one run's metrics on stdout (ARITHMETICS)
    p.add_argument("--opencv-plain", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args()
    sys.path.insert(0, str(ROOT))
    if a.metrics_of:
        if a.opencv_plain:
            import cv2

            cv2.setUseOptimized(False)
            cv2.setNumThreads(1)
        print(json.dumps(run_metrics(a.metrics_of)))
        sys.exit(0)
    for n in sorted(p.stem for p in SCENARIOS.glob("*.yaml")) if a.all else a.names:
        if not a.planted:
            write(n, a.changed)
            continue
        fixture = json.loads((FIXTURES / f"{n}.json").read_text())
        for what, overrides in planted_changes(n).items():
            diff = differences(run_metrics(n, overrides), fixture)
            print(f"{n}: {what}: {'caught, ' + str(len(diff)) + ' numbers out' if diff else 'NOT CAUGHT'}"
                  + (f" (e.g. {diff[0]})" if diff else ""), flush=True)
