"""matplotlib, imported on first use and set up once for files (never a window)."""
from __future__ import annotations

__all__ = ["pyplot", "plain_log_ticks", "save_figure"]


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
    >>> fig = pyplot().figure()
    >>> save_figure(fig, pathlib.Path(tempfile.mkdtemp()) / "a.png").stat().st_size > 0
    True
    """
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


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
