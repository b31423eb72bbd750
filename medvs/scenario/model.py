"""The scenario model, assembled from the registered components' parameter models."""
from __future__ import annotations

import functools
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, PrivateAttr, create_model, model_validator

from .. import registry
from .layout import MAX_DEVICES, MAX_ROBOTS, MountParams, PhantomPlacement
from .base import MAX_RATE_HZ, NonNegFloat, Pose, PositiveFloat, Rate, StrictModel

__all__ = ["scenario_model", "named_types", "COMPONENT_FIELDS", "StartSpec", "DesiredSpec", "SpiralTrajectory", "RunSpec", "TimingSpec", "OutputSpec", "JacobianSpec",
           "MAX_DURATION_S", "MAX_FEATURES", "MAX_MOTIONS", "MAX_CONTROLLERS"]

#: Longest simulated run (s): an hour, longer than any servoing task of a session.
MAX_DURATION_S = 3600.0
#: Longest lists of components: each feature, motion and compared controller costs time every tick.
MAX_FEATURES = 64
MAX_MOTIONS = 16
MAX_CONTROLLERS = 16


class StartSpec(StrictModel):
    """Where the run starts."""

    cMo: Pose = Field(description="initial pose of the phantom in the frame of the reference device; it "
                                  "places the commanded robot")
    device: Optional[str] = Field(None, description="devices form: the reference device of start.cMo and "
                                                    "desired.cMo (default: the device of the first feature)")


class SpiralTrajectory(StrictModel):
    """A reference that moves ``s*`` along an Archimedean spiral at constant speed, on two feature rows.

    ``s*(t) = s* + r(t)`` on ``rows``, with ``r`` from :func:`medvs.geometry.spiral.spiral`: the scan
    path of confocal mosaicking (Rosa et al. 2013). Lengths are in the rows' feature units (m for a
    position). A law that feeds the reference's velocity forward (``tracking``) reads ``ṡ*`` from the
    task state.

    Examples
    --------
    >>> ref = SpiralTrajectory(pitch=1e-3, speed=1e-3, radius=1e-2)
    >>> r, r_dot = ref.at(0.0)
    >>> r.tolist(), (r_dot * 1e3).round(9).tolist()     # leaves s* along +x of the first row at 1 mm/s
    ([0.0, 0.0], [1.0, 0.0])
    """

    type: Literal["spiral"] = Field("spiral", description="spiral: ρ = pitch θ / 2π from s*, at constant speed")
    rows: list[Annotated[int, Field(ge=0, le=10_000)]] = Field(
        default_factory=lambda: [0, 1], min_length=2, max_length=2,
        description="the two feature rows (0-based, in the task's order) the spiral moves: its x and y; "
                    "each at most 10000")
    pitch: float = Field(gt=0.0, le=1.0, description="distance between turns (feature units: m for a position), "
                                                     "at most 1")
    speed: float = Field(gt=0.0, le=10.0, description="speed along the path (feature units/s), at most 10")
    radius: float = Field(gt=0.0, le=1.0, description="outer radius (feature units), at most 1; the reference "
                                                      "stops there")

    @model_validator(mode="after")
    def _two_rows(self):
        if self.rows[0] == self.rows[1]:
            raise ValueError(f"two different rows, not {self.rows}")
        return self

    def at(self, t):
        """``(r, ṙ)``, shape (2,) each: the offset from ``s*`` on the two rows and its velocity at ``t`` (s)."""
        from ..geometry.spiral import spiral

        return spiral(t, self.pitch, self.speed, self.radius)

    def duration(self) -> float:
        """Time (s) the reference takes to reach its outer radius."""
        from ..geometry.spiral import spiral_length

        return spiral_length(self.pitch, self.radius) / self.speed


class DesiredSpec(StrictModel):
    """What the servo must reach."""

    cMo: Pose = Field(description="desired pose of the phantom in the frame of the reference device")
    source: Literal["pose", "teach"] = Field(
        "pose", description="pose: s* computed from the phantom model at cMo (a Euclidean reference: "
                            "exact geometry, so calibration errors show); teach: 'teach by showing', s* "
                            "measured by the device at cMo with its mode, noise and estimated intrinsics")
    trajectory: Optional[SpiralTrajectory] = Field(
        None, description="a reference s*(t) that moves from s* (a spiral on two rows, for a scan); the run's "
                          "e = s − s*(t) is then the tracking error, and the run converges only once the "
                          "reference has stopped")


class RunSpec(StrictModel):
    """Duration and stop criteria."""

    duration: PositiveFloat = Field(10.0, le=MAX_DURATION_S,
                                    description=f"simulated time (s), ≤ {MAX_DURATION_S:g} s (an hour)")
    stop_error: NonNegFloat = Field(1e-4, description="converged when ‖e‖₂ < stop_error (feature units); "
                                                      "0 never stops early")
    divergence_factor: PositiveFloat = Field(
        20.0, description="diverged when ‖e‖₂ > factor · max(‖e(0)‖₂, divergence_floor)")
    divergence_floor: PositiveFloat = Field(
        0.01, description="smallest reference error of the divergence test (feature units), for runs "
                          "that start on target")
    max_cond: PositiveFloat = Field(1e8, description="singular when cond(Ĵ) exceeds this")
    steady_after: Optional[NonNegFloat] = Field(
        None, description="start of the steady window of the tracking metrics (s); default: half the duration")


class TimingSpec(StrictModel):
    """Sensor and loop timing (lecture part 2: the z⁻¹ z⁻² chain of acquisition and processing)."""

    control_rate_hz: Optional[Rate] = Field(
        None, description="rate of the control law and of the zero-order-held robot command (Hz), "
                          f"≤ {MAX_RATE_HZ / 1000:g} kHz; an integer multiple of the device rate; default: "
                          "the device rate")
    delay_frames: int = Field(0, ge=0, le=1000, description="latency d of the measurement, in frames, "
                                                            "≤ 1000")
    processing_time: NonNegFloat = Field(0.0, le=10.0, description="image processing time added to the "
                                                                   "latency (s), rounded up to control "
                                                                   "ticks; ≤ 10 s")


class JacobianSpec(StrictModel):
    """Where the controller's task Jacobian comes from."""

    source: Literal["model", "estimated"] = Field(
        "model", description="model: L̂ W from the features and the robot; estimated: Ĵ = ΔF ΔR⁺ from "
                             "exploratory motions at the start")
    moves: int = Field(6, ge=1, le=100, description="exploratory motions (at least the robot's DOF), ≤ 100")
    amplitude: PositiveFloat = Field(0.01, description="size of each exploratory motion (robot command "
                                                       "units × s: m, rad, or rad per joint)")
    broyden: bool = Field(False, description="update Ĵ online from each new measurement (Broyden)")
    broyden_gain: float = Field(0.1, gt=0, le=1, description="Broyden step β")
    depth: Literal["fixed", "homography"] = Field(
        "fixed", description="fixed: Ĵ as estimated; homography: its translational part rescaled every frame "
                             "by the relative depth a feature estimates (template with warp: homography; Ott et al.)")

    @model_validator(mode="after")
    def _one_update(self):
        if self.depth == "homography" and (self.source != "estimated" or self.broyden):
            raise ValueError("depth: homography rescales an estimated Ĵ (source: estimated) and excludes broyden")
        return self


class OutputSpec(StrictModel):
    """What the results folder holds besides metrics.json and scenario.resolved.yaml."""

    timeseries: bool = Field(True, description="write timeseries.csv")
    plots: bool = Field(True, description="write plots/*.png")
    video: bool = Field(False, description="write video.mp4 (also --video)")
    video_fps: PositiveFloat = Field(15.0, le=120.0, description="frames per second of the video, ≤ 120")


class _Scenario(StrictModel):
    """The scenario's base: it remembers the unit suffixes its file was written with."""

    #: Dotted SI path → the suffix the key was written with (:func:`~medvs.scenario.units.to_si`),
    #: set by :func:`~medvs.scenario.load.validate_scenario`: later checks quote keys as written.
    _units: dict = PrivateAttr(default_factory=dict)


#: Where a scenario names its components: field → (seam, shape), shape "one" (a mapping),
#: "list" (of mappings) or "dict" (name → mapping).
COMPONENT_FIELDS = {"device": ("modality", "one"), "devices": ("modality", "dict"),
                    "robot": ("robot", "one"), "robots": ("robot", "dict"),
                    "features": ("feature", "list"), "motion": ("motion", "list"),
                    "controller": ("controller", "one"), "controllers": ("controller", "dict")}


def named_types(raw) -> tuple:
    """The component types that the scenario mapping ``raw`` names, by seam: the key of :func:`scenario_model`.

    A component written without a string ``type`` counts as ``None``.

    Examples
    --------
    >>> named_types({"device": {"type": "endoscope"}, "features": [{"type": "point"}, {"type": "line"}],
    ...              "controllers": {"fast": {"lambda": 2}}})
    (('modality', ('endoscope',)), ('robot', ()), ('feature', ('line', 'point')), ('motion', ()), ('controller', (None,)))
    """
    found = {seam: set() for seam, _ in COMPONENT_FIELDS.values()}
    for key, (seam, shape) in COMPONENT_FIELDS.items():
        value = raw.get(key)
        items = ([value] if shape == "one" else value if shape == "list" and isinstance(value, list)
                 else value.values() if shape == "dict" and isinstance(value, dict) else [])
        for item in items:
            if item is not None:
                kind = item.get("type") if isinstance(item, dict) else None
                found[seam].add(kind if isinstance(kind, str) else None)
    return tuple((seam, tuple(sorted(names, key=str))) for seam, names in found.items())


class _Unnamed(StrictModel):
    """The member of a seam that a scenario names no component of: it validates nothing, as nothing is there."""

    type: Literal[""]


def _union(seam, names=None):
    """The tagged union of the parameter models of ``names`` in ``seam`` (None: every one).

    Names that are not registered are left to the union's tag error, which
    :func:`~medvs.scenario.validate.raise_first_error` answers with every name;
    when none is registered but some entry was written, every model is in the
    union, so that the error is what the whole schema would give.
    """
    known = registry.names(seam)
    if names is not None and not any(n in known for n in names):
        names = None if names else ()
    if names is None:
        names = known
    models = tuple(registry.get(seam, n).params for n in names if n in known) or (_Unnamed,)
    return Annotated[Union[models], Field(discriminator="type")]


@functools.lru_cache(maxsize=None)
def scenario_model(named=None):
    """The pydantic model of a scenario file, built once for each set of named components.

    Parameters
    ----------
    named : tuple, optional
        The components the scenario names (:func:`named_types`): only their
        modules are imported and their models checked. None: every registered
        component (the whole schema, for ``medvs schema`` and the docs).

    Examples
    --------
    >>> M = scenario_model()
    >>> sorted(M.model_fields)[:4]
    ['controller', 'controllers', 'description', 'desired']
    >>> small = scenario_model(named_types({"features": [{"type": "point"}]}))
    >>> small.model_fields["features"].annotation.__args__[0].__args__[0].__name__
    'PointParams'
    """
    types = dict(named) if named is not None else {}
    Device, Feature, Controller, Robot, Motion = (_union(seam, types.get(seam)) for seam in
                                                  ("modality", "feature", "controller", "robot", "motion"))
    return create_model(
        "Scenario",
        __base__=_Scenario,
        name=(str, Field("scenario", description="name shown in reports")),
        description=(str, ""),
        seed=(int, Field(0, ge=0, le=2**63 - 1, description="seed of the run's random generator, "
                                                            "0 … 2⁶³ − 1")),
        phantom=(Union[str, PhantomPlacement], Field(
            description="a phantom file (relative to the scenario) or a shipped name; devices form: also "
                        "{name, on, pose} for a phantom carried by a robot")),
        device=(Optional[Device], Field(None, description="one-device form: the imaging device")),
        mount=(Optional[MountParams], Field(None, description="one-device form: how the device is mounted "
                                                              "(default eye_in_hand)")),
        robot=(Optional[Robot], Field(None, description="one-device form: the carrier (default ideal)")),
        devices=(dict[str, Device], Field(default_factory=dict, max_length=MAX_DEVICES,
                                          description="devices form: named devices, each on a robot or "
                                                      f"fixed in the world; at most {MAX_DEVICES}")),
        robots=(dict[str, Robot], Field(default_factory=dict, max_length=MAX_ROBOTS,
                                        description=f"devices form: named robots; at most {MAX_ROBOTS}")),
        features=(list[Feature], Field(min_length=1, max_length=MAX_FEATURES,
                                       description=f"visual features, stacked in order; at most "
                                                   f"{MAX_FEATURES}")),
        controller=(Controller, Field(description="the control law")),
        start=(StartSpec, ...),
        desired=(DesiredSpec, ...),
        timing=(TimingSpec, Field(default_factory=TimingSpec)),
        jacobian=(JacobianSpec, Field(default_factory=JacobianSpec)),
        motion=(list[Motion], Field(default_factory=list, max_length=MAX_MOTIONS,
                                    description="physiological motion of the phantom (entries compose); "
                                                f"at most {MAX_MOTIONS}")),
        run=(RunSpec, Field(default_factory=RunSpec)),
        controllers=(dict[str, Controller], Field(
            default_factory=dict, max_length=MAX_CONTROLLERS,
            description=f"named alternative controllers for medvs compare; at most {MAX_CONTROLLERS}")),
        output=(OutputSpec, Field(default_factory=OutputSpec)),
    )
