"""Relative depth of a planar patch from the homography between its reference and current views.

For a plane ``nᵀX = d*`` of the reference camera frame and the current camera
at ``X = R X* + t``, a point of the plane moves as ``X = H_e X*`` with the
Euclidean homography ``H_e = R + t nᵀ/d*``. In normalised coordinates
``x = X/Z``, ``Z x = Z* H_e x*``: the third row gives the depth ratio of the
point, ``Z/Z* = (H_e x*)₃``, exactly. An image homography (OpenCV, pixels)
is ``H_px = λ K H_e K⁻¹`` with an unknown scale λ; the middle singular value
of ``H_e`` is 1 (Ma, Soatto, Košecká, Sastry, *An invitation to 3-D vision*,
lemma 5.18), so ``|λ| = σ₂(K⁻¹ H_px K)`` and

    Z/Z* = |(H x*)₃| / σ₂(H),   H = K⁻¹ H_px K.

For a fronto-parallel plane (``n = e_z``) and ``R = I`` this is the familiar
scale of the affine part: ``H ∝ diag(1, 1, 1 + t_z/d*)``, so the image is
magnified by ``Z*/Z``; the formula above is exact for any pose and any plane,
the only assumptions being a planar patch and the believed intrinsics ``K``.
"""
from __future__ import annotations

import numpy as np

from ...errors import FeatureLost

__all__ = ["relative_depth", "track_homography"]


def relative_depth(H, x_star) -> float:
    """Depth ratio ``Z/Z*`` of a point of a plane from the plane's homography, in normalised coordinates.

    Parameters
    ----------
    H : array_like, shape (3, 3)
        Homography from the reference view to the current view, in normalised
        image coordinates (``K⁻¹ H_px K``), any scale and sign.
    x_star : array_like, shape (2,)
        The point in the reference view (normalised coordinates).

    Returns
    -------
    float
        ``Z/Z*``: the point's depth in the current camera frame over its depth
        in the reference one (> 1: the plane moved away).

    Examples
    --------
    >>> from medvs.geometry import skew
    >>> from scipy.linalg import expm
    >>> R, t, n, d = expm(skew([0.1, -0.2, 0.3])), np.array([0.01, 0.0, 0.02]), np.array([0, 0, 1.0]), 0.04
    >>> H = -3.0 * (R + np.outer(t, n) / d)           # any scale, any sign
    >>> X_star = np.array([0.005, -0.002, d])          # a point of the plane z = d
    >>> X = R @ X_star + t
    >>> bool(abs(relative_depth(H, X_star[:2] / d) - X[2] / d) < 1e-12)
    True
    """
    H = np.asarray(H, dtype=float)
    sigma2 = np.linalg.svd(H, compute_uv=False)[1]
    return float(abs(H[2] @ (x_star[0], x_star[1], 1.0)) / sigma2)


def track_homography(template, image, H0, what, min_score, iterations=60, eps=1e-5, mask=None, image_mask=None):
    """Homography that maps the template onto the image, refined by ECC from ``H0``.

    ECC (Evangelidis and Psarakis 2008, ``cv2.findTransformECC`` with
    ``MOTION_HOMOGRAPHY``) maximises the correlation coefficient between the
    template and the warped image over the 8 parameters: it uses every pixel
    of the patch (a smooth lesion has too few corners for keypoints and
    ``cv2.findHomography``), is invariant to brightness and contrast, and
    converges from the previous frame's homography.

    Parameters
    ----------
    template : ndarray of uint8, shape (h, w)
        Reference grey patch.
    image : ndarray of uint8, shape (H, W)
        Current grey image.
    H0 : ndarray, shape (3, 3)
        Initial homography, template pixels to image pixels.
    what : str
        The feature's name, for the error.
    min_score : float
        Lowest correlation coefficient accepted.
    mask : ndarray of uint8, shape (h, w), optional
        Template pixels used (non-zero), e.g. all but its highlights; default all.
    image_mask : ndarray of uint8, shape (H, W), optional
        Image pixels used (non-zero); default all. With either mask, ECC runs over the pixels valid in
        both (``cv2.findTransformECCWithMask``).

    Returns
    -------
    ndarray, shape (3, 3)
        ``H_px``, template pixels to image pixels, ``H[2, 2] = 1``.

    Raises
    ------
    FeatureLost
        When ECC does not converge or its correlation is below ``min_score``.

    Examples
    --------
    >>> import cv2
    >>> img = cv2.circle(np.zeros((120, 160), np.uint8), (80, 60), 20, 255, -1)
    >>> img = cv2.GaussianBlur(img, (9, 9), 3)
    >>> tpl = img[30:90, 50:110].copy()
    >>> H = track_homography(tpl, np.roll(img, 3, axis=1), np.array([[1, 0, 50], [0, 1, 30], [0, 0, 1.0]]),
    ...                      "disc", 0.6)
    >>> np.round(H[:2, 2], 2).tolist()                 # 3 px to the right
    [53.0, 30.0]
    """
    import cv2

    warp = np.asarray(H0, dtype=np.float32) / np.float32(H0[2, 2])
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, eps)
    try:
        if mask is None and image_mask is None:
            score, warp = cv2.findTransformECC(template, image, warp, cv2.MOTION_HOMOGRAPHY, criteria, None, 3)
        else:
            full = np.uint8(255)
            score, warp = cv2.findTransformECCWithMask(
                template, image, np.full(template.shape, full) if mask is None else mask,
                np.full(image.shape, full) if image_mask is None else image_mask, warp, cv2.MOTION_HOMOGRAPHY,
                criteria, 3)
    except cv2.error:
        raise FeatureLost(what, "homography tracking (ECC) did not converge") from None
    if not score >= min_score:
        raise FeatureLost(what, f"homography correlation {score:.2f} < min_score {min_score:g}")
    H = warp.astype(float)
    return H / H[2, 2]
