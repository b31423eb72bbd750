"""The world: named robots, devices placed on them or in the world, and the moving phantom."""
from __future__ import annotations

import numpy as np

from ..geometry import inverse, twist_transform
from ..motion.base import compose
from ..scenario.layout import WORLD

__all__ = ["World", "Mounted"]


class Mounted:
    """Where one thing (a device or the phantom) is: on a robot or fixed, true and believed.

    Parameters
    ----------
    on : str
        A robot name, or ``"world"``.
    T : ndarray, shape (4, 4)
        True pose in that robot's effector frame (``eTc``), or in the world (``wTc``).
    T_hat : ndarray, shape (4, 4)
        The pose the controller believes (``T · error``).
    """

    __slots__ = ("on", "T", "T_hat")

    def __init__(self, on, T, T_hat=None):
        self.on, self.T = on, T
        self.T_hat = T if T_hat is None else T_hat


class World:
    """Poses of everything at time t.

    Parameters
    ----------
    robots : dict
        Robot name → robot component (owns its effector pose ``wTe``).
    devices : dict
        Device name → :class:`Mounted`.
    phantom : Mounted
        Where the phantom rests (``T`` is ``wTo`` or ``eTo``).
    motions : list of Motion
        Physiological motion: ``wTo(t) = D(t) wTo``, applied to the rest pose
        (also to a phantom carried by a robot).
    commanded : str
        The robot the controller commands.
    """

    def __init__(self, robots, devices, phantom, motions=(), commanded=None):
        self.robots, self.devices, self.phantom = dict(robots), dict(devices), phantom
        self.motions = motions
        self.commanded = commanded or next(iter(self.robots))
        self.robot = self.robots[self.commanded]
        # W of a device on the commanded robot is constant: cVe from the believed hand-eye pose.
        self._cVe_hat = {name: twist_transform(inverse(m.T_hat)) for name, m in self.devices.items()
                         if m.on == self.commanded}

    @property
    def motions(self) -> list:
        """The physiological motions of the phantom (entries compose)."""
        return self._motions

    @motions.setter
    def motions(self, motions):
        self._motions = list(motions)
        ph = self.phantom
        self._still_at_origin = ph.on == WORLD and not self._motions and np.array_equal(ph.T, np.eye(4))

    @property
    def still_at_origin(self) -> bool:
        """Whether the phantom stays at the world origin (fixed there, no motion): then ``cTo = cTw``."""
        return self._still_at_origin

    @property
    def wTo(self) -> np.ndarray:
        """Rest pose of the phantom in the world now (without physiological motion)."""
        ph = self.phantom
        return ph.T if ph.on == WORLD else self.robots[ph.on].wTe @ ph.T

    def phantom_pose(self, t: float) -> np.ndarray:
        """True ``wTo`` at time ``t``."""
        wTo = self.wTo
        return compose(self.motions, t) @ wTo if self.motions else wTo

    def device_pose(self, name: str) -> np.ndarray:
        """True ``wTc`` of device ``name``."""
        m = self.devices[name]
        return m.T if m.on == WORLD else self.robots[m.on].wTe @ m.T

    def poses(self, name: str, t: float, wTo=None):
        """``(wTc, cTo)``: device ``name`` in the world and the phantom in its frame, at ``t``.

        ``wTo``: the phantom pose at ``t`` when already known (several devices share it).
        """
        wTc = self.device_pose(name)
        if self._still_at_origin:  # a phantom fixed at the world origin: cTo = cTw, no product
            return wTc, inverse(wTc)
        return wTc, inverse(wTc) @ (self.phantom_pose(t) if wTo is None else wTo)

    def instruments(self, name: str) -> list:
        """The robots' instruments (:class:`~medvs.robot.base.Instrument`) now, in device ``name``'s frame.

        World state at this tick, as the poses: what a device that sees instruments images.

        Examples
        --------
        >>> from medvs.robot.needle import Needle, NeedleParams
        >>> needle = Needle(NeedleParams(start_depth=0.01), np.diag([1.0, -1.0, -1.0, 1.0]), 0.01)  # pointing down
        >>> cam = np.eye(4); cam[2, 3] = 0.1                      # a device 10 cm above the entry point
        >>> w = World({"needle": needle}, {"us": Mounted("world", cam)}, Mounted("world", np.eye(4)))
        >>> (w.instruments("us")[0].points * 1e3).round(9).tolist()  # the guided 10 mm, in the device frame
        [[0.0, 0.0, -90.0], [0.0, 0.0, -100.0]]
        """
        cTw = inverse(self.device_pose(name))
        return [s.moved(cTw) for s in (r.shape() for r in self.robots.values()) if s is not None]

    def W_hat(self, name: str) -> np.ndarray:
        """Estimated twist of device ``name`` relative to the phantom (device frame) per unit command
        of the commanded robot, ``Ŵ eJe``, shape (6, ndof).

        Device on the commanded robot: ``cVe``. Phantom on it: ``−cVe`` (the
        target moves, not the device: lecture part 2), with the believed pose of
        the device.
        """
        robot = self.robot
        cVe = self._cVe_hat.get(name)
        if cVe is None:
            m = self.devices[name]
            wTc_hat = m.T_hat if m.on == WORLD else self.robots[m.on].wTe @ m.T_hat
            cVe = -twist_transform(inverse(wTc_hat) @ robot.wTe)
        return cVe @ robot.jacobian()

    def view_with(self, name: str, wTe: np.ndarray) -> np.ndarray:
        """``cTo`` of device ``name`` if the commanded robot's effector were at ``wTe`` (others as now, t = 0)."""
        def carrier(on, T):
            if on == WORLD:
                return T
            return (wTe if on == self.commanded else self.robots[on].wTe) @ T

        m, ph = self.devices[name], self.phantom
        return inverse(carrier(m.on, m.T)) @ carrier(ph.on, ph.T)

    def effector_for(self, name: str, cTo: np.ndarray) -> np.ndarray:
        """Pose ``wTe`` of the commanded robot that puts the phantom at ``cTo`` in device ``name``'s frame.

        Either the device or the phantom is on the commanded robot; the other
        is where it is now.
        """
        m = self.devices[name]
        if m.on == self.commanded:
            return self.wTo @ inverse(cTo) @ inverse(m.T)
        return self.device_pose(name) @ cTo @ inverse(self.phantom.T)
