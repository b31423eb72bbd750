"""matplotlib, imported on first use and set up once for files (never a window)."""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar

__all__ = ["pyplot", "figure", "plain_log_ticks", "save_figure", "captured_figures", "limit_lines", "view_legend"]

#: while :func:`captured_figures` runs: the dict that collects what :func:`save_figure` writes
_CAPTURE: ContextVar = ContextVar("medvs_captured_figures", default=None)


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend and mathtext parsing off.

    Titles and legends hold user strings (scenario and controller names); with
    parsing off, ``$x^$`` is printed as written instead of crashing the plot.

    Examples
    --------
    >>> plt = pyplot()
    >>> fig = plt.figure(); _ = fig.suptitle("$x^$"); fig.canvas.draw(); plt.close(fig)
    """
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False
    import matplotlib.pyplot as plt

    return plt


def figure(**kw):
    """A ``matplotlib.figure.Figure`` on an Agg canvas, made without pyplot (which costs a start 40 ms).

    Parameters
    ----------
    **kw
        Passed to ``Figure`` (``figsize`` in inches, ...).

    Examples
    --------
    >>> fig = figure(figsize=(4, 3)); _ = fig.suptitle("$x^$"); fig.canvas.draw()
    >>> fig.canvas.get_width_height()
    (400, 300)
    """
    import matplotlib

    matplotlib.rcParams["text.parse_math"] = False  # as pyplot(): user strings print as written
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, dpi=110):
    """Lay ``fig`` out, write it to ``path`` (PNG at ``dpi``), close it and return ``path``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : pathlib.Path
        The PNG to write (its folder must exist).
    dpi : float
        Pixels per inch of the file.

    Returns
    -------
    pathlib.Path
        ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> save_figure(figure(), folder / "a.png").stat().st_size > 0
    True
    >>> plt = pyplot(); fig = plt.figure(); _ = save_figure(fig, folder / "b.png"); plt.fignum_exists(fig.number)
    False
    """
    if fig.get_layout_engine() is not None:  # its own engine (constrained) lays it out as it is drawn
        fig.draw_without_rendering()
        wrap_titles(fig)
    else:
        _tight_layout(fig)
        if wrap_titles(fig):  # where the layout put the axes; taller titles need the layout again
            _tight_layout(fig)
    # zlib's fastest level: the same pixels, about 6 % more bytes, and a tenth less time per figure.
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 1})
    if fig.canvas.manager is not None:  # a pyplot figure: pyplot holds it until closed
        pyplot().close(fig)
    captured = _CAPTURE.get()
    if captured is not None:
        captured[path] = fig
    return path


def _tight_layout(fig):
    """``fig.tight_layout()`` without the placeholder layout engine it leaves on the figure.

    With any layout engine set, ``savefig`` draws the whole figure once more
    before writing it (for the engine), and that pass costs as much as the PNG.
    """
    from matplotlib.layout_engine import TightLayoutEngine

    TightLayoutEngine().execute(fig)


@contextmanager
def captured_figures():
    """Collect the figures that :func:`save_figure` writes meanwhile, for a caller that wants them.

    The plot functions of medvs write files; :meth:`medvs.api.Result.plot` runs them
    inside this block and returns the :class:`~matplotlib.figure.Figure` itself,
    so a notebook shows it and a user may restyle it.

    Yields
    ------
    dict
        Path written → its figure, filled as the block runs.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with captured_figures() as figs:
    ...     path = save_figure(figure(), pathlib.Path(tempfile.mkdtemp()) / "a.png")
    >>> type(figs[path]).__name__
    'Figure'
    """
    figs = {}
    token = _CAPTURE.set(figs)
    try:
        yield figs
    finally:
        _CAPTURE.reset(token)


def wrap_titles(fig, margin_px=4.0):
    """Wrap every figure and axes title of ``fig`` that is wider than the room it has in the figure.

    A title holds the scenario's name and its ``--set`` overrides, of any
    length; a centred title has twice the distance from its centre to the
    nearer edge of the figure.

    Returns
    -------
    bool
        Whether a title was wrapped (the figure's layout is then out of date).

    Examples
    --------
    >>> fig = pyplot().figure(figsize=(4, 3)); ax = fig.add_subplot()
    >>> _ = ax.set_title("word " * 30); wrap_titles(fig), len(ax.get_title().splitlines()) > 1
    (True, True)
    >>> _ = ax.set_title("short"); wrap_titles(fig)
    False
    """
    import textwrap

    renderer = fig.canvas.get_renderer()
    wrapped = False
    titles = [fig._suptitle] + [t for ax in fig.axes for t in (ax.title, ax._left_title, ax._right_title)]
    for t in (t for t in titles if t is not None and t.get_text().strip()):
        bb = t.get_window_extent(renderer)
        centre = 0.5 * (bb.x0 + bb.x1)
        room = 2.0 * min(centre - fig.bbox.x0, fig.bbox.x1 - centre) - 2.0 * margin_px
        if bb.width <= room or room <= 0:
            continue
        lines = t.get_text().split("\n")
        chars = int(max(map(len, lines)) * room / bb.width)
        while chars > 12 and t.get_window_extent(renderer).width > room:  # glyphs differ in width: measure
            t.set_text("\n".join(textwrap.fill(line, chars, break_on_hyphens=False) for line in lines))
            chars = int(0.9 * chars)
            wrapped = True
    return wrapped


_SUPERSCRIPT = str.maketrans("0123456789-−+", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁻⁺")


def _plain(label: str) -> str:
    """A log-axis tick label of matplotlib's mathtext as plain text.

    Examples
    --------
    >>> _plain(r"$\\mathdefault{10^{-5}}$"), _plain(r"$\\mathdefault{2\\times10^{-3}}$"), _plain("")
    ('10⁻⁵', '2×10⁻³', '')
    """
    import re

    text = label.replace("$", "").replace(r"\mathdefault", "").replace(r"\times", "×")
    text = re.sub(r"\^\{([^}]*)\}", lambda m: m.group(1).translate(_SUPERSCRIPT), text)
    return text.replace("{", "").replace("}", "")


def plain_log_ticks(axis) -> None:
    """Tick labels of a log ``axis`` (``ax.yaxis``) in plain text (10⁻⁵), for figures from :func:`pyplot`.

    Matplotlib writes log ticks in mathtext (``$\\mathdefault{10^{-5}}$``),
    which :func:`pyplot` turns off: without this the labels print raw.
    """
    from matplotlib import ticker

    class _Plain(ticker.Formatter):
        def __init__(self, inner):
            self.inner = inner

        def set_axis(self, ax):
            super().set_axis(ax)
            self.inner.set_axis(ax)

        def set_locs(self, locs):
            self.inner.set_locs(locs)

        def __call__(self, x, pos=None):
            return _plain(self.inner(x, pos))

    axis.set_major_formatter(_Plain(axis.get_major_formatter()))
    axis.set_minor_formatter(_Plain(axis.get_minor_formatter()))


def limit_lines(ax, data, limits, unit=""):
    """Fit the y-range of ``ax`` to ``data`` and draw each limit as a horizontal line, labelled.

    A limit near the data (the range widened to it spans at most four times
    the data's) is drawn in the range; one farther is still drawn (outside the
    visible range) and named at the edge of the axes it lies beyond, so that a
    20 N safety limit does not flatten a 2 N trace.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    data : array_like
        The plotted values (NaN ignored); the range follows them.
    limits : list of (float, str)
        Each limit's value (in the axis' unit) and its legend label.
    unit : str
        The axis' unit, for the note of a limit off the range.

    Examples
    --------
    >>> fig = pyplot().figure(); ax = fig.add_subplot()
    >>> _ = ax.plot([0, 1], [1.8, 2.1])
    >>> limit_lines(ax, [1.8, 2.1], [(20.0, "max_force")], "N")
    >>> lo, hi = ax.get_ylim(); bool(hi < 3), [t.get_text() for t in ax.texts]
    (True, ['max_force 20 N ↑'])
    >>> pyplot().close(fig)
    """
    import numpy as np

    d = np.asarray(data, float)
    d = d[np.isfinite(d)]
    lo, hi = (float(d.min()), float(d.max())) if d.size else (0.0, 1.0)
    span = hi - lo if hi > lo else max(abs(hi), 1e-12)
    for value, _ in limits:
        if max(hi, value) - min(lo, value) <= 4 * span:
            lo, hi = min(lo, value), max(hi, value)
    pad = 0.08 * (hi - lo if hi > lo else span)
    ax.set_ylim(lo - pad, hi + pad)
    for value, label in limits:
        ax.axhline(value, color="0.3", ls=":", lw=1.2, label=label)
        if not lo - pad <= value <= hi + pad:
            above = value > hi
            note = " ".join(w for w in (label, f"{value:g}", unit, "↑" if above else "↓") if w)
            ax.text(0.99, 0.97 if above else 0.03, note, transform=ax.transAxes, ha="right",
                    va="top" if above else "bottom", fontsize=8, color="0.3")


def view_legend(ax, pictures, extra=()):
    """A legend beside ``ax`` naming the view colours seen in any of ``pictures`` (RGB), and ``extra``.

    Only what is drawn is named: a desired outline hidden under the measured
    one is not in the legend (:func:`~medvs.figures.views.visible_colours`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The legend goes to its right, outside the picture.
    pictures : list of ndarray (h, w, 3) uint8
    extra : list of (str, colour)
        More entries (a path drawn by matplotlib), colour as matplotlib takes it.

    Examples
    --------
    >>> import numpy as np
    >>> fig = pyplot().figure(); ax = fig.add_subplot()
    >>> img = np.full((8, 8, 3), 90, np.uint8); img[2, 2:5] = (255, 0, 0)   # a red (desired) mark
    >>> [t.get_text() for t in view_legend(ax, [img]).get_texts()]
    ['desired']
    >>> pyplot().close(fig)
    """
    from matplotlib.patches import Patch

    from .views import visible_colours

    seen = {name: bgr for p in pictures for name, bgr in visible_colours(p, bgr=False)}
    handles = [Patch(color=[c / 255 for c in bgr[::-1]], label=name) for name, bgr in seen.items()]
    handles += [Patch(color=colour, label=name) for name, colour in extra]
    if not handles:
        handles = [Patch(color="none", label="no feature drawn")]
    return ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
