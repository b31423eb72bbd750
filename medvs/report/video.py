"""video.mp4: what the reference device sees, with current (green) and desired (red) features overlaid."""
from __future__ import annotations

from pathlib import Path

__all__ = ["write_video"]


def write_video(log, sim, path: Path, fps: float = 15.0):
    """Write the run as an MP4 (OpenCV, mp4v), sub-sampled to ``fps`` frames per second.

    Each frame is the reference device's :meth:`~medvs.modality.base.Modality.view`
    of a fresh acquisition at the logged pose (a rendered camera image is
    rendered again; an ideal-mode camera draws its markers); time and ‖e‖ are
    printed on it.

    Returns
    -------
    Path or None
        None when the run has no tick.

    Raises
    ------
    ValueError
        When the reference device has no picture to show (a force sensor):
        ``medvs run`` then says so in a warning.
    """
    import cv2

    if log.n == 0:
        return None
    ref = sim.reference
    step = max(1, int(round(1.0 / (sim.dt * fps))))  # log rows are control ticks
    label = f"{ref.name} " if len(sim.devices) > 1 else ""
    writer = None
    for k in range(0, log.n, step):
        frame = ref.modality.acquire(log.cTo[k], float(log.t[k]))
        rgb = ref.modality.view(frame, ref.stack.features, ref.frame_star)
        if rgb is None:
            raise ValueError(f"device '{ref.name}' ({ref.modality.params.type}) has no picture to show; "
                             "make a device with images the reference (start.device)")
        img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (img.shape[1], img.shape[0]))
        cv2.putText(img, f"{label}t={log.t[k]:.2f}s |e|={log.enorm[k]:.2e}", (5, 15),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, "green: measured  red: desired", (5, img.shape[0] - 6),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        writer.write(img)
    if writer is not None:
        writer.release()
    return Path(path)
