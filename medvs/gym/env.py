"""A scenario as a Gymnasium environment: one control tick of the run's loop per step."""
from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from ..api import metrics_inputs
from ..metrics.summary import summarize
from ..sim.build import build
from ..sim.loop import _DEFAULT_LAW, Loop

__all__ = ["ScenarioEnv", "REWARDS", "DEFAULT_LINEAR", "DEFAULT_ANGULAR", "DEFAULT_JOINT", "PICTURES"]

#: Bound of each action component where the robot states no limit: m/s of a translation, rad/s of a
#: rotation, and the robot's own unit (rad/s, m/s) of a joint.
DEFAULT_LINEAR, DEFAULT_ANGULAR, DEFAULT_JOINT = 0.1, 1.0, 1.0

#: Named rewards, each a function of ``(e, info)``.
REWARDS = {
    "neg_norm": lambda e, info: -math.sqrt(e @ e),
    "neg_squared": lambda e, info: -float(e @ e),
}


def _scenario_source(scenario):
    """``(model, base_dir, file, builder)`` of a path, a raw dict, a validated scenario model or an object
    with ``.build()`` (:func:`medvs.load`'s Scenario, which a path or a dict becomes)."""
    if hasattr(scenario, "model_copy") and hasattr(scenario, "seed"):  # a validated scenario model
        return scenario, Path("."), "<scenario>", None
    if not hasattr(scenario, "build"):
        if not isinstance(scenario, (str, Path, dict)):
            raise TypeError(f"a scenario path, dict or object with .build() was expected, found "
                            f"{type(scenario).__name__}")
        from ..api import load

        scenario = load(scenario)
    return (getattr(scenario, "model", None), Path(getattr(scenario, "base_dir", ".")),
            str(getattr(scenario, "file", "<scenario>")), scenario.build)


#: The named images a frame may make, in order, whose first is the device's picture: a 2D or 3D
#: B-mode, an OCT B-scan, a CT/MRI slice in the scanner's display window (uint8, as its views draw it).
PICTURES = ("bmode", "bscan", "display")


def _picture(frame):
    """The device's own uint8 picture of ``frame`` (a camera image, a B-mode, a B-mode volume, a B-scan, a
    windowed slice); None for a frame without one (ideal features, a confocal probe's float intensities)."""
    images = getattr(frame, "image", None)
    if callable(images):  # a frame of named images, made on demand
        for name in PICTURES:
            try:
                return images(name)
            except KeyError:
                continue
        return None
    return images if isinstance(images, np.ndarray) and images.dtype == np.uint8 and images.ndim >= 2 else None


def _command_bounds(robot, twist):
    """``(low, high)`` of each component of ``robot``'s own command: its own limits where it states them,
    the defaults elsewhere; ``twist`` the bound of a free carrier's twist command."""
    p = getattr(robot, "params", None)
    kind = getattr(p, "type", None)
    if kind == "needle":  # (insertion speed m/s, spin rate rad/s); it never pulls back
        return np.array([0.0, -p.max_spin_rate]), np.array([p.max_insertion_speed, p.max_spin_rate])
    if kind == "icaro":  # a Cartesian velocity (m/s)
        high = np.full(3, p.max_velocity or DEFAULT_LINEAR)
    elif kind == "rcm":  # (tilt˙, pan˙, insertion˙, roll˙): rad/s and m/s
        rot, ins = p.max_joint_velocity or DEFAULT_JOINT, p.max_insertion_velocity or DEFAULT_LINEAR
        high = np.array([rot, rot, ins, rot])
    elif kind == "flexible_endoscope":
        high = np.full(robot.ndof, p.max_joint_velocity or DEFAULT_JOINT)
    elif getattr(robot, "max_velocity", None) is not None and np.ndim(robot.max_velocity) == 1:
        high = np.asarray(robot.max_velocity, dtype=float)  # an arm's URDF joint limits
    elif robot.ndof == 6 and robot.joints() is None:
        high = twist  # a free carrier: its command is a twist
    else:
        high = np.full(robot.ndof, DEFAULT_JOINT)
    return -high, high


def _release(sim):
    """Disconnect the pybullet clients ``sim`` holds: its devices' phantom scenes, its arms' own."""
    for device in sim.devices.values():
        device.modality.close_scene()
    for robot in sim.world.robots.values():
        if hasattr(robot, "close"):
            robot.close()


def _reraise(exc):
    raise exc


class _NoLaw:
    """The metrics' ``controller`` of an episode commanded from outside: no law, no facts."""

    @staticmethod
    def info():
        return {}


_NO_LAW = _NoLaw()


class ScenarioEnv(gym.Env):
    """A medvs scenario as a Gymnasium environment: the policy commands the robot the scenario's law commands.

    Parameters
    ----------
    scenario : str, Path, dict or Scenario
        A scenario file, its raw contents, or an object with ``.build()`` (``medvs.load``'s Scenario).
    observation : {"features", "image", "both"}
        ``features``: ``e = s − s*`` (feature units), followed by the commanded robot's joint positions
        (rad or m) for a robot with joints, float64; ``image``: the reference device's uint8 picture
        as its views draw it (a camera image, a B-mode, a B-scan, a windowed CT/MRI slice); ``both``: a
        Dict of the two.
    action : {"twist", "joints"}
        ``twist``: the reference device's twist relative to the target in its own frame
        (m/s, rad/s; 6 values), mapped to the robot's command by ``u = W⁺ v``; ``joints``: the robot's
        own command (its ``ndof`` values), applied as is.
    reward : callable(e, info) or str, optional
        A function of the new error and the step's info, or a name of :data:`REWARDS`; default −‖e‖.
    max_steps : int, optional
        Steps after which the episode is truncated (default: the scenario's duration alone).

    Notes
    -----
    An episode is one run: the physiological motion, latencies and noise of the scenario are
    in it, and :meth:`reset` rebuilds the world from the scenario with ``seed`` (None: the scenario's
    own at the first reset, a seed drawn from :attr:`np_random` later), so that a seed gives the same
    episode and the episodes after it are new ones. ``info`` holds ``status``
    ("running" until the end), ``status_detail``, ``t`` and, at the end, ``metrics``: the
    summary ``medvs run`` writes to metrics.json (without its wall time and version).

    Examples
    --------
    >>> env = ScenarioEnv("scenarios/ibvs_4points.yaml", max_steps=3)
    >>> obs, info = env.reset()
    >>> obs.shape, info["status"]
    ((8,), 'running')
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(6))
    >>> bool(reward == -np.linalg.norm(obs))
    True
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario, observation="features", action="twist", reward=None, max_steps=None):
        if observation not in ("features", "image", "both"):
            raise ValueError(f"observation: 'features', 'image' or 'both' expected, found {observation!r}")
        if action not in ("twist", "joints"):
            raise ValueError(f"action: 'twist' or 'joints' expected, found {action!r}")
        self.model, self.base_dir, self.file, self._builder = _scenario_source(scenario)
        self.observation, self.action = observation, action
        if reward is None or isinstance(reward, str):
            if reward is not None and reward not in REWARDS:
                raise ValueError(f"reward: one of {sorted(REWARDS)} or a callable expected, found {reward!r}")
            reward = REWARDS[reward or "neg_norm"]
        self.reward_fn, self.max_steps = reward, max_steps
        self.sim = self._build(None)
        self._fresh = True  # self.sim as built, not yet run: the first reset() with the same seed keeps it
        self._resets = 0
        self.action_space = self._action_space()
        self.observation_space = self._observation_space()
        self.loop, self.steps, self._law_u, self._law_stop, self._ran = None, 0, None, None, None

    # -- building ---------------------------------------------------------------------------------
    def _build(self, seed):
        model = self.model
        if seed is not None and model is None:
            raise ValueError("reset(seed=...) needs a scenario whose model can be reseeded (a path, a dict, or "
                             "an object with .model)")
        if seed is None and self._builder is not None:
            return self._builder()
        if seed is not None and seed != model.seed:
            model = model.model_copy(update={"seed": int(seed)})
        return build(model, self.base_dir, self.file)

    def _action_space(self):
        robot = self.sim.robot
        lin, ang = robot.velocity_limits()
        twist = np.array([lin or DEFAULT_LINEAR] * 3 + [ang or DEFAULT_ANGULAR] * 3)
        if self.action == "twist":
            return gym.spaces.Box(-twist, twist, dtype=np.float64)
        low, high = _command_bounds(robot, twist)
        return gym.spaces.Box(low, high, dtype=np.float64)

    def _observation_space(self):
        sim = self.sim
        joints = sim.robot.joints()
        n = sim.stack.dim + (0 if joints is None else len(joints.q))
        features = gym.spaces.Box(-np.inf, np.inf, (n,), np.float64)
        if self.observation == "features":
            return features
        picture = _picture(sim.frame_star)
        if picture is None:
            raise ValueError(f"observation={self.observation!r} needs a reference device that makes uint8 pictures "
                             f"(an image-mode camera, ultrasound, OCT, a CT/MRI slice); {sim.reference.name} "
                             f"({sim.device.params.type}) makes none")
        image = gym.spaces.Box(0, 255, picture.shape, np.uint8)
        return image if self.observation == "image" else gym.spaces.Dict({"features": features, "image": image})

    def close(self):
        """Disconnect the pybullet clients of the current world (its devices' scenes, its arms)."""
        _release(self.sim)
        super().close()

    # -- the episode ------------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Start an episode: the world as built from the scenario with ``seed``; None: the scenario's own
        seed at the first reset, then one drawn from :attr:`np_random` (Gymnasium's semantics: the episodes
        go on from the last seed given)."""
        super().reset(seed=seed)
        if seed is None and self._resets and self.model is not None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self._resets += 1
        if not (self._fresh and seed in (None, self.sim.scenario.seed)):
            _release(self.sim)  # now, not whenever the garbage collector breaks the old world's cycles
            self.sim = self._build(seed)
        self._fresh = False
        self.loop, self.steps, self._law_u, self._law_stop, self._ran = Loop(self.sim), 0, None, None, None
        self.loop.reset()
        return self._observe(), self._info()

    def step(self, action):
        """Command the robot with ``action`` for one control tick; the five-tuple of Gymnasium 1.x."""
        loop = self.loop
        if loop is None or loop.done:
            raise RuntimeError("the episode has ended: call reset()")
        law, stop = self._law_u, self._law_stop
        self._law_u, self._law_stop = None, None
        if stop is not None:  # the law itself ended the run at this tick, as in the loop's own _guarded
            self._ran = stop[1]
            loop._guarded(_reraise, stop[0])
        elif law is not None and np.array_equal(action, law[0]):  # the baseline's own command, bit for bit
            self._ran = law[4]
            loop.step(law[1], law[2], law[3])
        else:  # a command from outside: its cond(Ĵ) is logged, not a reason to stop (docs/gym.md)
            loop.step(self.command(action), None, None, check_cond=False)
        self.steps += 1
        if not loop.done and self.max_steps is not None and self.steps >= self.max_steps:
            t = loop.log.t[loop.log.n - 1]  # the last tick commanded
            loop.end("completed", f"reached max_steps = {self.max_steps} at t = {t:.3f} s")
        obs, info = self._observe(), self._info()
        terminated = loop.done and loop.status != "completed"
        truncated = loop.done and loop.status == "completed"
        return obs, float(self.reward_fn(loop.e.copy(), info)), terminated, truncated, info

    def command(self, action) -> np.ndarray:
        """The robot command ``u`` (ndof,) of an action: ``W⁺ v`` for a twist, the action itself for joints."""
        a = np.array(action, dtype=float)  # a copy: the robot never keeps the caller's buffer
        if self.action == "joints":
            return a
        W = self.loop.task.W
        if W.shape[0] == W.shape[1]:  # a 6-DOF carrier: W⁺ = W⁻¹, an LU solve instead of an SVD
            from scipy.linalg import lapack

            u, info = lapack.dgesv(W, a)[2:]
            if info == 0:
                return u
        return _DEFAULT_LAW.apply_inverse(W, a)

    def law_action(self, controller):
        """The action ``controller`` (reset for this episode) gives at this tick, remembered so that
        :meth:`step` applies its command and cond(Ĵ) exactly as the run's loop would. A law that raises
        (:class:`~medvs.errors.StopRun` or any exception) gives zeros, and the next :meth:`step` ends the
        episode with the status and detail the loop would give."""
        task = self.loop.task
        try:
            u = controller.step(task)
        except Exception as exc:  # noqa: BLE001 - StopRun or a failure: the next step ends the run with it
            self._law_u, self._law_stop = None, (exc, controller)
            return np.zeros(self.action_space.shape)
        action = u if self.action == "joints" else task.W @ u
        self._law_u, self._law_stop = (action.copy(), u, controller.cond, controller.may_stop, controller), None
        return action

    # -- what the policy is given -----------------------------------------------------------------
    def _features(self):
        loop = self.loop
        joints = self.sim.robot.joints()
        return loop.e.copy() if joints is None else np.concatenate([loop.e, joints.q])

    def _observe(self):
        if self.observation == "features":
            return self._features()
        current = self.loop.refc.current  # None when the run ended before its first image
        # A copy: the frame's own array is the same object until the next image arrives.
        image = _picture(self.sim.frame_star if current is None else current.frame).copy()
        return image if self.observation == "image" else {"features": self._features(), "image": image}

    def _info(self):
        loop = self.loop
        info = {"status": loop.status if loop.done else "running",
                "status_detail": loop.detail if loop.done else "",
                "t": loop.k * loop.dt}
        if loop.done:
            info["metrics"] = self.metrics()
        return info

    def metrics(self) -> dict:
        """The finished episode's summary, as ``medvs run`` writes it (without wall time and version)."""
        inputs = metrics_inputs(self.sim)
        # the law that ran: ControllerPolicy's (its last tick's), none for a command from outside
        inputs["controller"] = self._ran if self._ran is not None else _NO_LAW
        metrics = summarize(self.loop.log, **inputs)
        metrics["seed"] = self.sim.scenario.seed
        return metrics
