"""video.mp4: what the reference device sees, with its measured and desired features overlaid and a legend."""
from __future__ import annotations

from pathlib import Path

from ..figures.views import VIEW_FONT, fit_line, magnification, scale_bar, visible_colours

__all__ = ["write_video", "video_device", "video_frame", "compose", "scale_bar"]

#: Height (px) of the dark bands above (time, ‖e‖) and below (the legend) the picture.
BAND = 24


def compose(img, title, scale=(None, ""), tail=""):
    """A picture framed for a reader (BGR uint8): ``img`` (BGR) enlarged to
    :data:`~medvs.figures.views.VIEW_MIN_SIDE` (its longer side, as a slice view already is), between
    a title band and a legend band naming the colours drawn on it, with a scale bar at its right.

    The video's frames and the snapshot's pictures. The text is not written on
    the picture, where a dark B-mode or a bright endoscope image would hide it.

    Parameters
    ----------
    img : ndarray (h, w, 3) uint8, BGR
    title : str
        Cut short with "..." when ``title + tail`` is wider than the picture (:func:`~medvs.figures.views.fit_line`).
    scale : (float or None, str)
        The device's :meth:`~medvs.modality.base.Modality.view_scale`: mm per pixel of ``img``, for a
        bar of a round length (:func:`scale_bar`, at most a quarter of the width), and a note written
        instead when there is none (an endoscope's focal length).
    tail : str
        Written whole after the title (the video's ‖e‖), however long the title.

    Examples
    --------
    >>> import numpy as np
    >>> out = compose(np.zeros((100, 120, 3), np.uint8), "t = 0 s", (0.5, ""))
    >>> out.shape                      # enlarged 4 times, the bands above and below; a 20 mm bar of 160 px
    (448, 480, 3)
    """
    import cv2
    import numpy as np

    shown = visible_colours(img)
    k = magnification(img.shape[:2])
    if k > 1:
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    h, w = img.shape[:2]
    out = np.full((h + 2 * BAND + h % 2, w + w % 2, 3), 30, np.uint8)  # even sides, as codecs want
    out[BAND:BAND + h, :w] = img
    (font, size), white = VIEW_FONT, (235, 235, 235)
    cv2.putText(out, fit_line(title, w - 12, tail), (6, BAND - 7), font, size, white, 1, cv2.LINE_AA)
    y = out.shape[0] - BAND // 2
    x = 6
    for text, colour in shown:
        cv2.rectangle(out, (x, y - 5), (x + 10, y + 5), colour, -1)
        cv2.putText(out, text, (x + 15, y + 5), font, size, white, 1, cv2.LINE_AA)
        x += 30 + cv2.getTextSize(text, font, size, 1)[0][0]
    if not shown:
        cv2.putText(out, "no feature drawn", (x, y + 5), font, size, white, 1, cv2.LINE_AA)
        x += 20 + cv2.getTextSize("no feature drawn", font, size, 1)[0][0]
    mm_per_px, note = scale
    if mm_per_px is not None:
        mm, n = scale_bar(mm_per_px / k, max(min(w / 4, w - x - 80), 10))   # 80 px: its label, clear of the legend
        label = f"{mm:g} mm"
        cv2.rectangle(out, (w - 6 - n, y - 1), (w - 7, y), white, -1)   # 2 px high, its length exact
        cv2.putText(out, label, (w - 12 - n - cv2.getTextSize(label, font, size, 1)[0][0], y + 5), font, size,
                    white, 1, cv2.LINE_AA)
    elif note:
        line = fit_line(note, w - x - 12)
        cv2.putText(out, line, (w - 6 - cv2.getTextSize(line, font, size, 1)[0][0], y + 5), font, size, white, 1,
                    cv2.LINE_AA)
    return out


def video_device(devices, reference, name=None):
    """The device (a :class:`~medvs.sim.build.DeviceRun`) whose pictures the video shows.

    Parameters
    ----------
    devices : dict of str to DeviceRun
        The run's devices (``Simulation.devices``).
    reference : str
        The reference device's name.
    name : str, optional
        ``--video-device``. Default: the reference device if it has pictures
        (:attr:`~medvs.modality.base.Modality.pictured`), else the first one that has
        (the 3D probe watching a needle whose tip tracker is the reference).

    Raises
    ------
    ConfigError
        ``name`` is not a device of the run with pictures (the error names those that have).
    ValueError
        No device has pictures (a force sensor alone): ``medvs run`` says so in a warning.

    Examples
    --------
    >>> from medvs.scenario.load import load_scenario
    >>> from medvs.sim.build import build
    >>> sim = build(load_scenario("scenarios/quickstart.yaml"))
    >>> video_device(sim.devices, sim.reference.name).name
    'device'
    """
    from ..errors import ConfigError, did_you_mean

    ref = devices[reference]
    pictured = [d for d in [ref, *(d for d in devices.values() if d is not ref)] if d.modality.pictured]
    names = [d.name for d in pictured]
    if name is None:
        if not pictured:
            raise ValueError(f"no device of this run has a picture to show (the reference '{ref.name}' is a "
                             f"{ref.modality.params.type}); add one with images, e.g. an endoscope or a probe")
        return pictured[0]
    if name not in names:
        raise ConfigError("--video-device", "", "a device of the scenario with pictures ("
                          f"{', '.join(names) or 'none has'})", name, did_you_mean(name, names))
    return devices[name]


def video_frame(log, device, row: int):
    """The frame of ``device`` at ``log`` row ``row``, for the video and the device's plots: acquired again
    at that tick's logged pose, with the instruments of its latest acquisition in the run
    (:func:`~medvs.sim.acquire.acquire`).

    At a tick where the device acquired in the run it is that acquisition, as the loop measured it
    (a rendered camera image is rendered again, a noisy device draws its noise again).
    """
    from ..sim.acquire import acquire

    k = int(round(float(log.t[row]) / device.clock.dt))
    return acquire(device, k, log.device_poses[device.name][row])


def write_video(log, devices, reference, path: Path, fps: float = 15.0, device=None):
    """Write the run as an MP4 (OpenCV, mp4v), sub-sampled to ``fps`` frames per second.

    Each frame is a device's :meth:`~medvs.modality.base.Modality.view` of its
    :func:`video_frame`, enlarged if small (:data:`~medvs.figures.views.VIEW_MIN_SIDE`),
    with time and ‖e‖ above it and the legend below. The device is ``device``
    (a name, ``--video-device``) or :func:`video_device`'s default, named in the title
    when the run has several. ``devices`` and ``reference`` are as for :func:`video_device`.

    Returns
    -------
    Path or None
        None when the run has no tick.

    Raises
    ------
    ConfigError, ValueError
        As :func:`video_device`.
    """
    import cv2

    if log.n == 0:
        return None
    shown = video_device(devices, reference, device)
    m = shown.modality
    step = max(1, int(round(1.0 / (shown.clock.dt * fps))))  # log rows are control ticks
    label = f"{shown.name}:   " if len(devices) > 1 else ""
    writer = None
    for row in range(0, log.n, step):
        rgb = m.view(video_frame(log, shown, row), shown.stack.features, shown.frame_star)
        img = compose(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), f"{label}t = {log.t[row]:.2f} s", m.view_scale(),
                      f"   |e| = {log.enorm[row]:.2e}")
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (img.shape[1], img.shape[0]))
        writer.write(img)
    if writer is not None:
        writer.release()
    return Path(path)
