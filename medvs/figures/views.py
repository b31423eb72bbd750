"""What every device view shares: its colours, the overlay shapes and their drawing, enlargement, text fitting.

A view is an RGB picture of what a device sees (``Modality.view``), with the
features' overlays drawn on it: measured in green, desired in red, a goal in
cyan. Devices draw them, the video and the snapshot compose them, and the
plots' legends name the colours that show; all read them here.
"""
from __future__ import annotations

from enum import Enum, auto

import numpy as np

__all__ = ["MEASURED_BGR", "DESIRED_BGR", "TARGET_BGR", "VIEW_MIN_SIDE", "VIEW_FONT", "Shape", "draw_shape",
           "visible_colours", "magnification", "fit_line", "fit_lines", "scale_bar"]

#: Colours (BGR) of every device view: what the features measure, and where they are at the desired pose.
MEASURED_BGR, DESIRED_BGR = (0, 200, 0), (0, 0, 255)
#: Colour (BGR) of a goal a feature steers to but does not itself match to s* (a needle's target): cyan,
#: which no grey level of a B-mode comes near and a red-green colour-blind reader tells from both.
TARGET_BGR = (255, 255, 0)
#: A view (or video frame) whose longer side is under this (px) is enlarged by a whole factor.
VIEW_MIN_SIDE = 480
#: cv2 font and scale of the text written beside a view (never on it, where the image would hide it)
VIEW_FONT = (0, 0.45)  # cv2.FONT_HERSHEY_SIMPLEX, without importing cv2 here


def magnification(shape, min_side: int = VIEW_MIN_SIDE) -> int:
    """The whole factor that enlarges a picture of ``shape`` until its longer side is at least ``min_side`` px.

    Whole, so that each pixel becomes a square of pixels (nearest-neighbour), never blurred or uneven.

    Parameters
    ----------
    shape : tuple of int
        The picture's (rows, columns) in px (more axes, a volume's, count as sides too).
    min_side : int
        Length (px) the longer side reaches; 1 is returned for a picture already that long.

    Examples
    --------
    >>> magnification((100, 120)), magnification((80, 80, 40), 256), magnification((600, 800))
    (4, 4, 1)
    """
    return max(1, -(-int(min_side) // int(max(shape))))


def visible_colours(img, bgr: bool = True) -> list:
    """Which of the views' colours show in ``img``: ``[(name, BGR)]``, measured, desired, then target.

    A colour counts when at least two pixels are within 40 grey levels of it
    on every channel: a desired marker drawn under the measured one at the
    same place is not seen, and a legend must not name it.

    Parameters
    ----------
    img : ndarray, shape (h, w, 3), uint8
    bgr : bool
        Channel order of ``img`` (False: RGB, as :meth:`Modality.view` returns).

    Examples
    --------
    >>> import numpy as np
    >>> img = np.full((4, 4, 3), 128, np.uint8); img[0, :2] = MEASURED_BGR
    >>> visible_colours(img)
    [('measured', (0, 200, 0))]
    """
    out = []
    for name, colour in (("measured", MEASURED_BGR), ("desired", DESIRED_BGR), ("target", TARGET_BGR)):
        c = np.array(colour if bgr else colour[::-1], np.int16)
        if np.count_nonzero(np.all(np.abs(img.astype(np.int16) - c) <= 40, axis=-1)) >= 2:
            out.append((name, colour))
    return out


class Shape(Enum):
    """The kind of a shape a feature's :meth:`~medvs.feature.base.Feature.overlay` asks a view to draw
    (:func:`draw_shape`), with the pixel coordinates ``uv`` it comes with."""

    #: a cross at each point of ``uv`` (the markers a feature measures)
    POINTS = auto()
    #: a closed outline through ``uv``
    POLYGON = auto()
    #: an open line through ``uv``
    POLYLINE = auto()
    #: a rectangle of opposite corners ``uv[0]`` and ``uv[1]``
    BOX = auto()
    #: a goal the feature steers to but does not match to s*: a ring of centre ``uv[0]`` through the rim
    #: point ``uv[1]``, in :data:`TARGET_BGR` whatever the colour asked
    TARGET = auto()


def draw_shape(img, kind: Shape, px, colour, marker=8):
    """Draw one :meth:`~medvs.feature.base.Feature.overlay` shape on ``img`` (BGR uint8, in place).

    Parameters
    ----------
    img : ndarray, shape (h, w, 3), uint8
    kind : Shape
    px : ndarray, shape (n, 2)
        Pixel coordinates (column, row) in ``img``.
    colour : tuple of int
        BGR.
    marker : int
        Side (px) of a point's cross.

    Examples
    --------
    >>> img = np.zeros((40, 40, 3), np.uint8)
    >>> draw_shape(img, Shape.TARGET, np.array([[20, 20], [30, 20]]), MEASURED_BGR)
    >>> tuple(int(c) for c in img[20, 30]), tuple(int(c) for c in img[20, 25])   # on the ring; inside it
    ((255, 255, 0), (0, 0, 0))
    """
    import cv2

    px = np.round(np.asarray(px, float)).astype(np.int32).reshape(-1, 2)
    if kind is Shape.POLYGON or kind is Shape.POLYLINE:
        cv2.polylines(img, [px], kind is Shape.POLYGON, colour, 1, cv2.LINE_AA)
    elif kind is Shape.BOX:
        cv2.rectangle(img, tuple(map(int, px[0])), tuple(map(int, px[1])), colour, 1)
    elif kind is Shape.TARGET:
        r = int(round(float(np.hypot(*(px[1] - px[0])))))
        cv2.circle(img, tuple(map(int, px[0])), max(r, 3), TARGET_BGR, 2)   # not anti-aliased: no grey-blended rim
    elif kind is Shape.POINTS:
        for u, v in px:
            cv2.drawMarker(img, (int(u), int(v)), colour, cv2.MARKER_CROSS, marker, 1)
    else:
        raise TypeError(f"an overlay's kind is a Shape, not {kind!r}")


def fit_line(text: str, width: int, tail: str = "") -> str:
    """``text + tail`` on one line of at most ``width`` px in :data:`VIEW_FONT` (cv2): ``text`` cut short
    and ended with "..." (cv2's fonts are ASCII) when it does not fit, ``tail`` kept whole.

    Examples
    --------
    >>> fit_line("probe: t = 1.25 s", 130, "   |e| = 1.0e-03")
    'probe...   |e| = 1.0e-03'
    >>> fit_line("t = 1.25 s", 400, "   |e| = 1.0e-03")
    't = 1.25 s   |e| = 1.0e-03'
    """
    import cv2

    font, scale = VIEW_FONT
    while cv2.getTextSize(text + tail, font, scale, 1)[0][0] > width and len(text) > 3:
        text = text[:-4] + "..."
    return text + tail


def fit_lines(text: str, width: int, sep: str = " ") -> list:
    """``text`` broken at ``sep`` into lines that each fit ``width`` px in :data:`VIEW_FONT` (cv2).

    A single word wider than ``width`` is cut and ends with "..." (cv2's fonts
    are ASCII) rather than left to run off the picture.

    Examples
    --------
    >>> fit_lines("x-y, z = 3.5 mm | z-y, x = -34.5 mm | x-z, y = 47.0 mm", 200, " | ")
    ['x-y, z = 3.5 mm', 'z-y, x = -34.5 mm', 'x-z, y = 47.0 mm']
    """
    lines = []
    for word in text.split(sep):
        joined = f"{lines[-1]}{sep}{word}" if lines else word
        if lines and fit_line(joined, width) == joined:
            lines[-1] = joined
            continue
        lines.append(fit_line(word, width))
    return lines


def scale_bar(mm_per_px: float, max_px: float) -> tuple:
    """The longest round length (1, 2 or 5 × 10ⁿ mm) whose bar fits in ``max_px`` pixels of ``mm_per_px``.

    Parameters
    ----------
    mm_per_px : float
        Side of one pixel of the picture (mm).
    max_px : float
        Longest bar allowed (px).

    Returns
    -------
    (float, int)
        Its length in mm and in pixels (rounded).

    Examples
    --------
    >>> scale_bar(0.2, 120)            # 20 mm would be 100 px, 50 mm 250 px
    (20.0, 100)
    >>> scale_bar(1 / 3, 120)
    (20.0, 60)
    """
    import math

    top = max_px * mm_per_px
    n = math.floor(math.log10(top))
    mm = max(m * 10.0 ** e for e in (n - 1, n) for m in (1, 2, 5) if m * 10.0 ** e <= top)
    return mm, int(round(mm / mm_per_px))
