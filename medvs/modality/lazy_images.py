"""What the image-making frames share (ultrasound slices and volumes, CT/MRI slices): images made on first use."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

__all__ = ["LazyImages"]


@dataclass(kw_only=True)
class LazyImages:
    """Base of a frame dataclass whose images are made on first use, by what its modality gave it when built.

    Attributes
    ----------
    images : callable, optional
        ``images(frame, name)`` → the image (or volume) ``name`` of ``frame`` (the names are the
        frame class's); None for a frame without images (one built by hand from its geometry).
    displace : callable, optional
        ``displace(cTc2)`` → the frame of the same tissue at the same time seen from the probe pose
        ``cTc2`` (4×4, in this probe's frame); None for a device that cannot be displaced.
    cache : dict
        The images made so far, by name (an image maker may put several there at once).
    """

    images: Optional[Callable[["LazyImages", str], np.ndarray]] = field(default=None, repr=False)
    displace: Optional[Callable[[np.ndarray], "LazyImages"]] = field(default=None, repr=False)
    cache: dict = field(default_factory=dict, repr=False)

    def image(self, name: str) -> np.ndarray:
        """The image (or volume) ``name`` of this frame, made on first access and cached.

        Raises
        ------
        KeyError
            When the frame has no images, or none of that name.

        Examples
        --------
        >>> from medvs.modality.ultrasound.frame import UsFrame
        >>> f = UsFrame(0.0, np.eye(4), 0.001, (2, 3), 1.0, images=lambda frame, name: np.zeros(frame.shape))
        >>> f.image("bmode").shape, "bmode" in f.cache
        ((2, 3), True)
        """
        if name not in self.cache:
            if self.images is None:
                raise KeyError(f"this frame has no {name} image")
            self.cache[name] = self.images(self, name)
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
        if self.displace is None:
            raise KeyError("this frame cannot be displaced")
        return self.displace(cTc2)
