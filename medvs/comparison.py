"""``medvs compare``: the same scenario, same seeds, once per controller."""
from __future__ import annotations

import multiprocessing
import os
import signal
from pathlib import Path

import numpy as np

from . import registry
from .errors import ConfigError, Interrupted, describe, did_you_mean
from .status import FAILED

__all__ = ["controller_variants", "compare", "check_budget", "write_error_plots", "COLUMNS"]

#: comparison.csv columns (feature units unless the name says otherwise).
COLUMNS = ["controller", "rms_error", "rms_error_std", "max_error", "rms_error_mm", "rms_error_mm_std", "max_error_mm",
           "settling_time_s", "control_effort_rms", "runs", "failed", "statuses"]


def controller_variants(scn, names, file="<scenario>"):
    """``(name, params)`` for each requested controller.

    A name is looked up in the scenario's ``controllers:`` mapping first;
    otherwise it must be a registered controller type, built with its defaults
    plus the options it shares with the scenario's ``controller`` (λ, L̂ choice,
    inversion...), so that the comparison changes only the law.
    """
    out = []
    base = scn.controller.model_dump(by_alias=True)
    known = [e.name for e in registry.entries("controller")]
    for name in names:
        if name in scn.controllers:
            out.append((name, scn.controllers[name]))
            continue
        if name not in known:
            raise ConfigError(file, "--controllers", f"a key of 'controllers' or one of {known}", name,
                              did_you_mean(name, [*scn.controllers, *known]))
        Params = registry.get("controller", name).params
        fields = {f.alias or k for k, f in Params.model_fields.items()}
        shared = {k: v for k, v in base.items() if k in fields and k != "type"}
        out.append((name, Params.model_validate({**shared, "type": name})))
    return out


def _one_run(args):
    """Worker: build and run one (controller, seed); return metrics and the curves to plot.

    Whatever goes wrong inside one run is that run's status, so one failed
    seed is a row of the table, not the end of the comparison.
    """
    from .api import metrics_inputs
    from .metrics.summary import pose_errors, summarize
    from .scenario.load import validate_scenario
    from .sim.build import build
    from .sim.loop import run

    raw, base_dir, file, figure = args  # a plain dict: the dynamic scenario model does not pickle
    try:
        scn = validate_scenario(raw, file)
        sim = build(scn, base_dir, file)
        log = run(sim)
        m = summarize(log, **metrics_inputs(sim))
    except Exception as exc:  # noqa: BLE001 - reported as this run's status
        return {"status": "error", "status_detail": describe(exc)}, np.zeros(0), np.zeros(0), np.zeros(0), [], None
    series = _error_series(log) if figure and log.n else None
    err_m, _ = pose_errors(log.cTo, scn.desired.cMo.T()) if log.n else (np.zeros(0), None)
    return m, log.t, log.enorm, err_m * 1e3, log.units, series


def _error_series(log):
    """What the run's error plot reads of its log, thinned as ``medvs run`` draws it: a few arrays
    that go back to the parent (the whole log would be pickled), which draws once it saves."""
    from types import SimpleNamespace

    from .report.plots import MAX_PLOT_POINTS

    thin = log.thinned(MAX_PLOT_POINTS)
    return SimpleNamespace(t=thin.t, e=thin.e, measured=thin.measured, enorm=thin.enorm, labels=list(thin.labels),
                           units=list(thin.units))


def _mean_std(values):
    v = [x for x in values if x is not None]
    if not v:
        return None, None
    return float(np.mean(v)), float(np.std(v))


def _jobs(scn, names, seeds, base_dir, file, plots=False):
    """The runs of a comparison; with ``plots``, each controller's first seed also draws its error plot."""
    variants = controller_variants(scn, names, file)
    raw = scn.model_dump(by_alias=True)
    jobs = [({**raw, "controller": params.model_dump(by_alias=True), "seed": scn.seed + i}, base_dir, file,
             plots and i == 0) for name, params in variants for i in range(seeds)]
    return variants, jobs


def check_budget(scn, names, base_dir, file, limit_bytes, workers=None):
    """Refuse (ConfigError) a comparison whose parallel runs would exceed ``limit_bytes``.

    Each controller's run is built (not run) and estimated by
    :func:`medvs.sim.budget.check_memory`; ``workers`` runs are in memory at once.
    """
    from .api import budget_inputs
    from .scenario.load import validate_scenario
    from .sim.budget import estimate_memory
    from .sim.build import build

    variants, jobs = _jobs(scn, names, 1, base_dir, file)
    per_run = max(estimate_memory(**budget_inputs(build(validate_scenario(raw, file), base_dir, file)))
                  for raw, *_ in jobs)
    n = workers or min(len(jobs), os.cpu_count() or 1)
    if per_run * n > limit_bytes:
        raise ConfigError(file, "run.duration", f"runs within the memory budget of {limit_bytes / 2**30:.3g} GiB "
                          f"({n} parallel runs; --max-memory)", f"an estimated {per_run * n / 2**30:.3g} GiB")


_STOP = {signal.SIGINT, signal.SIGTERM}


def _worker(job, conn, fn=None):
    # Ctrl-C reaches the whole process group; the parent handles it and kills the workers.
    # The signals were blocked across the fork, so none finds the parent's handlers here.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP)
    conn.send((fn or _one_run)(job))
    conn.close()


def run_all(jobs, workers, progress, fn=None):
    """Results of ``fn`` (default ``_one_run``, looked up at the call) over ``jobs``, in order, at most
    ``workers`` processes at once.

    One process per run rather than ``multiprocessing.Pool``: a Pool respawns
    workers that die, and after a SIGTERM to the whole process group its
    ``terminate`` was seen waiting over 30 s in CI. Here the parent kills the
    runs that are left and returns at once, whenever the signal lands.
    """
    fn = fn or _one_run
    if workers <= 1:
        out = []
        for j in jobs:
            out.append(fn(j))
            if progress:
                progress(len(out) / len(jobs))
        return out
    import socket
    import threading
    from multiprocessing.connection import wait

    ctx = multiprocessing.get_context("fork")
    out, running, todo = [None] * len(jobs), {}, list(enumerate(jobs))[::-1]
    # Ctrl-C and SIGTERM only set a flag here. A handler that raises can run in the middle of
    # ``Process.start`` (blocking the signal in this thread does not stop another thread from
    # taking it and flagging it to this one), after the fork but before the run is recorded:
    # that run, which ignores SIGINT, was left running and held the terminal's pipes open.
    stopped = []
    main = threading.current_thread() is threading.main_thread()
    handlers = {s: signal.signal(s, lambda signum, frame: stopped.append(signum)) for s in _STOP} if main else {}
    # A signal taken by another thread (BLAS workers) does not end this thread's wait; the wakeup
    # socket does.
    wake, wake_w = socket.socketpair()
    wake.setblocking(False)
    wake_w.setblocking(False)
    previous = signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False) if main else None
    try:
        while (todo or running) and not stopped:
            while todo and len(running) < workers and not stopped:
                i, job = todo.pop()
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_worker, args=(job, send, fn), daemon=True)
                signal.pthread_sigmask(signal.SIG_BLOCK, _STOP)  # the child sets its handlers first
                try:
                    proc.start()
                    running[recv] = (i, proc)
                finally:
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP)
                    send.close()
            for conn in wait([*running, wake]):
                if conn is wake:
                    wake.recv(4096)
                    continue
                i, proc = running.pop(conn)
                try:
                    out[i] = conn.recv()
                except EOFError:
                    proc.join()
                    if -proc.exitcode in _STOP:
                        stopped.append(-proc.exitcode)  # stopped from outside, like the parent
                        break
                    raise RuntimeError(f"a comparison run died (exit code {proc.exitcode}; "
                                       "-9 is a kill, often for lack of memory)") from None
                finally:
                    conn.close()
                proc.join()
                if progress:
                    progress(sum(r is not None for r in out) / len(jobs))
    finally:
        if main:
            signal.set_wakeup_fd(previous)
        wake.close()
        wake_w.close()
        for conn, (_, proc) in running.items():
            proc.kill()  # Ctrl-C, SIGTERM or a dead run: stop the others now, not after their runs
            proc.join()
            conn.close()
        for s, h in handlers.items():
            signal.signal(s, h)
    if stopped:
        raise Interrupted(stopped[0])
    return out


def compare(scn, names, seeds=1, base_dir=".", file="<scenario>", workers=None, progress=None, error_plots=None):
    """Run every controller over ``seeds`` seeds (scenario seed, seed + 1, ...).

    Parameters
    ----------
    workers : int, optional
        Parallel runs (default: one per core, at most one per run).
    progress : callable(fraction), optional
        Called after each finished run.
    error_plots : dict, optional
        Filled with controller name → what its first seed's error plot reads (t, e, measured, ‖e‖,
        labels, units, thinned; None when the run failed), which :func:`write_error_plots` draws.

    Returns
    -------
    rows : list of dict
        One per controller, keys :data:`COLUMNS` (means over the seeds whose
        run produced the quantity; ``failed`` counts the others, whose statuses
        are in ``statuses``).
    curves : dict
        Controller name → (t, ‖e‖, 3D error mm, the units of e's components) of the first seed.
    """
    variants, jobs = _jobs(scn, names, seeds, base_dir, file, error_plots is not None)
    for _, params in variants:
        registry.get("controller", params.type).cls.prepare()
    results = run_all(jobs, workers or min(len(jobs), os.cpu_count() or 1), progress)
    rows, curves = [], {}
    for i, (name, _) in enumerate(variants):
        res = results[i * seeds:(i + 1) * seeds]
        ms = [r[0] for r in res]
        curves[name] = res[0][1:5]
        if error_plots is not None:
            error_plots[name] = res[0][5]
        rms, rms_std = _mean_std([m.get("tracking_rms_error") for m in ms])
        rows.append({
            "controller": name, "rms_error": rms, "rms_error_std": rms_std,
            "max_error": _mean_std([m.get("tracking_max_error") for m in ms])[0],
            **dict(zip(("rms_error_mm", "rms_error_mm_std"), _mean_std([m.get("tracking_rms_error_mm") for m in ms]))),
            "max_error_mm": _mean_std([m.get("tracking_max_error_mm") for m in ms])[0],
            "settling_time_s": _mean_std([m.get("tracking_settling_time_s") for m in ms])[0],
            "control_effort_rms": _mean_std([m.get("control_effort_rms") for m in ms])[0],
            "runs": seeds,
            "failed": sum(m["status"] in FAILED for m in ms),
            "statuses": "/".join(sorted({m["status"] for m in ms})),
        })
    return rows, curves


def write_error_plots(error_plots, folder: Path, title, stop_error=None, file="<scenario>") -> list:
    """Draw ``<slug(controller)>/error.png`` in ``folder`` for each run of :func:`compare`'s ``error_plots``,
    as ``medvs run`` draws plots/error_norm.png, titled ``"<title>: <controller>"``; return the paths."""
    from .report.folder import slug
    from .report.plots import plot_error

    out = []
    for name, series in error_plots.items():
        if series is not None:
            path = Path(folder) / slug(name, file, "--controllers") / "error.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            plot_error(series, f"{title}: {name}", path, stop_error)
            out.append(path)
    return out


def _cell(x):
    if x is None:
        return ""
    return f"{x:.6g}" if isinstance(x, float) else str(x)


def write_csv(rows, path: Path):
    """comparison.csv: one row per controller (see :data:`COLUMNS`)."""
    lines = [",".join(COLUMNS)] + [",".join(_cell(r[c]) for c in COLUMNS) for r in rows]
    Path(path).write_text("\n".join(lines) + "\n")


def write_plot(rows, curves, title, steady_after, path: Path):
    """comparison.png: the true 3D position error (mm) and ‖e‖₂ (its unit named, or said to mix
    units) against time for every controller, and bars of the steady RMS 3D error (mm)."""
    from .figures.mpl import figure, plain_log_ticks, save_figure
    from .report.plots import norm_label, positive

    fig = figure(figsize=(12, 7.0))
    grid = fig.add_gridspec(2, 2, width_ratios=[2.2, 1])
    ax_mm = fig.add_subplot(grid[0, 0])
    ax_e = fig.add_subplot(grid[1, 0], sharex=ax_mm)
    ax2 = fig.add_subplot(grid[:, 1])
    ran = {name: c for name, c in curves.items() if len(c[0])}  # a failed first seed has no curve
    label, k = norm_label(next(iter(ran.values()))[3] if ran else [])
    for name, (t, enorm, mm, _) in ran.items():
        ax_mm.plot(t, mm, lw=1.0, label=name)
        ax_e.plot(t, positive(enorm * k), lw=1.0, label=name)
    for ax in (ax_mm, ax_e):
        if ran:
            ax.axvspan(steady_after, max(c[0][-1] for c in ran.values()), color="0.9", zorder=0,
                       label="steady window")
        ax.set_yscale("log")
        plain_log_ticks(ax.yaxis)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_mm.set_ylabel("3D position error (mm)")
    ax_mm.set_title(f"{title}: tracking error (first seed)\ntrue position error of the reference device",
                    fontsize=10)
    ax_e.set_ylabel(label)
    ax_e.set_title("measured feature error e = s − s*", fontsize=9)
    ax_e.set_xlabel("time (s)")
    names = [r["controller"] for r in rows]
    mm = [r["rms_error_mm"] or 0.0 for r in rows]
    err = [r["rms_error_mm_std"] or 0.0 for r in rows]
    bars = ax2.bar(names, mm, yerr=err if any(err) else None, color=[f"C{i}" for i in range(len(rows))], capsize=4)
    crowded = len(rows) > 4  # more bars than the labels' width allows side by side: smaller, and names slanted
    for b, r in zip(bars, rows):
        e = r["rms_error"]
        ax2.annotate(f"{r['rms_error_mm']:.2g} mm" + (f"\n‖e‖ {e * k:.2g}" if e is not None else "")
                     if r["rms_error_mm"] else "",
                     (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom",
                     fontsize=6.5 if crowded else 8)
    if crowded:
        ax2.tick_params(axis="x", labelrotation=35)
        for t in ax2.get_xticklabels():
            t.set_ha("right")
    positive = [x for x in mm if x > 0]
    if positive:  # log scale, with room above the tallest bar for its label
        ax2.set_yscale("log")
        plain_log_ticks(ax2.yaxis)
        ax2.set_ylim(min(positive) / 3, max(positive) * 6)
    else:  # no run reached the steady window
        ax2.text(0.5, 0.5, "no steady-window data\n(run shorter than run.steady_after?)", ha="center",
                 va="center", transform=ax2.transAxes)
    ax2.set_ylabel("RMS 3D position error (mm)")
    ax2.set_title(f"steady-window RMS\n(labels: also RMS {label})", fontsize=9)
    ax2.grid(alpha=0.3, axis="y", which="both")
    return save_figure(fig, path)


def table(rows) -> str:
    """The terminal table of a comparison."""
    head = ["controller", "RMS ‖e‖", "max ‖e‖", "RMS 3D (mm)", "max 3D (mm)", "settling (s)",
            "effort RMS", "status"]

    def f(x, spread=None):
        if x is None:
            return "—"
        s = f"{x:.3g}"
        return s + (f" ± {spread:.2g}" if spread is not None else "")

    body = [[r["controller"], f(r["rms_error"], r["rms_error_std"] if r["runs"] > 1 else None),
             f(r["max_error"]), f(r["rms_error_mm"]), f(r["max_error_mm"]), f(r["settling_time_s"]),
             f(r["control_effort_rms"]),
             r["statuses"] + (f" ({r['failed']} of {r['runs']} failed)" if r["failed"] else "")] for r in rows]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  " + "  ".join(str(c).ljust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(b) for b in body])


def steady_start(scn) -> float:
    """Start of the steady window (s)."""
    s = scn.run.steady_after
    return 0.5 * scn.run.duration if s is None else s
