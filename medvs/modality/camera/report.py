"""What an endoscope adds to a run's outputs: pixel tracks, the image-plane plot, its views.

The loop logs, for every point marker, the pixel it was measured at
(``px_<marker>_u``, ``px_<marker>_v``); the reports draw what the features
measure: the point markers they use, or the image centroid of the patches that
moment and template features track.
"""
from __future__ import annotations

import numpy as np

from ...figures.views import DESIRED_BGR, MEASURED_BGR

__all__ = ["pixel_columns", "fill_pixels", "feature_tracks", "plot_image_trajectories", "draw_view"]


def pixel_columns(phantom) -> list[str]:
    """``px_<marker>_u``, ``px_<marker>_v`` for every point marker, in phantom order.

    Examples
    --------
    >>> from medvs.phantom import load_phantom
    >>> pixel_columns(load_phantom("planar_4dots"))[:2]
    ['px_P1_u', 'px_P1_v']
    """
    return [f"px_{n}_{c}" for n in phantom.point_names for c in "uv"]


def fill_pixels(frame, features, out: np.ndarray) -> None:
    """Write the measured pixels of the markers in view into the row ``out`` (others stay NaN).

    It is the camera's :meth:`~medvs.modality.base.Modality.log_values` (``features`` unused).
    """
    # One masked copy, no boolean-index temporaries: this runs every tick.
    np.copyto(out.reshape(-1, 2), frame.points_px, where=frame.points_in_view[:, None])


def _used(features, phantom):
    """Point indices and patch names the features measure (every point for pose-only features)."""
    names = {m for f in features for m in f.markers()}
    patches = sorted(n for n in names if n in phantom.patches)
    points = [i for i, n in enumerate(phantom.point_names) if n in names]
    if not points and not patches:  # a pose is estimated from every point marker
        points = list(range(len(phantom.point_names)))
    return points, patches


def _patch_centroids_px(camera, verts, cTos):
    """True image centroid (px) of a patch for each pose ``cTo`` (NaN when behind the camera)."""
    from ...geometry.polygon import polygon_moments

    out = np.full((len(cTos), 2), np.nan)
    for k, cTo in enumerate(cTos):
        Vc = verts @ cTo[:3, :3].T + cTo[:3, 3]
        if np.all(Vc[:, 2] > 0):
            m = polygon_moments(camera.project(Vc), order=1)
            out[k] = m[1, 0] / m[0, 0], m[0, 1] / m[0, 0]
    return out


def feature_tracks(camera, phantom, features, pixels, cTos, frame_star):
    """``[(label, px (k, 2), desired px (2,))]`` for what the features measure.

    Parameters
    ----------
    camera : CameraModel
        The true camera (patch centroids are projected with it).
    phantom : Phantom
    features : list of Feature
        The features bound to this camera.
    pixels : ndarray, shape (k, 2p)
        The logged ``px_*`` columns.
    cTos : ndarray, shape (k, 4, 4)
        The phantom poses in the camera frame at the same ticks.
    frame_star : CameraFrame
        The frame seen at the desired pose.
    """
    points, patches = _used(features, phantom)
    px = pixels.reshape(len(pixels), -1, 2)
    tracks = [(phantom.point_names[i], px[:, i], frame_star.points_px[i]) for i in points]
    tracks += [(f"{name} (patch centroid)", _patch_centroids_px(camera, phantom.patches[name], cTos),
                _patch_centroids_px(camera, phantom.patches[name], [frame_star.cTo])[0]) for name in patches]
    return tracks


def plot_image_trajectories(camera, tracks, title, path):
    """Image paths of what the features measure, start (○) and desired (×) marked."""
    from matplotlib.patches import Rectangle

    from ...figures.mpl import figure, save_figure

    fig = figure(figsize=(7, 5.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.add_patch(Rectangle((0, 0), camera.width, camera.height, fill=False, color="0.3", lw=1.5))
    for name, p, star in tracks:
        ok = np.isfinite(p[:, 0])
        line, = ax.plot(p[ok, 0], p[ok, 1], lw=1.3, label=name)
        if ok.any():
            ax.plot(*p[np.argmax(ok)], "o", mfc="none", color=line.get_color(), ms=9)
        if np.all(np.isfinite(star)):
            ax.plot(*star, "x", color=line.get_color(), ms=11, mew=2)
    ax.plot([], [], "ko", mfc="none", label="start")
    ax.plot([], [], "kx", mew=2, label="desired")
    ax.set_xlim(-10, camera.width + 10)
    ax.set_ylim(camera.height + 10, -10)  # v grows downwards, as in the image
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title(f"{title}: feature trajectories in the image")
    ax.legend(fontsize=8, loc="best")
    save_figure(fig, path)


def _synthetic(camera, phantom, cTo):
    """A plain drawing of the markers for ideal-mode frames (nothing was rendered), BGR."""
    import cv2

    img = np.full((camera.height, camera.width, 3), 235, np.uint8)
    R, t = cTo[:3, :3], cTo[:3, 3]
    for verts in phantom.patches.values():
        Vc = verts @ R.T + t
        if np.all(Vc[:, 2] > 0):
            cv2.fillPoly(img, [np.round(camera.project(Vc)).astype(np.int32)], (170, 90, 40))
    for X in phantom.points @ R.T + t:
        if X[2] > 0:
            u, v = camera.project(X[None])[0]
            if abs(u) < 1e4 and abs(v) < 1e4:
                cv2.circle(img, (int(round(u)), int(round(v))), 4, (40, 40, 40), -1)
    return img


def draw_view(camera, phantom, features, frame, frame_star):
    """The frame's image (rendered, or drawn in ideal mode) with the features overlaid, RGB uint8.

    Green circles: what the features measure in this frame; red crosses:
    where they are at the desired pose.
    """
    import cv2

    img = (cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR) if frame.image is not None
           else _synthetic(camera, phantom, frame.cTo))
    row = np.full(2 * len(phantom.point_names), np.nan)
    fill_pixels(frame, features, row)
    for _name, px, star in feature_tracks(camera, phantom, features, row[None], frame.cTo[None], frame_star):
        if np.all(np.isfinite(star)):
            cv2.drawMarker(img, tuple(int(round(c)) for c in star), DESIRED_BGR, cv2.MARKER_CROSS, 12, 2)
        if np.all(np.isfinite(px[0])):
            cv2.circle(img, tuple(int(round(c)) for c in px[0]), 6, MEASURED_BGR, 2)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
