"""Shared building blocks of the scenario and phantom models.

Every number in a file is finite: NaN and ±inf are refused by every model
built on :class:`StrictModel`, and so are ``true``/``false`` where a number is
expected. Fields that drive the memory or the time of a run have upper bounds
(:data:`MAX_RATE_HZ`, :data:`MAX_PERIOD_S`, list lengths), written in their
descriptions so that docs/scenario-format.md shows them. Vectors are bounded
too, so that squares and norms of their components stay finite, and poses to
a robot cell.
"""
from __future__ import annotations

import functools
import math
import typing
from typing import Annotated, Optional

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

__all__ = ["DEPTH_SOURCE", "StrictModel", "Vec3", "Translation", "RotationVector", "Angle", "Pose", "PositiveFloat", "NonNegFloat",
           "Rate", "Period", "MAX_RATE_HZ", "MAX_PERIOD_S", "MIN_PERIOD_S", "MAX_MARKERS", "MAX_COORDINATE",
           "MAX_DISTANCE_M", "MAX_ANGLE_RAD", "ANGLE_BOUND", "MAX_REACH", "MIN_PHANTOM_SIZE"]

#: what a depth adaptation (``jacobian.depth: homography``, ``depth_correction``) needs, for its ConfigError
DEPTH_SOURCE = ("a feature that estimates the relative depth (template with warp: homography, on rendered "
                "images: device mode image)")

#: Fastest device or control rate (Hz): servo amplifiers run at 1–10 kHz, and an hour at
#: this rate is 36 million control ticks, which the memory budget of a run then judges.
MAX_RATE_HZ = 10_000.0
#: Longest period of a physiological motion or of a controller's disturbance model (s):
#: breathing, the slowest of them, lasts 2–10 s; a period-long history is kept per tick.
MAX_PERIOD_S = 60.0
#: Shortest such period (s): 10 control ticks at the fastest rate; 2π/T must stay finite.
MIN_PERIOD_S = 1e-3
#: Most markers of one kind on a phantom, and in one feature's marker list: every point marker
#: is projected, checked for occlusion and logged (two pixel coordinates) at every tick.
MAX_MARKERS = 256
#: Largest component of any 3-vector, whatever its unit: far beyond what a scenario needs, and
#: small enough that squares and norms stay finite (an angle of 10³⁰⁸° overflowed them).
MAX_COORDINATE = 1e6
#: Largest component of a pose translation (m): a robot cell; much farther, a phantom images to
#: a single pixel and pose estimation fails.
MAX_DISTANCE_M = 10.0
#: Largest angle (rad), one turn: the magnitude θ = ‖θu‖ of a rotation vector, each of roll, pitch
#: and yaw, a phase. No rotation needs more, and a larger number in radians was meant in degrees
#: (``thetau: [90, 0, 0]`` is 5157°): the error says so (:mod:`medvs.scenario.validate`).
MAX_ANGLE_RAD = 2 * math.pi
#: A device farther from the phantom than this many times the phantom's size is refused
#: (:mod:`medvs.sim.build`): no modality images that far (the shipped scenarios stay within 1.7),
#: and a pose in millimetres written as metres lands there.
MAX_REACH = 10.0
#: The size of a phantom smaller than this (m), for :data:`MAX_REACH`: one marker has no size.
MIN_PHANTOM_SIZE = 0.1
#: How the angle bound reads in descriptions.
ANGLE_BOUND = "within ±2π rad (±360°)"


def _vec3(bound: float):
    """Three floats, each within ``±bound``."""
    return Annotated[list[Annotated[float, Field(ge=-bound, le=bound)]], Field(min_length=3, max_length=3)]


def _within_turn(angle: float) -> float:
    """``angle`` (rad), or a validation error of type ``angle_beyond_turn`` beyond :data:`MAX_ANGLE_RAD`.

    Examples
    --------
    >>> _within_turn(3.0)
    3.0
    >>> _within_turn(90.0)
    Traceback (most recent call last):
    ...
    pydantic_core._pydantic_core.PydanticCustomError: an angle within ±2π rad (±360°)
    """
    if abs(angle) > MAX_ANGLE_RAD:
        raise PydanticCustomError("angle_beyond_turn", "an angle " + ANGLE_BOUND, {"angle": angle})
    return angle


def _rotation_within_turn(thetau: list) -> list:
    """``thetau`` if its angle ‖θu‖ is within a turn (math.hypot: no overflow for huge components)."""
    _within_turn(math.hypot(*thetau))
    return thetau


Vec3 = _vec3(MAX_COORDINATE)
Translation = _vec3(MAX_DISTANCE_M)
#: An angle (rad) within a turn.
Angle = Annotated[float, AfterValidator(_within_turn)]
#: A rotation vector θu (rad) whose angle ‖θu‖ is within a turn.
RotationVector = Annotated[list[float], Field(min_length=3, max_length=3), AfterValidator(_rotation_within_turn)]
#: Three angles (rad), each within a turn: roll, pitch, yaw.
Angles3 = Annotated[list[Angle], Field(min_length=3, max_length=3)]
PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Rate = Annotated[float, Field(gt=0, le=MAX_RATE_HZ)]
Period = Annotated[float, Field(ge=MIN_PERIOD_S, le=MAX_PERIOD_S)]


def _numeric(annotation) -> bool:
    """Whether a field's type takes numbers and not booleans (``bool`` is an ``int`` to Python).

    Examples
    --------
    >>> _numeric(Optional[list[float]]), _numeric(bool), _numeric(Optional[bool]), _numeric(str)
    (True, False, False, False)
    """
    found = set()

    def visit(ann):
        if ann in (int, float, bool):
            found.add(ann)
        for arg in typing.get_args(ann):
            visit(arg)

    visit(annotation)
    return bool(found) and bool not in found


def _holds_bool(value) -> bool:
    """Whether ``value`` is a boolean, or a list that holds one at any depth."""
    if isinstance(value, list):
        return any(_holds_bool(v) for v in value)
    return isinstance(value, bool)


@functools.lru_cache(maxsize=None)
def _numeric_keys(model) -> tuple:
    """The keys (names and aliases) of ``model``'s fields that take numbers, not booleans."""
    return tuple(key for name, field in model.model_fields.items() if _numeric(field.annotation)
                 for key in {name, field.alias} - {None})


class StrictModel(BaseModel):
    """Unknown keys and wrong types are errors, never silently dropped or coerced.

    Numbers must be finite, and neither a boolean nor a string is a number
    (``lambda: true`` and ``fy: "1e3"`` are errors, not λ = 1 and 1000). The
    YAML reader takes ``1e-4`` (no dot) for the number YAML 1.2 says it is
    (:mod:`medvs.scenario.yaml_io`), where PyYAML alone reads a string.

    Examples
    --------
    >>> class M(StrictModel):
    ...     gain: float = 1.0
    ...     on: bool = False
    >>> M(gain=1e-4, on=True).gain
    0.0001
    >>> for bad in (float("nan"), float("inf"), True, "1e3"):
    ...     try:
    ...         M(gain=bad)
    ...     except ValueError as exc:
    ...         print(exc.errors()[0]["msg"])
    Input should be a finite number
    Input should be a finite number
    a number, not true or false
    Input should be a valid number
    """

    model_config = ConfigDict(extra="forbid", strict=True, validate_default=True,
                              populate_by_name=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_as_number(cls, data):
        # Lax mode reads true as 1; a model-level check, since a field validator on
        # every field would also run on the discriminator 'type', which pydantic forbids.
        if not isinstance(data, dict):
            return data
        errors = [InitErrorDetails(type=PydanticCustomError("number_not_bool", "a number, not true or false"),
                                   loc=(key,), input=data[key])
                  for key in _numeric_keys(cls) if key in data and _holds_bool(data[key])]
        if errors:
            # Raised as a ValidationError so that each error carries its field's location.
            raise ValidationError.from_exception_data(cls.__name__, errors)
        return data


class Pose(StrictModel):
    """A rigid pose: translation ``t`` (m) and rotation as ``thetau`` (rad) or ``rpy`` (rad).

    In files write ``t_mm`` / ``thetau_deg`` / ``rpy_deg`` to use mm and degrees.
    ``rpy`` means ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
    """

    t: Translation = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                           description=f"translation (m), each component within ±{MAX_DISTANCE_M:g} m")
    thetau: Optional[RotationVector] = Field(
        None, description=f"rotation vector θu (rad), its angle ‖θu‖ {ANGLE_BOUND}")
    rpy: Optional[Angles3] = Field(
        None, description=f"roll, pitch, yaw (rad), R = Rz Ry Rx, each {ANGLE_BOUND}")

    @model_validator(mode="after")
    def _one_rotation(self):
        if self.thetau is not None and self.rpy is not None:
            raise ValueError("a rotation as thetau or rpy, not both")
        return self

    def T(self) -> np.ndarray:
        """The 4×4 homogeneous transform of this pose."""
        from ..geometry import homogeneous, rotation_from_rpy, rotation_from_thetau

        if self.rpy is not None:
            R = rotation_from_rpy(self.rpy)
        else:
            R = rotation_from_thetau(self.thetau or [0.0, 0.0, 0.0])
        return homogeneous(R, self.t)
