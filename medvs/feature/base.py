"""The feature seam: a feature gives ``s``, ``error(s, s_star)`` and ``L``.

As in ViSP's ``vpBasicFeature``: a feature never knows which controller uses
it, and the servo (:class:`FeatureStack`) stacks features without asking what
they are. Interaction matrices relate the feature velocity to the twist of the
*device* expressed in the device frame: ``ṡ = L v`` with ``v = (v, ω)`` (m/s,
rad/s), for a static target.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Optional

import numpy as np
from pydantic import Field

from ..errors import ConfigError, FeatureLost, did_you_mean
from ..scenario.base import StrictModel

__all__ = ["Feature", "FeatureParams", "MarkerParams", "MarkersParams", "FeatureStack", "parabola_peak", "wrap_angle"]


#: The data of an optional feature not measured this frame: not None, which is the data of a
#: feature whose L needs none (a constant desired L).
NOT_MEASURED = object()


class FeatureParams(StrictModel):
    """What every feature entry has: the device whose frames it reads."""

    device: Optional[str] = Field(None, description="the device whose frames the feature reads (a key of "
                                                    "'devices'; may be left out when there is one device)")
    optional: bool = Field(False, description="when it cannot be measured, its rows carry nothing this frame "
                                              "(s = s*, so e = 0, and L = 0) instead of ending the run as "
                                              "target_lost: for a law that switches on which features it has")

    def marker_names(self) -> list:
        """The phantom markers (points, lines, patches or meshes) this entry names: none."""
        return []


class MarkersParams(FeatureParams):
    """A feature entry naming several phantom markers, ``markers`` (each feature declares its own bounds).

    Examples
    --------
    >>> MarkersParams(markers=["P1", "P2"]).marker_names()
    ['P1', 'P2']
    """

    markers: list[str]

    def marker_names(self) -> list:
        """The phantom markers it names: its ``markers``."""
        return list(self.markers)


class MarkerParams(FeatureParams):
    """A feature entry naming one phantom marker, ``marker`` (a point, a patch or a mesh).

    Examples
    --------
    >>> MarkerParams(marker="lesion").marker_names()
    ['lesion']
    """

    marker: str

    def marker_names(self) -> list:
        """The phantom marker it names: its ``marker``."""
        return [self.marker]


def parabola_peak(lo, mid, hi):
    """Offset (−0.5 … 0.5 samples) of the vertex of the parabola through 3 samples around a maximum.

    The sub-pixel peak of a correlation map, along one axis (0 when the samples do not curve down).

    Examples
    --------
    >>> parabola_peak(0.25, 1.0, 0.75), parabola_peak(1.0, 1.0, 1.0)    # towards the higher neighbour
    (0.25, 0.0)
    """
    curv = lo - 2.0 * mid + hi
    return 0.5 * (lo - hi) / curv if curv < 0.0 else 0.0


def wrap_angle(a):
    """Wrap angles to (-π, π]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


class Feature(ABC):
    """Base class of visual features (ViSP's ``vpBasicFeature``).

    Subclasses define ``Params`` (a :class:`FeatureParams` subclass with a
    ``type`` literal), :attr:`frame_type`, :attr:`dim`, :attr:`labels`,
    :attr:`units`, :meth:`measure` and :meth:`interaction`. :meth:`error` is ``s − s*``
    unless the feature holds angles; :meth:`set_desired` does nothing unless
    the feature keeps something of the desired frame.

    Parameters
    ----------
    params : pydantic model
        The feature's entry in the scenario.
    phantom : Phantom
        Used to check marker names when the scenario is built.
    """

    #: indices of components of ``s`` that are angles (wrapped in :meth:`error`)
    angular: tuple = ()
    #: the frame class it reads (a modality's ``frame_type`` must be this class or a subclass)
    frame_type: type = object
    #: whether ``s*`` pins a place (where the features are at ``desired.cMo``); False for a relation
    #: that holds along a path, as a force, a centring or an image quality do
    pins_place: bool = True

    def __init__(self, params, phantom):
        self.params = params
        self.phantom = phantom

    # -- helpers for subclasses -------------------------------------------------
    def _check_names(self, names, available, kind, field="markers"):
        """ConfigError (path relative to the feature entry) for unknown marker names."""
        for i, n in enumerate(names):
            if n not in available:
                path = f"{field}.{i}" if field == "markers" else field
                raise ConfigError(self.phantom.file, path,
                                  f"a {kind} marker of phantom '{self.phantom.name}' "
                                  f"({', '.join(available) or 'none'})", n, did_you_mean(n, available))

    # -- the interface ----------------------------------------------------------
    dim: int = 0
    labels: list = []
    #: SI unit of each component of ``s`` (``""``: none, e.g. normalised image coordinates), as
    #: :attr:`dim` is their number; for a feature of n markers, one marker's units (repeated)
    units: tuple = ()

    def component_units(self) -> list:
        """The unit of each of the :attr:`dim` components of ``s`` (:attr:`units`, repeated per marker).

        Returns
        -------
        list of str
            ``dim`` units (``""`` for none); the plots group the error by them.

        Raises
        ------
        TypeError
            When the feature class declares no :attr:`units`, or a number that does not divide ``dim``.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> from medvs.feature.camera.line import LineFeature
        >>> LineFeature(LineFeature.Params(markers=["L1", "L2"]), load_phantom("planar_4dots")).component_units()
        ['', 'rad', '', 'rad']
        """
        n = len(self.units)
        if not n or self.dim % n:
            raise TypeError(f"{type(self).__name__} declares units {self.units} for its {self.dim} components")
        return list(self.units) * (self.dim // n)

    def markers(self) -> list:
        """Names of the phantom markers it measures (:meth:`FeatureParams.marker_names`; none for a pose)."""
        return self.params.marker_names()

    def overlay(self, frame) -> list:
        """What a picture of ``frame`` shows of this feature, for the device's view (default: nothing).

        Returns
        -------
        list of (Shape, uv)
            Each a :class:`~medvs.figures.views.Shape` and ``uv``, an (n, 2) array of pixel
            coordinates of ``frame`` (a volume's: (n, 3) voxel coordinates), as
            :func:`~medvs.figures.views.draw_shape` draws them. A device that draws its
            features itself (the endoscope) does not ask.
        """
        return []

    def set_desired(self, frame) -> None:
        """Called once with the frame seen at the desired pose, before the run (default: nothing)."""

    @abstractmethod
    def measure(self, frame):
        """Return ``(s, data)``: the feature vector and what :meth:`interaction` needs.

        Raises
        ------
        FeatureLost
            When the feature cannot be measured in this frame.
        """

    @abstractmethod
    def interaction(self, data) -> np.ndarray:
        """Interaction matrix ``L``, shape (dim, 6), from the data of :meth:`measure`.

        ``L`` relates ``ṡ`` to the twist ``(v, ω)`` (m/s, rad/s) of the device
        relative to the phantom, expressed in the device frame.
        """

    def error(self, s, s_star):
        """Task error ``e = s − s*`` (angles wrapped to (-π, π])."""
        e = s - s_star
        if self.angular:
            idx = list(self.angular)
            e[idx] = wrap_angle(e[idx])
        return e


class FeatureStack:
    """Stack of features: ``s``, ``e``, ``L``, labels and units concatenated in scenario order.

    Parameters
    ----------
    features : list of Feature

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.feature.camera.point import PointFeature
    >>> ph = load_phantom("planar_4dots")
    >>> stack = FeatureStack([PointFeature(PointFeature.Params(markers=["P1", "P2"]), ph)])
    >>> stack.dim, stack.units
    (4, ['', '', '', ''])
    """

    def __init__(self, features):
        self.features = list(features)
        self.dims = [f.dim for f in self.features]
        self.dim = int(sum(self.dims))
        self.slices = []
        k = 0
        for d in self.dims:
            self.slices.append(slice(k, k + d))
            k += d
        self.labels = [lab for f in self.features for lab in f.labels]
        self.units = [u for f in self.features for u in f.component_units()]

    def measure(self, frame, s_star=None):
        """``(s, data)`` with ``s`` of shape (dim,) and one data item per feature.

        FeatureLost propagates, unless the feature is ``optional`` and ``s_star`` is
        given: its rows then read ``s*`` and its data is :data:`NOT_MEASURED` (its L rows zero).
        """
        s = np.empty(self.dim)
        data = []
        for f, sl in zip(self.features, self.slices):
            try:
                si, di = f.measure(frame)
            except FeatureLost:
                if s_star is None or not f.params.optional:
                    raise
                si, di = s_star[sl], NOT_MEASURED
            s[sl] = si
            data.append(di)
        return s, data

    def interaction(self, data, out=None) -> np.ndarray:
        """Stacked ``L``, shape (dim, 6); zero rows for an optional feature not measured."""
        L = np.empty((self.dim, 6)) if out is None else out
        for f, sl, d in zip(self.features, self.slices, data):
            L[sl] = 0.0 if d is NOT_MEASURED else f.interaction(d)
        return L

    def error(self, s, s_star):
        """Stacked ``e = s − s*``, shape (dim,): each feature's own :meth:`Feature.error`."""
        if len(self.features) == 1:  # the common case, without the slicing
            return self.features[0].error(s, s_star)
        e = np.empty(self.dim)
        for f, sl in zip(self.features, self.slices):
            e[sl] = f.error(s[sl], s_star[sl])
        return e
