"""What the 2D and the 3D ultrasound probes share: they look along y, log their contact, and show
the first and the last acquisition of a run."""
from __future__ import annotations

from typing import Optional

import numpy as np
from pydantic import Field

from ...errors import StopRun
from ..base import ImagingParams, Modality

__all__ = ["UsProbe", "UsProbeParams"]


class UsProbeParams(ImagingParams):
    """The acoustics every ultrasound probe has: pulse, beam, display and the tissue's seed."""

    f0_mhz: float = Field(3.5, ge=0.5, le=50.0, description="centre frequency f0 (MHz), 0.5 … 50")
    bandwidth: float = Field(0.6, ge=0.05, le=2.0, description="fractional bandwidth (−6 dB), 0.05 … 2")
    f_number: float = Field(2.0, ge=0.5, le=20.0, description="F# of the lateral focus: lateral FWHM = λ·F#")
    elevation_fwhm: float = Field(0.002, gt=0.0, le=0.02,
                                  description="elevation beam thickness, FWHM of the two-way profile (m), ≤ 20 mm")
    dynamic_range_db: float = Field(60.0, ge=10.0, le=120.0, description="displayed dynamic range (dB)")
    tgc: bool = Field(True, description="time-gain compensation of the nominal attenuation tgc_alpha")
    tgc_alpha: float = Field(0.2, ge=0.0, le=10.0,
                             description="attenuation the TGC compensates (dB/cm/MHz): less than the tissue's, so "
                                         "that the image still darkens with depth")
    speckle_seed: Optional[int] = Field(None, ge=0, le=2**63 - 1,
                                        description="seed of the tissue's scatterers (default: from the phantom "
                                                    "name, so every probe and the taught slice see one tissue)")


class UsProbe(Modality):
    """Base of the ultrasound probes (``us2d``, ``us3d``): contact column and start/end views.

    Subclasses give ``_frame(cTo, t, contact)`` (the frame of an acquisition
    in contact, its images made on demand), ``view`` and, for ``bmode.png``,
    :attr:`plot_caption` and :meth:`panels`; frames carry ``contact`` (m).
    Off the tissue there is no image: :meth:`acquire` ends the run with
    ``contact_lost``.
    """

    look_axis = 1
    #: what ``bmode.png`` shows, after the scenario's title (its legend names the colours drawn)
    plot_caption = "B-mode"

    def __init__(self, params, phantom, rng):
        from .speckle import phantom_seed

        super().__init__(params, phantom, rng)
        #: the tissue's scatterers: by default from the phantom's name, so every probe sees one tissue
        self.speckle_seed = params.speckle_seed if params.speckle_seed is not None else phantom_seed(phantom.name)
        self.mesh_names = [m.name for m in phantom.spec.meshes]

    def acquire(self, cTo, t: float, ideal: bool = False):
        """The acquisition with the phantom at pose ``cTo`` (4×4) in the probe frame, at time ``t`` (s).

        Raises
        ------
        StopRun
            ``contact_lost`` when the probe face does not press into the tissue.
        """
        return self._frame(np.array(cTo, float), t, self.contact(cTo))

    def contact(self, cTo) -> float:
        """Penetration (m, > 0) of the probe face into the tissue with the phantom at ``cTo`` (4×4).

        Raises
        ------
        StopRun
            ``contact_lost`` when the probe face does not press into the tissue.
        """
        from ...scene.contact import probe_contact

        contact = probe_contact(self.scene(), [tis for _, tis in self.phantom.surfaces()], cTo)
        if not contact.depth > 0:
            gap = "no tissue under the probe" if not np.isfinite(contact.depth) \
                else f"probe {-contact.depth * 1e3 + 0.0:.2f} mm above the tissue"  # + 0.0: no "-0.00"
            raise StopRun("contact_lost", gap)
        return contact.depth

    def log_columns(self, features) -> list[str]:
        """``contact_mm``: the probe's penetration into the tissue."""
        return ["contact_mm"]

    def log_values(self, frame, features, out) -> None:
        out[0] = frame.contact * 1e3

    def panels(self, frame, features, frame_star) -> list:
        """The pictures of ``frame`` in ``bmode.png``: ``[(title, rgb, extent, xlabel, ylabel)]``.

        ``extent`` is matplotlib's ``(left, right, bottom, top)`` in mm of the probe frame.
        """
        raise NotImplementedError

    def start_end_views(self, log, features, frame_star, frame_at) -> list:
        """``[(row, panels), …]``: the :meth:`panels` of ``frame_at(row)`` at the first row of ``log`` and at
        the last one that had contact.

        The last row may be the tick that lost the contact: the last acquisition there was, up to
        five rows earlier, is shown instead.
        """
        n = log.n
        shots = []
        for k in (0, n - 1):
            for j in range(k, max(k - 5, -1), -1) if k else (0,):
                try:
                    shots.append((j, self.panels(frame_at(j), features, frame_star)))
                    break
                except StopRun:
                    continue
        return shots

    def plots(self, name, log, columns, features, frame_star, title, folder, suffix="", *, frame_at) -> list:
        """``bmode<suffix>.png``: what the probe saw (:meth:`panels`) at the first and at the last tick,
        in mm of the probe frame, with a legend of the colours drawn."""
        import textwrap

        from ...figures.mpl import figure, save_figure, view_legend

        shots = self.start_end_views(log, features, frame_star, frame_at)
        if not shots:
            return []
        rows, cols = (len(shots), len(shots[0][1])) if len(shots[0][1]) > 1 else (1, len(shots))
        w = [p[2][1] - p[2][0] for p in shots[0][1]] * (len(shots) if rows == 1 else 1)
        fig = figure(figsize=(3.3 * cols + 1.4, 3.6 * rows + 0.5), layout="constrained")
        axes = fig.subplots(rows, cols, squeeze=False, width_ratios=w)
        pictures = []
        for i, ((k, panels), what) in enumerate(zip(shots, ("start", "end"))):
            for j, (sub, rgb, extent, xlabel, ylabel) in enumerate(panels):
                ax = axes[i, j] if rows > 1 else axes[0, i]
                ax.imshow(rgb, extent=extent, interpolation="nearest")
                ax.set_xlabel(xlabel, fontsize=8)
                ax.set_ylabel(ylabel, fontsize=8)
                ax.tick_params(labelsize=7)
                ax.set_title(f"{what}: t = {log.t[k]:.2f} s" + (f"\n{sub}" if sub else ""), fontsize=9)
                pictures.append(rgb)
        view_legend(axes[0, -1], pictures)
        caption = f"{title}: {self.plot_caption}" + (f" [{name}]" if suffix else "")
        fig.suptitle("\n".join(textwrap.wrap(caption, 100)), fontsize=9)   # long titles (--set …) wrap
        return [save_figure(fig, folder / f"bmode{suffix}.png")]
