"""report.html: one self-contained page of a results folder (``medvs report``).

The page needs no network and no other file: every picture is a ``data:`` URI,
the style is inline, and there is no script. It reads what a run, a
comparison, a snapshot or an analysis wrote (docs/report.md lists what goes in).
A page medvs wrote carries :data:`GENERATOR`; any other ``report.html`` is never
replaced.
"""
from __future__ import annotations

import base64
import csv
import html
import json
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..errors import ConfigError
from ..status import FAILED
from .folder import MARKER, slug

__all__ = ["write_report", "render", "GENERATOR", "VIDEO_MAX_BYTES", "VIDEO_MAX_FRAMES", "STRIP_FRAMES"]

#: Marks a page as medvs's own: only such a file is replaced.
GENERATOR = '<meta name="generator" content="medvs report">'
#: A video larger than this (bytes, as embedded) is left out of the page; its strip of frames stays.
VIDEO_MAX_BYTES = 20 * 2**20
#: A timeseries.csv up to this size (bytes) is embedded as a download link.
CSV_MAX_BYTES = 5 * 2**20
#: Frames of the embedded video at most: a longer video keeps every k-th frame (VP8 takes 15-35 ms a frame).
VIDEO_MAX_FRAMES = 240
#: Frames in the strip drawn from a video, first to last, evenly spaced.
STRIP_FRAMES = 6
_STRIP_HEIGHT = 300  # px of each frame in the strip

#: What a student should read in each figure, by file stem (a device's plot has ``_<device>`` after it).
CAPTIONS = {
    "error_norm": "Feature error e = s − s* against time, one panel per unit of the task's components; the "
                  "bottom panel is its norm ‖e‖₂ on a log scale (with several units, each unit's norm over its "
                  "own largest value, since newtons and radians do not add). A straight falling line there is an "
                  "exponential decrease, e ≈ e₀ exp(−λt) for the proportional law; the dashed red line, when "
                  "there is one, is run.stop_error, under which the run counts as converged.",
    "image_trajectories": "Where the features moved in the image (pixels), from their start (circle) to their "
                          "desired place s* (cross). Image-based laws draw nearly straight lines here.",
    "velocity": "The velocity the controller commanded, in the device frame: linear part in mm/s, angular "
                "in deg/s. It shrinks with the error; a spike means a large error or a badly conditioned "
                "interaction matrix. Under a robot's speed limits, extra panels show the capped speeds.",
    "trajectory_3d": "The device's path in space, from its start to the desired pose, with the phantom "
                     "(world frame, mm). A path much longer than the straight line is a detour in 3D.",
    "bmode": "What the ultrasound probe saw (B-mode, mm of the probe frame) at the first and at the last "
             "tick, with the features drawn as the legend says.",
    "slice": "The CT/MRI slice at the first and at the last tick, with the features drawn and the paths "
             "of the measured points.",
    "bscan": "The OCT B-scan at the first and at the last tick, with the features drawn (mm of the OCT frame).",
    "force": "The contact force the sensor measured against time, with its desired value and its limit.",
    "needle": "The needle tip's path in two orthogonal planes with the target, the target's distance in the "
              "tip frame, and the bevel angle.",
    "mosaic": "The confocal mosaic at the measured positions beside the true coverage of the tissue.",
    "scan_path": "The probe's path over the tissue, measured and true.",
    "comparison": "One line per controller. Top: the true 3D position error of the reference device (mm, log "
                  "scale, first seed); below: the measured feature error ‖e‖₂. Right: the RMS 3D error over "
                  "the steady window (grey band), with its spread over the seeds. Lower is better.",
    "sensitivity": "The loop's sensitivity |S| per controller against frequency: below 0 dB a disturbance "
                   "at that frequency is attenuated, above it amplified; the marks are the physiological "
                   "motion's harmonics.",
    "lyapunov": "The stability condition along the run: the smallest eigenvalue of the symmetric part of "
                "L̂⁺L for each choice of L̂. Above 0 the proportional law is locally stable there.",
}
_ORDER = list(CAPTIONS)

#: A metric's unit, by the end of its name (longest first).
_UNITS = (("_mm_s", "mm/s"), ("_deg_s", "deg/s"), ("_1_m", "1/m"), ("_mm", "mm"), ("_deg", "deg"),
          ("_hz", "Hz"), ("_s", "s"))
_FEATURE_UNIT = "features' units"

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;background:#f6f8fa;color:#1f2328}
main{max-width:1100px;margin:0 auto;padding:24px 32px 48px;background:#fff;min-height:100vh}
h1{font-size:1.7em;margin:0 0 4px}h2{font-size:1.25em;margin:32px 0 8px;border-bottom:1px solid #d0d7de;
padding-bottom:4px}.sub{color:#59636e;margin:0 0 16px}
.status{display:inline-block;padding:8px 16px;border-radius:8px;color:#fff;font-size:1.3em;font-weight:600}
.detail{margin:8px 0 0;font-size:1.05em}.ok{background:#1a7f37}.done{background:#0969da}
.failed{background:#cf222e}.error{background:#82071e}.other{background:#59636e}
.cell-ok{color:#1a7f37;font-weight:600}.cell-failed{color:#cf222e;font-weight:600}
.warn{background:#fff8c5;border:1px solid #d4a72c;border-radius:6px;padding:8px 12px;margin:12px 0}
table{border-collapse:collapse;margin:8px 0;font-size:.95em}th,td{padding:4px 10px;text-align:left;
border-bottom:1px solid #eaeef2}th{background:#f6f8fa}td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr:nth-child(even) td{background:#fbfcfd}
figure{margin:16px 0;padding:12px;border:1px solid #d0d7de;border-radius:8px}
figure img,figure video{max-width:100%;height:auto;display:block;margin:0 auto}
figcaption{margin-top:8px;color:#383f47;font-size:.95em}figcaption b{color:#1f2328}
details{margin:8px 0}summary{cursor:pointer;font-weight:600}
pre{background:#f6f8fa;padding:12px;border-radius:6px;overflow:auto;font-size:.85em;max-height:600px}
code{background:#eff1f3;padding:1px 4px;border-radius:4px}
footer{margin-top:40px;color:#59636e;font-size:.85em}
"""


def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def _status_class(status: str) -> str:
    if status == "error":
        return "error"
    if status in FAILED:
        return "failed"
    return {"converged": "ok", "completed": "done"}.get(status, "other")


def _image(path: Path, alt: str):
    """``<img>`` of ``path`` as a data URI, or None when it does not decode (a truncated PNG)."""
    import cv2
    import numpy as np

    data = path.read_bytes()
    if cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) is None:
        return None
    kind = "jpeg" if path.suffix.lower() in (".jpg", ".jpeg") else "png"
    return f'<img alt="{_esc(alt)}" src="data:image/{kind};base64,{base64.b64encode(data).decode()}">'


def _key(stem: str):
    """The :data:`CAPTIONS` key of a figure's file stem, or None; a device's plot is ``<key>_<device>``."""
    return next((k for k in sorted(CAPTIONS, key=len, reverse=True) if stem == k or stem.startswith(k + "_")), None)


def _figure(path: Path, title: str, caption: str = "", folder: Path | None = None) -> str:
    img = _image(path, title)
    name = path.relative_to(folder).as_posix() if folder else path.name
    if img is None:
        return f'<p class="warn">{_esc(name)} is not a picture that can be read; left out.</p>'
    return (f"<figure>{img}<figcaption><b>{_esc(title)}</b> <code>{_esc(name)}</code>"
            f"{'<br>' + _esc(caption) if caption else ''}</figcaption></figure>")


def _figures(paths, folder: Path) -> str:
    """The figures in :data:`CAPTIONS`' order, each titled by its name (and device), then the others."""
    keys = {p: _key(p.stem) for p in paths}
    parts = []
    for p in sorted(paths, key=lambda p: (_ORDER.index(keys[p]) if keys[p] else len(_ORDER), p.as_posix())):
        key = keys[p]
        device = p.stem[len(key) + 1:] if key and p.stem != key else None
        title = (key or p.stem).replace("_", " ") + (f" ({device})" if device else "")
        parts.append(_figure(p, title, CAPTIONS.get(key, ""), folder))
    return "\n".join(parts)


def _unit(key: str) -> str:
    if "feature_error" in key or key in ("tracking_rms_error", "tracking_max_error"):
        return _FEATURE_UNIT
    return next((u for end, u in _UNITS if key.endswith(end)), "")


def _value(x) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, (list, tuple)):
        return ", ".join(_value(v) for v in x)
    return str(x)


def _metric_rows(metrics: dict, prefix: str = "") -> list:
    """``(name, value, unit)`` of every metric but the status, nested dicts flattened (``robot_info.spins``)."""
    rows = []
    for k, v in metrics.items():
        if not prefix and k in ("status", "status_detail", "warnings"):
            continue
        if isinstance(v, dict):
            rows += _metric_rows(v, f"{prefix}{k}.")
        else:
            rows.append((prefix + k, _value(v), _unit(k)))
    return rows


def _table(head, rows, classes=None) -> str:
    """An HTML table; ``classes[i][j]`` is the class of cell (i, j) when given."""
    th = "".join(f"<th>{_esc(h)}</th>" for h in head)
    body = []
    for i, r in enumerate(rows):
        cells = []
        for j, c in enumerate(r):
            cls = classes[i][j] if classes else ""
            cells.append(f'<td class="{cls}">{_esc(c)}</td>' if cls else f"<td>{_esc(c)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _status_block(status: str, detail: str) -> str:
    return (f'<div class="status {_status_class(status)}">status: {_esc(status)}</div>'
            f'<p class="detail">{_esc(detail)}</p>')


def _details(summary: str, text: str) -> str:
    return f"<details><summary>{_esc(summary)}</summary><pre>{_esc(text)}</pre></details>"


def _strip(frames) -> bytes:
    """PNG of ``frames`` (BGR, the first one's shape) side by side, in rows of three."""
    import cv2
    import numpy as np

    h, w = _STRIP_HEIGHT, max(1, round(frames[0].shape[1] * _STRIP_HEIGHT / frames[0].shape[0]))
    tiles = [cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames]
    tiles += [np.full_like(tiles[0], 255)] * (-len(tiles) % 3)  # a last row as wide as the others
    gap_v, gap_h = np.full((h, 8, 3), 255, np.uint8), np.full((8, 3 * w + 16, 3), 255, np.uint8)
    rows = [np.hstack([tiles[k], gap_v, tiles[k + 1], gap_v, tiles[k + 2]]) for k in range(0, len(tiles), 3)]
    return cv2.imencode(".png", np.vstack([x for r in rows for x in (r, gap_h)][:-1]))[1].tobytes()


@contextmanager
def _quiet_stderr():
    """File descriptor 2 sent to /dev/null: what a C library prints there cannot be caught otherwise."""
    sys.stderr.flush()
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def _read_video(path: Path, embed: bool) -> dict:
    """One pass over the video at ``path``, one frame in memory at a time.

    Returns ``strip`` (the :data:`STRIP_FRAMES` frames, first to last, evenly spaced), ``webm``
    (every ``k``-th frame at 1/k the rate, as WebM VP8: browsers do not play video.mp4's MPEG-4
    part 2; ``b""`` unless ``embed`` or when the writer does not open), ``frames``, ``fps``, ``k``.
    """
    import cv2
    import numpy as np

    cap = cv2.VideoCapture(str(path))
    n, fps = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), cap.get(cv2.CAP_PROP_FPS) or 15.0
    k = max(1, -(-n // VIDEO_MAX_FRAMES))
    wanted = set(np.linspace(0, max(n - 1, 0), STRIP_FRAMES).round().astype(int).tolist())
    strip, writer, opened, i, last = [], None, False, 0, None
    with tempfile.TemporaryDirectory(prefix="medvs-report-") as d:
        webm = os.path.join(d, "video.webm")
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                if i in wanted:
                    strip.append(frame)
                if embed and i % k == 0:
                    if writer is None:
                        with _quiet_stderr():  # FFmpeg's WebM has no fourcc tags: OpenCV says it falls back
                            writer = cv2.VideoWriter(webm, cv2.VideoWriter_fourcc(*"VP80"), fps / k,
                                                     (frame.shape[1], frame.shape[0]))
                        opened = writer.isOpened()
                    writer.write(frame)
                i, last = i + 1, frame
        finally:
            cap.release()
            if writer is not None:
                writer.release()
        if last is not None and i - 1 not in wanted:
            strip = strip[:STRIP_FRAMES - 1] + [last]  # a wrong frame count in the file: still end on the last
        data = Path(webm).read_bytes() if opened else b""
    return {"strip": strip, "webm": data, "frames": i, "fps": fps, "k": k}


def _video_section(folder: Path) -> str:
    path = folder / "video.mp4"
    if not path.is_file():
        return ("<p>This folder has no video. <code>medvs run --video</code> records what the reference device "
                "sees (a device without pictures, such as a force sensor, has none to record).</p>")
    size = path.stat().st_size
    v = _read_video(path, size <= VIDEO_MAX_BYTES)
    if not v["frames"]:
        return "<p class=\"warn\">video.mp4 holds no frame that can be read.</p>"
    parts = []
    if v["webm"] and len(v["webm"]) <= VIDEO_MAX_BYTES:
        kept = f", one frame in {v['k']} kept" if v["k"] > 1 else ""
        import cv2

        # The first frame as the poster: a video not yet played shows it, not an empty box.
        poster = base64.b64encode(cv2.imencode(".jpg", v["strip"][0])[1].tobytes()).decode()
        parts.append(f'<figure><video controls loop muted preload="metadata" '
                     f'poster="data:image/jpeg;base64,{poster}" '
                     f'src="data:video/webm;base64,{base64.b64encode(v["webm"]).decode()}"></video>'
                     f"<figcaption><b>video</b> <code>video.mp4</code>, {v['frames']} frames at {v['fps']:g} fps, "
                     f"re-encoded here as WebM (VP8), which every browser plays{kept}.</figcaption></figure>")
    else:
        parts.append(f"<p>video.mp4 ({size / 2**20:.1f} MB) is too large to embed here (over "
                     f"{VIDEO_MAX_BYTES // 2**20} MB); it stays in the results folder.</p>")
    strip = base64.b64encode(_strip(v["strip"])).decode()
    parts.append(f'<figure><img alt="frames of the video" src="data:image/png;base64,{strip}">'
                 f"<figcaption><b>frames of the video</b> {len(v['strip'])} of its {v['frames']} frames, evenly "
                 f"spaced from the first (top left) to the last (bottom right).</figcaption></figure>")
    return "\n".join(parts)


def _download(path: Path, mime: str, data: bytes | None = None) -> str:
    """A download link of the file at ``path`` (or of ``data`` under its name), unless over :data:`CSV_MAX_BYTES`."""
    size = path.stat().st_size if data is None else len(data)
    if size > CSV_MAX_BYTES:
        return f"<li><code>{_esc(path.name)}</code> ({size / 2**20:.1f} MB): in the results folder, too large to embed</li>"
    uri = f"data:{mime};base64,{base64.b64encode(path.read_bytes() if data is None else data).decode()}"
    return f'<li><a download="{_esc(path.name)}" href="{uri}">{_esc(path.name)}</a> ({size / 1024:.0f} KB)</li>'


def _run_body(folder: Path, metrics: dict) -> tuple:
    import yaml

    resolved = folder / "scenario.resolved.yaml"
    text = resolved.read_text() if resolved.is_file() else ""
    scn = yaml.safe_load(text) if text else {}
    scn = scn if isinstance(scn, dict) else {}
    name = scn.get("name") or folder.name
    parts = [_status_block(metrics.get("status", "?"), metrics.get("status_detail", ""))]
    for w in metrics.get("warnings", []):
        parts.append(f'<p class="warn">warning: {_esc(w)}</p>')
    parts.append("<h2>Metrics</h2><p>From <code>metrics.json</code>; docs/results.md says how each is computed. "
                 "Feature errors are in the features' own SI units, which the error plot names (none for "
                 "normalised image coordinates).</p>")
    rows = _metric_rows(metrics)
    parts.append(_table(["metric", "value", "unit"], [r for r in rows if r[1] != "—"]))
    if undefined := [r[0] for r in rows if r[1] == "—"]:
        parts.append(f"<p>Not defined for this run: {_esc(', '.join(undefined))}.</p>")
    plots = sorted((folder / "plots").glob("*.png")) if (folder / "plots").is_dir() else []
    why = ("the run ended before its first tick, with nothing to plot" if metrics.get("iterations") == 0
           else "output.plots: false")
    parts.append("<h2>Plots</h2>" + (_figures(plots, folder) if plots else f"<p>No plots ({why}).</p>"))
    parts.append("<h2>Video</h2>" + _video_section(folder))
    parts.append("<h2>Scenario</h2><p>The scenario that ran, every default filled in, SI units: "
                 "save it as a .yaml file to run it again.</p>")
    parts.append(_details("scenario.resolved.yaml", text) if text else "<p>No scenario.resolved.yaml.</p>")
    files = [_download(p, m) for p, m in ((folder / "timeseries.csv", "text/csv"),
                                           (folder / "metrics.json", "application/json")) if p.is_file()]
    parts.append("<h2>Data</h2><ul>" + "".join(files) + "</ul>")
    sub = f"{scn.get('description', '')}"
    return name, sub, parts, plots


#: comparison.csv's columns as headed on the page (‖e‖ is in the features' SI unit, said under the table).
_COMPARE_HEAD = {"controller": "controller", "rms_error": "RMS ‖e‖", "rms_error_std": "± (seeds)",
                 "max_error": "max ‖e‖", "rms_error_mm": "RMS 3D error (mm)", "rms_error_mm_std": "± (seeds, mm)",
                 "max_error_mm": "max 3D error (mm)", "settling_time_s": "settling time (s)",
                 "control_effort_rms": "effort RMS", "runs": "runs", "failed": "failed", "statuses": "statuses"}


def _comparison_body(folder: Path) -> tuple:
    with open(folder / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    head = [_COMPARE_HEAD.get(c, c) for c in (rows[0].keys() if rows else _COMPARE_HEAD)]
    cells, classes = [], []
    for r in rows:
        cells.append([(_value(float(v)) if v not in ("",) and k not in ("controller", "statuses", "runs", "failed")
                       else (v or "—")) for k, v in r.items()])
        bad = any(s in FAILED for s in r.get("statuses", "").split("/"))
        classes.append(["cell-failed" if k == "statuses" and bad else "cell-ok" if k == "statuses" else
                        "num" if k not in ("controller",) else "" for k in r])
    parts = ["<p>The same scenario and seeds, once per controller: only the law changes.</p>",
             "<h2>Table</h2>", _table(head, cells, classes),
             "<p>‖e‖ is the feature error e = s − s* over the steady window (the tracking phase), in the "
             "features' SI unit; the 3D error is the true position error of the reference device; the effort "
             "is the RMS of the command u. ± is the spread over the seeds. A failed run (its status in red) "
             "has no numbers and is counted under “failed”.</p>"]
    shown = []
    if (folder / "comparison.png").is_file():
        shown.append(folder / "comparison.png")
        parts += ["<h2>Comparison</h2>", _figure(folder / "comparison.png", "comparison", CAPTIONS["comparison"])]
    per = []
    for r in rows:
        p = folder / slug(r["controller"]) / "error.png"
        if p.is_file():
            per.append(_figure(p, f"{r['controller']}: feature error", CAPTIONS["error_norm"], folder))
            shown.append(p)
    parts += ["<h2>Per controller</h2>"] + (per or ["<p>No per-controller figures in this folder "
                                                     "(a comparison written before medvs wrote them).</p>"])
    return folder.name, "controller comparison", parts, shown


def _snapshot_body(folder: Path) -> tuple:
    info = json.loads((folder / "frame.json").read_text())
    parts = [f"<p>What every device sees at the <b>{_esc(info.get('at', '?'))}</b> pose, without running the "
             "loop.</p>"]
    shown = []
    for name, d in info.get("devices", {}).items():
        parts.append(f"<h2>{_esc(name)} ({_esc(d.get('type', '?'))})</h2>")
        rows = [(f.get("type", "?"), len(f.get("s") or []), f.get("lost", "")) for f in d.get("features", [])]
        if rows:
            parts.append(_table(["feature", "values", "lost"], rows))
        pngs = [folder / f for f in d.get("files", []) if f.endswith(".png") and (folder / f).is_file()]
        for p in pngs:
            parts.append(_figure(p, f"{name}: {p.stem}", f"{p.stem} at the {info.get('at', '?')} pose", folder))
        shown += pngs
        if not pngs:
            parts.append("<p>This device has no picture to show.</p>")
    text = json.dumps(info, indent=1)
    parts.append(_details("frame.json (features, interaction matrices, device poses)",
                          text if len(text) < 500_000 else text[:500_000] + "\n… (cut; the file has it all)"))
    return info.get("scenario", folder.name), "snapshot", parts, shown


def _analysis_body(folder: Path) -> tuple:
    shown = [p for p in (folder / "sensitivity.png", folder / "lyapunov.png") if p.is_file()]
    return folder.name, "linear analysis of the loop", ["<h2>Figures</h2>", _figures(shown, folder)], shown


#: Rows of a sweep's summary shown on its page at most (summary.parquet has them all).
SWEEP_MAX_ROWS = 200
_PARQUET = "application/vnd.apache.parquet"


def _sweep_metric(folder: Path, summary) -> str:
    """The metric the sweep's plots drew (plots/plots.json), or the first of the defaults the summary has."""
    made = folder / "plots" / "plots.json"
    if made.is_file():
        return json.loads(made.read_text())["metric"]
    return next((m for m in ("tracking_rms_error_mm", "final_feature_error") if f"{m}_mean" in summary
                 and summary[f"{m}_mean"].notna().any()), "final_feature_error")


def _sweep_body(folder: Path) -> tuple:
    """A study (``medvs sweep``): what it ran, the summary of its metric per point, its plots, the tables."""
    import pandas as pd
    import yaml

    stamp = folder / "study.json"
    study = json.loads(stamp.read_text()).get("study", {}) if stamp.is_file() else {}
    params = list(study.get("parameters", {}))
    summary = pd.read_parquet(folder / "summary.parquet")
    metric = _sweep_metric(folder, summary)
    runs, failed = int(summary["runs"].sum()), int(summary["failed"].sum())
    fixed = [p for p in params if summary[p].nunique() <= 1]
    params = [p for p in params if p not in fixed]
    same = "; ".join(f"{p} = {_value(summary[p].iloc[0])}" for p in fixed)
    parts = [f"<p>The scenario <code>{_esc(study.get('scenario', '?'))}</code> over {len(summary)} (point, "
             f"controller) pairs, {runs} runs, <b>{failed} failed</b> (a failure status: diverged, target_lost, "
             f"…){f', with {_esc(same)} in every run' if same else ''}. The metric shown: "
             f"<code>{_esc(metric)}</code> (docs/results.md).</p>"]
    stats = ("mean", "std", "median", "p95")
    head = [*params, "controller", "runs", "failed"] + list(stats)
    cols = [*params, "controller", "runs", "failed"] + [f"{metric}_{s}" for s in stats]
    shown = summary[[c for c in cols if c in summary]].head(SWEEP_MAX_ROWS)
    cells = [[_value(None if pd.isna(v) else v.item() if hasattr(v, "item") else v) for v in r]
             for r in shown.itertuples(index=False)]
    classes = [["cell-failed" if c == "failed" and r[k] not in ("0", "—") else "num" if c not in ("controller",)
                else "" for k, c in enumerate(shown.columns)] for r in cells]
    parts += [f"<h2>Summary of {_esc(metric)}</h2>",
              _table([h for h, c in zip(head, cols) if c in summary], cells, classes),
              f"<p>One row per point and controller: the mean, standard deviation (population), median and 95th "
              f"percentile of {_esc(metric)} over its runs that have it; “failed” counts the runs that ended with a "
              "failure status. summary.parquet has these statistics for every metric." + (f" The first {SWEEP_MAX_ROWS} of {len(summary)} rows; summary.parquet has them all."
                           if len(summary) > SWEEP_MAX_ROWS else "") + "</p>"]
    made = folder / "plots" / "plots.json"
    figures = json.loads(made.read_text())["figures"] if made.is_file() else []
    plots = [(folder / "plots" / f["file"], f) for f in figures if (folder / "plots" / f["file"]).is_file()]
    parts.append("<h2>Plots</h2>" + ("\n".join(_figure(p, f["title"], f["caption"], folder) for p, f in plots)
                                     if plots else "<p>No plots (the study ran with --no-plots).</p>"))
    default = "metric" in study and not study["metric"]
    shown_study = {**study, "metric": metric} if default else study  # the metric drawn, not an empty field
    parts.append("<h2>Study</h2><p>The study as validated (study.json)"
                 + (f"; its metric is the base scenario's default, {_esc(metric)}" if default else "") + ".</p>"
                 + _details("study", yaml.safe_dump(shown_study, sort_keys=False, allow_unicode=True)))
    table = pd.read_parquet(folder / "runs.parquet") if (folder / "runs.parquet").is_file() else None
    files = [_download(folder / "runs.csv", "text/csv", table.to_csv(index=False).encode())] if table is not None else []
    files += [_download(folder / f, _PARQUET) for f in ("runs.parquet", "summary.parquet") if (folder / f).is_file()]
    parts.append("<h2>Data</h2><p>One row per run (every parameter, the seed, the status, every metric), as CSV "
                 "and as the Parquet the sweep wrote; docs/sweeps.md reads them with pandas.</p><ul>"
                 + "".join(files) + "</ul>")
    return study.get("name") or folder.name, "a study over parameters, controllers and seeds", parts, [p for p, _ in plots]


#: The file that tells each kind of results folder, and how its page is made.
_KINDS = (("metrics.json", "run"), ("comparison.csv", "comparison"), ("frame.json", "snapshot"),
          ("sensitivity.png", "analysis"), ("summary.parquet", "sweep"))


def _kind(folder: Path) -> str:
    where = "RESULTS_DIR"
    if not folder.is_dir():
        raise ConfigError(str(folder), where, "a results folder that medvs wrote",
                          "a file" if folder.exists() else "nothing (no such folder)")
    if not (folder / MARKER).is_file():
        raise ConfigError(str(folder), where, f"a results folder that medvs wrote (it holds {MARKER})",
                          "a folder without that marker")
    kind = next((k for f, k in _KINDS if (folder / f).is_file()), None)
    if kind is None:
        raise ConfigError(str(folder), where, "a run, comparison, snapshot, analysis or finished sweep folder "
                          "(metrics.json, comparison.csv, frame.json, sensitivity.png or summary.parquet)",
                          "none of these files")
    return kind


def _check_target(out: Path) -> None:
    if out.is_dir():
        raise ConfigError(str(out), "--out", "a file name for the page", "a folder")
    if not out.parent.is_dir():
        raise ConfigError(str(out), "--out", "a file in an existing folder", f"no folder {out.parent}")
    if out.exists():
        with open(out, "rb") as fh:
            head = fh.read(4096)
        if GENERATOR.encode() not in head:
            raise ConfigError(str(out), "--out", "a new file or a report.html that medvs wrote",
                              "a file that medvs did not write (left untouched)")


def render(folder, title=None) -> str:
    """The page of the results folder ``folder``, as text (see :func:`write_report`).

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / ".medvs-results").write_text("{}")
    >>> _ = (d / "metrics.json").write_text(json.dumps({"status": "diverged", "status_detail": "‖e‖ grew"}))
    >>> page = render(d, "demo")
    >>> '<div class="status failed">status: diverged</div>' in page, "http" in page
    (True, False)
    """
    from ..version import __version__

    folder = Path(folder)
    kind = _kind(folder)
    if kind == "run":
        name, sub, parts, shown = _run_body(folder, json.loads((folder / "metrics.json").read_text()))
    else:
        name, sub, parts, shown = {"comparison": _comparison_body, "snapshot": _snapshot_body,
                                   "analysis": _analysis_body, "sweep": _sweep_body}[kind](folder)
    name = title or name
    shown = {p.resolve() for p in shown}
    rest = [p for p in sorted(folder.rglob("*.png")) if p.resolve() not in shown]
    if rest:
        parts += ["<h2>Other figures</h2>", _figures(rest, folder)]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">" + GENERATOR
            + f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{_esc(name)} — medvs report</title><style>{_CSS}</style></head><body><main>"
            f"<h1>{_esc(name)}</h1><p class=\"sub\">{_esc(sub)} · medvs {kind} report</p>\n"
            + "\n".join(parts)
            + f"<footer>Written by medvs {__version__} (<code>medvs report</code>). This page is self-contained: "
            "it can be mailed or opened offline.</footer></main></body></html>\n")


def write_report(results_dir, out=None, title=None) -> Path:
    """Write ``report.html``, one self-contained page, of a results folder that medvs wrote.

    Parameters
    ----------
    results_dir : str or Path
        A run folder (metrics.json, plots/, scenario.resolved.yaml, optional video.mp4), a comparison
        (comparison.csv, comparison.png, ``<controller>/error.png``), a snapshot (frame.json), an
        analysis (sensitivity.png) or a finished sweep (summary.parquet, runs.parquet, plots/), holding
        medvs's marker.
    out : str or Path, optional
        The page's path; default ``results_dir/report.html``. An existing file is replaced only when
        medvs wrote it (:data:`GENERATOR`).
    title : str, optional
        The page's heading; default the scenario's name (a comparison's or analysis's: the folder's).

    Returns
    -------
    Path
        The page written.

    Raises
    ------
    ConfigError
        ``results_dir`` is not such a folder, or ``out`` is a folder or a file medvs did not write.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / ".medvs-results").write_text("{}")
    >>> _ = (d / "metrics.json").write_text(json.dumps({"status": "converged", "status_detail": "ok"}))
    >>> write_report(d).name
    'report.html'
    >>> write_report(d / "metrics.json")     # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: ...metrics.json: RESULTS_DIR: expected a results folder that medvs wrote, found 'a file'
    """
    folder = Path(results_dir)
    _kind(folder)  # a bad folder is refused before the target is looked at
    out = Path(out) if out is not None else folder / "report.html"
    _check_target(out)
    page = render(folder, title)
    fd, tmp = tempfile.mkstemp(prefix=".report.", suffix=".partial", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(page)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
