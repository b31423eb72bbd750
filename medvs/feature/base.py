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


class FeatureParams(StrictModel):
    """What every feature entry has: the device whose frames it reads."""

    device: Optional[str] = Field(None, description="the device whose frames the feature reads (a key of "
                                                    "'devices'; may be left out when there is one device)")
    optional: bool = Field(False, description="when it cannot be measured, its rows are marked not measured "
                                              "this frame and carry nothing (s = s*, so e = 0, and L = 0) "
                                              "instead of ending the run as target_lost; the run cannot end "
                                              "converged while they are: for a law that switches on which "
                                              "features it has")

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
    #: whether :meth:`measure` also estimates the relative depth of its target, :attr:`depth_ratio`
    estimates_depth: bool = False
    #: ``Z/Z*`` of the target at the latest :meth:`measure` (depth now over depth in the reference view),
    #: for a feature that estimates it; None otherwise
    depth_ratio = None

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

    def measure(self, frame):
        """``(s, data)`` with ``s`` of shape (dim,) and one data item per feature; FeatureLost propagates.

        For the frames that every feature must see (the desired one, the start of
        an exploration), ``optional`` or not. The loop uses :meth:`measure_available`.
        """
        s, data, _ = self.measure_available(frame)
        return s, data

    def measure_available(self, frame, s_star=None):
        """``(s, data, measured)``: ``s`` of shape (dim,), one data item per feature, and which were measured.

        FeatureLost propagates, unless the feature is ``optional`` and ``s_star`` is
        given: its rows then read ``s*`` (so ``e = 0``), its data is None and its entry
        in ``measured`` is False. Those rows carry no measurement; :meth:`valid`
        says which they are, and :meth:`interaction` gives them zero ``L`` so that
        a law that does not look still does not act on them.

        Returns
        -------
        s : ndarray, shape (dim,)
        data : list
            What each feature's :meth:`Feature.interaction` needs (None where not measured).
        measured : tuple of bool
            One per feature.

        Examples
        --------
        >>> from medvs.phantom import load_phantom
        >>> from medvs.feature.camera.point import PointFeature
        >>> from medvs.modality.camera.endoscope import Endoscope, EndoscopeParams
        >>> from medvs.geometry import T_from_pose
        >>> ph = load_phantom("planar_4dots")
        >>> seen = PointFeature(PointFeature.Params(markers=["P1", "P4"]), ph)
        >>> gone = PointFeature(PointFeature.Params(markers=["P2", "P3"], optional=True), ph)
        >>> stack = FeatureStack([seen, gone])
        >>> cam = Endoscope(EndoscopeParams(), ph, np.random.default_rng(0))
        >>> frame = cam.acquire(T_from_pose([0.12, 0.0, 0.3], [np.pi, 0, 0]), 0.0)   # P2, P3 out of view
        >>> s, data, measured = stack.measure_available(frame, np.full(8, 0.5))
        >>> measured, stack.valid(measured).astype(int).tolist(), s[4:].tolist()
        ((True, False), [1, 1, 1, 1, 0, 0, 0, 0], [0.5, 0.5, 0.5, 0.5])
        >>> bool(stack.interaction(data, measured)[4:].any())    # no L where nothing was measured
        False
        """
        s = np.empty(self.dim)
        data, measured = [], []
        for f, sl in zip(self.features, self.slices):
            try:
                si, di = f.measure(frame)
                ok = True
            except FeatureLost:
                if s_star is None or not f.params.optional:
                    raise
                si, di, ok = s_star[sl], None, False
            s[sl] = si
            data.append(di)
            measured.append(ok)
        return s, data, tuple(measured)

    def valid(self, measured):
        """Row mask of the measured features, bool of shape (dim,); None when every feature was measured.

        ``measured`` is the third item of :meth:`measure_available`. None is the common case,
        kept cheap: a law or the loop tests ``valid is None`` before looking at rows.
        """
        if all(measured):
            return None
        return np.repeat(np.asarray(measured, bool), self.dims)

    def interaction(self, data, measured=None, out=None) -> np.ndarray:
        """Stacked ``L``, shape (dim, 6); zero rows for a feature not measured.

        ``measured`` is the third item of :meth:`measure_available` (None: every feature was).

        ``data`` items may be None for a feature that was measured (one that keeps
        its desired ``L``): only ``measured`` says which were not.
        """
        L = np.empty((self.dim, 6)) if out is None else out
        for i, (f, sl, d) in enumerate(zip(self.features, self.slices, data)):
            L[sl] = f.interaction(d) if measured is None or measured[i] else 0.0
        return L

    def error(self, s, s_star):
        """Stacked ``e = s − s*``, shape (dim,): each feature's own :meth:`Feature.error`."""
        if len(self.features) == 1:  # the common case, without the slicing
            return self.features[0].error(s, s_star)
        e = np.empty(self.dim)
        for f, sl in zip(self.features, self.slices):
            e[sl] = f.error(s[sl], s_star[sl])
        return e
