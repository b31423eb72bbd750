"""From a validated scenario to the objects of one run (the world and its parts)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np

from .. import registry
from ..errors import ConfigError, FeatureLost, StopRun, describe
from ..feature.base import FeatureStack
from ..geometry import thetau_from_rotation
from ..phantom import load_phantom
from ..robot.base import Unreachable
from ..scenario.base import DEPTH_SOURCE, MAX_REACH, MIN_PHANTOM_SIZE
from ..scenario.layout import SHORTHAND_DEVICE, Clock, Layout, Placement, layout
from .acquire import Seen, acquire
from .guard import TissueGuard
from .jacobian import JacobianEstimator, estimate_jacobian
from .world import Mounted, World

__all__ = ["Simulation", "DeviceRun", "build", "component_rng", "stream_name"]


def component_rng(seed: int, name: str) -> np.random.Generator:
    """The run's generator for one component: same seed and name, same stream.

    Streams are keyed by name, so adding a component does not shift the others.
    """
    key = [ord(c) for c in name]
    return np.random.default_rng([seed, *key])


@dataclass
class DeviceRun:
    """One device of a run: its modality, its clock and the features that read it.

    Attributes
    ----------
    name : str
    modality : Modality
    clock : Clock
        Its rate, the control ticks between two acquisitions and its latency.
    stack : FeatureStack
        Its features, in scenario order.
    rows : slice or ndarray of int
        Where its features sit in the whole task vector (a slice when they are contiguous).
    frame_star : Frame
        What it saw at the desired pose.
    seen : Seen
        The instruments of each acquisition of the run (:func:`~medvs.sim.acquire.acquire`).
    """

    name: str
    modality: object
    clock: Clock
    stack: FeatureStack
    rows: object
    frame_star: object = None
    seen: Seen = field(default_factory=Seen)


@dataclass
class Simulation:
    """Everything one run needs, built from a scenario."""

    scenario: object
    layout: Layout
    phantom: object
    devices: dict            # name → DeviceRun, in scenario order
    world: World
    stack: FeatureStack      # every feature, in scenario order
    controller: object
    s_star: np.ndarray
    L_star: np.ndarray
    dt: float                # control period Tc (s)
    jacobian: Optional[JacobianEstimator] = None   # task Jacobian estimated from data, if any
    wTo_start: Optional[np.ndarray] = None         # phantom rest pose in the world at t = 0
    wTc_star: Optional[np.ndarray] = None          # reference device's world pose at the desired pose
    guard: Optional[TissueGuard] = None            # cameras out of the tissue, tips out of forbidden tissue

    @property
    def robot(self):
        """The commanded robot."""
        return self.world.robot

    @property
    def reference(self) -> DeviceRun:
        """The device of start.cMo and desired.cMo, whose path and view the reports show."""
        return self.devices[self.layout.reference]

    @property
    def device(self):
        """The reference device's modality."""
        return self.reference.modality

    @property
    def frame_star(self):
        return self.reference.frame_star

    @property
    def frame_every(self) -> int:
        return self.reference.clock.every

    @property
    def delay(self) -> int:
        return self.reference.clock.delay

    def believed(self, params=None):
        """``(delay ticks, dynamics)`` a controller assumes: its ``model``, else the truth.

        ``params`` are the controller's (default: the scenario's controller);
        the truth is the reference device's latency and the commanded robot's
        velocity-loop dynamics.
        """
        m = (params or self.scenario.controller).model
        dynamics = m.dynamics if m.dynamics is not None else self.true_dynamics
        return self.reference.clock.assumed(m), dynamics

    @property
    def true_dynamics(self):
        """The commanded robot's velocity-loop dynamics (None for a robot without)."""
        return self.world.robots[self.layout.robot].velocity_loop


def stream_name(lay, name, role):
    """Random-stream name of a device (``role`` "device" or "teach") of layout ``lay``: the one-device form
    keeps its own (:func:`component_rng` draws from it)."""
    return role if name == SHORTHAND_DEVICE and len(lay.devices) == 1 else f"{role}.{name}"


_stream = stream_name  # the name callers used before it was public


def _check_controller(scn, robot, devices, stack, file):
    """Consistency of the controller with the robot, the timing and the features (ConfigError otherwise).

    A law that splits the task by feature index is bound to the stack here, so that an index beyond
    the features is refused before the run, not met at its first tick.
    """
    for path, params in _controller_entries(scn):
        every = max(d.clock.every for d in devices.values())
        _raise_first(file, path, params.setup_problems(robot.ndof, every) + params.robot_problems(robot.joints())
                     + params.reference_problems(scn.desired.trajectory))
        try:
            registry.get("controller", params.type).cls(params).bind_features(stack.slices)
        except ValueError as exc:
            raise ConfigError(file, path, f"feature indices within the task's {len(stack.slices)} features "
                              "(0-based, in the order of 'features')", str(exc)) from None


def _features(scn, lay, phantom, modalities, file):
    features = []
    for i, (fp, dev) in enumerate(zip(scn.features, lay.feature_devices)):
        cls = registry.get("feature", fp.type).cls
        kind = modalities[dev].frame_type
        if not issubclass(kind, cls.frame_type):
            where = f"features.{i}.device" if scn.devices else f"features.{i}.type"
            raise ConfigError(file, where, f"a device whose frames a '{fp.type}' feature can read "
                              f"({cls.frame_type.__name__})", f"'{dev}', which gives {kind.__name__}")
        try:
            features.append(cls(fp, phantom))
        except ConfigError as exc:
            raise exc.moved(file, f"features.{i}.{exc.path}") from None
    return features


def _set_desired_frames(scn, lay, world, devices, phantom, file):
    """What each device sees at the desired pose (``frame_star``): the commanded robot moved there, the
    rest as at t = 0, and no instruments (where they would be there is not known before the run)."""
    cdTo = scn.desired.cMo.T()
    wTe_star = world.effector_for(lay.reference, cdTo)
    for name, d in devices.items():
        # The reference device's pose as written, not through the world: no rounding.
        cTo = cdTo if name == lay.reference else world.view_with(name, wTe_star)
        # Teach by showing uses its own device instance, so that image trackers start
        # afresh at the start pose.
        teach = scn.desired.source == "teach"
        device = replace(d, modality=registry.get("modality", d.modality.params.type).cls(
            d.modality.params, phantom, component_rng(scn.seed, _stream(lay, name, "teach")))) if teach else d
        try:
            d.frame_star = acquire(device, 0, cTo, ideal=not teach)
        except StopRun as exc:  # e.g. a probe that does not touch the tissue there: no image to aim at
            raise ConfigError(file, "desired.cMo", "a desired pose at which every device acquires an image",
                              f"{name}: {exc}" if len(devices) > 1 else str(exc)) from None


def _check_reach(scn, lay, world, phantom, file):
    """ConfigError for a device implausibly far from the phantom, at the start or the desired pose.

    The phantom's size is the diagonal of the bounding box of its meshes and
    markers, at least :data:`MIN_PHANTOM_SIZE`; a device may be up to
    :data:`MAX_REACH` sizes from the box's centre. The error names the pose
    that placed it, and ``t_mm`` when its ``t`` read as millimetres is near.
    """
    box = phantom.bounds()
    if box is None:
        return
    size = max(float(np.linalg.norm(box[1] - box[0])), MIN_PHANTOM_SIZE)
    centre, limit = np.append(box.mean(axis=0), 1.0), MAX_REACH * size
    for when, wTe in (("start", world.robot.wTe),
                      ("desired", world.effector_for(lay.reference, scn.desired.cMo.T()))):
        for name in lay.devices:
            distance = float(np.linalg.norm((world.view_with(name, wTe) @ centre)[:3]))
            if distance <= limit:
                continue
            own = name == lay.reference or when == "desired"
            pose = getattr(scn, when).cMo if own else lay.placements[name].pose
            field = f"{when}.cMo.t" if own else f"devices.{name}.pose.t"
            metres = float(np.linalg.norm(pose.t))
            hint = None
            if scn._units.get(field) == "_mm":
                field += "_mm"
            elif metres * 1e-3 <= limit:  # millimetres written as metres
                hint = f"t is in metres ({metres:.3g} m here): did you mean 't_mm'?"
            raise ConfigError(file, field, f"a device within {limit:.3g} m of the phantom ({MAX_REACH:g} × its "
                              f"size, {size * 1e3:.0f} mm: the diagonal of its meshes' and markers' bounding box)",
                              f"{name} {distance:.3g} m from the phantom's centre", hint)


def _pose_yaml(T) -> str:
    """A pose as a scenario writes it, to four decimals of mm and degrees (within a jointed robot's
    tolerance of a reachable pose)."""
    def numbers(values):
        return ", ".join(f"{v:.4f}" if round(v, 4) != 0 else "0" for v in values)

    return "{t_mm: [%s], thetau_deg: [%s]}" % (numbers(T[:3, 3] * 1e3), numbers(np.degrees(thetau_from_rotation(T[:3, :3]))))


def _robots(scn, lay, world_devices, phantom_at, dt, base_dir, file):
    """The robots, each at its start pose; the commanded one placed by ``start.cMo``.

    A robot that cannot start where it is asked (:class:`~medvs.robot.base.Unreachable`) is a
    ConfigError at the pose that asked, with the nearest pose it reaches when there is one; a
    ConfigError of the robot's own is moved to its entry's field.
    """
    def make(name, wTe, field, nearest_as):
        params = lay.robots[name]
        cls = registry.get("robot", params.type).cls
        if wTe is None and not cls.places_itself:
            wTe = np.eye(4)
        try:
            return cls(params.relative_to(base_dir), wTe, dt, component_rng(scn.seed, f"robot.{name}"))
        except Unreachable as exc:
            hint = None if exc.nearest is None else f"the nearest pose it reaches: {nearest_as(exc.nearest)}"
            raise ConfigError(file, field, f"a start pose that robot '{name}' ({params.type}) can reach: "
                              f"{exc.expected}", exc.found, hint) from None
        except ConfigError as exc:
            raise exc.moved(file, f"{entry(name)}.{exc.path}") from None

    def entry(name):
        return f"robots.{name}" if scn.robots else "robot"

    robots = {name: None for name in lay.robots}  # the commanded one is placed once the others are
    for name, params in lay.robots.items():
        if name != lay.robot:
            robots[name] = make(name, None if params.start is None else params.start.T(), f"{entry(name)}.start",
                                _pose_yaml)
    world = World(robots, world_devices, phantom_at, (), lay.robot)
    wTe = world.effector_for(lay.reference, scn.start.cMo.T())
    world.robots[lay.robot] = world.robot = make(
        lay.robot, wTe, "start.cMo", lambda wTe: _pose_yaml(world.view_with(lay.reference, wTe)))
    return world


def _rows(stack, idx):
    """Where features ``idx`` (in scenario order) sit in ``stack``'s task vector: a slice when contiguous."""
    rows = np.concatenate([np.arange(stack.slices[i].start, stack.slices[i].stop) for i in idx] or [[]]).astype(int)
    if len(rows) == 0:
        return slice(0, 0)
    if rows[-1] - rows[0] == len(rows) - 1:  # increasing, so contiguous
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _mounted(p: Placement) -> Mounted:
    T = p.pose.T()
    return Mounted(p.on, T, T @ p.error.T())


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
        raise ConfigError(file, "(building the world)", "a scenario whose devices, features and robots can "
                          "be set up", describe(exc)) from None


def _build(scn, base_dir, file):
    lay = layout(scn, file)
    phantom = load_phantom(lay.phantom, base_dir, file)
    modalities = {name: registry.get("modality", params.type).cls(params, phantom,
                                                                   component_rng(scn.seed, _stream(lay, name, "device")))
                  for name, params in lay.devices.items()}
    dt = lay.clocks[lay.reference].dt
    features = _features(scn, lay, phantom, modalities, file)
    stack = FeatureStack(features)
    if len(modalities) > 1:  # the same marker seen by two devices: each row named with its device
        stack.labels = [f"{dev}_{lab}" for f, dev in zip(features, lay.feature_devices) for lab in f.labels]
    world = _robots(scn, lay, {n: _mounted(p) for n, p in lay.placements.items()}, _mounted(lay.phantom_at), dt,
                    base_dir, file)
    _check_reach(scn, lay, world, phantom, file)
    devices = {}
    for name, m in modalities.items():
        idx = [i for i, d in enumerate(lay.feature_devices) if d == name]
        devices[name] = DeviceRun(name, m, lay.clocks[name], FeatureStack([features[i] for i in idx]),
                                  _rows(stack, idx))
    _set_desired_frames(scn, lay, world, devices, phantom, file)
    s_star, L_star = np.empty(stack.dim), np.empty((stack.dim, 6))
    for d in devices.values():
        try:
            for f in d.stack.features:
                f.set_desired(d.frame_star)
            s, data = d.stack.measure(d.frame_star)
        except FeatureLost as exc:
            raise ConfigError(file, "desired.cMo", "a desired pose where every feature is visible",
                              f"{d.name}: {exc}" if len(devices) > 1 else str(exc)) from None
        s_star[d.rows], L_star[d.rows] = s, d.stack.interaction(data)
    motions = []
    for i, mp in enumerate(scn.motion):
        mp = mp.relative_to(base_dir)
        try:
            motions.append(registry.get("motion", mp.type).cls(mp, component_rng(scn.seed, f"motion{i}")))
        except ConfigError as exc:
            if exc.path != "motion.file":  # a problem inside the recording: its own file and row
                raise
            raise exc.moved(file, f"motion.{i}.file") from None
    world.motions = motions
    path = scn.desired.trajectory
    if path is not None and max(path.rows) >= stack.dim:
        raise ConfigError(file, "desired.trajectory.rows", f"rows of the task's {stack.dim} (0-based)",
                          str(path.rows))
    controller = registry.get("controller", scn.controller.type).cls(scn.controller)
    _check_controller(scn, world.robot, devices, stack, file)
    wTe_star = world.effector_for(lay.reference, scn.desired.cMo.T())
    ref = world.devices[lay.reference]
    wTc_star = wTe_star @ ref.T if ref.on == lay.robot else world.device_pose(lay.reference)
    guard = TissueGuard(phantom, world.robots, [n for n, m in modalities.items() if m.solid])
    sim = Simulation(scn, lay, phantom, devices, world, stack, controller, s_star, L_star, dt,
                     wTo_start=world.wTo, wTc_star=wTc_star, guard=guard if guard.active else None)
    if scn.jacobian.source == "estimated":
        if len(devices) > 1:
            raise ConfigError(file, "jacobian.source", "'model' with several devices (exploratory motions "
                              "are measured by one device)", "estimated")
        try:
            J = estimate_jacobian(sim, scn.jacobian, component_rng(scn.seed, "jacobian"))
        except ConfigError as exc:
            raise exc.moved(file, exc.path) from None
        sim.jacobian = JacobianEstimator(J, scn.jacobian)
    _check_depth(scn, sim.reference.stack, file)
    return sim


def _check_depth(scn, stack, file):
    """ConfigError when a depth adaptation is asked for and no feature of ``stack`` estimates the depth.

    ``stack`` is the reference device's: the loop gives the laws its depth ratio. After the desired
    measurement (and the exploration): a feature that estimates the depth has one now.
    """
    known = any(f.depth_ratio is not None for f in stack.features)
    if scn.jacobian.source == "estimated" and scn.jacobian.depth == "homography" and not known:
        raise ConfigError(file, "jacobian.depth", f"fixed, or {DEPTH_SOURCE}", "homography")
    for path, params in _controller_entries(scn):
        _raise_first(file, path, params.feature_problems(known))


def _controller_entries(scn):
    """``(field path, params)`` of ``controller`` and of each ``controllers`` entry."""
    return [("controller", scn.controller)] + [(f"controllers.{k}", v) for k, v in scn.controllers.items()]


def _raise_first(file, path, problems):
    """ConfigError for the first of a controller entry's ``(field, expected, found)`` problems, if any
    (the first, as for any other field)."""
    if problems:
        field, expected, found = problems[0]
        raise ConfigError(file, f"{path}.{field}", expected, found)
