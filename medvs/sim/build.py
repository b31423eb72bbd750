"""From a validated scenario to the objects of one run (the world and its parts)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .. import registry
from ..errors import ConfigError
from ..feature.base import FeatureLost, FeatureStack
from ..modality.mount import Mount
from ..phantom import load_phantom
from .jacobian import JacobianEstimator, estimate_jacobian
from .world import World

__all__ = ["Simulation", "build", "component_rng"]


def component_rng(seed: int, name: str) -> np.random.Generator:
    """The run's generator for one component: same seed and name, same stream.

    Streams are keyed by name, so adding a component does not shift the others.
    """
    key = [ord(c) for c in name]
    return np.random.default_rng([seed, *key])


@dataclass
class Simulation:
    """Everything one run needs, built from a scenario."""

    scenario: object
    phantom: object
    device: object
    world: World
    stack: FeatureStack
    controller: object
    s_star: np.ndarray
    L_star: np.ndarray
    frame_star: object       # what the device saw at the desired pose
    dt: float                # control period Tc (s)
    frame_every: int         # control ticks between two images
    delay: int               # latency of a measurement, in control ticks
    jacobian: Optional[JacobianEstimator] = None   # task Jacobian estimated from data, if any

    @property
    def robot(self):
        return self.world.robot

    @property
    def mount(self):
        return self.world.mount


def _make_device(scn, phantom, rng_name):
    entry = registry.get("modality", scn.device.type)
    return entry.cls(scn.device, phantom, component_rng(scn.seed, rng_name))


def _timing(scn, rate_hz, file):
    """Control period, ticks per image and latency ticks from ``scn.timing``."""
    tm = scn.timing
    control = tm.control_rate_hz or rate_hz
    every = control / rate_hz
    if abs(every - round(every)) > 1e-6 or round(every) < 1:
        raise ConfigError(file, "timing.control_rate_hz",
                          f"an integer multiple of the device rate ({rate_hz:g} Hz)", control)
    every = int(round(every))
    dt = 1.0 / control
    delay = tm.delay_frames * every + int(math.ceil(tm.processing_time / dt - 1e-9))
    return dt, every, delay


def _check_controller(scn, robot, every, file):
    """Consistency of the controller with the robot and the timing (ConfigError otherwise)."""
    for path, params in [("controller", scn.controller)] + [(f"controllers.{k}", v)
                                                            for k, v in scn.controllers.items()]:
        sec = getattr(params, "secondary", None)
        if sec is not None and len(sec.velocity) != robot.ndof:
            raise ConfigError(file, f"{path}.secondary.velocity", f"{robot.ndof} values (the robot's DOF)",
                              sec.velocity)
        if getattr(params, "feedforward", False) and every > 1:
            raise ConfigError(file, f"{path}.feedforward", "false when the control rate exceeds the device "
                              "rate (the velocity estimate needs a new image every tick)", True)


def build(scn, base_dir: Path | str = ".", file: str = "<scenario>") -> Simulation:
    """Build the run objects; raise :class:`ConfigError` for inconsistent scenarios.

    An exception of a component while building (OpenCV or pybullet on a
    degenerate pose, say) is a :class:`ConfigError` too: the scenario cannot
    give a world, and that is said in one line, never as a traceback.

    Parameters
    ----------
    scn : validated scenario model
    base_dir : path
        Folder of the scenario file (phantom and recording paths are relative to it).
    file : str
        The scenario file name, for error messages.
    """
    try:
        return _build(scn, base_dir, file)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - see the docstring
        text = " ".join(str(exc).split())
        raise ConfigError(file, "(building the world)", "a scenario whose devices, features and robot can "
                          "be set up", f"{type(exc).__name__}: {text[:200]}") from None


def _build(scn, base_dir, file):
    phantom = load_phantom(scn.phantom, base_dir, file)
    features = []
    for i, fp in enumerate(scn.features):
        try:
            features.append(registry.get("feature", fp.type).cls(fp, phantom))
        except ConfigError as exc:
            raise ConfigError(file, f"features.{i}.{exc.path}", exc.expected, exc.found) from None
    stack = FeatureStack(features)
    device = _make_device(scn, phantom, "device")
    dt, every, delay = _timing(scn, device.rate_hz, file)
    mount = Mount(scn.mount)
    wTo = np.eye(4)
    cdTo = scn.desired.cMo.T()
    # Teach by showing uses its own device instance, so that image trackers start
    # afresh at the start pose.
    teacher = _make_device(scn, phantom, "teach") if scn.desired.source == "teach" else device
    frame_star = teacher.acquire(cdTo, 0.0, ideal=scn.desired.source == "pose")
    try:
        for f in features:
            if hasattr(f, "set_desired"):
                f.set_desired(frame_star)
        s_star, data_star = stack.measure(frame_star)
    except FeatureLost as exc:
        raise ConfigError(file, "desired.cMo", "a desired pose where every feature is visible",
                          str(exc)) from None
    L_star = stack.interaction(data_star)
    robot = registry.get("robot", scn.robot.type).cls(scn.robot, mount.effector_for(scn.start.cMo.T(), wTo), dt)
    motions = []
    for i, mp in enumerate(scn.motion):
        if getattr(mp, "file", None) is not None:  # recordings are relative to the scenario
            mp = mp.model_copy(update={"file": str(Path(base_dir) / mp.file)})
        try:
            motions.append(registry.get("motion", mp.type).cls(mp, component_rng(scn.seed, f"motion{i}")))
        except ConfigError as exc:
            if exc.path != "motion.file":  # a problem inside the recording: its own file and row
                raise
            raise ConfigError(file, f"motion.{i}.file", exc.expected, exc.found) from None
    controller = registry.get("controller", scn.controller.type).cls(scn.controller)
    _check_controller(scn, robot, every, file)
    sim = Simulation(scn, phantom, device, World(robot, mount, wTo, motions), stack, controller,
                     s_star, L_star, frame_star, dt, every, delay)
    if scn.jacobian.source == "estimated":
        try:
            J = estimate_jacobian(sim, scn.jacobian, component_rng(scn.seed, "jacobian"))
        except ConfigError as exc:
            raise ConfigError(file, exc.path, exc.expected, exc.found) from None
        sim.jacobian = JacobianEstimator(J, scn.jacobian)
    return sim
