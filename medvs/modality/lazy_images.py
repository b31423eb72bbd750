"""What the image-making frames share (ultrasound slices and volumes, CT/MRI slices): images made on first use."""
from __future__ import annotations

import numpy as np

__all__ = ["LazyImages"]


class LazyImages:
    """Mixin of a frame dataclass with the fields ``images`` (``name → array`` or None), ``cache`` (dict)
    and, for a frame of a probe that can be displaced, ``displace`` (``cTc2 → frame`` or None)."""

    def image(self, name: str) -> np.ndarray:
        """The image (or volume) ``name`` of this frame, made on first access and cached.

        Raises
        ------
        KeyError
            When the frame has no images, or none of that name.
        """
        if name not in self.cache:
            if self.images is None:
                raise KeyError(f"this frame has no {name} image")
            self.cache[name] = self.images(name)
        return self.cache[name]

    def displaced(self, cTc2: np.ndarray):
        """The frame of the same tissue at the same time seen from the probe pose ``cTc2`` (4×4, in this
        probe's frame): the neighbouring slices of an elevation sweep.

        Examples
        --------
        >>> from medvs.modality.ultrasound.us2d import Us2d, Us2dParams
        >>> from medvs.phantom import load_phantom
        >>> from medvs.geometry import T_from_pose
        >>> probe = Us2d(Us2dParams(depth=0.02, width=0.02), load_phantom("gel_box"), np.random.default_rng(0))
        >>> f = probe.acquire(T_from_pose([0, -0.002, 0], [np.pi / 2, 0, 0]), 0.0)
        >>> g = f.displaced(T_from_pose([0.001, 0, 0], [0, 0, 0]))   # 1 mm along x
        >>> round(float(g.cTo[0, 3] - f.cTo[0, 3]) * 1e3, 6)
        -1.0
        """
        displace = getattr(self, "displace", None)
        if displace is None:
            raise KeyError("this frame cannot be displaced")
        return displace(cTc2)
