"""The features whose ``s`` is where thin objects' axes cross a device's plane: a 2D probe's, a slice's."""
from __future__ import annotations

import numpy as np

from ..figures.views import Shape
from ..sections.crossings import crossing_interaction, thin_axes
from .base import Feature

__all__ = ["CrossingPoints"]


class CrossingPoints(Feature):
    """Base of the features whose ``s`` is where thin objects' axes cross an image plane, (x, y) each (m).

    Holds the objects' axes, the labels and the track: :meth:`continues` says
    whether a frame is the run's next one (its search may start from the last
    detections), and :meth:`interaction` is :func:`~medvs.sections.crossings.crossing_interaction` per
    object. Subclasses give ``measure(frame)`` returning ``(s, (s, dirs))``.
    """

    #: what the meshes must be, for the error on a mesh too short for an axis
    thin_kind = "a thin mesh (a rod, a string, a jaw)"
    units = ("m", "m")

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._check_names(params.markers, [m.name for m in phantom.spec.meshes], "mesh")
        self.axes = thin_axes(phantom, params.markers, self.thin_kind)
        self.dim = 2 * len(params.markers)
        self.labels = [f"{n}_{c}" for n in params.markers for c in ("x", "y")]
        self._star = None
        self._track = None          # (time, detections (n, 2) m) of the run's last frame

    def set_desired(self, frame):
        """The desired frame starts no track (a subclass says how its first frame is searched)."""
        self._star = frame

    def continues(self, frame) -> bool:
        """True for the run's next frame; False for the desired one and for frames seen again (video, plots)."""
        return frame is not self._star and (self._track is None or frame.t > self._track[0])

    def overlay(self, frame):
        """The measured crossing points."""
        return [(Shape.POINTS, frame.to_pixels(self.measure(frame)[0].reshape(-1, 2)))]

    def interaction(self, data):
        s, dirs = data
        return np.vstack([crossing_interaction(s[2 * i], s[2 * i + 1], d) for i, d in enumerate(dirs)])
