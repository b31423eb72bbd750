"""video.mp4: what the reference device sees, with its measured and desired features overlaid and a legend."""
from __future__ import annotations

from pathlib import Path

from ..modality.base import VIEW_FONT, VIEW_MIN_SIDE, fit_lines, visible_colours

__all__ = ["write_video", "compose"]

#: Height (px) of the dark bands above (time, ‖e‖) and below (the legend) the picture.
BAND = 24


def compose(img, title):
    """A picture framed for a reader (BGR uint8): ``img`` (BGR) enlarged to
    :data:`~medvs.modality.base.VIEW_MIN_SIDE` (its longer side, as a slice view already is), between
    a title band and a legend band naming the colours drawn on it.

    The video's frames and the snapshot's pictures. The text is not written on
    the picture, where a dark B-mode or a bright endoscope image would hide it.

    Examples
    --------
    >>> import numpy as np
    >>> out = compose(np.zeros((100, 120, 3), np.uint8), "t = 0 s")
    >>> out.shape                      # enlarged 4 times, the bands above and below
    (448, 480, 3)
    """
    import cv2
    import numpy as np

    shown = visible_colours(img)
    k = -(-VIEW_MIN_SIDE // max(img.shape[:2]))
    if k > 1:
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    h, w = img.shape[:2]
    out = np.full((h + 2 * BAND + h % 2, w + w % 2, 3), 30, np.uint8)  # even sides, as codecs want
    out[BAND:BAND + h, :w] = img
    (font, scale), white = VIEW_FONT, (235, 235, 235)
    cv2.putText(out, fit_lines(title, w - 12)[0], (6, BAND - 7), font, scale, white, 1, cv2.LINE_AA)
    y = out.shape[0] - BAND // 2
    x = 6
    for text, colour in shown:
        cv2.rectangle(out, (x, y - 5), (x + 10, y + 5), colour, -1)
        cv2.putText(out, text, (x + 15, y + 5), font, scale, white, 1, cv2.LINE_AA)
        x += 30 + cv2.getTextSize(text, font, scale, 1)[0][0]
    if not shown:
        cv2.putText(out, "no feature drawn", (x, y + 5), font, scale, white, 1, cv2.LINE_AA)
    return out


def write_video(log, sim, path: Path, fps: float = 15.0):
    """Write the run as an MP4 (OpenCV, mp4v), sub-sampled to ``fps`` frames per second.

    Each frame is a device's :meth:`~medvs.modality.base.Modality.view` of a
    fresh acquisition at the logged pose (a rendered camera image is rendered
    again; an ideal-mode camera draws its markers), enlarged if small
    (:data:`~medvs.modality.base.VIEW_MIN_SIDE`), with time and ‖e‖ above it and
    the legend below. The device is the reference, or when it has no picture
    (a needle's tip tracker) the first device that has one (the 3D probe
    watching the insertion), named in the title.

    Returns
    -------
    Path or None
        None when the run has no tick.

    Raises
    ------
    ValueError
        When no device has a picture to show (a force sensor alone):
        ``medvs run`` then says so in a warning.
    """
    import cv2

    if log.n == 0:
        return None
    shown, first = _shown_device(log, sim)
    step = max(1, int(round(1.0 / (sim.dt * fps))))  # log rows are control ticks
    label = f"{shown.name}:   " if len(sim.devices) > 1 else ""
    writer = None
    for k in range(0, log.n, step):
        rgb = first if k == 0 else shown.modality.view(shown.modality.acquire(log.device_poses[shown.name][k],
                                                                              float(log.t[k])),
                                                       shown.stack.features, shown.frame_star)
        img = compose(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), f"{label}t = {log.t[k]:.2f} s   |e| = {log.enorm[k]:.2e}")
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (img.shape[1], img.shape[0]))
        writer.write(img)
    if writer is not None:
        writer.release()
    return Path(path)


def _shown_device(log, sim):
    """The device the video shows (the reference first) and its view at the first tick."""
    ref = sim.reference
    for d in [ref] + [d for d in sim.devices.values() if d is not ref]:
        rgb = d.modality.view(d.modality.acquire(log.device_poses[d.name][0], float(log.t[0])), d.stack.features,
                              d.frame_star)
        if rgb is not None:
            return d, rgb
    raise ValueError(f"no device of this run has a picture to show (the reference '{ref.name}' is a "
                     f"{ref.modality.params.type}); add one with images, e.g. an endoscope or a probe")
