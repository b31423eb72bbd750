"""Figure of docs/scenarios/endoscope_specular_highlights.md: what the tip sees when the highlight bites a
dot, the naive colour threshold's dots, and the robust segmentation's dots and highlight mask.

Run from the repository root: ``python docs/images/endoscope_specular_highlights/make_masks.py``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import medvs
from medvs.geometry import T_from_pose
from medvs.modality.camera.endoscope import Endoscope
from medvs.modality.camera.extract import MarkerTracker
from medvs.phantom import load_phantom

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
DOT = (30, 30, 45)


def view():
    """The lit image at the pose along the start → desired path where the highlight is nearest a dot's
    edge, with its true dot pixels: ``(image, uv_true)``."""
    model = medvs.load(ROOT / "scenarios" / "endoscope_specular_highlights.yaml").model
    ph = load_phantom("wet_mucosa")
    best = None
    for ty in np.arange(-11.0, 0.1, 0.5):
        cam = Endoscope(model.device, ph, np.random.default_rng(0))
        cTo = T_from_pose([0.0, ty * 1e-3, 0.05], [np.pi, 0, 0])
        image = cam.acquire(cTo, 0.0).image
        core = np.argwhere(image.min(axis=2) >= 240)
        if not len(core):
            continue
        uv = cam.camera.project(ph.points @ cTo[:3, :3].T + cTo[:3, 3])
        gap = np.abs(np.linalg.norm(uv - core.mean(axis=0)[::-1], axis=1).min() - 6.0)
        if best is None or gap < best[0]:
            best = (gap, image, uv)
    return best[1], best[2]


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    image, uv_true = view()
    ph = load_phantom("wet_mucosa")
    front = np.ones(len(uv_true), bool)
    naive, robust = (MarkerTracker(ph, 0.0, None, extraction=e) for e in ("naive", "robust"))
    (un, vn, _), (ur, vr, _) = naive.extract(image, uv_true, front), robust.extract(image, uv_true, front)
    rgb_robust = np.zeros_like(image)
    rgb_robust[..., 2] = robust._mask(image, DOT)
    rgb_robust[..., 0] = robust._maps.highlight
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    panels = [(image, "what the tip sees (lit, textured, noisy)"),
              (np.dstack([naive._mask(image, DOT)] * 3), f"naive: flat colour ±10 — {vn.sum()} of 4 dots"),
              (rgb_robust, f"robust: dark ink (blue), highlight (red) — {vr.sum()} of 4 dots")]
    for ax, (im, title) in zip(axes, panels):
        ax.imshow(im)
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax, uv, seen in ((axes[1], un, vn), (axes[2], ur, vr)):
        ax.plot(*uv[seen].T, "+", color="lime", ms=10, mew=1.5)
    axes[0].plot(*uv_true.T, "o", mfc="none", color="yellow", ms=14, mew=0.8)
    fig.text(0.5, 0.02, "yellow circles: the dots' true projections; green crosses: centroids found", ha="center",
             fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(HERE / "masks.png", dpi=110)


if __name__ == "__main__":
    main()
