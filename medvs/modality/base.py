"""The modality seam: a device that acquires frames of the world.

A modality is one kind of imaging or sensing device (an endoscope camera, later
an ultrasound probe, a force sensor...). The loop only knows this interface:
it asks a device for a :class:`Frame` when the device's own clock says so, and
hands frames to the features bound to that device. What a modality adds to the
log, to the plots, to the video and to a snapshot is its own code, behind the
methods below; the loop and the reports never read a modality's fields.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from enum import Enum, auto
from typing import ClassVar, Optional, Protocol

import numpy as np
from pydantic import Field

from ..scenario.base import MAX_RATE_HZ, Pose, Rate, StrictModel

__all__ = ["DeviceParams", "Frame", "Modality", "Shape", "MAX_DELAY_FRAMES", "MAX_PROCESSING_TIME_S", "MEASURED_BGR",
           "DESIRED_BGR", "TARGET_BGR", "VIEW_MIN_SIDE", "VIEW_FONT", "visible_colours", "magnification", "fit_line",
           "fit_lines", "draw_shape"]

#: Longest latency in frames, and longest processing time (s): they size the loop's queues.
MAX_DELAY_FRAMES = 1000
MAX_PROCESSING_TIME_S = 10.0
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


class DeviceParams(StrictModel):
    """What every device entry has besides its modality's own fields: where it is, its rate and its latency.

    In the one-device form (``device:``, ``mount:``) the placement comes from
    ``mount`` and the latency from ``timing``; leave these fields out there.
    A device's ``Params`` gives its own default rate in :attr:`default_rate_hz`,
    which its ``rate_hz`` field (declared here once) takes, in the schema too.

    Examples
    --------
    >>> class SlowParams(DeviceParams):
    ...     default_rate_hz = 2.0
    >>> schema = SlowParams.model_json_schema()["properties"]["rate_hz"]
    >>> SlowParams().rate_hz, SlowParams(rate_hz=5).rate_hz, schema["default"]
    (2.0, 5.0, 2.0)
    """

    on: Optional[str] = Field(None, description="devices form: the robot that carries the device, or "
                                                "'world' for a fixed device (default: the only robot)")
    pose: Pose = Field(default_factory=Pose, description="devices form: pose of the device in the effector "
                                                         "frame of its robot (eMc), or in the world (wMc)")
    pose_error: Pose = Field(default_factory=Pose, description="devices form: calibration error, the "
                                                               "estimated pose is pose·pose_error")
    delay_frames: Optional[int] = Field(None, ge=0, le=MAX_DELAY_FRAMES,
                                        description="devices form: latency d in frames of this device "
                                                    f"(default timing.delay_frames), ≤ {MAX_DELAY_FRAMES}")
    processing_time: Optional[float] = Field(None, ge=0, le=MAX_PROCESSING_TIME_S,
                                             description="devices form: processing time (s) added to the "
                                                         f"latency (default timing.processing_time), "
                                                         f"≤ {MAX_PROCESSING_TIME_S:g}")
    rate_hz: Rate = Field(description=f"acquisition rate (Hz), ≤ {MAX_RATE_HZ / 1000:g} kHz; the control rate "
                                      "is the fastest device's unless timing.control_rate_hz says otherwise")

    #: this device's default ``rate_hz`` (Hz); None in a base of devices, whose entries must then give one
    default_rate_hz: ClassVar[Optional[float]] = None

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs):
        super().__pydantic_init_subclass__(**kwargs)
        field = cls.model_fields["rate_hz"]
        if cls.default_rate_hz is not None and field.default != cls.default_rate_hz:
            cls.model_fields["rate_hz"] = type(field).merge_field_infos(field, default=cls.default_rate_hz)
            cls.model_rebuild(force=True)   # the validator and the JSON schema take the device's default


class Frame(Protocol):
    """What every acquisition gives, whatever the modality.

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the device frame: the truth the
        metrics and the ``ideal`` options of features need.
    """

    t: float
    cTo: np.ndarray


class Modality(ABC):
    """Base class of devices.

    Subclasses define ``Params`` (a :class:`DeviceParams` subclass with a
    ``type`` literal and a :attr:`~DeviceParams.default_rate_hz`), :attr:`frame_type` and :meth:`acquire`;
    the other methods have neutral defaults.

    Parameters
    ----------
    params : DeviceParams subclass
        The device's entry in the scenario.
    phantom : Phantom
        The observed phantom.
    rng : numpy.random.Generator
        The device's own random stream (noise).
    """

    #: the class of the frames it acquires; a feature reads frames of its own ``frame_type``
    frame_type: type = object
    #: the device-frame axis (0 x, 1 y, 2 z) along which it looks: a camera's optical axis z, a probe's depth y
    look_axis: int = 2
    #: whether it images the robots' instruments: then :meth:`acquire` takes ``instruments=``, the
    #: world's :meth:`~medvs.sim.world.World.instruments` in its frame (a needle in a 3D ultrasound volume)
    sees_instruments: bool = False
    #: whether it is a body that must stay out of the tissue (a camera): its origin inside a closed
    #: tissue mesh ends the run ``collision``. A probe presses into the tissue, a tip tracker or a
    #: scanner's slice is in it by design.
    solid: bool = False
    _scene = None

    def scene(self):
        """The pybullet scene of ``self.phantom``, built on first use (rendering, occlusion and contact rays)."""
        if self._scene is None:
            from ..scene.scene import PhantomScene

            self._scene = PhantomScene(self.phantom)
        return self._scene

    def __init__(self, params, phantom, rng):
        self.params, self.phantom, self.rng = params, phantom, rng

    @property
    def rate_hz(self) -> float:
        """Acquisition rate (Hz): the entry's ``rate_hz``."""
        return self.params.rate_hz

    @abstractmethod
    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> Frame:
        """Acquire a frame with the phantom at pose ``cTo`` in the device frame, at time ``t`` (s).

        ``ideal=True`` asks for the model's view: no noise, true parameters
        (desired features computed from a desired pose use it). A modality that
        :attr:`sees_instruments` also takes ``instruments``: a list of
        :class:`~medvs.robot.base.Instrument` in the device frame, or None when
        the caller does not know them (the desired view, made before the run).
        """

    def log_columns(self, features) -> list[str]:
        """Names of the columns this device adds to each logged tick (default: none).

        ``features`` are the features bound to the device, so that it logs
        what they use.
        """
        return []

    def log_values(self, frame, features, out: np.ndarray) -> None:
        """Fill ``out`` (one value per :meth:`log_columns` entry) from ``frame``; NaN for missing."""

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """Write this device's own plots into ``folder`` and return their paths (default: none).

        ``columns`` is the (k, c) array of the device's logged columns;
        ``log.device_poses[name]`` the phantom poses in its frame; ``suffix``
        ends the file names when there are several devices. ``frame_at(row)`` is the
        device's frame at ``log`` row ``row``, acquired again through the run's one
        acquisition path (:func:`medvs.sim.acquire.acquire`, with the instruments the
        device saw then): a device draws its frames from it and never acquires itself.
        """
        return []

    def view(self, frame, features, frame_star) -> Optional[np.ndarray]:
        """An RGB uint8 picture of ``frame`` with what ``features`` measure drawn on it, or None."""
        return None

    @property
    def pictured(self) -> bool:
        """Whether :meth:`view` draws a picture (the video shows only such a device): one that defines it."""
        return type(self).view is not Modality.view

    def view_scale(self) -> tuple:
        """``(mm_per_px, note)``: the side (mm) of one pixel of :meth:`view` for the framed picture's scale
        bar (None: no single metric scale, as in a perspective image), and a note on the scale written
        where the bar would be ("" for none). Default: ``(None, "")``."""
        return None, ""

    def views(self, frame, features, frame_star) -> dict:
        """The pictures ``medvs snapshot`` writes, name → RGB uint8 (default: ``view`` alone, if any)."""
        view = self.view(frame, features, frame_star)
        return {} if view is None else {"view": view}

    def arrays(self, frame) -> dict:
        """Raw arrays of ``frame`` for ``medvs snapshot`` (name → ndarray; default: none)."""
        return {}

    def frame_bytes(self, video: bool = False) -> int:
        """Memory (bytes) one acquisition holds, and its drawing when ``video``; for the run's budget."""
        return 0
