"""The Python API: load a scenario, run it, compare controllers, look at what the devices see.

Every ``medvs`` verb that runs something is a thin layer over these calls, so a
notebook and the command line give the same metrics, the same files and the
same errors (:class:`~medvs.errors.ConfigError`, naming the file and the field).

Examples
--------
>>> import medvs
>>> scn = medvs.load("scenarios/ibvs_4points.yaml", set={"run.duration": 2.0})
>>> res = scn.run()
>>> res.status, round(res.metrics["final_feature_error"], 4) < round(res.metrics["initial_feature_error"], 4)
('completed', True)
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from .version import __version__
from .errors import ConfigError

__all__ = ["load", "compare", "snapshot", "analyze", "calibrate", "Scenario", "Result", "Comparison", "Snapshot",
           "Analysis", "Calibration", "progress_line"]

#: the plots every run has, by :meth:`Result.plot` name, and their files in ``plots/``
STANDARD_PLOTS = {"error": "error_norm.png", "velocity": "velocity.png", "trajectory": "trajectory_3d.png"}


def progress_line(what="simulating", after_s=1.0, stream=None):
    """A progress bar on one line of ``stream`` (standard error), shown once ``after_s`` has passed.

    Returns
    -------
    callable(fraction)
        What :meth:`Scenario.run` and :func:`compare` call with the fraction done (0 … 1).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO(); show = progress_line("runs", after_s=0.0, stream=out); show(0.5)
    >>> out.getvalue().strip()
    'runs [###############               ]  50.0 %'
    """
    start = time.perf_counter()

    def show(fraction):
        if time.perf_counter() - start >= after_s:
            bar = "#" * int(30 * fraction)
            print(f"\r  {what} [{bar:30s}] {100 * fraction:5.1f} %", end="", file=stream or sys.stderr, flush=True)

    return show


def _drawn(write):
    """Run ``write(folder)`` in a temporary folder; return its result and the figures it saved, by path."""
    import tempfile

    from .figures.mpl import captured_figures

    with tempfile.TemporaryDirectory() as tmp, captured_figures() as figs, _own_rc():
        written = write(Path(tmp))
    return written, figs


def _progress(progress, what):
    if callable(progress):
        return progress
    return progress_line(what) if progress else None


def load(source, set=None, *, base_dir=None, file=None) -> "Scenario":
    """Read, override and validate a scenario.

    Parameters
    ----------
    source : str, Path or dict
        A scenario YAML file, or the scenario as a mapping (the same fields, units as in a file).
    set : dict or sequence of str, optional
        Overrides applied before validation: ``{"controller.lambda": 0.8}`` (a path in ``--set``
        syntax → a Python value), or ``["controller.lambda=0.8"]`` (values read as YAML, as
        ``--set`` reads them).
    base_dir : str or Path, optional
        Where a relative phantom or recorded-motion path resolves: default the file's folder,
        or the working folder for a mapping.
    file : str, optional
        The name errors give a mapping (default ``"<dict>"``).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        With the file (or ``set`` for an override given as a mapping), the field path, what was
        expected and what was found.

    Examples
    --------
    >>> scn = load("scenarios/quickstart.yaml", set={"controller.lambda": 0.8})
    >>> scn.name, scn.model.controller.lambda_
    ('quickstart', 0.8)
    >>> load("scenarios/quickstart.yaml", set={"controller.lambda": "fast"})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: scenarios/quickstart.yaml: controller.lambda: expected ...
    """
    from collections.abc import Mapping
    from os import PathLike

    from .scenario.load import read_yaml

    if isinstance(source, Mapping):
        raw, name, stem = dict(source), file or "<dict>", None
        base = Path(base_dir) if base_dir is not None else Path.cwd()  # now: a later chdir changes nothing
    elif isinstance(source, (str, PathLike)):
        raw, name, stem = read_yaml(Path(source)), file or str(source), Path(source).stem
        base = Path(base_dir) if base_dir is not None else Path(source).parent
    else:
        raise ConfigError("medvs.load", "source", "a scenario file path or a mapping", type(source).__name__)
    return Scenario._made(raw, name, base, _assignments(set), stem)


def _assignments(set_) -> list:
    """``set`` as a list of overrides: ``(path, value)`` pairs of a mapping, ``path=value`` strings of a list."""
    if not set_:
        return []
    if isinstance(set_, dict):
        return list(set_.items())
    if isinstance(set_, (list, tuple)):
        for a in set_:
            if not isinstance(a, str):
                raise ConfigError("set", repr(a), "a 'path=value' string", type(a).__name__)
        return list(set_)
    raise ConfigError("set", "", "a mapping {path: value} or a list of 'path=value' strings", type(set_).__name__)


class Scenario:
    """A validated scenario, ready to run: what :func:`load` returns.

    Attributes
    ----------
    model : pydantic model
        The validated scenario (:func:`medvs.scenario.model.scenario_model`), SI units, every default filled.
    name, description : str
    file : str
        Its file (or ``"<dict>"``), as errors name it.
    base_dir : Path
        Where its relative paths resolve.
    overrides : list of str
        The overrides applied, as ``path=value`` (titles of plots show them).

    Examples
    --------
    >>> scn = load("scenarios/quickstart.yaml")
    >>> scn.with_set({"seed": 3}).model.seed, scn.model.seed
    (3, 1)
    """

    def __init__(self, model, file, base_dir, raw, assignments, stem=None):
        self.model, self.file, self.base_dir = model, file, Path(base_dir)
        # The file's own mapping and the overrides, kept apart: with_set and compare re-apply them.
        self._raw, self._assignments, self._stem = raw, list(assignments), stem
        self.overrides = [a if isinstance(a, str) else f"{a[0]}={a[1]!r}" for a in assignments]

    @classmethod
    def _made(cls, raw, file, base_dir, assignments, stem=None):
        """Overrides applied to the mapping first, then one validation (an override may mend the file)."""
        from .scenario.load import validate_scenario

        return cls(validate_scenario(_applied(raw, assignments, stem), file), file, base_dir, raw, assignments, stem)

    def mapping(self) -> dict:
        """The scenario as a mapping, its overrides applied, before validation: what :func:`load` takes
        (with ``base_dir`` and ``file``) to make this scenario again, in another process for instance.

        Examples
        --------
        >>> scn = load("scenarios/quickstart.yaml", set={"seed": 3})
        >>> load(scn.mapping(), base_dir=scn.base_dir, file=scn.file).model == scn.model
        True
        """
        return _applied(self._raw, self._assignments, self._stem)

    def _with(self, set_):
        """A new scenario with the overrides ``set_`` (mapping or ``path=value`` strings) applied."""
        more = _assignments(set_)
        if not more:
            return self
        return Scenario._made(self._raw, self.file, self.base_dir, [*self._assignments, *more], self._stem)

    def with_set(self, set) -> "Scenario":
        """This scenario with more overrides (as :func:`load`'s ``set``); this one is unchanged."""
        return self._with(set)

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def description(self) -> str:
        return self.model.description

    def __repr__(self):
        extra = f" [{', '.join(self.overrides)}]" if self.overrides else ""
        return f"<medvs.Scenario '{self.name}' from {self.file}{extra}>"

    def build(self):
        """A freshly built :class:`~medvs.sim.build.Simulation` (the world, devices, robot and law at t = 0).

        Raises :class:`ConfigError` for what only the built world shows (a marker the phantom lacks,
        a desired pose out of reach). ``medvs validate`` is this call.
        """
        from .sim.build import build

        return build(self.model, self.base_dir, self.file)

    def run(self, progress=False, *, max_memory=2 * 2**30, video=False, video_device=None, sim=None) -> "Result":
        """Simulate the scenario once, until its stop criterion.

        Parameters
        ----------
        progress : bool or callable(fraction), optional
            True: a progress bar on standard error (after the first second).
        max_memory : int, optional
            Refuse (ConfigError) a run whose estimated memory exceeds this many bytes (default 2 GiB).
        video, video_device : optional
            Whether :meth:`Result.save` writes a video (by default), and of which device: counted
            in the memory estimate, and a bad device name fails before the run.
        sim : Simulation, optional
            What :meth:`build` returned, not yet run (to look at it first); default a fresh one.

        Returns
        -------
        Result
            The run's status (never an exception for numerical trouble: a named status).

        Examples
        --------
        >>> res = load("scenarios/quickstart.yaml", set={"run.duration": 1.0}).run()
        >>> res.status, res.metrics["iterations"]
        ('completed', 31)
        """
        from .metrics.summary import summarize
        from .sim.budget import check_memory
        from .sim.loop import run

        sim = self.build() if sim is None else sim
        video = _wants_video(self.model, video, video_device)
        if video_device is not None:
            from .report.video import video_device as pick

            pick(sim.devices, sim.reference.name, video_device)
        check_memory(max_memory, self.file, **budget_inputs(sim, video))
        t0 = time.perf_counter()
        log = run(sim, _progress(progress, "simulating"))
        wall = time.perf_counter() - t0
        metrics = summarize(log, **metrics_inputs(sim))
        metrics.update(seed=self.model.seed, wall_time_s=round(wall, 3), medvs_version=__version__)
        return Result(self, sim, log, metrics, video, video_device)

    def compare(self, controllers, seeds=1, **kw) -> "Comparison":
        """:func:`compare` of this scenario."""
        return compare(self, controllers, seeds, **kw)

    def snapshot(self, at="start") -> "Snapshot":
        """:func:`snapshot` of this scenario."""
        return snapshot(self, at)

    def analyze(self, controllers=None) -> "Analysis":
        """:func:`analyze` of this scenario."""
        return analyze(self, controllers)

    def calibrate(self, views=15) -> "Calibration":
        """:func:`calibrate` of this scenario."""
        return calibrate(self, views)


def metrics_inputs(sim) -> dict:
    """What the metrics read of a built simulation: ``summarize(log, **metrics_inputs(sim))``.

    Examples
    --------
    >>> sorted(metrics_inputs(load("scenarios/quickstart.yaml").build()))
    ['controller', 'look_axis', 'robot', 'scenario']
    """
    return {"scenario": sim.scenario, "controller": sim.controller, "robot": sim.robot,
            "look_axis": sim.device.look_axis}


def budget_inputs(sim, video: bool = False) -> dict:
    """What the memory budget reads of a built simulation, and the plots' point cap it is handed.

    ``video``: whether a video is written besides what ``output.video`` says.
    See :func:`medvs.sim.budget.memory_parts`.

    Examples
    --------
    >>> budget_inputs(load("scenarios/quickstart.yaml").build())["max_plot_points"]
    20000
    """
    from .report.plots import MAX_PLOT_POINTS

    delay, dynamics = sim.believed()
    return {"scenario": sim.scenario, "devices": sim.devices, "reference": sim.layout.reference,
            "controller": sim.controller, "delay": delay, "dynamics": dynamics, "dt": sim.dt,
            "ndof": sim.robot.ndof, "n_robots": len(sim.world.robots), "max_plot_points": MAX_PLOT_POINTS,
            "video": video}


def _title(name, overrides, width=70):
    """Plot title: the scenario name and its overrides, cut to fit a figure."""
    text = name + (f" [{', '.join(overrides)}]" if overrides else "")
    return text if len(text) <= width else text[: width - 1] + "…"


class Result:
    """One run: its metrics, time series and status; its plots and results folder on demand.

    Attributes
    ----------
    scenario : Scenario
        What ran.
    metrics : dict
        Exactly what ``metrics.json`` holds (docs/results.md): None, never NaN, for what does not exist.
    log : medvs.sim.log.Log
        The time series as arrays (one row a control tick).
    sim : medvs.sim.build.Simulation
        The simulation after the run (its devices draw the plots and the video).
    """

    def __init__(self, scenario, sim, log, metrics, video=False, video_device=None):
        from .report.results import json_safe

        self.scenario, self.sim, self.log = scenario, sim, log
        self.metrics = json_safe(metrics)
        self._timeseries = self._figs = None
        self._video = video, video_device  # what run() decided: save()'s default

    @property
    def status(self) -> str:
        """``converged``, ``completed``, or the failure's name (``target_lost``, ``diverged``, …)."""
        return self.metrics["status"]

    @property
    def status_detail(self) -> str:
        return self.metrics["status_detail"]

    def __repr__(self):
        return f"<medvs.Result '{self.scenario.name}': {self.status} ({self.status_detail})>"

    @property
    def timeseries(self):
        """A pandas DataFrame, one row a control tick, the columns of ``timeseries.csv``.

        NaN where a value does not exist (an optional feature not measured), where the CSV
        has an empty cell.

        Examples
        --------
        >>> res = load("scenarios/quickstart.yaml", set={"run.duration": 1.0}).run()
        >>> res.timeseries[["t", "e_norm"]].shape
        (31, 2)
        """
        if self._timeseries is None:
            import pandas as pd

            from .report.results import timeseries_header, timeseries_values

            self._timeseries = pd.DataFrame(timeseries_values(self.log), columns=timeseries_header(self.log))
        return self._timeseries

    def _plot_args(self):
        sim = self.sim
        return dict(title=_title(self.scenario.name, self.scenario.overrides),
                    stop_error=self.scenario.model.run.stop_error, devices=sim.devices, phantom=sim.phantom,
                    mount=sim.world.phantom, wTo_start=sim.wTo_start, wTc_star=sim.wTc_star,
                    robot=sim.layout.robot, velocity_limits=sim.robot.velocity_limits())

    def write_plots(self, folder):
        """Write every plot of the run (``medvs run``'s ``plots/``) into ``folder``; return name → path."""
        from .report.plots import write_plots

        return write_plots(self.log, Path(folder), **self._plot_args())

    def _figures(self):
        """Name → Figure of every plot of the run, drawn once (a device's are ``device:stem``)."""
        if self._figs is None:
            if not self.log.n:
                return {}
            paths, figs = _drawn(self.write_plots)
            self._figs = {name: figs[path] for name, path in paths.items()}
        return self._figs

    @property
    def plots(self) -> list:
        """The names :meth:`plot` takes: ``error``, ``velocity``, ``trajectory``, then each device's own."""
        return list(self._figures())

    def plot(self, name="error"):
        """One plot of the run as a :class:`matplotlib.figure.Figure` (a notebook shows it inline).

        Parameters
        ----------
        name : str
            One of :attr:`plots`: ``error`` (e = s − s* and ‖e‖ against time), ``velocity`` (the
            commanded twist), ``trajectory`` (the 3D path), or a device's own, named
            ``device:file stem`` (``device:image_trajectories``). The figures are drawn once,
            the first time one is asked for; the same Figure is returned each time.

        Examples
        --------
        >>> res = load("scenarios/quickstart.yaml", set={"run.duration": 1.0}).run()
        >>> res.plots
        ['error', 'velocity', 'trajectory', 'device:image_trajectories']
        >>> fig = res.plot("error"); len(fig.axes) > 1
        True
        """
        from .errors import did_you_mean

        figs = self._figures()
        if not figs:
            raise ConfigError("Result.plot", "name", f"a plot of a run with ticks (this one has none: {self.status}, "
                              f"{self.status_detail})", name)
        if name not in figs:
            raise ConfigError("Result.plot", "name", f"one of {', '.join(figs)}", name, did_you_mean(name, list(figs)))
        return figs[name]

    def save(self, out=None, *, force=False, video=None, video_device=None) -> Path:
        """Write the results folder, as ``medvs run`` does, and return its path.

        Parameters
        ----------
        out : str or Path, optional
            The folder (default ``results/<scenario name>``). It is written beside and moved into
            place at the end, and replaces an existing folder only if medvs wrote it (or ``force``).
        video, video_device : optional
            Also write ``video.mp4`` (of that device); default what :meth:`Scenario.run` was given,
            and the scenario's ``output.video``. A device without pictures is a ConfigError.

        Returns
        -------
        Path

        Examples
        --------
        >>> import tempfile, pathlib
        >>> res = load("scenarios/quickstart.yaml", set={"run.duration": 1.0}).run()
        >>> out = res.save(pathlib.Path(tempfile.mkdtemp()) / "q")
        >>> sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
        ['metrics.json', 'plots', 'scenario.resolved.yaml', 'timeseries.csv']
        """
        from .report.folder import resolve_out, results_folder

        out = resolve_out(out, force, self.scenario.name, self.scenario.file)
        self._check_video_device(video_device)  # before anything is written
        with results_folder(out, force) as tmp:
            self.write_into(tmp, video=video, video_device=video_device)
        return out

    def _check_video_device(self, name):
        if name is not None:
            from .report.video import video_device

            video_device(self.sim.devices, self.sim.reference.name, name)

    def write_into(self, folder, *, video=None, video_device=None) -> dict:
        """Write the results files into an existing ``folder`` (:meth:`save` without its folder rules).

        Returns the metrics written: :attr:`metrics`, and the warnings of a plot or video that
        could not be drawn (each write starts from :attr:`metrics` again).
        """
        from .report.results import write_metrics, write_resolved, write_timeseries

        scn, sim, log, tmp = self.scenario.model, self.sim, self.log, Path(folder)
        if video is None and video_device is None:
            video, video_device = self._video  # what run() decided
        else:
            self._check_video_device(video_device)
            video = _wants_video(scn, video, video_device)
        metrics = {**self.metrics, "warnings": list(self.metrics.get("warnings", []))}
        write_resolved(scn, tmp / "scenario.resolved.yaml", self.scenario.base_dir)
        if scn.output.timeseries:
            write_timeseries(log, tmp / "timeseries.csv")
        with _own_rc():
            if scn.output.plots and log.n:
                _optional(metrics, "plots", self.write_plots, tmp / "plots")
            if video and log.n:
                from .report.video import write_video

                _optional(metrics, "video", write_video, log, sim.devices, sim.reference.name, tmp / "video.mp4",
                          scn.output.video_fps, video_device)
        if not metrics["warnings"]:
            del metrics["warnings"]
        write_metrics(metrics, tmp / "metrics.json")
        return metrics


def _applied(raw, assignments, stem):
    """The mapping ``raw`` with the overrides ``assignments`` applied, named ``stem`` unless it has a name."""
    from .scenario.load import apply_override, set_path

    mapping = raw
    for a in assignments:
        mapping = apply_override(mapping, a) if isinstance(a, str) else set_path(mapping, a[0], a[1], "set")
    if stem is not None:
        mapping = {**mapping}
        mapping.setdefault("name", stem)
    return mapping


def _wants_video(model, video, video_device) -> bool:
    """Whether a run writes a video: asked for, or the scenario's ``output.video``, or a device named for it."""
    return bool(video or model.output.video or video_device is not None)


def _optional(metrics, what, write, *args):
    """Write a plot or video; a failure is a warning in ``metrics``, not a lost run."""
    from .errors import describe

    try:
        write(*args)
    except Exception as exc:  # noqa: BLE001 - the metrics of the run are still worth having
        text = describe(exc)
        metrics["warnings"].append(f"{what} not written: {text}")
        print(f"medvs: warning: {what} not written: {text}", file=sys.stderr)


def _save(what, out, force, suffix) -> Path:
    """``what.write_into`` a results folder (default ``results/<scenario name><suffix>``), atomically."""
    from .report.folder import resolve_out, results_folder

    out = resolve_out(out, force, what.scenario.name, what.scenario.file, suffix)
    with results_folder(out, force) as tmp, _own_rc():
        what.write_into(tmp)
    return out


def _own_rc():
    """matplotlib's settings restored after medvs draws: its figures turn mathtext off, the user's keep it."""
    import matplotlib

    return matplotlib.rc_context()


def _scenario(scenario) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load(scenario)


def compare(scenario, controllers, seeds=1, *, jobs=None, progress=False, max_memory=2 * 2**30,
            planned=False) -> "Comparison":
    """Run a scenario once per controller (and seed) and compare their tracking.

    Parameters
    ----------
    scenario : Scenario, str, Path or dict
        What :func:`load` takes, or a loaded scenario.
    controllers : str or sequence of str
        Keys of the scenario's ``controllers`` or registered controller types (``"p,pi"`` works too).
        A ``controller.X`` override of the scenario applies to the named controllers too.
    seeds : int
        Seeds per controller: the scenario's seed, seed + 1, … (mean and spread).
    jobs : int, optional
        Parallel runs (processes; default one per core).
    progress : bool or callable(fraction)
    max_memory : int
        Budget of each run (bytes), times the parallel runs.
    planned : bool
        True: ``scenario`` and ``controllers`` are what :func:`plan_comparison` returned; its
        checks (which build every controller's world) are not made again.

    Returns
    -------
    Comparison

    Examples
    --------
    >>> cmp = compare("scenarios/quickstart.yaml", ["p", "pi"], jobs=1)
    >>> [row["controller"] for row in cmp.rows]
    ['p', 'pi']
    """
    from . import comparison as cmp

    if planned:
        scn, names, notes = scenario, list(controllers), []
    else:
        scn, names, notes = plan_comparison(scenario, controllers, seeds, jobs=jobs, max_memory=max_memory)
    t0 = time.perf_counter()
    error_plots = {}
    rows, curves = cmp.compare(scn.model, names, seeds, scn.base_dir, scn.file, jobs, _progress(progress, "runs"),
                               error_plots)
    return Comparison(scn, names, seeds, rows, curves, time.perf_counter() - t0, notes, error_plots)


def plan_comparison(scenario, controllers, seeds=1, *, jobs=None, max_memory=2 * 2**30):
    """What :func:`compare` checks before any run: ``(scenario, names, notes)``, or a ConfigError.

    The names are resolved (a bad one is refused with the known ones), the memory budget is
    checked, and a ``controller.X`` override is carried to the scenario's named controllers
    (``notes`` says so). ``medvs compare`` calls it before its results folder exists.
    """
    from . import comparison as cmp

    scn = _scenario(scenario)
    items = controllers.split(",") if isinstance(controllers, str) else list(controllers)
    names = [n.strip() for n in items if isinstance(n, str) and n.strip()]
    if not names or any(not isinstance(n, str) for n in items):
        raise ConfigError("--controllers", "", "one or more controller names separated by commas", controllers)
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        raise ConfigError("--seeds", "", "a whole number ≥ 1", seeds)
    if jobs is not None and not (isinstance(jobs, int) and 1 <= jobs <= 64):
        raise ConfigError("--jobs", "", "a whole number from 1 to 64", jobs)
    notes = []
    carried = [_carried(a, name) for name in scn.model.controllers for a in scn._assignments
               if _key(a).startswith("controller.")]
    if carried:
        scn = scn.with_set([a for a in carried if isinstance(a, str)]).with_set(
            {k: v for a in carried if not isinstance(a, str) for k, v in [a]})
        notes.append(f"--set controller.… applied to the named controllers too: {', '.join(scn.model.controllers)}")
    cmp.controller_variants(scn.model, names, scn.file)  # bad names fail before anything runs
    cmp.check_budget(scn.model, names, scn.base_dir, scn.file, max_memory, jobs)
    return scn, names, notes


def _key(assignment) -> str:
    return assignment.split("=", 1)[0].strip() if isinstance(assignment, str) else assignment[0]


def _carried(assignment, name):
    """The override ``controller.X`` of ``assignment`` made ``controllers.<name>.X``, in the same form."""
    if isinstance(assignment, str):
        return f"controllers.{name}.{assignment.strip().split('.', 1)[1]}"
    return (f"controllers.{name}.{assignment[0].split('.', 1)[1]}", assignment[1])


class Comparison:
    """Controllers compared on one scenario: what :func:`compare` returns.

    Attributes
    ----------
    scenario : Scenario
    controllers : list of str
    seeds : int
    rows : list of dict
        One per controller, the columns of ``comparison.csv`` (:data:`medvs.comparison.COLUMNS`).
    curves : dict
        Controller → (t, ‖e‖, 3D position error in mm, units of e) of its first seed.
    steady_after : float
        Start of the steady window the RMS figures are taken over (s).
    wall_time_s : float
    notes : list of str
        What the comparison did that the caller did not say (an override carried to the named laws).
    error_plots : dict
        Controller → what its first seed's error plot reads (None when that run failed);
        :meth:`write_into` draws them.
    """

    def __init__(self, scenario, controllers, seeds, rows, curves, wall_time_s, notes, error_plots=None):
        from .comparison import steady_start

        self.scenario, self.controllers, self.seeds = scenario, controllers, seeds
        self.rows, self.curves, self.wall_time_s, self.notes = rows, curves, wall_time_s, notes
        self.error_plots = error_plots or {}
        self.steady_after = steady_start(scenario.model)

    def __repr__(self):
        return f"<medvs.Comparison '{self.scenario.name}': {', '.join(self.controllers)} × {self.seeds} seed(s)>"

    @property
    def table(self):
        """The comparison as a pandas DataFrame, indexed by controller."""
        import pandas as pd

        from .comparison import COLUMNS

        return pd.DataFrame(self.rows, columns=COLUMNS).set_index("controller")

    def text(self) -> str:
        """The terminal table of ``medvs compare``."""
        from .comparison import table

        return table(self.rows)

    def plot(self):
        """``comparison.png`` as a :class:`matplotlib.figure.Figure`: the errors against time, the steady RMS."""
        path, figs = _drawn(lambda folder: self._write_plot(folder / "comparison.png"))
        return figs[path]

    def _write_plot(self, path):
        from .comparison import write_plot

        return write_plot(self.rows, self.curves, self.scenario.name, self.steady_after, path)

    def save(self, out=None, *, force=False) -> Path:
        """Write what :meth:`write_into` writes into a results folder (default
        ``results/<scenario name>_compare``), with :meth:`Result.save`'s folder rules."""
        return _save(self, out, force, "_compare")

    def write_into(self, folder):
        """Write ``comparison.csv``, ``comparison.png`` and each controller's ``<controller>/error.png``
        into an existing ``folder``."""
        from .comparison import write_csv, write_error_plots

        write_csv(self.rows, Path(folder) / "comparison.csv")
        self._write_plot(Path(folder) / "comparison.png")
        write_error_plots(self.error_plots, folder, self.scenario.name, self.scenario.model.run.stop_error,
                          self.scenario.file)


def snapshot(scenario, at="start") -> "Snapshot":
    """What every device sees at one pose, without running the loop.

    Parameters
    ----------
    scenario : Scenario, str, Path or dict
    at : {"start", "desired"}
        ``start``: the run's first acquisition (its mode and noise); ``desired``: the frames
        s* is measured on.

    Returns
    -------
    Snapshot

    Examples
    --------
    >>> snap = snapshot("scenarios/ibvs_4points.yaml")
    >>> snap.images["device"]["view"].shape[2], snap.features("device")[0]["type"]
    (3, 'point')
    """
    from .report.snapshot import take_snapshot

    if at not in ("start", "desired"):
        raise ConfigError("--at", "", "start or desired", at)
    scn = _scenario(scenario)
    sim = scn.build()
    snap = take_snapshot(devices=sim.devices, world=sim.world, reference=sim.layout.reference,
                         cMo_star=sim.scenario.desired.cMo.T(), scenario_name=sim.scenario.name, at=at)
    return Snapshot(scn, snap)


class Snapshot:
    """What :func:`snapshot` returns.

    Attributes
    ----------
    scenario : Scenario
    images : dict
        Device → picture name → RGB uint8 image with the measured (green) and desired (red)
        features drawn (``view.png`` of ``medvs snapshot``, before its caption).
    arrays : dict
        Device → name → raw array (a rendered camera image, a B-mode in [0, 1], a volume).
    info : dict
        ``frame.json``: device poses (m), each feature's s, s*, e = s − s* and L.
    """

    def __init__(self, scenario, snap):
        self.scenario, self._snap = scenario, snap
        self.images, self.arrays, self.info = snap["views"], snap["arrays"], snap["info"]

    def __repr__(self):
        return f"<medvs.Snapshot '{self.scenario.name}' at {self.info['at']}: {', '.join(self.images)}>"

    def features(self, device=None) -> list:
        """The feature entries of ``device`` (default the first): type, labels, s, s*, e and L (or ``lost``)."""
        devices = self.info["devices"]
        return devices[device if device is not None else next(iter(devices))]["features"]

    def save(self, out, *, force=False) -> Path:
        """Write the snapshot folder (pictures, ``.npy`` arrays, ``frame.json``), as ``medvs snapshot``."""
        from .report.folder import check_out, results_folder
        from .report.snapshot import write_snapshot

        out = Path(out)
        check_out(out, force)
        with results_folder(out, force) as tmp:
            write_snapshot(tmp, self._snap)
        return out


def analyze(scenario, controllers=None) -> "Analysis":
    """Linear analysis of the scenario's loop (python-control) and its local stability condition.

    Parameters
    ----------
    scenario : Scenario, str, Path or dict
    controllers : str or sequence of str, optional
        Controllers to analyse (as :func:`compare` names them); default the scenario's
        controller and its named ``controllers``.

    Returns
    -------
    Analysis
        Margins, closed-loop poles and their verdict, |S| at the motion's harmonics, per
        controller; and λ_min of the symmetric part of L̂⁺L along a run (docs/analysis.md).

    Examples
    --------
    >>> a = analyze("scenarios/endoscope_breathing.yaml", ["p", "pi"])
    >>> [(r["controller"], r["stability"]) for r in a.rows]
    [('p', 'stable'), ('pi', 'stable')]
    """
    from .analysis.report import analysis

    scn = _scenario(scenario)
    if isinstance(controllers, str):
        controllers = [n.strip() for n in controllers.split(",") if n.strip()]
    return Analysis(scn, analysis(scn.model, scn.build(), controllers or None, scn.file))


class Analysis:
    """What :func:`analyze` returns.

    Attributes
    ----------
    scenario : Scenario
    rows : list of dict
        Per controller: ``gain_margin_db``, ``phase_margin_deg``, ``modulus_margin``,
        ``crossover_hz``, ``max_pole_modulus``, ``stability`` (stable, marginal, unstable) and
        ``S_at_<f>_hz`` at each motion harmonic; or ``skipped`` for a law with no linear model.
    condition : dict
        The Lyapunov condition (:func:`medvs.analysis.lyapunov.run_condition`).
    details : dict
        Everything else: the transfer functions ``C`` and ``G`` of each row, ``dt``, ``delay``, ``harmonics``.
    """

    def __init__(self, scenario, details):
        from .analysis.report import analysis_table

        self.scenario, self.details = scenario, details
        self.rows, self.condition = analysis_table(details), details["condition"]

    def __repr__(self):
        return f"<medvs.Analysis '{self.scenario.name}': {', '.join(r['controller'] for r in self.rows)}>"

    @property
    def table(self):
        """:attr:`rows` as a pandas DataFrame, indexed by controller."""
        import pandas as pd

        return pd.DataFrame(self.rows).set_index("controller")

    def text(self) -> str:
        """What ``medvs analyze`` prints."""
        from .analysis.report import analysis_text

        return analysis_text(self.details)

    def write_into(self, folder) -> dict:
        """Write ``sensitivity.png`` (and ``lyapunov.png``) into an existing folder; return name → path."""
        from .analysis.report import write_analysis

        return write_analysis(self.details, folder)

    def plot(self, name="sensitivity"):
        """``sensitivity`` (|S| against frequency) or ``lyapunov`` (the condition along the run) as a Figure."""
        paths, figs = _drawn(self.write_into)
        if name not in paths:
            raise ConfigError("Analysis.plot", "name", f"one of {', '.join(paths)}", name)
        return figs[paths[name]]

    def save(self, out=None, *, force=False) -> Path:
        """Write the ``medvs analyze`` folder (default ``results/<scenario name>_analysis``)."""
        return _save(self, out, force, "_analysis")


def calibrate(scenario, views=15) -> "Calibration":
    """Calibrate the scenario's endoscope from rendered checkerboard views (``medvs calibrate``).

    The endoscope renders the ``checkerboard`` phantom from ``views`` poses of its robot;
    OpenCV finds the corners, calibrates the intrinsics and distortion, then the hand-eye pose
    (Tsai–Lenz and Park). docs/labs/lab5_calibration.md walks through it.

    Parameters
    ----------
    scenario : Scenario, str, Path or dict
        Its reference device must be an endoscope carried by a robot.
    views : int
        Checkerboard views, 3 … 200.

    Returns
    -------
    Calibration

    Examples
    --------
    >>> c = calibrate("scenarios/pbvs.yaml", views=6)
    >>> abs(c.errors["fx_percent"]) < 1.0, c.overrides[0].startswith("device.believed")
    (True, True)
    """
    from .calibration.command import calibration_of

    scn = _scenario(scenario)
    return Calibration(scn, calibration_of(scn.model, views, scn.file))


class Calibration:
    """What :func:`calibrate` returns.

    Attributes
    ----------
    scenario : Scenario
    report : dict
        ``calibration.yaml``: the estimates, the truth, their ``errors`` and ``warnings``.
    errors : dict
        ``fx_percent``, ``fy_percent``, ``cx_px``, ``cy_px``, ``k1_abs``, ``k2_abs`` and ``hand_eye``
        (per method: ``rotation_deg``, ``translation_mm``).
    overrides : list of str
        The ``path=value`` overrides that make a run believe the estimates: ``scenario.with_set(c.overrides)``.
    warnings : list of str
        A poor calibration said in words (re-projection RMS, board in few views, a loose parameter).
    """

    def __init__(self, scenario, c):
        self.scenario, self._c = scenario, c
        self.report, self.overrides = c["report"], c["overrides"]
        self.errors, self.warnings = self.report["errors"], self.report["warnings"]

    def __repr__(self):
        return (f"<medvs.Calibration '{self.scenario.name}': {self._c['cal'].views} of {self._c['views']} views, "
                f"RMS {self._c['cal'].rms_px:.3f} px>")

    def text(self) -> str:
        """What ``medvs calibrate`` prints."""
        from .calibration.command import calibration_text

        return calibration_text(self._c)

    def write_into(self, folder):
        """Write ``calibration.yaml``, ``overrides.txt`` and ``views.png`` into an existing folder."""
        from .calibration.command import write_calibration

        write_calibration(self._c, folder)

    def plot(self):
        """``views.png`` (the views with their corners) as a Figure."""
        _, figs = _drawn(self.write_into)
        return next(fig for path, fig in figs.items() if path.name == "views.png")

    def save(self, out=None, *, force=False) -> Path:
        """Write the ``medvs calibrate`` folder (default ``results/<scenario name>_calibration``)."""
        return _save(self, out, force, "_calibration")


def sweep(study, *, out=None, workers=None, resume=False, force=False, progress=False, engine="auto",
          executor="local", plots=True, report=False):
    """Run a study (docs/sweeps.md): every (point, controller, seed), batched where the engine covers it.

    Parameters
    ----------
    study : str, Path or dict
        A study YAML file, or its mapping.
    out : str or Path, optional
        The results folder (default ``results/<study name>_sweep``): runs.parquet, summary.parquet,
        the committed chunks.
    workers : int, optional
        Parallel runs (default: one per core).
    resume : bool
        Keep the runs ``out`` already holds and run only the others.
    progress : bool or callable(done, failed)
    engine : {"auto", "batch", "pool"}
        ``auto``: each (point, controller) group the batched engine covers runs there (docs/batch.md),
        the others one process per run; ``batch``: every group must be covered (ConfigError naming
        why not); ``pool``: every run one by one. Which runs went where is said once on stderr.
    executor : str
        ``"local"`` (the process pool) or ``"dask://HOST:PORT"``, a running Dask scheduler whose
        workers run the study (``workers`` is then theirs to set).
    plots : bool
        Write the study's plots into ``out/plots/`` (:func:`medvs.study.plots.write_study_plots`).
    report : bool
        Write ``out/report.html`` (:func:`medvs.report.html.write_report`).

    Returns
    -------
    pandas.DataFrame
        One row per run: the parameters, controller, seed, status, every scalar metric, the medvs
        version and the scenario's hash.

    Examples
    --------
    >>> import tempfile
    >>> runs = sweep({"scenario": "scenarios/quickstart.yaml", "seeds": 2,
    ...               "parameters": {"run.duration": {"grid": [0.5, 1.0]}}}, out=tempfile.mkdtemp() + "/s", workers=1)
    >>> len(runs), list(runs["status"].unique())
    (4, ['completed'])
    """
    from .report.folder import default_out
    from .study import expand, load_study, run_study
    from .study.executor import open_executor
    from .study.run import progress_counter

    from .study.batched import ENGINES

    if engine not in ENGINES:  # named as the argument it is here, before anything is read
        raise ConfigError("medvs.sweep", "engine", " or ".join(ENGINES), str(engine))
    spec, file, base = load_study(study)
    runs = expand(spec, base)
    out = Path(out) if out is not None else default_out(spec.name, "_sweep", file)
    if progress is True:
        progress = progress_counter(len(runs))
    with open_executor(executor, workers, ("medvs.sweep", "executor"), ("medvs.sweep", "workers")) as ex:
        table = run_study(spec, file, base, runs, out, resume=resume, force=force, progress=progress or None,
                          engine=engine, say=lambda line: print(line, file=sys.stderr), executor=ex)
    write_study_outputs(table, out, spec, base, plots, report)
    return table


def write_study_outputs(table, out, study, base, plots: bool, report: bool) -> None:
    """After a study's tables: its plots (``out/plots/``), then its page (``out/report.html``, which shows them).

    Parameters
    ----------
    table : pandas.DataFrame
        The runs table :func:`sweep` returned.
    out : Path
        The study's results folder.
    study, base
        The validated study and its base scenario (:func:`medvs.study.load_study`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from medvs.study import load_study
    >>> study = {"scenario": "scenarios/quickstart.yaml", "seeds": 2, "parameters": {"run.duration": {"grid": [0.2, 0.4]}}}
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "s"
    >>> runs = sweep(study, out=out, plots=False)
    >>> write_study_outputs(runs, out, *load_study(study)[::2], plots=True, report=False)
    >>> sorted(p.name for p in (out / "plots").iterdir())
    ['cdf.png', 'plots.json', 'vs_run_duration.png']
    """
    if plots:
        from .study.plots import write_study_plots

        write_study_plots(table, out, study, base)
    if report:
        from .report.html import write_report

        write_report(out)
