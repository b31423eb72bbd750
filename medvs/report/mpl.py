"""matplotlib, imported on first use and set up once for files (never a window)."""
from __future__ import annotations

__all__ = ["pyplot"]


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
