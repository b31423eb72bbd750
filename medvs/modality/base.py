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
from typing import ClassVar, Literal, Optional, Protocol

import numpy as np
from pydantic import Field

from ..scenario.base import MAX_RATE_HZ, Pose, Rate, StrictModel

__all__ = ["DeviceParams", "ImagingParams", "Frame", "Modality", "MAX_DELAY_FRAMES", "MAX_PROCESSING_TIME_S"]

#: Longest latency in frames, and longest processing time (s): they size the loop's queues.
MAX_DELAY_FRAMES = 1000
MAX_PROCESSING_TIME_S = 10.0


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

    def label(self) -> str:
        """How ``medvs validate`` names the device: its type (and, for a device with two, its measurement path).

        Examples
        --------
        >>> from medvs.modality.sensor.force import ForceSensorParams
        >>> ForceSensorParams().label()
        'force_sensor'
        """
        return self.type


class ImagingParams(DeviceParams):
    """A device with two measurement paths: ``ideal`` (from the true geometry) or ``image`` (from its pictures).

    Each such device declares ``mode`` again with its own default and description.

    Examples
    --------
    >>> from medvs.modality.camera.endoscope import EndoscopeParams
    >>> EndoscopeParams(mode="image").label()
    'endoscope/image'
    """

    mode: Literal["ideal", "image"]

    def label(self) -> str:
        return f"{self.type}/{self.mode}"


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

    def close_scene(self):
        """Disconnect the pybullet scene if one was built (the next :meth:`scene` builds a new one)."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None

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
