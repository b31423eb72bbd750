"""Figures that explain themselves: no text cut off, one unit per panel, limits as lines, pictures in mm
with a legend naming only what is drawn."""
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from medvs import registry
from medvs.geometry import T_from_pose
from medvs.figures.views import DESIRED_BGR, MEASURED_BGR, VIEW_FONT, VIEW_MIN_SIDE, fit_lines
from medvs.figures.mpl import limit_lines, pyplot
from medvs.sim.log import Log
from shipped import SCENARIOS, shipped

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIOS.glob("*.yaml")))
def test_no_text_of_a_shipped_scenario_plot_is_cut_off(name):
    assert shipped(name).cut_texts == ()


def test_the_cut_text_check_finds_a_text_beyond_the_saved_file_and_skips_one_clipped_away(tmp_path):
    """The check behind cut_texts, on a figure saved as the plots are (at the file's dpi, not the figure's)."""
    from medvs.figures.mpl import figure
    from shipped import _checking_figures

    fig = figure(figsize=(4, 3))
    ax = fig.add_subplot()
    ax.set_title("inside")
    fig.text(0.98, 0.5, "past the right edge")  # starts inside, ends outside
    ax.text(5.0, 5.0, "clipped away", clip_on=True)  # far outside the axes (0–1): never shown
    found = []
    with _checking_figures(found):
        fig.savefig(tmp_path / "f.png", dpi=110)
    assert found == ["f.png: 'past the right edge'"]


def test_titles_with_long_overrides_are_wrapped_not_cut():
    """The title holds the --set overrides, of any length; the axes move left for a legend."""
    r = shipped("quickstart", "controller.lambda=0.5", "run.duration=1", "device.pixel_noise=0.3")
    assert r.code == 0 and r.cut_texts == ()


@pytest.fixture
def saved(monkeypatch):
    """The figures the plotting code saves, kept open to be read (save_figure is imported on each call)."""
    import medvs.figures.mpl as mpl
    import medvs.report.plots as plots

    figs = []

    def keep(fig, path, dpi=110):
        fig.canvas.draw()
        figs.append(fig)
        return path

    monkeypatch.setattr(mpl, "save_figure", keep)
    monkeypatch.setattr(plots, "save_figure", keep)
    yield figs
    for f in figs:
        pyplot().close(f)


# -- units -------------------------------------------------------------------------------------------
def test_every_feature_type_declares_a_unit_for_its_components():
    registry.load_all()
    for entry in registry.entries("feature"):
        units = entry.cls.units
        assert units and all(isinstance(u, str) for u in units), entry.name
        dim = entry.cls.__dict__.get("dim")
        if isinstance(dim, int):   # a fixed size: one unit each
            assert len(units) == dim, entry.name


def test_us_force_scanning_declares_newtons_and_radians():
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    path = ROOT / "scenarios" / "us_force_scanning.yaml"
    sim = build(load_scenario(path), path.parent, str(path))
    assert sim.stack.units == ["N", "rad", "rad"]


def _log(units, labels, e):
    log = Log(len(e), labels, 6, units=units)
    log.n = len(e)
    log.t = np.linspace(0, 1, len(e))
    log.e = np.asarray(e, float)
    log.enorm = np.linalg.norm(log.e, axis=1)
    return log


def test_the_error_plot_puts_each_unit_on_its_own_panel(saved, tmp_path):
    from medvs.report.plots import plot_error

    t = np.linspace(0, 1, 50)[:, None]
    e = np.hstack([-0.2 * np.exp(-5 * t), 0.04 * np.exp(-3 * t), 0.0 * t])   # N, rad, rad
    plot_error(_log(["N", "rad", "rad"], ["force_F", "probe_qual", "probe_theta"], e), "s", tmp_path / "e.png")
    axes = saved[0].axes
    assert [a.get_ylabel() for a in axes] == ["e (N)", "e (deg)", "‖e‖₂ / its largest"]
    assert [ln.get_label() for ln in axes[0].get_lines() if not ln.get_label().startswith("_")] == ["force_F"]
    # The radians are drawn in degrees: 0.04 rad is 2.29°, on an axis that reaches it.
    assert np.isclose(axes[1].get_lines()[0].get_ydata()[0], np.degrees(0.04))
    assert axes[1].get_ylim()[1] > np.degrees(0.04) and axes[1].get_ylim()[1] < 2 * np.degrees(0.04)
    # No norm mixes the units: one per unit, each over its own largest value (the zero one is not drawn).
    norms = axes[2].get_lines()
    assert [ln.get_label() for ln in norms] == ["‖e‖ in N", "‖e‖ in deg"]
    assert all(np.isclose(np.nanmax(ln.get_ydata()), 1.0) for ln in norms)


def test_one_unit_keeps_its_norm_and_draws_stop_error_as_a_line(saved, tmp_path):
    from medvs.report.plots import plot_error

    e = np.column_stack([np.geomspace(1e-2, 1e-6, 40), np.zeros(40)])
    plot_error(_log(["", ""], ["P1_x", "P1_y"], e), "s", tmp_path / "e.png", stop_error=1e-4)
    ax = saved[0].axes[-1]
    assert ax.get_ylabel() == "‖e‖₂ (no unit)"
    stop = [ln for ln in ax.get_lines() if ln.get_label() == "stop_error"]
    assert len(stop) == 1 and np.allclose(stop[0].get_ydata(), 1e-4)


# -- limits ------------------------------------------------------------------------------------------
def test_a_far_limit_is_a_line_named_at_the_edge_and_the_range_follows_the_data():
    fig = pyplot().figure()
    ax = fig.add_subplot()
    limit_lines(ax, [1.8, 2.0, 2.1], [(20.0, "max_force")], "N")
    lo, hi = ax.get_ylim()
    assert 1.7 < lo < 1.8 and 2.1 < hi < 2.2   # within 8 % of the 0.3 N span, not stretched to 20 N
    line, = ax.get_lines()
    assert np.allclose(line.get_ydata(), 20.0) and line.get_label() == "max_force"
    assert [t.get_text() for t in ax.texts] == ["max_force 20 N ↑"]
    pyplot().close(fig)


def test_a_near_limit_is_in_the_range():
    fig = pyplot().figure()
    ax = fig.add_subplot()
    limit_lines(ax, [0.0, 5.0], [(8.0, "max_force")], "N")
    assert ax.get_ylim()[1] > 8.0 and not ax.texts
    pyplot().close(fig)


def test_the_force_plot_follows_the_trace_not_the_limit(saved, tmp_path):
    from medvs.modality.sensor.force import ForceSensor, ForceSensorParams
    from medvs.phantom import load_phantom

    sensor = ForceSensor(ForceSensorParams(max_force=20.0), load_phantom("force_pad_soft"), np.random.default_rng(0))
    t = np.linspace(0, 5, 100)
    columns = np.column_stack([2.0 - 0.2 * np.exp(-10 * t), np.zeros_like(t)])
    sensor.plots("force", SimpleNamespace(t=t, n=len(t)), columns, [], None, "s", tmp_path, frame_at=None)
    ax = saved[0].axes[0]
    assert ax.get_ylim()[1] < 2.5 and any(np.allclose(ln.get_ydata(), 20.0) for ln in ax.get_lines())


# -- pictures ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def us3d():
    """A 3D probe over the lesion of lesion_gel, its target feature, and two acquisitions (at and off s*)."""
    from medvs.feature.ultrasound.volume import Us3dTargetFeature
    from medvs.modality.ultrasound.us3d import Us3d, Us3dParams
    from medvs.phantom import load_phantom

    ph = load_phantom("lesion_gel")
    probe = Us3d(Us3dParams(width=0.04, depth=0.04, elevation=0.03), ph, np.random.default_rng(0))
    f = Us3dTargetFeature(Us3dTargetFeature.Params(marker="lesion"), ph)
    cTo = T_from_pose([0.0, -0.002, 0.0], [np.pi / 2, 0.0, 0.0])
    star = probe.acquire(cTo, 0.0)
    off = probe.acquire(T_from_pose([0.004, 0.0, 0.0], [0, 0, 0]) @ cTo, 0.0)
    return probe, f, star, off, cTo


def _plot_bmode(probe, features, frame_star, poses, saved, tmp_path, frame_at=None):
    """``bmode.png`` of ``probe`` at ``poses``, its frames acquired there (or given by ``frame_at(row)``)."""
    log = SimpleNamespace(device_poses={"probe": np.array(poses)}, n=len(poses), t=np.arange(len(poses), dtype=float))
    probe.plots("probe", log, None, features, frame_star, "s", tmp_path,
                frame_at=frame_at or (lambda row: probe.acquire(poses[row], log.t[row])))
    fig = saved[-1]
    pictures = [a for a in fig.axes if a.images]
    legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    return fig, pictures, [t.get_text() for lg in legends for t in lg.get_texts()]


def test_the_3d_bmode_is_in_mm_of_the_probe_with_a_legend(us3d, saved, tmp_path):
    probe, f, star, off, cTo = us3d
    fig, pictures, legend = _plot_bmode(probe, [f], star, [off.cTo, cTo], saved, tmp_path)
    assert len(pictures) == 6
    for ax in pictures:
        assert ax.get_xlabel().endswith("(mm)") and ax.get_ylabel().endswith("(mm)")
    left, right, bottom, top = pictures[0].images[0].get_extent()
    assert np.isclose(right - left, 40.0, atol=1.0) and np.isclose(bottom - top, 40.0, atol=1.0)  # width, depth
    left, right, _, _ = pictures[1].images[0].get_extent()
    assert np.isclose(right - left, 30.0, atol=1.0)  # the z-y slice spans the elevation
    assert legend == ["measured", "desired"]
    assert "(red)" not in fig._suptitle.get_text() and "(green)" not in fig._suptitle.get_text()


@pytest.mark.parametrize("elevation", [0.03, 0.004])        # the fixture's probe; a thin one (8 voxels of z)
def test_the_3d_bmode_panels_have_no_text_over_another_or_beyond_the_figure(us3d, saved, tmp_path, elevation):
    """Each panel's title, axis labels in mm and ticks, the legend and the title: drawn (constrained layout)
    with no two texts overlapping and none cut by the figure's edge (the shipped plots' check)."""
    from shipped import _outside, _recording_texts

    probe, f, star, off, cTo = us3d
    if elevation != 0.03:
        from medvs.modality.ultrasound.us3d import Us3d, Us3dParams

        probe = Us3d(Us3dParams(width=0.04, depth=0.04, elevation=elevation), probe.phantom, None)
        star = probe.acquire(cTo, 0.0)
    fig, pictures, _ = _plot_bmode(probe, [f], star, [off.cTo, cTo], saved, tmp_path)
    assert len(pictures) == 6
    drawn = []
    with _recording_texts(drawn):
        fig.canvas.draw()
    assert _outside(drawn, 1.0) == []
    shown = [(text, bb) for text, bb, clip, _ in drawn if clip is None or bb.overlaps(clip)]
    assert len(shown) > 6 * 8                                    # titles, labels and ticks of six panels
    for i, (a, A) in enumerate(shown):
        for b, B in shown[i + 1:]:
            assert not A.shrunk(0.98, 0.9).overlaps(B.shrunk(0.98, 0.9)), (a, b)


def test_a_legend_does_not_name_a_colour_hidden_under_another(us3d, saved, tmp_path):
    probe, f, star, _, cTo = us3d
    _, _, legend = _plot_bmode(probe, [f], star, [cTo, cTo], saved, tmp_path)   # measured drawn over desired
    assert legend == ["measured"]


def test_each_3d_slice_is_named_over_its_own_column_with_its_axes_and_a_scale_bar():
    """A thin elevation (8 voxels of z against 80 of x, needle_steering_3dus' case): each slice's name is
    centred over it, within its column and the picture, on two lines when one does not fit; under each
    slice its axes and a bar of a round length, exact to a pixel."""
    import cv2

    from medvs.modality.ultrasound.us3d import AXES_BAND, SLICE_MIN_COLUMN, Us3d, Us3dParams
    from medvs.phantom import load_phantom

    probe = Us3d(Us3dParams(width=0.04, depth=0.03, elevation=0.004), load_phantom("lesion_gel"), None)
    frame = probe.acquire(T_from_pose([0.0, -0.002, 0.0], [np.pi / 2, 0.0, 0.0]), 0.0)
    slices = probe._slices(frame, [], None)
    slices["slice_zy"] = ("z-y, x = -34.5 mm, t = 36.0 s",) + slices["slice_zy"][1:]   # wider than its column
    view = probe._beside(slices)
    pictures = [rgb for _, rgb, _ in slices.values()]
    assert pictures[1].shape[1] == 32 < SLICE_MIN_COLUMN and pictures[2].shape[0] == 32
    widths = [max(p.shape[1], SLICE_MIN_COLUMN) for p in pictures]
    assert view.shape[1] == sum(widths) + 4 * (len(widths) - 1)
    top = view.shape[0] - AXES_BAND - max(p.shape[0] for p in pictures)
    assert top == 16 * 2 + 6                  # two lines in every view: a video's frames keep one size
    ink = np.all(view > 120, axis=-1)                             # the white text on the dark bands
    left = 0
    for (title, rgb, _), W in zip(slices.values(), widths):
        x0 = left + (W - rgb.shape[1]) // 2                       # the slice, centred in its column
        assert np.array_equal(view[top:top + rgb.shape[0], x0:x0 + rgb.shape[1]], rgb)
        rows, cols = np.nonzero(ink[:top, left:left + W])
        assert cols.min() > 0 and cols.max() < W - 1 and rows.max() < top - 1    # inside the column and band
        assert abs((cols.min() + cols.max()) / 2 - W / 2) <= 2                   # centred over the slice
        lines = len(fit_lines(title, W - 8, ", "))
        assert lines == (2 if title.startswith("z-y") else 1)
        assert all(cv2.getTextSize(line, *VIEW_FONT, 1)[0][0] <= W - 8 for line in fit_lines(title, W - 8, ", "))
        inked = np.unique(rows)
        assert 1 + np.count_nonzero(np.diff(inked) > 1) == lines                 # its lines of ink
        below = view[top + rgb.shape[0]:top + rgb.shape[0] + AXES_BAND, left:left + W]
        assert np.all(view[top + rgb.shape[0] + AXES_BAND:, left:left + W] == 30)  # nothing further down
        n, mm_per_px = _bar(below), probe.view_scale()[0]
        assert any(abs(n * mm_per_px - m) <= mm_per_px for m in (1, 2, 5, 10, 20)) and 4 < n < W - 54
        left += W + 4
    assert left - 4 == view.shape[1]
    assert not ink[:, sum(widths[:1]):sum(widths[:1]) + 4].any()              # no text in the gaps


def _bar(band):
    """Length (px) of the longest horizontal run of the views' white (235) on two rows at once in ``band``."""
    white = np.all(band == 235, axis=-1)
    both = white[1:] & white[:-1]
    best = 0
    for row in both:
        run = 0
        for on in row:
            run = run + 1 if on else 0
            best = max(best, run)
    return best


def test_fit_lines_breaks_and_cuts_what_would_overflow():
    import cv2

    width = 60
    lines = fit_lines("z-y | x = -34.5 mm", width, " | ")
    assert lines[0] == "z-y" and lines[1].endswith("...")
    assert all(cv2.getTextSize(line, *VIEW_FONT, 1)[0][0] <= width for line in lines)


def test_the_2d_bmode_cuts_no_label_and_is_in_mm():
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    r = shipped("us_lesion_positioning")
    assert not [c for c in r.cut_texts if c.startswith("bmode")]
    assert (r.folder / "plots" / "bmode.png").is_file()
    path = SCENARIOS / "us_lesion_positioning.yaml"
    scn = load_scenario(path, [])
    probe = next(iter(build(scn, path.parent, str(path)).devices.values())).modality
    frame = probe.acquire(scn.start.cMo.T(), 0.0)
    (_, rgb, (left, right, bottom, top), xlabel, ylabel), = probe.panels(frame, [], None)
    H, W = rgb.shape[:2]
    mm = probe.params.pixel_size * 1e3
    # The extent spans the image in mm: in m it would be 1e-3 of this, in px 1/mm of it.
    assert (right - left, bottom - top) == pytest.approx((W * mm, H * mm), rel=1e-9)
    assert xlabel.endswith("(mm)") and ylabel.endswith("(mm)")


def test_a_long_video_title_keeps_its_error_norm():
    import cv2

    from medvs.figures.views import fit_line

    tail = "   |e| = 1.23e-04"
    line = fit_line("a_probe_with_a_long_name:   t = 12.34 s", 200, tail)
    assert line.endswith("..." + tail)
    assert cv2.getTextSize(line, *VIEW_FONT, 1)[0][0] <= 200
    assert fit_line("t = 0.00 s", 400, tail) == "t = 0.00 s" + tail


def test_the_video_legend_names_only_the_colours_drawn():
    from medvs.report.video import BAND, compose

    img = np.full((120, 160, 3), 100, np.uint8)
    img[50:53, 40:80] = MEASURED_BGR
    out = compose(img, "t = 0 s")
    legend = out[-BAND:].astype(int)

    def has(c):
        return np.any(np.all(np.abs(legend - np.array(c)) <= 10, axis=-1))

    assert has(MEASURED_BGR) and not has(DESIRED_BGR)


def test_a_snapshot_view_is_enlarged_with_a_legend(tmp_path):
    import cv2

    from medvs.cli import main
    from medvs.report.video import BAND

    assert main(["snapshot", str(ROOT / "scenarios" / "us_lesion_positioning.yaml"), "--out", str(tmp_path / "snap")]) == 0
    view = cv2.imread(str(tmp_path / "snap" / "view.png"))
    raw = np.load(tmp_path / "snap" / "bmode.npy")
    assert max(view.shape[:2]) >= VIEW_MIN_SIDE > max(raw.shape)        # enlarged by a whole factor
    assert view.shape[0] - 2 * BAND in {k * raw.shape[0] + d for k in range(2, 5) for d in (0, 1)}
    legend = view[-BAND:].astype(int)
    for colour in (MEASURED_BGR, DESIRED_BGR):   # the start: both outlines drawn, both named
        assert np.any(np.all(np.abs(legend - np.array(colour)) <= 10, axis=-1))


# -- the needle's target -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def needle_sim():
    """needle_steering_3dus built, and its probe's first acquisition (with the needle in the volume)."""
    from medvs.report.snapshot import snapshot_frames
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    path = ROOT / "scenarios" / "needle_steering_3dus.yaml"
    sim = build(load_scenario(path), path.parent, str(path))
    return sim, snapshot_frames(sim.devices, sim.world)["probe"]


def _colour_mask(rgb, bgr, tol=40):
    return np.all(np.abs(rgb.astype(int) - np.array(bgr[::-1])) <= tol, axis=-1)


def test_the_needle_target_is_a_ring_of_its_radius_in_its_own_colour(needle_sim):
    from medvs.figures.views import TARGET_BGR

    sim, frame = needle_sim
    d = sim.devices["probe"]
    f = d.stack.features[0]
    c, r = f.target.sphere(frame)
    assert np.isclose(r, 2.5e-3, rtol=0.25)                      # the 2.5 mm sphere, from its voxels
    tip = f.needle(frame)[0]
    assert np.linalg.norm(c - tip) > 0.05                         # at the start: far apart, so not confused
    title, rgb, _ = d.modality._slices(frame, d.stack.features, d.frame_star)["slice_xy"]
    scale = rgb.shape[1] / frame.shape[2]                          # px per voxel
    u, v, _ = frame.to_voxels(c[None])[0]
    cx, cy, R = (u + 0.5) * scale - 0.5, (v + 0.5) * scale - 0.5, r / frame.voxel_size * scale
    cyan = _colour_mask(rgb, TARGET_BGR)
    yy, xx = np.nonzero(cyan)
    dist = np.hypot(xx - cx, yy - cy)
    assert len(dist) > 2 * np.pi * R                               # a whole ring, 2 px thick
    assert np.all(np.abs(dist - R) <= 2.5)                         # at the target's radius, and nowhere else
    # The tip's cross is the measured colour, not the target's.
    ut, vt, _ = frame.to_voxels(tip[None])[0]
    tx, ty = int(round((ut + 0.5) * scale - 0.5)), int(round((vt + 0.5) * scale - 0.5))
    around = (slice(max(ty - 3, 0), ty + 4), slice(max(tx - 3, 0), tx + 4))
    assert _colour_mask(rgb, MEASURED_BGR)[around].any() and not cyan[around].any()


def test_the_needle_bmode_legend_names_the_target(needle_sim, saved, tmp_path):
    from medvs.sim.acquire import acquire

    sim, frame = needle_sim
    d = sim.devices["probe"]
    # The frames of the one acquisition path: the needle the probe saw at tick 0 is in them.
    _, _, legend = _plot_bmode(d.modality, d.stack.features, d.frame_star, [frame.cTo, frame.cTo], saved, tmp_path,
                               lambda row: acquire(d, 0, frame.cTo))
    assert legend == ["measured", "target"]


def test_the_video_shows_the_probe_when_the_reference_has_no_picture(needle_sim):
    from medvs.figures.views import TARGET_BGR
    from medvs.report.video import compose, video_device, video_frame

    sim, frame = needle_sim
    assert sim.reference.name == "tip" and sim.reference.modality.view(None, [], None) is None
    log = SimpleNamespace(device_poses={"tip": np.eye(4)[None], "probe": frame.cTo[None]}, t=np.zeros(1))
    shown = video_device(sim.devices, sim.reference.name)
    assert shown.name == "probe"
    rgb = shown.modality.view(video_frame(log, shown, 0), shown.stack.features, shown.frame_star)
    legend = compose(rgb[..., ::-1].copy(), "t = 0 s")[-24:]
    assert _colour_mask(legend, TARGET_BGR[::-1], 10).any()       # BGR picture: the legend's cyan key


def test_the_needle_plot_marks_the_tip_at_the_end_apart_from_the_target(needle_sim, saved, tmp_path):
    sim, _ = needle_sim
    tip = sim.reference
    k = 20
    z = np.linspace(-0.01, -0.08, k)
    wTc = np.tile(np.eye(4), (k, 1, 1))
    wTc[:, 0, 3], wTc[:, 2, 3] = np.linspace(0, 0.012, k), z
    cTo = np.linalg.inv(wTc)                                      # phantom frame = world frame
    log = SimpleNamespace(n=k, t=np.linspace(0, 1, k), wTc=wTc, cTo=cTo, u=np.zeros((k, 2)))
    tip.modality.plots("tip", log, None, tip.stack.features, tip.frame_star, "s", tmp_path, frame_at=None)
    ax = saved[-1].axes[0]
    end, = [ln for ln in ax.get_lines() if ln.get_label() == "tip at the end"]
    assert np.allclose([end.get_xdata()[0], end.get_ydata()[0]], [12.0, -80.0])
    assert "target" in [t.get_text() for t in ax.get_legend().get_texts()]


# -- scale bars --------------------------------------------------------------------------------------
def _bar_px(framed):
    """Length (px) of the longest run of the bar's white in the legend band, on two rows at once."""
    from medvs.report.video import BAND

    return _bar(framed[-BAND:])


@pytest.mark.parametrize("scenario, device, key", [("us_lesion_positioning", "device", "view"),
                                                   ("needle_steering_3dus", "probe", "slice_xy"),
                                                   ("slice_rods_ibvs", "ct", "view")])
def test_a_framed_view_has_a_scale_bar_of_its_pixel_size(scenario, device, key):
    from medvs.report.snapshot import snapshot_frames
    from medvs.report.video import compose
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    path = ROOT / "scenarios" / f"{scenario}.yaml"
    sim = build(load_scenario(path), path.parent, str(path))
    d = sim.devices[device]
    frame = snapshot_frames(sim.devices, sim.world)[device]
    picture = d.modality.views(frame, d.stack.features, d.frame_star)[key]
    mm_per_px, note = d.modality.view_scale()
    # The pixel size against the device's field of view: its width (mm) spans the picture's columns.
    assert np.isclose(mm_per_px * picture.shape[1], d.modality.params.width * 1e3, atol=2 * mm_per_px)
    framed = compose(picture[..., ::-1].copy(), "t", (mm_per_px, note))
    k = -(-VIEW_MIN_SIDE // max(picture.shape[:2]))            # compose's enlargement
    px_mm = mm_per_px / k                                       # mm per pixel of the framed picture
    bar_mm = _bar_px(framed) * px_mm
    exponent = np.floor(np.log10(bar_mm))
    m = min((1, 2, 5, 10), key=lambda m: abs(bar_mm / 10 ** exponent - m))
    assert abs(bar_mm - m * 10 ** exponent) < 1.5 * px_mm         # a round length, to a pixel
    # The longest round length in a quarter of the width: the next one (×2 or ×2.5) would not fit.
    assert _bar_px(framed) <= framed.shape[1] / 4 + 1 < {1: 2, 2: 2.5, 5: 2, 10: 2}[m] * _bar_px(framed)


def test_the_endoscope_view_gives_its_focal_length_and_field_of_view_not_a_bar():
    from medvs.report.video import compose
    from medvs.scenario.load import load_scenario
    from medvs.sim.build import build

    path = ROOT / "scenarios" / "quickstart.yaml"
    sim = build(load_scenario(path), path.parent, str(path))
    cam = sim.reference.modality.camera
    mm_per_px, note = sim.reference.modality.view_scale()
    assert mm_per_px is None
    fov = np.degrees(2 * np.arctan(cam.width / (2 * cam.fx)))
    assert note == f"f = {cam.fx:.0f} px, FOV {fov:.0f} x {np.degrees(2 * np.arctan(cam.height / (2 * cam.fy))):.0f} deg"
    assert 50 < fov < 60                                        # quickstart: 320 px at f = 300 px
    framed = compose(np.full((cam.height, cam.width, 3), 200, np.uint8), "t", (mm_per_px, note))
    assert _bar_px(framed) < 20                                 # text, no bar


# -- comparison and velocity plots -------------------------------------------------------------------
def _compare_rows(names):
    return [{"controller": n, "rms_error": 0.01 * (i + 1), "rms_error_std": 0.0, "rms_error_mm": 2.0 * (i + 1),
             "rms_error_mm_std": 0.1} for i, n in enumerate(names)]


@pytest.mark.parametrize("units, label, k", [(["m", "m", "m"], "‖e‖₂ (mm)", 1e3),
                                             (["N", "rad", "rad"], "‖e‖₂ mixing N, rad (SI values, no unit)", 1.0)])
def test_the_comparison_plots_mm_and_names_the_unit_of_e(saved, tmp_path, units, label, k):
    from medvs.comparison import write_plot

    t = np.linspace(0, 10, 50)
    curves = {n: (t, 0.01 * np.exp(-t), 5.0 * np.exp(-t), units) for n in ("p", "pi")}
    write_plot(_compare_rows(["p", "pi"]), curves, "s", 5.0, tmp_path / "c.png")
    ax_mm, ax_e, bars = saved[-1].axes
    assert ax_mm.get_ylabel() == "3D position error (mm)" and np.allclose(ax_mm.get_lines()[0].get_ydata(), 5 * np.exp(-t))
    assert ax_e.get_ylabel() == label and np.allclose(ax_e.get_lines()[0].get_ydata(), 0.01 * k * np.exp(-t))
    assert bars.get_ylabel() == "RMS 3D position error (mm)"
    assert [p.get_height() for p in bars.patches] == [2.0, 4.0]    # the mm, not the feature-unit RMS
    assert "feature units" not in " ".join(a.get_ylabel() for a in saved[-1].axes)


def _velocity_log(k=40):
    t = np.linspace(0, 2, k)
    u = np.zeros((k, 6))
    u[:, 0], u[:, 4] = 0.03 * np.exp(-t), 0.2 * np.exp(-t)         # 30 mm/s and 0.2 rad/s at the start
    v = u.copy()
    v[:, 0] *= 1.5                                                  # a device off the effector: faster
    return SimpleNamespace(t=t, u=u, v=v)


def test_velocity_limits_are_drawn_on_the_effector_speed_they_cap(saved, tmp_path):
    from medvs.report.plots import plot_velocity

    log = _velocity_log()
    plot_velocity(log, "s", tmp_path / "v.png", (0.05, None))
    axes = saved[-1].axes
    assert len(axes) == 3                                           # the twist (2) and |v| alone: ω not limited
    for ax in axes[:2]:                                             # no limit on the device twist
        assert not [ln for ln in ax.get_lines() if ln.get_label().startswith("max_")]
    speed, limit = axes[2].get_lines()
    assert np.allclose(speed.get_ydata(), np.linalg.norm(log.u[:, :3], axis=1) * 1e3)
    assert limit.get_label() == "max_linear_velocity" and np.allclose(limit.get_ydata(), 50.0)
    assert axes[2].get_ylabel() == "|v| (mm/s)"


def test_velocity_without_limits_draws_the_twist_only(saved, tmp_path):
    from medvs.report.plots import plot_velocity

    plot_velocity(_velocity_log(), "s", tmp_path / "v.png")
    assert [a.get_ylabel() for a in saved[-1].axes] == ["linear (mm/s)", "angular (deg/s)"]
