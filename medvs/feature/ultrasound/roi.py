"""A region of interest of a 2D ultrasound image, in the probe frame: the rectangle the speckle and intensity features read.

x lateral, y depth (docs/conventions.md); metres, ``center_mm`` and
``size_mm`` allowed in a scenario.
"""
from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from ...scenario.base import StrictModel

__all__ = ["Roi", "default_roi"]

Pair = Annotated[list[Annotated[float, Field(ge=-0.3, le=0.3)]], Field(min_length=2, max_length=2)]
Size = Annotated[list[Annotated[float, Field(gt=0.0, le=0.6)]], Field(min_length=2, max_length=2)]


class Roi(StrictModel):
    """A rectangle of the image plane, axis-aligned in the probe frame (m).

    Examples
    --------
    >>> (Roi(center=[0.0, 0.02], size=[0.01, 0.004]).corners() * 1e3).round(6).tolist()
    [[-5.0, 18.0], [5.0, 22.0]]
    """

    center: Pair = Field(description="centre (x, y) in the probe frame (m, `center_mm` allowed): x lateral, y depth")
    size: Size = Field(description="width along x and height along y (m, `size_mm` allowed)")

    @model_validator(mode="after")
    def _below_the_face(self):
        if self.center[1] - self.size[1] / 2 < 0.0:
            raise ValueError(f"a region below the probe face: its top y = center y − height/2 = "
                             f"{(self.center[1] - self.size[1] / 2) * 1e3:.4g} mm must be ≥ 0")
        return self

    def corners(self) -> np.ndarray:
        """``[[x0, y0], [x1, y1]]`` (m), the top-left and bottom-right corners; shape (2, 2)."""
        c, h = np.asarray(self.center, float), np.asarray(self.size, float) / 2
        return np.array([c - h, c + h])


def default_roi() -> Roi:
    """20 × 20 mm centred on the probe axis, 20 mm deep.

    Examples
    --------
    >>> default_roi().center
    [0.0, 0.02]
    """
    return Roi(center=[0.0, 0.02], size=[0.02, 0.02])
