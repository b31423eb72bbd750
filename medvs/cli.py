"""The ``medvs`` command line: run, validate, schema, list, bench.

Heavy libraries are imported inside the commands, so ``medvs --help`` is instant.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from . import __version__
from .errors import ConfigError, Interrupted, describe
from .status import FAILED

__all__ = ["main"]


def _size(text):
    """``--max-memory`` value: bytes, or a number with K, M, G (powers of 1024)."""
    units = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30}
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    unit = t[-1:] if t[-1:] in units else ""
    try:
        value = float(t[: len(t) - len(unit)]) * units[unit]
    except ValueError:
        value = -1.0
    if not (0 < value < 2**50):
        raise argparse.ArgumentTypeError(f"expected a size such as 2G or 500M, found {text[:40]!r}")
    return int(value)


def _parser():
    p = argparse.ArgumentParser(
        prog="medvs",
        description="Simulate medical-robotics visual servoing from a YAML scenario.",
        epilog="Example: medvs run scenarios/quickstart.yaml --video")
    p.add_argument("--version", action="version", version=f"medvs {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # Every verb takes the same --quiet / --verbose.
    common = argparse.ArgumentParser(add_help=False)
    talk = common.add_mutually_exclusive_group()
    talk.add_argument("--quiet", "-q", action="store_true",
                      help="print nothing but errors (schema, list and bench still print what they are for)")
    talk.add_argument("--verbose", "-v", action="store_true",
                      help="print more: the devices and timing of a run, a traceback on an internal error")

    def verb(name, help_):
        return sub.add_parser(name, help=help_, description=help_[0].upper() + help_[1:] + ".", parents=[common])

    def scenario(sp):
        sp.add_argument("file", type=Path, help="the scenario YAML file")
        sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE",
                        help="override a scenario field, e.g. --set controller.lambda=0.8 (repeatable; the "
                             "value is read as YAML)")

    def output(sp, default, required=False):
        sp.add_argument("--out", type=Path, required=required,
                        help=f"the output folder{f' (default: {default})' if default else ''}; an existing "
                             "folder is replaced only if medvs wrote it")
        sp.add_argument("--force", action="store_true",
                        help="replace --out even if it is a folder or file that medvs did not write")

    def budget(sp):
        sp.add_argument("--max-memory", type=_size, default=2 * 2**30, metavar="SIZE",
                        help="refuse a run whose estimated memory exceeds SIZE, e.g. 500M or 4G (default 2G)")

    r = verb("run", "run a scenario and write its results folder")
    scenario(r)
    output(r, "results/<scenario name>")
    budget(r)
    r.add_argument("--video", action="store_true", help="also write video.mp4")
    r.add_argument("--video-device", metavar="NAME",
                   help="the device the video shows (implies --video; default: the reference device if it "
                        "has pictures, else the first device that has)")
    r.add_argument("--check", action="store_true",
                   help="exit 1 when the run ends with a failure status: anything but converged or completed")
    r.add_argument("--report", action="store_true",
                   help="also write report.html: one self-contained page of the results (see medvs report)")

    v = verb("validate", "check a scenario file (and build its world) without running it")
    scenario(v)

    c = verb("compare", "run a scenario once per controller and compare their tracking")
    scenario(c)
    c.add_argument("--controllers", required=True, metavar="A,B,...",
                   help="controller names: keys of the scenario's 'controllers' or registered types")
    c.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="seeds per controller: the scenario seed, seed + 1, … (mean and spread; default 1)")
    c.add_argument("--jobs", type=int, metavar="N", help="parallel runs (default: one per core)")
    output(c, "results/<scenario name>_compare")
    budget(c)
    c.add_argument("--report", action="store_true",
                   help="also write report.html: one self-contained page of the comparison")

    a = verb("analyze", "linear analysis of the loop: margins, poles, sensitivity plot")
    scenario(a)
    a.add_argument("--controllers", metavar="A,B,...",
                   help="controllers to analyse (default: the scenario's controller and its 'controllers')")
    output(a, "results/<scenario name>_analysis")

    sn = verb("snapshot", "write what every device sees at one pose, without running the loop")
    scenario(sn)
    sn.add_argument("--at", choices=("start", "desired"), default="start",
                    help="start: the run's first acquisition (mode, noise); desired: the frames s* comes from")
    output(sn, None, required=True)

    sc = verb("schema", "print the JSON Schema of scenario files")
    sc.add_argument("--markdown", action="store_true",
                    help="print the scenario-format reference (docs/scenario-format.md) instead")
    verb("list", "list every registered component and shipped phantom")
    b = verb("bench", "time the closed loop (medians on this machine)")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.add_argument("--repeat", type=int, default=5, metavar="N", help="repetitions per figure (default 5)")

    cal = verb("calibrate", "calibrate the scenario's endoscope (intrinsics, distortion, hand-eye) from "
                            "rendered checkerboard views")
    scenario(cal)
    output(cal, "results/<scenario name>_calibration")
    cal.add_argument("--views", type=int, default=15, metavar="N", help="checkerboard views (default 15)")

    ve = verb("verify", "run the reference cases (closed forms, ViSP's tutorial, speckle, needle, force) "
                        "and print expected, measured and tolerance; exit 1 when one fails")
    ve.add_argument("--case", dest="cases", action="append", default=[], metavar="NAME",
                    help="run only this case (repeatable; default: all, listed in docs/verification.md)")
    ve.add_argument("--json", action="store_true", help="print the outcomes as JSON")

    sw = verb("sweep", "run a study: a scenario over parameter grids, random draws, controllers and seeds "
                       "(docs/sweeps.md)")
    sw.add_argument("file", type=Path, metavar="STUDY", help="the study YAML file")
    sw.add_argument("--workers", type=int, metavar="N", help="parallel runs of the local pool (default: one per core)")
    sw.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT",
                    help="where the runs run: the local pool (default) or a running Dask scheduler")
    sw.add_argument("--resume", action="store_true",
                    help="continue the study in --out: keep its finished runs, run the others")
    sw.add_argument("--engine", choices=["auto", "batch", "pool"], default="auto",
                    help="auto: the batched engine for the groups of runs it covers, the process pool for the "
                         "others; batch: every run batched (exit 2 naming why not); pool: every run one by one")
    output(sw, "results/<study name>_sweep")
    sw.add_argument("--report", action="store_true",
                    help="also write report.html: the study, its summary table and plots, the runs as a download")
    sw.add_argument("--no-plots", dest="plots", action="store_false",
                    help="do not write plots/ (the metric's CDF, against each parameter, heat maps)")

    rep = verb("report", "write report.html: one self-contained page (plots, metrics, scenario, video) of a "
                         "results folder")
    rep.add_argument("dir", type=Path, metavar="RESULTS_DIR",
                     help="a folder that medvs run, compare, snapshot, analyze or sweep wrote")
    rep.add_argument("--out", type=Path, metavar="FILE",
                     help="the page (default: RESULTS_DIR/report.html); an existing file is replaced only if "
                          "medvs wrote it")
    return p


def cmd_validate(args):
    from .api import load
    from .scenario.layout import layout

    scn = load(args.file, args.overrides)
    scn.build()
    lay = layout(scn.model, str(args.file))
    devices = ", ".join(f"{n} ({p.label()} on {lay.placements[n].on})" for n, p in lay.devices.items())
    if args.quiet:
        return 0
    print(f"{args.file}: valid scenario '{scn.name}' ({len(scn.model.features)} feature entries, "
          f"controller {scn.model.controller.type} commanding {lay.robot}, devices: {devices})")
    return 0


def _progress(quiet, what="simulating"):
    """A progress line on a terminal (after the first second), or None."""
    if quiet or not sys.stderr.isatty():
        return None
    from .api import progress_line

    return progress_line(what)


def _clear_progress(quiet):
    if not quiet and sys.stderr.isatty():
        print("\r" + " " * 60 + "\r", end="", file=sys.stderr)


def _table(rows):
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def _fmt(x, unit="", digits=4):
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def summary_rows(m, task="positioning", moves=True, by_unit=()):
    """The lines of the terminal summary: the rows that fit the run's task.

    Parameters
    ----------
    m : dict
        The run's metrics (metrics.json).
    task : str
        One of :data:`medvs.metrics.summary.TASKS`, as :func:`~medvs.metrics.summary.run_task`
        decides it: a positioning shows its final pose error, a scan none (its
        desired pose is no goal), an insertion its targeting error, a sweep
        (no target) its insertion and duty cycle only.
    moves : bool
        False for a device the commanded robot does not carry: no path rows.
    by_unit : list of (str, float, float, float)
        :func:`~medvs.metrics.summary.error_by_unit` of the run's log. With more than one unit the
        feature error is printed per unit, labelled, in place of ‖e‖₂ and its settling time, which
        add newtons and radians.

    Returns
    -------
    list of (str, str)
        Row name and value (docs/results.md#the-terminal-summary).

    Examples
    --------
    >>> m = {"status": "completed", "status_detail": "…", "iterations": 3001, "simulated_time_s": 30.0,
    ...      "robot_info": {"insertion_mm": 60.0, "path_length_mm": 60.1, "spins": 30, "curvature_1_m": 10.0},
    ...      "controller_info": {"mode": "fixed", "mean_duty_cycle": 0.5}, "targeting_error_mm": 91.3}
    >>> [name for name, _ in summary_rows(m, "sweep")][2:4]
    ['shaft in tissue (start depth included) / tip path, spins', 'duty cycle, κ (1 − DC)']
    >>> summary_rows(m, "sweep")[3][1]
    '0.5, 5 /m'
    >>> s = {"status": "completed", "status_detail": "…", "iterations": 501, "simulated_time_s": 5.0}
    >>> by_unit = [("N", 2.0, 0.005, 0.1), ("deg", 11.0, 0.3, 2.0)]
    >>> summary_rows(s, "scanning", by_unit=by_unit)[2:4]
    [('feature error ‖e‖ in N: initial → final, RMS', '2 → 0.005, 0.1'),
     ('feature error ‖e‖ in deg: initial → final, RMS', '11 → 0.3, 2')]
    """
    needle = task in ("insertion", "sweep")
    rows = [("status", f"{m['status']} ({m['status_detail']})"),
            ("ticks / simulated time", f"{m['iterations']} / {_fmt(m['simulated_time_s'], ' s')}")]
    if task != "sweep":  # its features only say where the tip is; nothing servoes them
        if task != "scanning" or m["status"] == "converged":  # a scan is not meant to converge
            rows.append(("convergence time", _fmt(m.get("convergence_time_s"), " s")))
        if len(by_unit) > 1:
            rows += [(f"feature error ‖e‖ in {unit}: initial → final, RMS", f"{_fmt(a)} → {_fmt(b)}, {_fmt(r)}")
                     for unit, a, b, r in by_unit]
        else:
            rows += [
                ("settling time (2 %)", _fmt(m.get("settling_time_s"), " s")),
                ("feature error ‖e‖ initial → final", f"{_fmt(m.get('initial_feature_error'))} → "
                                                     f"{_fmt(m.get('final_feature_error'))}"),
                ("RMS feature error", _fmt(m.get("rms_feature_error")))]
    if task == "positioning":
        rows.append(("final pose error", f"{_fmt(m.get('final_pose_error_mm'), ' mm')}, "
                                         f"{_fmt(m.get('final_pose_error_deg'), ' deg')}"))
    if task == "insertion":
        rows.append(("targeting error, shaft angle", f"{_fmt(m.get('targeting_error_mm'), ' mm')}, "
                                                     f"{_fmt(m.get('shaft_angle_deg'), ' deg')}"))
    if needle:
        r = m.get("robot_info", {})
        rows.append(("shaft in tissue (start depth included) / tip path, spins",
                     f"{_fmt(r.get('insertion_mm'), ' mm')} / {_fmt(r.get('path_length_mm'), ' mm')}, "
                     f"{_fmt(r.get('spins'))}"))
    if task == "sweep":
        dc, k = m.get("controller_info", {}).get("mean_duty_cycle"), m.get("robot_info", {}).get("curvature_1_m")
        rows.append(("duty cycle, κ (1 − DC)", f"{_fmt(dc)}, "
                                               f"{_fmt(None if None in (dc, k) else k * (1 - dc), ' /m')}"))
    if moves and not needle:  # a needle's own path is in its row above
        rows.append(("device path / straight line", f"{_fmt(m.get('device_path_length_mm'), ' mm')} / "
                                                    f"{_fmt(m.get('device_straight_line_mm'), ' mm')} "
                                                    f"(ratio {_fmt(m.get('path_ratio'))})"))
        if task == "positioning":
            rows.append(("max retreat along viewing axis", _fmt(m.get("max_retreat_mm"), " mm")))
    rows.append(("max |v|, max |ω|", f"{_fmt(m.get('max_linear_velocity_mm_s'), ' mm/s')}, "
                                     f"{_fmt(m.get('max_angular_velocity_deg_s'), ' deg/s')}"))
    if task != "sweep":
        rows.append(("max cond(Ĵ)", _fmt(m.get("max_cond_J"))))
    return rows


def cmd_run(args):
    from .api import load
    from .metrics.summary import error_by_unit, run_task
    from .report.folder import resolve_out, results_folder

    scn = load(args.file, args.overrides)
    out = resolve_out(args.out, args.force, scn.name, str(args.file))  # a bad --out fails before the run
    sim = scn.build()
    if args.verbose:
        for name, d in sim.devices.items():
            print(f"  device {name}: {d.modality.params.type} at {d.clock.rate_hz:g} Hz, every {d.clock.every} "
                  f"tick(s), latency {d.clock.delay} tick(s), {d.stack.dim} feature values", file=sys.stderr)
        print(f"  control period {sim.dt * 1e3:.4g} ms, commanding robot {sim.layout.robot} "
              f"({sim.robot.ndof} DOF)", file=sys.stderr)
    with results_folder(out, args.force) as tmp:  # there during the run: a killed run's folder is found stale
        res = scn.run(_progress(args.quiet), max_memory=args.max_memory, video=args.video, video_device=args.video_device,
                      sim=sim)
        _clear_progress(args.quiet)
        res.write_into(tmp)
        if args.report:
            from .report.html import write_report

            write_report(tmp, title=scn.name)
    metrics = res.metrics
    if not args.quiet:
        print(f"medvs {__version__} — {scn.name}: {scn.description}".rstrip(": "))
        task = run_task(sim.layout, sim.robot, sim.controller, sim.stack.features)
        print(_table(summary_rows(metrics, *task, by_unit=error_by_unit(res.log) if res.log.n else ())))
        print(f"  results in {out}/")
    failed = metrics["status"] in FAILED if args.check else metrics["status"] == "error"
    return 1 if failed else 0


def cmd_compare(args):
    from .api import compare, load, plan_comparison
    from .report.folder import resolve_out, results_folder

    if args.seeds < 1:
        raise ConfigError("--seeds", "", "a whole number ≥ 1", args.seeds)
    scn = load(args.file, args.overrides)
    out = resolve_out(args.out, args.force, scn.name, str(args.file), "_compare")
    # Everything checkable is checked before the folder exists (pydantic turns a Ctrl-C in its schema
    # building into its own error: not inside the block that Ctrl-C must clean up).
    scn, names, notes = plan_comparison(scn, args.controllers, args.seeds, jobs=args.jobs,
                                        max_memory=args.max_memory)
    if not args.quiet:
        for note in notes:
            print(f"  {note}", file=sys.stderr)
    with results_folder(out, args.force) as tmp:
        cmp = compare(scn, names, args.seeds, jobs=args.jobs, progress=_progress(args.quiet, "runs"), planned=True)
        _clear_progress(args.quiet)
        cmp.write_into(tmp)
        if args.report:
            from .report.html import write_report

            write_report(tmp, title=f"{scn.name}: comparison")
    if not args.quiet:
        print(f"medvs {__version__} — {scn.name}: {len(cmp.controllers)} controllers × {args.seeds} seed(s), "
              f"steady window from {cmp.steady_after:g} s, {cmp.wall_time_s:.1f} s wall time")
        print(cmp.text())
        print(f"  results in {out}/")
    return 0


def cmd_snapshot(args):
    from .api import load, snapshot
    from .report.folder import resolve_out

    scn = load(args.file, args.overrides)
    out = resolve_out(args.out, args.force, scn.name, str(args.file))
    snap = snapshot(scn, args.at)
    snap.save(out, force=args.force)
    if args.quiet:
        return 0
    for name, d in snap.info["devices"].items():
        lost = [f["lost"] for f in d["features"] if "lost" in f]
        print(f"  {name}: {', '.join(d['files']) or 'no picture'}" + (f"; lost: {'; '.join(lost)}" if lost else ""))
    print(f"  snapshot at {args.at} in {out}/ (frame.json: features, interaction matrices, device poses)")
    return 0


def cmd_report(args):
    from .report.html import write_report

    path = write_report(args.dir, args.out)
    if not args.quiet:
        print(f"  report in {path} ({path.stat().st_size / 2**20:.1f} MB, self-contained: open it in a browser)")
    return 0


def cmd_analyze(args):
    from .analysis.report import analyze

    return analyze(args)


def cmd_schema(args):
    from .scenario.model import scenario_model

    if args.markdown:
        from .scenario.reference import reference_markdown

        print(reference_markdown(), end="")
        return 0
    print(json.dumps(scenario_model().model_json_schema(by_alias=True), indent=2, ensure_ascii=False))
    return 0


#: Width of ``medvs list``: an 80-column terminal.
LIST_WIDTH = 80
#: Joins words that :func:`list_entry` keeps on one line; printed as a space.
NBSP = "\xa0"


def list_entry(name, text, rows=(), width=LIST_WIDTH):
    """One entry of ``medvs list``: ``name``, then ``text`` and the labelled ``rows`` wrapped beside it.

    Parameters
    ----------
    name : str
        The component or phantom name; one longer than 20 characters gets a line of its own.
    text : str
        Its description, whitespace collapsed, wrapped whole (never cut).
    rows : sequence of (label, value)
        Lines after the text, each ``label: value`` wrapped under its value.
    width : int
        Longest line (characters).

    Returns
    -------
    str
        Lines of at most ``width`` characters (unless a single word is longer).

    Examples
    --------
    >>> print(list_entry("pad", "A gel pad with two dots on top.", [("points", "P1, P2")], width=40))
      pad                  A gel pad with
                           two dots on top.
                           points: P1, P2
    """
    import re
    import textwrap

    head, indent = f"  {name:20s} ", " " * 23
    lines = [] if len(head) <= len(indent) else [head.rstrip()]

    def fill(words, first, rest):  # textwrap breaks at ASCII spaces only: a no-break space holds
        words = re.sub(r"[ \t\r\n]+", " ", words).strip()
        return [line.replace(NBSP, " ") for line in textwrap.wrap(
            words, width, initial_indent=first, subsequent_indent=rest, break_long_words=False,
            break_on_hyphens=False)]

    lines += fill(text, indent if lines else head, indent) or [head.rstrip()]
    for label, value in rows:
        lines += fill(value, f"{indent}{label}: ", indent + " " * (len(label) + 2))
    return "\n".join(lines)


def phantom_rows(spec):
    """What a scenario's features may name in a phantom: its meshes, then its markers by kind.

    Parameters
    ----------
    spec : medvs.phantom.PhantomSpec

    Returns
    -------
    list of (label, value)
        ``("meshes", ...)``: each run of meshes of one tissue, then in brackets
        the tissue's name (unless it is the mesh's own) and ``forbidden`` for a
        tissue a needle must not enter; then ``"point markers"``, ``"line
        markers"`` and ``"patch markers"``, leaving out the kinds the phantom
        has none of. :data:`NBSP` keeps a bracket on the line of its mesh.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> print(list_entry("needle_gel_vessel", "", phantom_rows(load_phantom("needle_gel_vessel").spec)))
      needle_gel_vessel
                           meshes: gel; target (inclusion); vessel (forbidden)
                           point markers: target
    """
    from itertools import groupby

    def tissue(m):
        return m.tissue.name, m.tissue.forbidden

    runs = []
    for (name, forbidden), run in groupby(spec.meshes, tissue):
        names = [m.name for m in run]
        notes = ([name] if names != [name] else []) + (["forbidden"] if forbidden else [])
        runs.append(", ".join(names) + (f"{NBSP}({f',{NBSP}'.join(notes)})" if notes else ""))
    rows = [("meshes", "; ".join(runs))]
    marks = spec.markers
    rows += [(f"{kind} markers", ", ".join(m.name for m in of_kind))
             for kind, of_kind in (("point", marks.points), ("line", marks.lines), ("patch", marks.patches))]
    return [(label, value) for label, value in rows if value]


def cmd_list(args):
    from . import registry
    from .phantom import load_phantom, shipped_phantoms

    for seam in registry.SEAMS:
        print(f"{seam}:")
        for e in registry.entries(seam):
            print(list_entry(e.name, e.summary.replace("``", "")))
    print("phantom (features name its meshes and markers in 'marker' or 'markers'):")
    for name in sorted(shipped_phantoms()):
        spec = load_phantom(name).spec
        print(list_entry(name, spec.description, phantom_rows(spec)))
    return 0


def cmd_bench(args):
    from .bench import run_benchmarks

    figures = run_benchmarks(repeat=args.repeat)
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        for k, v in figures.items():
            print(f"  {k:32s} {v}")
    return 0


def cmd_calibrate(args):
    from .api import calibrate, load
    from .calibration.command import MAX_VIEWS
    from .report.folder import resolve_out, results_folder

    if not 3 <= args.views <= MAX_VIEWS:  # before the world is built
        raise ConfigError("--views", "", f"a whole number from 3 to {MAX_VIEWS}", args.views)
    scn = load(args.file, args.overrides)
    out = resolve_out(args.out, args.force, scn.name, scn.file, "_calibration")
    c = calibrate(scn, args.views)
    with results_folder(out, args.force) as tmp:
        c.write_into(tmp)
    for w in c.warnings:
        print(f"medvs: warning: calibrate: {w}", file=sys.stderr)
    if not args.quiet:
        print(c.text())
        print(f"  results in {out}/ (calibration.yaml, views.png; overrides.txt: --set arguments for medvs run)")
    return 0


def cmd_verify(args):
    from .verify import format_table, run_cases

    outcomes = run_cases(args.cases)
    if args.json:
        print(json.dumps([o.as_dict() for o in outcomes], indent=2, ensure_ascii=False))
    elif not args.quiet or not all(o.passed for o in outcomes):
        print(format_table(outcomes))
    return 0 if all(o.passed for o in outcomes) else 1


def cmd_sweep(args):
    from .report.folder import default_out
    from .study import expand, load_study, run_study
    from .study.executor import open_executor
    from .study.run import progress_counter

    import time

    if args.workers is not None and not 1 <= args.workers <= 64:
        raise ConfigError("--workers", "", "a whole number from 1 to 64", args.workers)
    study, file, base = load_study(args.file)
    runs = expand(study, base)
    out = args.out if args.out is not None else default_out(study.name, "_sweep", file)
    executor = open_executor(args.executor, args.workers)  # before the folder: a bad one writes nothing
    show = None if args.quiet or not sys.stderr.isatty() else progress_counter(len(runs))
    t0 = time.perf_counter()
    try:
        table = run_study(study, file, base, runs, out, resume=args.resume, force=args.force, progress=show,
                          engine=args.engine, say=None if args.quiet else lambda line: print(line, file=sys.stderr),
                          executor=executor)
    except KeyboardInterrupt as exc:  # unlike a run's folder, the finished chunks stay
        _clear_progress(args.quiet)
        print(f"\nmedvs: sweep stopped; its finished runs are kept in {out}/ (add --resume to continue)",
              file=sys.stderr)
        return exc.exit_code if isinstance(exc, Interrupted) else 128 + signal.SIGINT
    finally:
        executor.close()
    _clear_progress(args.quiet)
    wall = time.perf_counter() - t0
    from .api import write_study_outputs

    write_study_outputs(table, out, study, base, args.plots, args.report)
    if not args.quiet:
        failed = int(table["status"].isin(FAILED).sum())
        n = {k: table[k].nunique() for k in ("point", "controller", "seed")}
        print(f"medvs {__version__} — {study.name}: {len(runs)} runs ("
              + " × ".join(f"{v} {k}{'s' * (v > 1)}" for k, v in n.items())
              + f"), {failed} failed, {wall:.1f} s wall time")
        ran = table.attrs["ran"]
        kept = f", {len(runs) - ran} kept from the folder" if ran < len(runs) else ""
        print(f"  {ran} runs now ({ran / wall:.1f} runs/s){kept}")
        written = ["runs.parquet", "summary.parquet"] + ["plots/"] * args.plots + ["report.html"] * args.report
        print(f"  results in {out}/ ({', '.join(written)})")
    return 0


COMMANDS = {"run": cmd_run, "validate": cmd_validate, "compare": cmd_compare, "analyze": cmd_analyze,
            "snapshot": cmd_snapshot,
            "schema": cmd_schema, "list": cmd_list, "bench": cmd_bench, "calibrate": cmd_calibrate,
            "verify": cmd_verify, "report": cmd_report, "sweep": cmd_sweep}


def _terminated(signum, frame):
    raise Interrupted(signum)  # SIGTERM cleans up like Ctrl-C: no .partial folder is left


def main(argv=None):
    args = _parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return COMMANDS[args.command](args)
    except ConfigError as exc:
        print(f"medvs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        code = exc.exit_code if isinstance(exc, Interrupted) else 128 + signal.SIGINT
        what = "terminated" if code == 128 + signal.SIGTERM else "interrupted"
        print(f"\nmedvs: {what}; no results folder was written", file=sys.stderr)
        return code
    except BrokenPipeError:  # output piped into head & co: not an error of ours (before Exception)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # noqa: BLE001 - a bug of ours: one line, the traceback on --verbose
        if args.verbose:  # every verb has it
            import traceback

            traceback.print_exc()
        print(f"medvs: internal error: {describe(exc)} (please report it; --verbose shows where)",
              file=sys.stderr)
        return 3
    finally:
        signal.signal(signal.SIGTERM, previous)


def entry():
    """The ``medvs`` command: :func:`main`, then an exit that skips the interpreter's teardown.

    Everything medvs writes is closed, and a results folder renamed into place,
    before :func:`main` returns. What the interpreter would still do is free the
    objects of numpy, matplotlib and trimesh one by one: 0.4–0.5 s of a
    quickstart run on a 2-core machine, for nothing. Tests call :func:`main`.
    """
    import os

    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:  # a reader that left (head): nothing more to say
        pass
    os._exit(code)


if __name__ == "__main__":
    entry()
