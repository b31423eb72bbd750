"""Contact-force feature: ``s = F`` (N) along the probe axis, from a force sensor."""
from __future__ import annotations

from typing import Literal, Optional, Union

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.sensor.force import ForceFrame
from ...registry import register
from ...scenario.base import PositiveFloat
from ..base import Feature, FeatureParams

__all__ = ["ForceFeature"]


class ForceParams(FeatureParams):
    type: Literal["force"] = "force"
    stiffness: Union[Literal["ideal"], PositiveFloat] = Field(
        "ideal", description="the stiffness k̂ (N/m) of the interaction L = [0, k̂, 0, 0, 0, 0]: 'ideal' is "
                             "the tissue's true k (the law then cancels it), a value is a belief (a gain "
                             "tuned for one tissue, used on another)")
    desired_N: Optional[float] = Field(None, ge=0.0, le=1e4,
                                       description="desired force F* (N); default: the force at the desired pose")


@register("feature", "force")
class ForceFeature(Feature):
    """``s = F`` (N), the force along +y of the sensor; ``L = [0, k̂, 0, 0, 0, 0]``.

    With the spring ``F = k δ`` and a static tissue, ``Ḟ = k δ̇`` and
    ``δ̇ = v_y`` to first order when the surface normal is along the probe axis
    (a flat pad pressed square on): a rotation about an axis through the face
    centre, or a slide along the surface, changes δ at second order only.
    On a tilted or curved surface ``L`` misses those terms. ``k̂`` is the
    tissue's true stiffness (``stiffness: ideal``) or a believed one.

    With a believed ``k̂`` the P law ``u = −λ Ĵ⁺ e`` gives the discrete force
    loop ``e[n+1] = (1 − λ Te k / k̂) e[n]`` (ideal robot, no latency): the time
    constant is ``k̂ / (k λ)``, and the loop is unstable once ``λ Te k / k̂ > 2``.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.modality.sensor.force import ForceFrame
    >>> f = ForceFeature(ForceFeature.Params(stiffness=1000.0), load_phantom("planar_4dots"))
    >>> s, data = f.measure(ForceFrame(0.0, np.eye(4), 1.5, 0.00075, 2000.0, True))
    >>> s.tolist(), f.interaction(data).tolist()
    ([1.5], [[0.0, 1000.0, 0.0, 0.0, 0.0, 0.0]])
    """

    Params = ForceParams
    frame_type = ForceFrame
    pins_place = False  # a force holds on any spot of the surface
    dim = 1
    units = ("N",)

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self.labels = ["F"]
        self._desired_frame = None

    def set_desired(self, frame):
        """Remember the desired frame: its force is ``desired_N`` when given."""
        self._desired_frame = frame

    def measure(self, frame):
        p = self.params
        if p.stiffness == "ideal":
            if frame.stiffness <= 0:
                raise FeatureLost("force", "no tissue along the sensor axis")
            k = frame.stiffness
        else:
            k = float(p.stiffness)
        F = p.desired_N if (p.desired_N is not None and frame is self._desired_frame) else frame.force
        return np.array([float(F)]), k

    def interaction(self, k):
        return np.array([[0.0, k, 0.0, 0.0, 0.0, 0.0]])
