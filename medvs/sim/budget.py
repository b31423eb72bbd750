"""The memory a run will allocate, estimated from the built simulation before it starts.

A run preallocates its log (:class:`~medvs.sim.log.Log`, one row a control
tick), its controller keeps histories that reach a period or the latency
back, measurements wait out the latency in a queue, image-mode devices render
frames, and the metrics and plots work on the whole log at the end.
:func:`check_memory` refuses a run whose estimate exceeds a budget, so that a
scenario the schema accepts (10 kHz for an hour) ends with exit 2 and a figure
before anything large is allocated, not with an allocation error.

The figures are estimates of what medvs allocates for the run, on top of the
interpreter and its libraries (about 300 MB once OpenCV, pybullet and
matplotlib are loaded and a figure is drawn), and of what is independent of
the run's size (meshes, a few MB).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["DEFAULT_LIMIT", "Part", "ticks", "log_bytes", "after_run_bytes", "memory_parts", "estimate_memory",
           "check_memory", "format_bytes"]

#: Default budget of one run (bytes): 2 GiB.
DEFAULT_LIMIT = 2 * 2**30

#: Bytes per tick the metrics work with after the run (pose errors over the whole log; measured ≈ 275).
_METRICS_PER_TICK = 320
#: Bytes per tick and plotted line that matplotlib holds while it draws a figure (measured ≈ 90);
#: the error figure has the most lines.
_PLOT_LINE_PER_TICK = 96
#: Lines of the error figure: at most 16 feature components, and ‖e‖.
_PLOTTED_COMPONENTS = 16
#: Python and NumPy overhead of one small array or object (bytes).
_OBJECT = 120


@dataclass(frozen=True)
class Part:
    """One allocation of a run: its size and the scenario fields that drive it."""

    bytes: int
    what: str


def ticks(duration: float, dt: float) -> int:
    """Control ticks of a run of ``duration`` s at period ``dt`` s (as :func:`medvs.sim.loop.run` counts).

    Examples
    --------
    >>> ticks(10.0, 1 / 30)
    301
    """
    return int(math.floor(duration / dt + 1e-9)) + 1


def log_bytes(n: int, dim: int, n_columns: int, ndof: int, n_robots: int = 1, n_devices: int = 1) -> int:
    """Bytes of the :class:`~medvs.sim.log.Log` of ``n`` ticks (:meth:`Log.row_bytes` a row).

    Examples
    --------
    >>> log_bytes(1000, 8, 8, 6)
    760000
    """
    from .log import Log

    return n * Log.row_bytes(dim, ndof, n_columns, n_robots, n_devices)


def _log_shape(sim):
    """``(dim, device columns, ndof, robots, devices)`` of the run's log."""
    cols = sum(len(d.modality.log_columns(d.stack.features)) for d in sim.devices.values())
    return sim.stack.dim, cols, sim.robot.ndof, len(sim.world.robots), len(sim.devices)


def _controller_rows(sim) -> int:
    """Rows the controller's histories hold, each ``dim`` floats wide.

    A copy of the controller is reset with zero-width rows: it allocates
    nothing, and its histories (``History`` buffers, sized by the law from the
    period, the period range and the latency) say how long they are.
    """
    from ..controller.feedback import History

    ctrl = type(sim.controller)(sim.controller.params)
    delay, dynamics = sim.believed()
    ctrl.reset(sim.dt, delay, 0, sim.robot.ndof, dynamics)
    return sum(len(h.buf) for h in vars(ctrl).values() if isinstance(h, History))


def _controller_part(sim) -> Part:
    """The controller's histories, allocated whole when the run starts, whatever its length."""
    dim = sim.stack.dim
    rows = _controller_rows(sim)
    size = rows * (8 * dim)
    params = sim.controller.params
    if getattr(params, "period_range", None) is not None and params.period is None:
        # The online period estimate stacks three longest periods of the disturbance (one view
        # object a row, then copies of the window) each time it runs.
        size += 3 * ticks(params.period_range[1], sim.dt) * (_OBJECT + 4 * 8 * dim)
    return Part(size, f"controller histories of {rows:,} ticks × {dim} values (controller.period, "
                      "controller.period_range, timing.delay_frames, timing.processing_time)")


def _latency_part(sim) -> Part:
    """Measurements wait out the latency in a queue, and the commands since the last one are kept."""
    dim, cols, ndof, _, _ = _log_shape(sim)
    n = ticks(sim.scenario.run.duration, sim.dt)
    waiting = sum(min(d.clock.delay // d.clock.every + 1, n // d.clock.every + 1) for d in sim.devices.values())
    commands = min(sim.delay + sim.frame_every + 1, n)
    # A waiting measurement holds s, e, L (8 dim values) and its frame (about its logged columns).
    size = waiting * (8 * (8 * dim + cols) + cols + 5 * _OBJECT) + commands * (8 * ndof + _OBJECT)
    return Part(size, f"{waiting:,} measurements and {commands:,} commands held during the latency "
                      "(timing.delay_frames, timing.processing_time, device.rate_hz)")


def _image_part(sim, video: bool) -> Part:
    """One frame at a time per device, as each modality says (:meth:`Modality.frame_bytes`)."""
    video = video or sim.scenario.output.video
    size = sum(d.modality.frame_bytes(video and d is sim.reference) for d in sim.devices.values())
    return Part(size, "acquiring and drawing one frame of each device (the devices' image sizes)")


def after_run_bytes(n: int, dim: int, plots: bool) -> int:
    """Bytes the metrics, then the plots, work with over a log of ``n`` ticks (the larger of the two).

    Plots draw at most :data:`~medvs.report.plots.MAX_PLOT_POINTS` rows, so
    their part stops growing there.

    Examples
    --------
    >>> after_run_bytes(1000, 8, plots=False), after_run_bytes(1000, 8, plots=True)
    (320000, 864000)
    """
    from ..report.plots import MAX_PLOT_POINTS

    plot = _PLOT_LINE_PER_TICK * (min(dim, _PLOTTED_COMPONENTS) + 1) * min(n, MAX_PLOT_POINTS) if plots else 0
    return max(_METRICS_PER_TICK * n, plot)


def _ticks_part(sim) -> Part:
    """The log, then the metrics and the plots over it: all scale with the ticks."""
    scn = sim.scenario
    n = ticks(scn.run.duration, sim.dt)
    dim, cols, ndof, n_robots, n_devices = _log_shape(sim)
    plots = scn.output.plots
    total = log_bytes(n, dim, cols, ndof, n_robots, n_devices) + after_run_bytes(n, dim, plots)
    return Part(total,
                f"{n:,} ticks (run.duration {scn.run.duration:g} s × {1 / sim.dt:g} Hz, "
                f"timing.control_rate_hz or device.rate_hz) × {total // max(n, 1):,} B of log, "
                f"metrics{' and plots' if plots else ''}")


def memory_parts(sim, video: bool = False) -> list[Part]:
    """What a run of ``sim`` allocates, part by part, largest first.

    Parameters
    ----------
    sim : Simulation
        Built by :func:`medvs.sim.build.build`, not yet run.
    video : bool
        Whether a video is written besides what ``output.video`` says (``--video``).

    Returns
    -------
    list of Part
        The log and what works on it after the run, the controller's
        histories, the measurements and commands held during the latency, and
        the rendered images.

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> sim = build(load_scenario("scenarios/quickstart.yaml"), "scenarios")
    >>> memory_parts(sim)[0].what.split(" (")[0]
    '301 ticks'
    """
    parts = [_ticks_part(sim), _controller_part(sim), _latency_part(sim), _image_part(sim, video)]
    return sorted(parts, key=lambda part: -part.bytes)


def estimate_memory(sim, video: bool = False) -> int:
    """Bytes a run of ``sim`` is expected to allocate (the sum of :func:`memory_parts`).

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> sim = build(load_scenario("scenarios/quickstart.yaml"), "scenarios")
    >>> estimate_memory(sim) // 1000      # kB: 301 ticks at 30 Hz
    496
    """
    return sum(part.bytes for part in memory_parts(sim, video))


def format_bytes(n: int) -> str:
    """A size in MiB below a GiB, in GiB from there.

    Examples
    --------
    >>> format_bytes(500 * 2**20), format_bytes(2 * 2**30), format_bytes(9.56e9)
    ('500 MiB', '2.0 GiB', '8.9 GiB')
    """
    return f"{n / 2**20:.0f} MiB" if n < 2**30 else f"{n / 2**30:.1f} GiB"


def check_memory(sim, limit_bytes: int, file: str = "<scenario>", video: bool = False) -> int:
    """Refuse a run whose estimated memory exceeds ``limit_bytes``, before it allocates anything large.

    Parameters
    ----------
    sim : Simulation
        Built, not yet run.
    limit_bytes : int
        The budget (``--max-memory``; :data:`DEFAULT_LIMIT` by default).
    file : str
        The scenario file, for the message.
    video : bool
        Whether a video is written besides what ``output.video`` says (``--video``).

    Returns
    -------
    int
        The estimate (bytes), when within the budget.

    Raises
    ------
    ConfigError
        At path ``run``, giving the estimate and the part that dominates it
        with the fields that drive that part (e.g. ``run.duration`` × the
        control rate).

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> sim = build(load_scenario("scenarios/quickstart.yaml", ["device.rate_hz=10000",
    ...                                                          "run.duration=3600"]), "scenarios")
    >>> try:
    ...     check_memory(sim, DEFAULT_LIMIT, "q.yaml")
    ... except ConfigError as exc:
    ...     print(exc.path, "|", exc.expected, "|", exc.found.split(" (")[0])
    run | a run within the memory budget of 2.0 GiB (--max-memory) | an estimated 36.7 GiB, mostly 36,000,001 ticks
    """
    parts = memory_parts(sim, video)
    total = sum(part.bytes for part in parts)
    if total > limit_bytes:
        raise ConfigError(file, "run", f"a run within the memory budget of {format_bytes(limit_bytes)} "
                                       "(--max-memory)",
                          f"an estimated {format_bytes(total)}, mostly {parts[0].what}")
    return total
