"""A force sensor on the probe: the contact force along its axis, with noise, bias and a safety limit.

The sensor frame is the probe frame (x lateral, y along the probe axis, into
the tissue, z elevation). The contact is the spring of :mod:`.contact`:
``F = k δ`` along +y, δ the penetration of the face y = 0 along the axis and
k the stiffness of the tissue first met. The measured force is
``F + bias + n``, ``n ~ N(0, noise²)``.

Two ways a run ends here, each with its status (:class:`~medvs.errors.StopRun`):

- ``force_limit``: the measured force exceeds ``max_force`` (a safety stop);
- ``contact_lost``: no contact while ``contact_required`` (by default a lost
  contact only shows in the frame, ``in_contact`` False and force bias + noise:
  ending the run then is the ultrasound probe's job).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np
from pydantic import Field

from ...errors import StopRun
from ...registry import register
from ...scenario.base import NonNegFloat, PositiveFloat
from ..base import DeviceParams, Modality
from ...scene.contact import probe_contact

__all__ = ["ForceFrame", "ForceSensor", "ForceSensorParams"]


@dataclass
class ForceFrame:
    """One force-sensor reading.

    Attributes
    ----------
    t : float
        Acquisition time (s).
    cTo : ndarray, shape (4, 4)
        True pose of the phantom frame in the sensor frame.
    force : float
        Measured contact force along +y of the sensor frame (N): ``k δ + bias + noise``.
    depth : float
        True penetration δ of the probe face along its axis (m); ≤ 0 out of contact,
        −inf when the axis meets no tissue.
    stiffness : float
        Stiffness k (N/m) of the tissue under the sensor (0 when the axis meets none).
    in_contact : bool
        δ > 0.
    """

    t: float
    cTo: np.ndarray
    force: float
    depth: float
    stiffness: float
    in_contact: bool

    @property
    def true_force(self) -> float:
        """``k δ`` in contact, 0 otherwise (N): the force without the sensor's errors."""
        return self.stiffness * self.depth if self.in_contact else 0.0


class ForceSensorParams(DeviceParams):
    type: Literal["force_sensor"] = "force_sensor"
    default_rate_hz = 100.0
    noise: NonNegFloat = Field(0.0, le=100.0, description="std of the Gaussian noise on the force (N), ≤ 100")
    bias: float = Field(0.0, ge=-100.0, le=100.0, description="constant offset of the measured force (N), "
                                                              "within ±100")
    max_force: Optional[PositiveFloat] = Field(
        20.0, le=1e4, description="safety limit (N): a measured force above it ends the run with status "
                                  "force_limit; null: no limit")
    contact_required: bool = Field(False, description="end the run with status contact_lost when the probe "
                                                      "face is out of contact")


@register("modality", "force_sensor")
class ForceSensor(Modality):
    """A one-axis force sensor along the probe axis (+y of its frame), on the contact spring F = k δ.

    Parameters
    ----------
    params : ForceSensorParams
    phantom : Phantom
        The tissue it presses on (each mesh's ``tissue.stiffness``).
    rng : numpy.random.Generator
        Source of the force noise.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> s = ForceSensor(ForceSensorParams(), load_phantom("planar_4dots"), np.random.default_rng(0))
    >>> f = s.acquire(T_from_pose([0, -0.00105, 0], [np.pi / 2, 0, 0]), 0.0)   # 1 mm into a 2000 N/m pad
    >>> round(f.force, 6), f.in_contact
    (2.0, True)
    """

    Params = ForceSensorParams
    frame_type = ForceFrame
    look_axis = 1

    def __init__(self, params: ForceSensorParams, phantom, rng):
        super().__init__(params, phantom, rng)
        self._tissues = [t for _, t in phantom.surfaces()]

    def acquire(self, cTo: np.ndarray, t: float, ideal: bool = False) -> ForceFrame:
        """Read the force with the phantom at pose ``cTo`` in the sensor frame, at time ``t`` (s).

        ``ideal=True``: no noise, no bias, and no stop (the model's reading).

        Raises
        ------
        StopRun
            ``force_limit`` above ``max_force``; ``contact_lost`` out of contact when
            ``contact_required`` (not in ideal mode).
        """
        c = probe_contact(self.scene(), self._tissues, cTo)
        p = self.params
        touching = bool(c.depth > 0)
        force = c.force
        if not ideal:
            force += p.bias
            if p.noise > 0:
                force += float(self.rng.normal(0.0, p.noise))
            if p.max_force is not None and force > p.max_force:
                raise StopRun("force_limit", f"force {force:.3g} N over the {p.max_force:g} N limit")
            if p.contact_required and not touching:
                where = "no tissue under the probe" if not np.isfinite(c.depth) else \
                    f"probe {-c.depth * 1e3:.3g} mm off the tissue"
                raise StopRun("contact_lost", where)
        return ForceFrame(t, cTo, float(force), float(c.depth), float(c.stiffness), touching)

    def log_columns(self, features) -> list[str]:
        """``force_N`` (measured force) and ``contact_mm`` (true penetration, NaN with no tissue below)."""
        return ["force_N", "contact_mm"]

    def log_values(self, frame, features, out) -> None:
        out[0] = frame.force
        out[1] = frame.depth * 1e3 if np.isfinite(frame.depth) else np.nan

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``force<suffix>.png``: the measured force, its limit and the desired force of the features."""
        from ...figures.mpl import figure, limit_lines, save_figure

        k = log.n
        fig = figure(figsize=(7, 4))
        ax = fig.subplots()
        ax.plot(log.t[:k], columns[:k, 0], lw=1.3, label="measured F")
        targets = [float(f.measure(frame_star)[0][0]) for f in features]
        for F_star in targets:
            ax.axhline(F_star, color="C3", ls="--", lw=1, label="F*")
        limits = [] if self.params.max_force is None else [(self.params.max_force, "max_force")]
        limit_lines(ax, np.concatenate([columns[:k, 0], targets]), limits, "N")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("force along the probe axis (N)")
        ax.set_title(f"{title}: contact force" + (f" [{name}]" if suffix else ""))
        ax.legend(fontsize=8, loc="best")
        return [save_figure(fig, folder / f"force{suffix}.png")]
