"""The one acquisition path: a device's frame at a control tick, from the world state it is given.

The loop, the Jacobian's exploratory motions, the desired view, ``medvs snapshot``
and the video all acquire through :func:`acquire`, so that whether a device
images the robots' instruments is decided here and nowhere else.
"""
from __future__ import annotations

import bisect

__all__ = ["acquire", "Seen"]


class Seen:
    """The instruments a device was given at each acquisition of a run, by control tick.

    What a replay after the run (the video) gives the device again: the world
    that held them has moved on.

    Examples
    --------
    >>> seen = Seen()
    >>> seen.add(0, ["a"]); seen.add(25, ["b"]); seen.add(25, ["c"])   # a later one at a tick replaces it
    >>> seen.at(-1), seen.at(0), seen.at(24), seen.at(30)
    (None, ['a'], ['a'], ['c'])
    """

    __slots__ = ("ticks", "instruments")

    def __init__(self):
        self.ticks, self.instruments = [], []

    def add(self, k: int, instruments: list) -> None:
        """Record the ``instruments`` of an acquisition at tick ``k`` (not before the latest one)."""
        if self.ticks and self.ticks[-1] == k:
            self.instruments[-1] = instruments
            return
        self.ticks.append(k)
        self.instruments.append(instruments)

    def at(self, k: int):
        """The instruments of the latest acquisition at or before tick ``k``; None before the first."""
        i = bisect.bisect_right(self.ticks, k)
        return self.instruments[i - 1] if i else None

    def clear(self) -> None:
        """Forget every acquisition (a run starts)."""
        self.ticks.clear()
        self.instruments.clear()


def acquire(device, k: int, cTo, world=None, ideal: bool = False):
    """The frame of ``device`` at control tick ``k`` with the phantom at ``cTo`` in its frame.

    Parameters
    ----------
    device : DeviceRun
        Its modality, its :class:`~medvs.scenario.layout.Clock` (the time of tick ``k``) and its
        :class:`Seen` record.
    k : int
        Control tick; the frame's time is ``device.clock.time(k)`` (s).
    cTo : ndarray, shape (4, 4)
        Pose of the phantom in the device frame at tick ``k``.
    world : World, optional
        The world at tick ``k``: a device that sees instruments images the robots' instruments as
        the world holds them (:meth:`~medvs.sim.world.World.instruments`), recorded in
        ``device.seen``. None: a replay after the run, given the instruments of its latest
        acquisition at or before ``k`` (none before its first, as in the desired view).
    ideal : bool
        The model's view: no noise, true parameters (the desired features).

    Returns
    -------
    Frame

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> sim = build(load_scenario("scenarios/quickstart.yaml"))
    >>> d = sim.reference
    >>> frame = acquire(d, 3, sim.world.poses(d.name, d.clock.time(3))[1], sim.world)
    >>> round(frame.t, 12) == round(3 * sim.dt, 12)
    True
    """
    m = device.modality
    t = device.clock.time(k)
    if not m.sees_instruments:
        return m.acquire(cTo, t, ideal)
    if world is None:
        instruments = device.seen.at(k)
    else:
        instruments = world.instruments(device.name)
        device.seen.add(k, instruments)
    return m.acquire(cTo, t, ideal, instruments=instruments)
