"""What must not enter the tissue: a camera (``collision``), a needle tip into a forbidden tissue (``obstacle_hit``).

Checked at every control tick, on the poses of that tick, before the devices
acquire. A point is inside a tissue when it lies in the mesh's bounding box
and trimesh finds it inside the closed mesh (``Trimesh.contains``, a ray
test): the bounding box keeps the ray test to the ticks near the mesh.
"""
from __future__ import annotations

from ..errors import ConfigError, StopRun

__all__ = ["TissueGuard", "inside", "collision"]


class TissueGuard:
    """The collision and obstacle checks of one run.

    Parameters
    ----------
    phantom : Phantom
        Its closed meshes are what a camera must stay out of; those whose tissue is
        ``forbidden`` are what an inserted tip must stay out of.
    robots : dict
        Robot name → robot; those that insert (``Robot.inserts``, a needle) carry a tip.
    solid_devices : list of str
        The devices that are bodies to keep out of the tissue (``Modality.solid``: cameras).

    Raises
    ------
    ConfigError
        A forbidden tissue on a mesh that is not closed (inside is undefined there).

    Examples
    --------
    >>> import numpy as np
    >>> from medvs.phantom import load_phantom
    >>> from medvs.robot.needle import Needle, NeedleParams
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.sim.world import Mounted, World
    >>> ph = load_phantom("needle_gel_vessel")            # a forbidden vessel across, 40 mm deep
    >>> tip = Needle(NeedleParams(), T_from_pose([0, 0, -0.040], [np.pi, 0, 0]), 0.01)
    >>> world = World({"needle": tip}, {}, Mounted("world", np.eye(4)))
    >>> g = TissueGuard(ph, world.robots, [])
    >>> g.check(world, np.eye(4))
    Traceback (most recent call last):
    ...
    medvs.errors.StopRun: obstacle_hit: the needle tip entered vessel (mesh vessel)
    """

    def __init__(self, phantom, robots, solid_devices):
        # The meshes' arrays: trimesh is needed only once a point comes into a closed mesh's box.
        named = [(spec.name, mesh, tissue) for spec, (mesh, tissue) in zip(phantom.spec.meshes, phantom.surfaces())]
        for i, (name, mesh, tissue) in enumerate(named):
            if tissue.forbidden and not mesh.is_watertight:
                raise ConfigError(phantom.file, f"meshes.{i}.tissue.forbidden",
                                  "a closed (watertight) mesh, whose inside is defined", f"mesh {name} is open")
        self._forbidden = [_Solid(*m) for m in named if m[2].forbidden]
        self._closed = [_Solid(*m) for m in named if m[1].is_watertight]
        self.tips = [n for n, r in robots.items() if r.inserts] if self._forbidden else []
        self.devices = list(solid_devices) if self._closed else []

    @property
    def closed(self) -> list:
        """The phantom's closed meshes, which a solid device may not enter (each with its ``box``: its bounds
        ((x0, x1), (y0, y1), (z0, z1)) in the phantom frame, m)."""
        return self._closed

    @property
    def active(self) -> bool:
        """Whether there is anything to check."""
        return bool(self.tips or self.devices)

    def check(self, world, wTo):
        """Raise :class:`~medvs.errors.StopRun` if a tip or a solid device is where it must not be.

        Parameters
        ----------
        world : World
            The robots (tip poses ``wTe``) and devices (``device_pose``) now.
        wTo : ndarray, shape (4, 4)
            The phantom's pose now (physiological motion included).
        """
        R, t = wTo[:3, :3], wTo[:3, 3]
        for name in self.tips:
            hit = inside(self._forbidden, (world.robots[name].wTe[:3, 3] - t) @ R)
            if hit is not None:
                raise StopRun("obstacle_hit", f"the {name} tip entered {hit.tissue} (mesh {hit.name})")
        for name in self.devices:
            hit = inside(self._closed, (world.device_pose(name)[:3, 3] - t) @ R)
            if hit is not None:
                raise collision(name, hit)


class _Solid:
    __slots__ = ("name", "mesh", "tissue", "box")

    def __init__(self, name, mesh, tissue):
        self.name, self.mesh, self.tissue = name, mesh, tissue.name
        self.box = tuple(zip(*mesh.bounds.tolist()))   # ((x0, x1), (y0, y1), (z0, z1))


def collision(name, solid) -> StopRun:
    """The stop of device ``name`` entering ``solid`` (one of :attr:`TissueGuard.closed`)."""
    return StopRun("collision", f"device {name} entered the tissue {solid.tissue} (mesh {solid.name})")


def inside(solids, p):
    """The first of ``solids`` whose closed mesh holds point ``p`` (phantom frame, m), else None."""
    (x, y, z) = q = p.tolist()           # plain floats: the box test runs every tick, numpy's costs µs
    for s in solids:
        (x0, x1), (y0, y1), (z0, z1) = s.box
        if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1 and s.mesh.trimesh().contains([q])[0]:
            return s
    return None


_inside = inside  # the name callers used before it was public
