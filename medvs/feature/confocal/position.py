"""The probe's position on the tissue, by phase correlation of confocal images integrated over time.

Rosa et al. (2013), lecture 000 §4: "planar motion of the probe with respect to
tissues is measured using correlation ⟹ position obtained using time integration".

**Correlation.** The central square of side ``crop`` × the field of view (the
disc's inscribed square is 1/√2 ≈ 0.707 of it, so the disc's fixed edge never
enters, which would pull the peak to zero shift), weighted by a Hann window,
is phase-correlated (``cv2.phaseCorrelate``) with that of a key image: the
shift ``(du, dv)`` (px) is how far the tissue's pattern moved in the image,
with sub-pixel precision from the peak's weighted centroid.

**Integration.** The pattern moves opposite to the probe, so the probe moved
by ``−δ (du, dv)`` (m, ``δ`` the pixel size) since the key image, and
``s = p_key − δ (du, dv)``: dead reckoning in the *mosaic frame*, the axes of
the desired image with its centre as origin. The key image is renewed when the
shift exceeds ``keyframe_shift`` × the correlated side: fewer, larger steps
than frame-to-frame integration, so the random error of each correlation adds
up over fewer terms (a random walk: σ√k after k renewals). Only the shift at a
renewal is kept, and it is refined first: the Hann window weights the moved
pattern unevenly and biases a shift towards zero (≈ 0.4 %, 0.17 px at 42 px,
a scale error of the whole mosaic), so the frame is moved back by the shift
(``cv2.warpAffine``, bilinear) and correlated again, and what remains is added.
It is still dead reckoning: nothing bounds the error, which grows with the path.

**Interaction.** For a probe translating parallel to the image plane with its
axes fixed on the tissue (the 2-DOF PBVS of the lecture), the probe's centre
moves in the mosaic frame by its own velocity: ``ṡ = (vx, vy)``, ``L = [I₂ 0]``.
A rotation about the optical axis leaves the centre in place (zero ω columns)
but turns the image, which phase correlation does not measure.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ...errors import FeatureLost
from ...modality.confocal.probe import ConfocalFrame
from ...registry import register
from ..base import Feature, FeatureParams

__all__ = ["ConfocalPositionFeature", "image_shift"]


def image_shift(key, image, window):
    """Shift of ``image``'s pattern relative to ``key``'s, by phase correlation.

    Parameters
    ----------
    key, image : ndarray of float32, shape (m, m)
    window : ndarray of float32, shape (m, m)
        Apodisation (Hann), against the wrap-around of the FFT.

    Returns
    -------
    shift : ndarray, shape (2,)
        ``(du, dv)`` (px): ``image(u, v) ≈ key(u − du, v − dv)``, + when the pattern moved to +u, +v.
    response : float
        Peak height, 0 … 1: low when the images share little.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> a = rng.random((64, 64), dtype=np.float32)
    >>> b = np.roll(a, (2, 5), axis=(0, 1))                 # pattern moved 5 px to +u, 2 px to +v
    >>> np.round(image_shift(a, b, np.ones((64, 64), np.float32))[0], 6).tolist()
    [5.0, 2.0]
    """
    import cv2

    (du, dv), response = cv2.phaseCorrelate(key, image, window)
    return np.array([du, dv]), float(response)


class ConfocalPositionParams(FeatureParams):
    type: Literal["confocal_position"] = "confocal_position"
    crop: float = Field(0.7, ge=0.2, le=0.707, description="side of the correlated central square, a fraction "
                                                           "of the field of view (≤ 1/√2: inside the disc)")
    keyframe_shift: float = Field(0.25, gt=0.0, le=0.45,
                                  description="the key image is renewed when the shift exceeds this fraction of "
                                              "the correlated side (phase correlation wraps at half of it)")
    min_response: float = Field(0.05, ge=0.0, lt=1.0,
                                description="lowest phase-correlation peak: below, the images share too little "
                                            "tissue (the probe moved too far in a frame) and the feature is lost")


@register("feature", "confocal_position")
class ConfocalPositionFeature(Feature):
    """Probe position ``s = (x, y)`` (m) in the mosaic frame, integrated from phase correlations.

    See the module docstring for the correlation, the integration and ``L``.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> from medvs.geometry import T_from_pose
    >>> from medvs.modality.confocal.probe import Confocal, ConfocalParams
    >>> ph = load_phantom("stomach_wall")
    >>> probe = Confocal(ConfocalParams(tissue_size=0.002, noise=0.0), ph, np.random.default_rng(0))
    >>> f = ConfocalPositionFeature(ConfocalPositionFeature.Params(), ph)
    >>> cTo = T_from_pose([0, 0, 0], [np.pi, 0, 0])          # probe on the surface, looking down (-z)
    >>> f.set_desired(probe.acquire(cTo, 0.0))
    >>> move = T_from_pose([-5e-5, 0, 0], [0, 0, 0])          # the probe 50 µm to its +x
    >>> s, _ = f.measure(probe.acquire(move @ cTo, 0.1))
    >>> bool(np.allclose(s, [5e-5, 0.0], atol=1e-6))       # within 1 µm, half a pixel
    True
    """

    Params = ConfocalPositionParams
    frame_type = ConfocalFrame
    dim = 2
    labels = ["confocal_x", "confocal_y"]
    units = ("m", "m")
    pins_place = False  # dead reckoning from the desired image: s* = 0 wherever that is

    def __init__(self, params, phantom):
        super().__init__(params, phantom)
        self._key = self._window = None
        self._p_key = np.zeros(2)

    def _crop(self, frame):
        if frame.lost:
            raise FeatureLost("confocal image", frame.lost)
        n = len(frame.image)
        m = int(self.params.crop * n) // 2 * 2
        a = (n - m) // 2
        if self._window is None or len(self._window) != m:
            import cv2

            self._window = cv2.createHanningWindow((m, m), cv2.CV_32F)
        return np.ascontiguousarray(frame.image[a:a + m, a:a + m])

    def set_desired(self, frame):
        """The desired image is the first key image: the mosaic frame's origin."""
        self._key, self._p_key = self._crop(frame), np.zeros(2)

    def measure(self, frame):
        img = self._crop(frame)
        shift, response = image_shift(self._key, img, self._window)
        if response < self.params.min_response:
            raise FeatureLost("confocal image", f"phase correlation peak {response:.3f} < min_response "
                                                f"{self.params.min_response:g} (too little tissue in common)")
        if np.max(np.abs(shift)) > self.params.keyframe_shift * len(img):
            shift = shift + self._residual(frame, shift)
            p = self._p_key - frame.pixel_size * shift
            self._key, self._p_key = img, p
            return p, response
        return self._p_key - frame.pixel_size * shift, response

    def _residual(self, frame, shift):
        """What remains of the shift once the frame is moved back by it (bilinear): the window's bias removed."""
        import cv2

        n = len(frame.image)
        M = np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]]])
        back = cv2.warpAffine(frame.image, M, (n, n), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        m = len(self._key)
        a = (n - m) // 2
        return image_shift(self._key, np.ascontiguousarray(back[a:a + m, a:a + m]), self._window)[0]

    def interaction(self, data):
        L = np.zeros((2, 6))
        L[0, 0] = L[1, 1] = 1.0
        return L
