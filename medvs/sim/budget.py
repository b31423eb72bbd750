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

#: float64 values in a log row besides the features and markers: t, ‖e‖, cond (3), the twist (6),
#: the poses wTc and cTo (2 × 16).
_LOG_FIXED = 41
#: Bytes per tick the metrics work with after the run (pose errors over the whole log; measured ≈ 275).
_METRICS_PER_TICK = 320
#: Bytes per tick and plotted line that matplotlib holds while it draws a figure (measured ≈ 90);
#: the error figure has the most lines.
_PLOT_LINE_PER_TICK = 96
#: Lines of the error figure: at most 16 feature components, and ‖e‖.
_PLOTTED_COMPONENTS = 16
#: Bytes a rendered pixel costs while a frame is acquired (pybullet's buffers, the RGB image, the
#: marker masks), and once more while a distorted lens builds its remap tables (measured: ≈ 60, ≈ 120).
_RENDER_PER_PIXEL = 60
_LENS_PER_PIXEL = 120
#: Bytes a pixel of an ideal-mode video frame costs (the drawing and its colour conversion).
_DRAWING_PER_PIXEL = 12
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


def log_bytes(n: int, dim: int, n_points: int, ndof: int) -> int:
    """Bytes of the :class:`~medvs.sim.log.Log` of ``n`` ticks.

    A row holds ``s``, ``s*`` and ``e`` (``dim`` each), the robot command
    (``ndof``), the pixels of every point marker (2 each) and the fixed
    columns (time, ‖e‖, cond, twist, two poses), all float64.

    Examples
    --------
    >>> log_bytes(1000, 8, 4, 6)   # 1000 rows of 8 · (41 + 24 + 6 + 8) bytes
    632000
    """
    return n * 8 * (_LOG_FIXED + 3 * dim + ndof + 2 * n_points)


def _controller_rows(sim) -> int:
    """Rows the controller's histories hold, each ``dim`` floats wide.

    A copy of the controller is reset with zero-width rows: it allocates
    nothing, and its histories (``History`` buffers, sized by the law from the
    period, the period range and the latency) say how long they are.
    """
    from ..controller.feedback import History

    ctrl = type(sim.controller)(sim.controller.params)
    ctrl.reset(sim.dt, sim.delay, 0, sim.robot.ndof, getattr(sim.scenario.robot, "dynamics", None))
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
    dim, p, ndof = sim.stack.dim, len(sim.phantom.points), sim.robot.ndof
    n = ticks(sim.scenario.run.duration, sim.dt)
    waiting = min(sim.delay // sim.frame_every + 1, n // sim.frame_every + 1)
    commands = min(sim.delay + sim.frame_every + 1, n)
    # A waiting measurement holds s, e, L (8 dim values) and the pixels and visibility of every point.
    size = waiting * (8 * (8 * dim + 2 * p) + p + 5 * _OBJECT) + commands * (8 * ndof + _OBJECT)
    return Part(size, f"{waiting:,} measurements and {commands:,} commands held during the latency "
                      "(timing.delay_frames, timing.processing_time, device.rate_hz)")


def _image_part(sim, video: bool) -> Part:
    """One frame at a time: rendered for image-mode measurements (and their video), or drawn for a video."""
    params = sim.device.params
    cam = sim.device.camera
    if getattr(params, "mode", "ideal") == "image":
        per_pixel = _RENDER_PER_PIXEL + (_LENS_PER_PIXEL if any(params.distortion) else 0)
    elif video or sim.scenario.output.video:
        per_pixel = _DRAWING_PER_PIXEL
    else:
        return Part(0, "no images")
    return Part(cam.width * cam.height * per_pixel,
                f"rendering images of {cam.width} × {cam.height} px (device.intrinsics.width, height, "
                "device.distortion)")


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
    dim, p, ndof = sim.stack.dim, len(sim.phantom.points), sim.robot.ndof
    plots = scn.output.plots
    total = log_bytes(n, dim, p, ndof) + after_run_bytes(n, dim, plots)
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
    457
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
    run | a run within the memory budget of 2.0 GiB (--max-memory) | an estimated 50.7 GiB, mostly 36,000,001 ticks
    """
    parts = memory_parts(sim, video)
    total = sum(part.bytes for part in parts)
    if total > limit_bytes:
        raise ConfigError(file, "run", f"a run within the memory budget of {format_bytes(limit_bytes)} "
                                       "(--max-memory)",
                          f"an estimated {format_bytes(total)}, mostly {parts[0].what}")
    return total
