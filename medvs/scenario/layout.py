"""Who carries what: the named robots and devices of a scenario, and the phantom's place.

A scenario is written in one of two forms:

- the one-device form (``device:``, ``robot:``, ``mount:``), the shorthand
  of every early scenario: one device, one robot, eye-in-hand or eye-to-hand;
- the devices form (``robots:``, ``devices:``), where each device is on a
  named robot or fixed in the world, the phantom is fixed or carried, each
  feature names its device and the controller names its robot.

:func:`layout` reads either into one :class:`Layout`, so that nothing after
the scenario layer asks which form was written.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from ..errors import ConfigError, did_you_mean
from .base import Pose, StrictModel

__all__ = ["DEFAULT_ROBOT", "MountParams", "PhantomPlacement", "Placement", "Clock", "Layout", "layout", "WORLD",
           "SHORTHAND_ROBOT", "SHORTHAND_DEVICE", "MAX_ROBOTS", "MAX_DEVICES"]

#: The name of the world frame where ``on:`` expects a robot.
WORLD = "world"
#: The robot of an entry that names no ``type`` (and of a scenario that names no robot).
DEFAULT_ROBOT = "ideal"
#: Names the one-device form gives its robot and device.
SHORTHAND_ROBOT = "robot"
SHORTHAND_DEVICE = "device"
#: Most robots and devices in one scenario (each costs time every tick).
MAX_ROBOTS = 8
MAX_DEVICES = 8
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,39}")


class MountParams(StrictModel):
    """One-device form: how the device is mounted, and the user's (possibly wrong) knowledge of it."""

    type: Literal["eye_in_hand", "eye_to_hand"] = Field(
        "eye_in_hand", description="eye_in_hand: the robot carries the device; eye_to_hand: the device "
                                   "is fixed and the robot carries the phantom")
    eMc: Pose = Field(default_factory=Pose,
                      description="eye_in_hand: pose of the device in the effector frame (hand-eye)")
    wMc: Pose = Field(default_factory=Pose,
                      description="eye_to_hand: pose of the fixed device in the world frame")
    eMo: Pose = Field(default_factory=Pose,
                      description="eye_to_hand: pose of the carried phantom in the effector frame")
    error: Pose = Field(default_factory=Pose,
                        description="calibration error: the estimate is eMc·error (eye_in_hand) "
                                    "or wMc·error (eye_to_hand); e.g. thetau_deg: [25, 0, 25]")


class PhantomPlacement(StrictModel):
    """Devices form: the phantom and where it is."""

    name: str = Field(description="a phantom file (relative to the scenario) or a shipped name")
    on: str = Field(WORLD, description="'world' (fixed) or the robot that carries it")
    pose: Pose = Field(default_factory=Pose, description="pose of the phantom in the world (wMo), or in the "
                                                         "effector frame of its robot (eMo)")


@dataclass(frozen=True)
class Placement:
    """Where a device or the phantom is: on a robot (``on`` its name) or in the world.

    Attributes
    ----------
    on : str
        A robot name, or :data:`WORLD`.
    pose : Pose
        Its pose in that robot's effector frame, or in the world frame.
    error : Pose
        Calibration error: the pose the controller believes is ``pose · error``.
    """

    on: str
    pose: Pose
    error: Pose


def latency_ticks(delay_frames: int, processing_time: float, every: int, dt: float) -> int:
    """Control ticks between an acquisition and its delivery: ``delay_frames · every + ⌈processing_time / dt⌉``.

    Parameters
    ----------
    delay_frames : int
        Whole frames of the device that the measurement waits.
    processing_time : float
        Processing time (s), rounded up to whole control ticks.
    every : int
        Control ticks between two acquisitions of the device.
    dt : float
        Control period (s).

    Examples
    --------
    >>> latency_ticks(2, 0.015, 3, 0.01)   # 2 frames of 3 ticks, then 15 ms: 2 more ticks
    8
    """
    return delay_frames * every + int(math.ceil(processing_time / dt - 1e-9))


@dataclass(frozen=True)
class Clock:
    """One device's clock in the control loop, every source of its latency resolved.

    Attributes
    ----------
    rate_hz : float
        Acquisition rate (Hz).
    dt : float
        Control period (s).
    every : int
        Control ticks between two acquisitions (it acquires at ticks k with k mod every = 0).
    delay_frames : int
        Latency in frames: ``devices.X.delay_frames``, else ``timing.delay_frames``.
    processing_time : float
        Processing time (s): ``devices.X.processing_time``, else ``timing.processing_time``.
    delay : int
        Latency in control ticks (:func:`latency_ticks`).

    Examples
    --------
    >>> from types import SimpleNamespace as model   # a controller's ``model``: what it believes
    >>> c = Clock.at(10.0, 2, 0.0, 30.0, "s.yaml", "devices.slow.rate_hz")
    >>> c.every, c.delay, round(c.time(6), 12), c.assumed(model(delay_frames=0, processing_time=None))
    (3, 6, 0.2, 0)
    """

    rate_hz: float
    dt: float
    every: int
    delay_frames: int
    processing_time: float
    delay: int

    @classmethod
    def at(cls, rate_hz, delay_frames, processing_time, control_hz, file, field) -> "Clock":
        """The clock of a device at ``rate_hz`` in a loop at ``control_hz``; ConfigError (at ``field``
        of ``file``) unless ``control_hz`` is a whole multiple of ``rate_hz``."""
        every = control_hz / rate_hz
        if abs(every - round(every)) > 1e-6 or round(every) < 1:
            raise ConfigError(file, field, f"an integer multiple of every device rate ({rate_hz:g} Hz here)",
                              control_hz)
        every, dt = int(round(every)), 1.0 / control_hz
        return cls(rate_hz, dt, every, delay_frames, processing_time,
                   latency_ticks(delay_frames, processing_time, every, dt))

    def time(self, k: int) -> float:
        """Time (s) of control tick ``k``."""
        return k * self.dt

    def assumed(self, model) -> int:
        """The latency (control ticks) a controller with ``model`` (its ``ControllerModel``) believes:
        its ``delay_frames`` and ``processing_time`` where given, this clock's elsewhere."""
        if model.delay_frames is None and model.processing_time is None:
            return self.delay
        frames = self.delay_frames if model.delay_frames is None else model.delay_frames
        processing = self.processing_time if model.processing_time is None else model.processing_time
        return latency_ticks(frames, processing, self.every, self.dt)


@dataclass(frozen=True)
class Layout:
    """The named parts of a scenario, whichever form it was written in.

    Attributes
    ----------
    robots : dict
        Robot name → its parameters (a registered robot's ``Params``), in order.
    devices : dict
        Device name → its parameters (a registered modality's ``Params``), in order.
    placements : dict
        Device name → :class:`Placement`.
    phantom : str
        The phantom reference (file or shipped name).
    phantom_at : Placement
        Where the phantom is.
    feature_devices : tuple of str
        The device each feature reads, in feature order.
    robot : str
        The robot the controller commands.
    reference : str
        The device in whose frame ``start.cMo`` and ``desired.cMo`` are given.
    clocks : dict
        Device name → its :class:`Clock` (the control rate is ``timing.control_rate_hz``, else the
        fastest device's rate).
    """

    robots: dict
    devices: dict
    placements: dict
    phantom: str
    phantom_at: Placement
    feature_devices: tuple
    robot: str
    reference: str
    clocks: dict


def _shorthand(scn, file):
    m = scn.mount
    if m is None:
        m = MountParams()
    for name in ("on", "delay_frames", "processing_time"):
        if getattr(scn.device, name) is not None:
            raise ConfigError(file, f"device.{name}", "no placement or latency in the one-device form "
                              "(use mount: and timing:, or write the devices form)", getattr(scn.device, name))
    if scn.start.device is not None:
        raise ConfigError(file, "start.device", "no device name in the one-device form", scn.start.device)
    ident = Pose()
    if m.type == "eye_in_hand":
        dev = Placement(SHORTHAND_ROBOT, m.eMc, m.error)
        ph = Placement(WORLD, ident, ident)
    else:
        dev = Placement(WORLD, m.wMc, m.error)
        ph = Placement(SHORTHAND_ROBOT, m.eMo, ident)
    robot = scn.robot if scn.robot is not None else _default_robot()
    return Layout({SHORTHAND_ROBOT: robot}, {SHORTHAND_DEVICE: scn.device}, {SHORTHAND_DEVICE: dev},
                  scn.phantom, ph, (SHORTHAND_DEVICE,) * len(scn.features), SHORTHAND_ROBOT, SHORTHAND_DEVICE,
                  _clocks(scn, {SHORTHAND_DEVICE: scn.device}, file))


def _clocks(scn, devices, file):
    """Device name → :class:`Clock`: each device's latency is its own entry's, else ``timing``'s."""
    tm = scn.timing
    control_hz = tm.control_rate_hz or max(d.rate_hz for d in devices.values())
    clocks = {}
    for name, d in devices.items():
        field = "timing.control_rate_hz" if tm.control_rate_hz else f"devices.{name}.rate_hz"
        clocks[name] = Clock.at(d.rate_hz, tm.delay_frames if d.delay_frames is None else d.delay_frames,
                                tm.processing_time if d.processing_time is None else d.processing_time,
                                control_hz, file, field)
    return clocks


def _default_robot():
    from .. import registry

    return registry.get("robot", DEFAULT_ROBOT).params()


def _check_name(file, path, name):
    if name == WORLD or not _NAME.fullmatch(name):
        raise ConfigError(file, path, "a name of letters, digits, '-' and '_' starting with a letter "
                          f"(at most 40), not '{WORLD}'", name)


def _one_of(file, path, name, names, what):
    if name not in names:
        raise ConfigError(file, path, f"one of the scenario's {what} ({', '.join(names)})", name,
                          did_you_mean(name, names))


def _devices_form(scn, file):
    for key in ("device", "robot", "mount"):
        if getattr(scn, key) is not None:
            raise ConfigError(file, key, "no one-device field beside 'devices' (give each device its 'on' "
                              "and 'pose', and the robots under 'robots')", "both forms")
    robots = dict(scn.robots) or {SHORTHAND_ROBOT: _default_robot()}
    for name in robots:
        _check_name(file, f"robots.{name}", name)
    carriers = [*robots, WORLD]
    placements = {}
    for name, d in scn.devices.items():
        _check_name(file, f"devices.{name}", name)
        on = d.on
        if on is None:
            if len(robots) != 1:
                raise ConfigError(file, f"devices.{name}.on", f"the robot that carries it or '{WORLD}' "
                                  "(there is more than one robot)", None)
            on = next(iter(robots))
        _one_of(file, f"devices.{name}.on", on, carriers, "robots or 'world'")
        placements[name] = Placement(on, d.pose, d.pose_error)
    ph = scn.phantom
    if isinstance(ph, str):
        ref, at = ph, Placement(WORLD, Pose(), Pose())
    else:
        _one_of(file, "phantom.on", ph.on, carriers, "robots or 'world'")
        ref, at = ph.name, Placement(ph.on, ph.pose, Pose())
    names = list(scn.devices)
    feature_devices = []
    for i, f in enumerate(scn.features):
        dev = f.device
        if dev is None:
            if len(names) != 1:
                raise ConfigError(file, f"features.{i}.device", "the device whose frames it reads (there is "
                                  "more than one device)", None)
            dev = names[0]
        _one_of(file, f"features.{i}.device", dev, names, "devices")
        feature_devices.append(dev)
    robot = scn.controller.robot
    if robot is None:
        if len(robots) != 1:
            raise ConfigError(file, "controller.robot", "the robot it commands (there is more than one robot)",
                              None)
        robot = next(iter(robots))
    _one_of(file, "controller.robot", robot, list(robots), "robots")
    reference = scn.start.device or feature_devices[0]
    _one_of(file, "start.device", reference, names, "devices")
    return Layout(robots, dict(scn.devices), placements, ref, at, tuple(feature_devices), robot, reference,
                  _clocks(scn, scn.devices, file))


def layout(scn, file: str = "<scenario>") -> Layout:
    """The :class:`Layout` of a validated scenario; ConfigError for inconsistent names.

    Raises
    ------
    ConfigError
        Both forms mixed, a device on an unknown robot, a feature of an
        unknown device, an ambiguous default (several robots or devices), or
        a commanded robot that moves neither the reference device nor the
        phantom (the task would not depend on it).

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> lay = layout(load_scenario("scenarios/quickstart.yaml"))
    >>> lay.robot, lay.reference, lay.placements["device"].on
    ('robot', 'device', 'robot')
    """
    if scn.devices and scn.device is not None:
        raise ConfigError(file, "devices", "either 'device' (one-device form) or 'devices', not both", "both")
    if not scn.devices and scn.device is None:
        raise ConfigError(file, "device", "a device (one-device form) or 'devices' (named devices)", None)
    if scn.device is not None and scn.robots:
        raise ConfigError(file, "robots", "either 'robot' (one-device form) or 'robots' with 'devices'", "robots")
    lay = _shorthand(scn, file) if scn.device is not None else _devices_form(scn, file)
    ref_on, ph_on = lay.placements[lay.reference].on, lay.phantom_at.on
    if (ref_on == lay.robot) == (ph_on == lay.robot):
        # Say where each one is: the fix is often in their placement, not in the robot's name.
        if scn.devices:
            chosen = ("start.device" if scn.start.device
                      else "the first device of the features, as start.device is unset")
            where = f"devices.{lay.reference}.on is {ref_on}, phantom.on is {ph_on}; the reference is {chosen}"
        else:
            where = f"the mount puts the device on {ref_on}, the phantom on {ph_on}"
        raise ConfigError(file, "controller.robot", "a robot that carries either the reference device "
                          f"('{lay.reference}') or the phantom, not both or neither",
                          f"{lay.robot}, which carries {'both' if ref_on == lay.robot else 'neither'} "
                          f"({where})")
    return lay
