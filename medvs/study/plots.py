"""What a study shows: the metric's CDF per controller, the metric against each swept parameter, heat maps.

The plots go to ``plots/`` of the sweep folder, after its tables, with ``plots/plots.json``:
the metric drawn and each figure's title and caption (what ``medvs report`` shows them with).
A failed run (its status in :data:`medvs.status.FAILED`) is never dropped: the CDF counts it at
+∞ (the curve stops short of 1 by the failed fraction), the curves against a parameter have a
panel of the failed fraction under them, and a heat map's cell says how many of its runs failed.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from ..figures.mpl import figure, save_figure
from ..report.folder import slug
from ..status import FAILED

__all__ = ["METRICS", "default_metric", "study_metric", "write_study_plots", "metric_label", "feature_unit",
           "parameter_label", "plot_cdf", "plot_against", "plot_heatmap"]

#: the unit of a feature-error metric: the base scenario's features' (:func:`feature_unit`)
_FEATURE = "feature units"
#: metrics.json's scalar metrics a study may plot (docs/results.md), each with its unit
METRICS = {
    "iterations": "ticks", "simulated_time_s": "s", "convergence_time_s": "s", "settling_time_s": "s",
    "initial_feature_error": _FEATURE, "final_feature_error": _FEATURE, "rms_feature_error": _FEATURE,
    "final_pose_error_mm": "mm", "final_pose_error_deg": "deg", "device_path_length_mm": "mm",
    "device_straight_line_mm": "mm", "path_ratio": "", "max_retreat_mm": "mm", "max_linear_velocity_mm_s": "mm/s",
    "max_angular_velocity_deg_s": "deg/s", "max_cond_J": "", "targeting_error_mm": "mm", "shaft_angle_deg": "deg",
    "plan_error_max_mm": "mm", "plan_error_rms_mm": "mm", "tracking_rms_error": _FEATURE,
    "tracking_max_error": _FEATURE, "tracking_rms_error_mm": "mm", "tracking_max_error_mm": "mm",
    "tracking_settling_time_s": "s", "control_effort_rms": "robot units", "rms_linear_velocity_mm_s": "mm/s",
    "rms_angular_velocity_deg_s": "deg/s",
}
#: a swept parameter's unit, by the last word of its path (SI as the scenario takes it, or its suffix)
_PARAM_UNITS = {"lambda": "1/s", "lambda_f": "1/s", "ki": "1/s²", "delay_frames": "frames", "pixel_noise": "px",
                "stiffness": "N/m", "duration": "s", "period": "s", "steady_after": "s", "processing_time": "s",
                "rate_hz": "Hz", "f0_mhz": "MHz", "desired_N": "N", "noise": "N"}
_SUFFIXES = (("_mm_s", "mm/s"), ("_deg_s", "deg/s"), ("_mm", "mm"), ("_deg", "deg"), ("_hz", "Hz"), ("_s", "s"))
#: cells of a heat map annotated with their value at most (more would not be legible)
_MAX_ANNOTATED = 150
#: CDF curves drawn one per (controller, point) at most; beyond, one per controller, pooled over the points
_MAX_CDF_CURVES = 8


def default_metric(base) -> str:
    """The metric a study plots by default: the steady tracking error for a moving target, else the final error.

    A scenario whose phantom moves, or that never stops on convergence (``run.stop_error: 0``),
    tracks: its steady RMS 3D error ``tracking_rms_error_mm`` is what tells laws apart.

    Examples
    --------
    >>> import medvs
    >>> default_metric(medvs.load("scenarios/endoscope_breathing.yaml")), default_metric(medvs.load("scenarios/quickstart.yaml"))
    ('tracking_rms_error_mm', 'final_feature_error')
    """
    tracks = bool(base.model.motion) or not base.model.run.stop_error
    return "tracking_rms_error_mm" if tracks else "final_feature_error"


def study_metric(study, base) -> str:
    """The study's ``metric``, or :func:`default_metric` of its base scenario.

    Examples
    --------
    >>> from medvs.study import load_study
    >>> study, _, base = load_study({"scenario": "scenarios/quickstart.yaml"})
    >>> study_metric(study, base), study_metric(study.model_copy(update={"metric": "iterations"}), base)
    ('final_feature_error', 'iterations')
    """
    return study.metric or default_metric(base)


def feature_unit(units) -> str:
    """The unit of ‖e‖₂ (SI, as metrics.json has it) over feature components of ``units``.

    Examples
    --------
    >>> feature_unit([""] * 8), feature_unit(["m", "m"]), feature_unit(["N", "rad", "rad"])
    ('no unit', 'm', 'mixing N, rad: SI values, see the features')
    """
    kinds = list(dict.fromkeys(units))
    if len(kinds) == 1:
        return kinds[0] or "no unit"
    return f"mixing {', '.join(u or 'unitless' for u in kinds)}: SI values, see the features"


def metric_label(metric: str, units=None) -> str:
    """The axis label of ``metric``: its name and unit; a feature error's from the features' ``units`` (SI, per component).

    Examples
    --------
    >>> metric_label("tracking_rms_error_mm"), metric_label("path_ratio")
    ('tracking_rms_error_mm (mm)', 'path_ratio')
    >>> metric_label("final_feature_error", [""] * 8), metric_label("final_feature_error")
    ('final_feature_error (no unit)', "final_feature_error (feature units: see the scenario's features)")
    """
    unit = METRICS.get(metric, "")
    if unit == _FEATURE:
        unit = feature_unit(units) if units else f"{_FEATURE}: see the scenario's features"
    return f"{metric} ({unit})" if unit else metric


def parameter_label(path: str) -> str:
    """The axis label of a swept parameter: its ``--set`` path and, when known, its unit.

    Examples
    --------
    >>> parameter_label("controller.lambda"), parameter_label("start.cMo.t_mm.0"), parameter_label("phantom")
    ('controller.lambda (1/s)', 'start.cMo.t_mm.0 (mm)', 'phantom')
    """
    word = next((w for w in reversed(path.split(".")) if not w.isdigit()), path)
    unit = _PARAM_UNITS.get(word) or next((u for end, u in _SUFFIXES if word.endswith(end)), "")
    return f"{path} ({unit})" if unit else path


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _log_axis(values, axis) -> bool:
    """A log scale for a log-uniform draw, or three or more positive values in geometric progression or over a decade."""
    import numpy as np

    from .study import LogUniform

    if isinstance(axis, LogUniform):
        return True
    if not _numeric(values) or len(values) < 3 or min(values) <= 0:
        return False
    ratios = np.diff(np.log(np.sort(np.asarray(values, float))))
    return bool(np.allclose(ratios, ratios[0], rtol=1e-3) or max(values) >= 10 * min(values))


def _log_values(values) -> bool:
    """A log scale for positive values over more than a decade."""
    import numpy as np

    v = np.asarray([x for x in values if x is not None], float)
    v = v[np.isfinite(v)]
    return bool(v.size and v.min() > 0 and v.max() > 10 * v.min())


def _log_scale(axis, ticks=None) -> None:
    """Plain numbers (0.3, 10) on the log ``axis`` (``ax.xaxis``): at ``ticks`` (a grid's values) when given.

    Under two decades the minor ticks at 2 and 5 × 10ᵏ are labelled too (all of them would crowd).
    """
    import numpy as np
    from matplotlib import ticker

    plain = ticker.FuncFormatter(lambda v, _: f"{v:g}")
    some = ticker.FuncFormatter(lambda v, _: f"{v:g}" if round(v / 10 ** np.floor(np.log10(v)), 6) in (2, 5) else "")
    if ticks is not None:
        axis.set_ticks(sorted(ticks), [f"{v:g}" for v in sorted(ticks)])
        axis.set_minor_formatter(ticker.NullFormatter())
        return
    axis.set_major_formatter(plain)
    lo, hi = axis.get_view_interval()
    few = lo > 0 and np.log10(hi / lo) < 2
    axis.set_minor_formatter(some if few else ticker.NullFormatter())


def _prepared(table, metric):
    """The table with ``_failed`` (status a failure) and ``_value`` (the metric, NaN when failed or missing)."""
    import numpy as np

    t = table.copy()
    t["_failed"] = t["status"].isin(FAILED).astype(bool)
    values = t[metric].astype("float64").to_numpy(na_value=np.nan) if metric in t else np.full(len(t), np.nan)
    t["_value"] = np.where(t["_failed"].to_numpy(), np.nan, values)
    return t


def _tally(rows) -> str:
    """``3 failed: 2 diverged, 1 target_lost`` for the failed rows of ``rows`` (empty when none failed)."""
    failed = rows.loc[rows["_failed"], "status"].value_counts()
    return f"{failed.sum()} failed: " + ", ".join(f"{n} {s}" for s, n in failed.items()) if len(failed) else ""


def _point_name(params, key) -> str:
    """``controller.lambda = 0.4, timing.delay_frames = 2``: a point's values of the swept ``params``."""
    key = key if isinstance(key, tuple) else (key,)
    return ", ".join(f"{p} = {v:g}" if _numeric([v]) else f"{p} = {v}" for p, v in zip(params, key))


def plot_cdf(t, metric, path, title, params=(), label=None):
    """The empirical CDF of ``metric`` over the runs, a failed run counted at +∞.

    One curve per controller and point (the values of the swept ``params``) when that makes at
    most :data:`_MAX_CDF_CURVES` curves; otherwise one per controller, pooled over the points
    (said in the title), since curves of different points pooled are a mixture, not a spread.

    Parameters
    ----------
    t : pandas.DataFrame
        The runs table as :func:`_prepared` gives it (``_failed``, ``_value``).
    metric, path, title : str, Path, str
        The metric drawn, the PNG written, the study's name.
    params : list of str
        The parameters that take more than one value.
    label : str, optional
        The metric's axis label (default :func:`metric_label`).

    Examples
    --------
    >>> import pandas as pd, tempfile
    >>> from medvs.figures.mpl import captured_figures
    >>> t = _prepared(pd.DataFrame({"controller": "p", "controller.lambda": [0.4, 0.4, 0.8, 0.8],
    ...                             "status": ["completed"] * 3 + ["diverged"], "iterations": [9, 7, 4, 99]}), "iterations")
    >>> with captured_figures() as figs:
    ...     png = plot_cdf(t, "iterations", Path(tempfile.mkdtemp()) / "cdf.png", "demo", ["controller.lambda"])
    >>> [ln.get_label() for ln in figs[png].axes[0].get_lines() if ln.get_drawstyle() == "steps-post"]
    ['p, controller.lambda = 0.4: 2 runs', 'p, controller.lambda = 0.8: 2 runs\\n(1 failed: 1 diverged)']
    """
    import numpy as np

    fig = figure(figsize=(8.5, 4.8))
    ax = fig.add_subplot()
    finite = t["_value"].dropna()
    log = _log_values(finite)
    params = list(params)
    per_point = bool(params) and t.groupby(["controller", *params], sort=False).ngroups <= _MAX_CDF_CURVES
    keys = ["controller", *params] if per_point else ["controller"]
    for k, (key, rows) in enumerate(t.groupby(keys, sort=False)):
        key = key if isinstance(key, tuple) else (key,)
        name = f"{key[0]}, {_point_name(params, key[1:])}" if per_point else str(key[0])
        v = np.sort(rows["_value"].dropna().to_numpy())
        n, missing = len(rows), int((~rows["_failed"] & rows["_value"].isna()).sum())
        notes = [x for x in (_tally(rows), f"{missing} without a value" if missing else "") if x]
        text = f"{name}: {n} runs" + ("\n(" + ";\n".join(notes) + ")" if notes else "")
        if v.size:
            y = np.arange(1, v.size + 1) / n
            ax.step(np.r_[v[0], v], np.r_[0.0, y], where="post", color=f"C{k}", lw=1.6, label=text)
            ax.plot(v[-1], y[-1], "o", color=f"C{k}", ms=4)
        else:
            ax.plot([], [], color=f"C{k}", label=text + ": no value to draw")
    if not finite.size:  # rather than an empty axis around 0
        ax.text(0.5, 0.5, f"no run has a value of {metric}", transform=ax.transAxes, ha="center", va="center")
        ax.set_xticks([])
    if log:
        ax.set_xscale("log")
        _log_scale(ax.xaxis)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel(label or metric_label(metric))
    ax.set_ylabel(f"fraction of the runs with {metric} ≤ x")
    points = t.groupby(params, sort=False).ngroups if params else 1
    what = ("per controller and point" if per_point else "per controller" if points == 1 else
            f"per controller, pooled over {points} points of {', '.join(params)}")
    ax.set_title(f"{title}: empirical CDF of {metric} {what}\n"
                 "(a failed run counts as +∞: its curve ends below 1 by the failed fraction)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return save_figure(fig, path)


def _positions(values):
    """x positions of a parameter's values and their tick labels (categorical when not numeric)."""
    keys = list(dict.fromkeys(values))
    if _numeric(keys):
        return {v: float(v) for v in keys}, None
    return {v: float(i) for i, v in enumerate(keys)}, [str(v) for v in keys]


def plot_against(t, metric, param, axis, path, title, label=None):
    """The metric's median and 5–95 % band per controller against one swept parameter; below, the failed runs.

    ``t`` is the runs table as :func:`_prepared` gives it, ``axis`` the parameter's axis of the
    study (a log x axis for a log-uniform draw), ``label`` the metric's axis label (default
    :func:`metric_label`). The lower panel, the percentage of failed runs, is drawn when a run failed.

    Examples
    --------
    >>> import pandas as pd, tempfile
    >>> from medvs.figures.mpl import captured_figures
    >>> from medvs.study.study import Grid
    >>> t = _prepared(pd.DataFrame({"controller": "p", "controller.lambda": [0.4, 0.4, 0.8, 0.8],
    ...                             "status": "completed", "iterations": [9, 7, 4, 6]}), "iterations")
    >>> with captured_figures() as figs:
    ...     png = plot_against(t, "iterations", "controller.lambda", Grid(grid=[0.4, 0.8]),
    ...                        Path(tempfile.mkdtemp()) / "vs.png", "demo")
    >>> [(ln.get_label(), ln.get_ydata().tolist()) for ln in figs[png].axes[0].get_lines()]
    [('p: median', [8.0, 5.0])]
    """
    import numpy as np

    pos, ticks = _positions(t[param].tolist())
    any_failed = bool(t["_failed"].any())
    fig = figure(figsize=(8.5, 5.6 if any_failed else 4.6))
    axes = fig.subplots(2 if any_failed else 1, 1, sharex=True, squeeze=False,
                        height_ratios=[3, 1] if any_failed else [1])[:, 0]
    ax = axes[0]
    for k, (c, rows) in enumerate(t.groupby("controller", sort=False)):
        g = rows.groupby(param, sort=False)
        x = np.array([pos[v] for v in g.groups])
        order = np.argsort(x)
        q = g["_value"].quantile([0.05, 0.5, 0.95]).unstack()
        q = q.reindex(list(g.groups)).to_numpy(dtype=float)[order]
        fail = (g["_failed"].mean().reindex(list(g.groups)).to_numpy(dtype=float) * 100)[order]
        xs = x[order]
        if ticks is None:
            ax.plot(xs, q[:, 1], "o-", color=f"C{k}", lw=1.6, ms=4, label=f"{c}: median")
            ax.fill_between(xs, q[:, 0], q[:, 2], color=f"C{k}", alpha=0.18, lw=0, label=f"{c}: 5–95 %")
        else:  # categories: no line between them; the controllers side by side
            xs = xs + 0.08 * (k - 0.5 * (t["controller"].nunique() - 1))
            ax.errorbar(xs, q[:, 1], yerr=np.abs(q[:, [0, 2]].T - q[:, 1]), fmt="o", color=f"C{k}", ms=5,
                        capsize=4, label=f"{c}: median, 5–95 %")
        if any_failed:
            axes[1].plot(xs, fail, "s-" if ticks is None else "s", color=f"C{k}", lw=1.2, ms=4, label=c)
    if _log_values(t["_value"]):
        ax.set_yscale("log")
        _log_scale(ax.yaxis)
    if t["_value"].isna().all():  # rather than an empty axis around 0
        ax.text(0.5, 0.5, f"no run has a value of {metric}", transform=ax.transAxes, ha="center", va="center")
        ax.set_yticks([])
    ax.set_ylabel(label or metric_label(metric))
    n = t.groupby(["controller", param]).size()
    ax.set_title(f"{title}: {metric} against {param}\n(median and 5–95 % over the {n.min()}"
                 f"{'' if n.min() == n.max() else f'–{n.max()}'} runs at each value: seeds and the other "
                 "parameters; failed runs left out of the band)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if any_failed:
        axes[1].set_ylabel("failed runs (%)")
        axes[1].set_ylim(-5, 105)
        axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for a in axes:
        a.grid(alpha=0.3, which="both")
    if ticks is not None:
        axes[-1].set_xticks(range(len(ticks)), ticks)
    else:
        from .study import Grid, Values

        grid = sorted(pos) if isinstance(axis, (Grid, Values)) and len(pos) <= 12 else None  # its values as ticks
        if _log_axis(list(pos), axis):
            axes[-1].set_xscale("log")
            _log_scale(axes[-1].xaxis, grid)
        elif grid is not None:
            axes[-1].set_xticks(grid, [f"{v:g}" for v in grid])
    axes[-1].set_xlabel(parameter_label(param))
    return save_figure(fig, path)


def _cell_text(value, failed, n, status):
    """A cell's value and failures, or its commonest status when it has no value (all failed, none converged)."""
    if failed == n or value != value:
        return status
    return f"{value:.3g}" + (f"\n{failed}/{n} failed" if failed else "")


def plot_heatmap(t, metric, px, py, path, title, label=None):
    """One panel per controller: the metric's median in each cell of two swept parameters; failed cells hatched.

    ``t`` is the runs table as :func:`_prepared` gives it, ``px`` the parameter across, ``py`` up,
    ``label`` the metric's colour-bar label (default :func:`metric_label`).

    Examples
    --------
    >>> import pandas as pd, tempfile
    >>> from medvs.figures.mpl import captured_figures
    >>> t = _prepared(pd.DataFrame({"controller": "p", "a": [1, 2, 1, 2], "b": [0, 0, 1, 1],
    ...                             "status": ["completed"] * 3 + ["diverged"], "iterations": [4, 6, 8, 99]}), "iterations")
    >>> with captured_figures() as figs:
    ...     png = plot_heatmap(t, "iterations", "a", "b", Path(tempfile.mkdtemp()) / "h.png", "demo")
    >>> panel = figs[png].axes[0]
    >>> panel.get_images()[0].get_array().tolist(), sorted(x.get_text() for x in panel.texts)
    ([[4.0, 6.0], [8.0, None]], ['4', '6', '8', 'diverged'])
    """
    import numpy as np
    from matplotlib.colors import LogNorm, Normalize

    xs, ys = sorted(dict.fromkeys(t[px].tolist()), key=_sortable), sorted(dict.fromkeys(t[py].tolist()), key=_sortable)
    groups = list(t.groupby("controller", sort=False))
    cols = min(2, len(groups))
    rows_n = -(-len(groups) // cols)
    fig = figure(figsize=(1.6 + 5.0 * cols, 1.0 + 3.9 * rows_n))
    gs = fig.add_gridspec(rows_n, cols + 1, width_ratios=[1.0] * cols + [0.05])
    axes = [fig.add_subplot(gs[i, j]) for i in range(rows_n) for j in range(cols)]
    finite = t["_value"].dropna().to_numpy()
    lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    norm = LogNorm(lo, hi) if _log_values(finite) else Normalize(lo, hi if hi > lo else lo + 1)
    annotate = len(xs) * len(ys) <= _MAX_ANNOTATED
    narrow = len(xs) > 5  # a status on two lines, smaller
    image = None
    for ax, (c, rows) in zip(axes, groups):
        grid = np.full((len(ys), len(xs)), np.nan)
        g = rows.groupby([py, px])
        med, failed, size = g["_value"].median(), g["_failed"].sum(), g.size()
        for (vy, vx), n in size.items():
            i, j = ys.index(vy), xs.index(vx)
            grid[i, j] = med[(vy, vx)]
            status = rows.loc[(rows[py] == vy) & (rows[px] == vx), "status"].mode().iloc[0]
            if failed[(vy, vx)] == n:
                ax.add_patch(_hatched(j, i))
            if annotate:
                v = grid[i, j]
                dark = v == v and norm(v) < 0.5
                text = _cell_text(v, int(failed[(vy, vx)]), int(n), status.replace("_", "_\n") if narrow else status)
                ax.text(j, i, text, ha="center", va="center", fontsize=7 if narrow else 8,
                        color="white" if dark else "black")
        image = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis", norm=norm, origin="lower", aspect="auto")
        ax.set_xticks(range(len(xs)), [f"{v:g}" if _numeric([v]) else str(v) for v in xs], fontsize=8)
        ax.set_yticks(range(len(ys)), [f"{v:g}" if _numeric([v]) else str(v) for v in ys], fontsize=8)
        ax.set_xlabel(parameter_label(px))
        ax.set_ylabel(parameter_label(py))
        ax.set_title(f"{c}" + (f" ({_tally(rows)})" if rows["_failed"].any() else ""), fontsize=9)
    for ax in axes[len(groups):]:
        ax.set_visible(False)
    if finite.size:
        bar = fig.colorbar(image, cax=fig.add_subplot(gs[:, -1]))
        bar.set_label(f"median {label or metric_label(metric)}")
        if isinstance(norm, LogNorm):
            _log_scale(bar.ax.yaxis)
    none = f"no run has a value of {metric}: each cell's commonest status" if not finite.size else ""
    fig.suptitle(f"{title}: median {metric} over the runs of each cell\n" + (none or "(hatched grey: every run of "
                 "the cell failed, its status written; 'k/n failed': the median is over the others)"), fontsize=10)
    return save_figure(fig, path)


def _sortable(v):
    return (0, float(v), "") if _numeric([v]) else (1, 0.0, str(v))


def _hatched(j, i):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.85", hatch="///", edgecolor="0.55", lw=0)


def write_study_plots(table, out, study, base) -> list:
    """Write the study's plots into ``out/plots/`` (replacing earlier ones) and ``plots/plots.json``.

    Parameters
    ----------
    table : pandas.DataFrame
        The runs table (:func:`medvs.study.run.runs_table`).
    out : str or Path
        The sweep folder.
    study : Study
    base : medvs.Scenario
        The base scenario (for the default metric and the titles).

    Returns
    -------
    list of Path
        The PNGs written: ``cdf.png``; ``vs_<parameter>.png`` for each parameter that takes more
        than one value; ``heatmap_<x>__<y>.png`` for each pair of them that are grids or lists.

    Examples
    --------
    >>> import tempfile, medvs
    >>> from medvs.study import load_study
    >>> spec, _, base = load_study({"scenario": "scenarios/quickstart.yaml",
    ...                             "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}}})
    >>> runs = medvs.sweep(spec.model_dump(), out=tempfile.mkdtemp() + "/s", workers=1, plots=False)
    >>> [p.name for p in write_study_plots(runs, tempfile.mkdtemp(), spec, base)]
    ['cdf.png', 'vs_controller_lambda.png']
    """
    from .study import Grid, Values

    folder = Path(out) / "plots"
    if folder.is_dir():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    metric = study_metric(study, base)
    label = metric_label(metric, base.build().stack.units if METRICS.get(metric) == _FEATURE else None)
    t = _prepared(table, metric)
    title = study.name
    swept = [p for p in study.parameters if t[p].nunique() > 1]
    none = f" No run has a value of {metric}: the figures say so." if t["_value"].isna().all() else ""
    figures = [(plot_cdf(t, metric, folder / "cdf.png", title, swept, label), f"CDF of {metric}",
                f"The fraction of the runs whose {metric} is at most x, per controller (and per point of the "
                "swept parameters when they are few; else pooled over the points, as the title says): a curve "
                "to the left is better, a steep one is consistent over the seeds. A failed run counts as +∞, so "
                "a curve that ends below 1 lost that fraction of its runs; the legend names their statuses." + none)]
    failures = ("failed runs are left out of the band and counted in the lower panel." if t["_failed"].any()
                else "no run failed (so no panel of failures under it).")
    for p in swept:
        figures.append((plot_against(t, metric, p, study.parameters[p], folder / f"vs_{slug(p)}.png", title, label),
                        f"{metric} against {p}",
                        f"The median of {metric} at each value of {p}, per controller, with the band from the 5th to "
                        "the 95th percentile of the runs there (the seeds and every other parameter's values); "
                        + failures + none))
    grids = [p for p in swept if isinstance(study.parameters[p], (Grid, Values))]
    for k, px in enumerate(grids):
        for py in grids[k + 1:]:
            figures.append((plot_heatmap(t, metric, px, py, folder / f"heatmap_{slug(px)}__{slug(py)}.png", title,
                                         label),
                            f"heat map of {metric} over {px} × {py}",
                            f"Each cell: the median {metric} of the runs at that {px} (across) and {py} (up), "
                            "one panel per controller, one colour scale for all. A hatched grey cell is one where "
                            "every run failed, its status written in it." + none))
    (folder / "plots.json").write_text(json.dumps({
        "metric": metric, "label": label, "scenario": base.name,
        "figures": [{"file": p.name, "title": ti, "caption": ca} for p, ti, ca in figures]}, indent=1) + "\n")
    return [p for p, _, _ in figures]
