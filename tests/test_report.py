"""report.html: one self-contained page that a browser shows whole (medvs report, run/compare --report)."""
import base64
import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from medvs.cli import main
from medvs.errors import ConfigError
from medvs.report.folder import MARKER
from medvs.report.html import GENERATOR, write_report
from shipped import shipped

# One xdist worker for the file: its tests share one cached run of the quickstart with a video.
pytestmark = pytest.mark.xdist_group("report")
ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
DATA_URI = re.compile(r'(?:src|href)="data:([a-z]+/[a-z0-9.+-]+);base64,([A-Za-z0-9+/=]*)"')


@pytest.fixture
def run_folder(tmp_path):
    """A copy of a real ``medvs run`` folder with a video (the cached shipped run stays untouched)."""
    r = shipped("quickstart", "output.video=true")
    assert r.code == 0 and (r.folder / "video.mp4").is_file()
    return Path(shutil.copytree(r.folder, tmp_path / "run"))


def _first_frame(path):
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read()
    cap.release()
    assert ok, path
    return frame


def _uris(page):
    return [(mime, base64.b64decode(data, validate=True)) for mime, data in DATA_URI.findall(page)]


def test_page_needs_no_network_and_every_data_uri_decodes(run_folder, tmp_path):
    page = write_report(run_folder).read_text()
    assert page.count(GENERATOR) == 1
    links = re.findall(r'(?:src|href)="([^"]*)"', page)
    assert links and all(x.startswith("data:") for x in links), [x[:40] for x in links if not x.startswith("data:")]
    assert not re.search(r"https?://", page)  # no stylesheet, font or script from anywhere
    uris = _uris(page)
    images = [data for mime, data in uris if mime.startswith("image/")]
    plots = sorted((run_folder / "plots").glob("*.png"))
    assert len(images) == len(plots) + 1 == page.count("<img")  # the plots and the strip of frames
    for data in images:
        assert cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) is not None
    strip = cv2.imdecode(np.frombuffer(images[-1], np.uint8), cv2.IMREAD_COLOR)
    assert strip.shape[0] > 2 * 300 and strip.std() > 10  # two rows of three frames, not a blank
    (video,) = [data for mime, data in uris if mime == "video/webm"]
    (tmp_path / "v.webm").write_bytes(video)
    webm, mp4 = _first_frame(tmp_path / "v.webm"), _first_frame(run_folder / "video.mp4")
    assert webm.shape == mp4.shape and np.abs(webm.astype(float) - mp4).mean() < 10  # the same picture, re-encoded
    files = {mime: data for mime, data in uris if not mime.startswith(("image/", "video/"))}
    assert files["text/csv"] == (run_folder / "timeseries.csv").read_bytes()
    assert json.loads(files["application/json"]) == json.loads((run_folder / "metrics.json").read_text())
    scenario = (run_folder / "scenario.resolved.yaml").read_text()
    assert f"<details><summary>scenario.resolved.yaml</summary><pre>{html.escape(scenario)}</pre>" in page


def test_a_long_video_keeps_one_frame_in_k_and_the_strip_spans_it(tmp_path, monkeypatch):
    from medvs.report import html as report_html

    path = tmp_path / "video.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 15, (64, 48))
    for i in range(250):
        writer.write(np.full((48, 64, 3), i, np.uint8))  # frame i is grey level i
    writer.release()
    monkeypatch.setattr(report_html, "VIDEO_MAX_FRAMES", 100)
    v = report_html._read_video(path, embed=True)
    assert (v["frames"], v["k"], v["fps"]) == (250, 3, 15)
    levels = [float(f.mean()) for f in v["strip"]]
    assert len(levels) == report_html.STRIP_FRAMES and levels == sorted(levels)
    assert abs(levels[0] - 0) < 3 and abs(levels[-1] - 249) < 3  # the first frame and the last
    (tmp_path / "v.webm").write_bytes(v["webm"])
    cap = cv2.VideoCapture(str(tmp_path / "v.webm"))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(5, rel=0.01)  # the same duration at 1/k the rate
    kept = []
    while (r := cap.read())[0]:
        kept.append(float(r[1].mean()))
    assert len(kept) == 84 and abs(kept[1] - 3) < 3  # frames 0, 3, 6, …, 249


def test_status_is_named_and_coloured_and_metrics_carry_units(tmp_path):
    (tmp_path / MARKER).write_text("{}")
    (tmp_path / "metrics.json").write_text(json.dumps(
        {"status": "target_lost", "status_detail": "P3 left the image at t = 1.2 s", "max_linear_velocity_mm_s": 12.5,
         "final_pose_error_deg": 3.0, "robot_info": {"spins": 4}, "tracking_rms_error": None,
         "warnings": ["video not written: no pictures"]}))
    page = write_report(tmp_path).read_text()
    assert '<div class="status failed">status: target_lost</div>' in page
    assert "P3 left the image at t = 1.2 s" in page and "warning: video not written" in page
    assert "<td>max_linear_velocity_mm_s</td><td>12.5</td><td>mm/s</td>" in page
    assert "<td>final_pose_error_deg</td><td>3</td><td>deg</td>" in page
    assert "<td>robot_info.spins</td><td>4</td>" in page
    assert "Not defined for this run: tracking_rms_error." in page
    assert "This folder has no video" in page
    (tmp_path / "metrics.json").write_text(json.dumps({"status": "converged", "status_detail": "ok"}))
    assert '<div class="status ok">status: converged</div>' in write_report(tmp_path).read_text()


def test_bad_input_is_refused_and_a_user_file_never_replaced(tmp_path, capsys):
    with pytest.raises(ConfigError, match="no such folder"):
        write_report(tmp_path / "missing")
    with pytest.raises(ConfigError, match=r"holds \.medvs-results"):
        write_report(tmp_path)
    (tmp_path / MARKER).write_text("{}")
    with pytest.raises(ConfigError, match="none of these files"):
        write_report(tmp_path)
    assert main(["report", str(tmp_path)]) == 2 and "medvs: error:" in capsys.readouterr().err
    (tmp_path / "metrics.json").write_text(json.dumps({"status": "converged", "status_detail": "ok"}))
    (tmp_path / "report.html").write_text("<p>my notes</p>")
    assert main(["report", str(tmp_path)]) == 2
    assert "medvs did not write" in capsys.readouterr().err
    assert (tmp_path / "report.html").read_text() == "<p>my notes</p>"
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r.html")]) == 0
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r.html")]) == 0  # ours: replaced
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "no" / "r.html")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == [MARKER, "metrics.json", "r.html", "report.html"]


def test_run_report_flag_and_a_failed_report_leaves_no_folder(tmp_path, monkeypatch):
    quick = ["run", str(ROOT / "scenarios" / "quickstart.yaml"), "--set", "run.duration=0.5", "-q", "--report"]
    assert main([*quick, "--out", str(tmp_path / "ok")]) == 0
    assert GENERATOR in (tmp_path / "ok" / "report.html").read_text()

    def fails(*args, **kwargs):
        raise RuntimeError("planted")

    monkeypatch.setattr("medvs.report.html.write_report", fails)
    assert main([*quick, "--out", str(tmp_path / "bad")]) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok"]  # no half folder, no .partial


def test_compare_writes_each_controllers_error_plot_and_its_report(tmp_path):
    out = tmp_path / "cmp"
    code = main(["compare", str(ROOT / "scenarios" / "constant_velocity.yaml"), "--controllers", "p,pi",
                 "--set", "run.duration=2", "--set", "run.steady_after=1", "--jobs", "1", "-q", "--report",
                 "--out", str(out)])
    assert code == 0
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == [
        MARKER, "comparison.csv", "comparison.png", "p/error.png", "pi/error.png", "report.html"]
    page = (out / "report.html").read_text()
    assert page.count("<img") == 3 and "<b>pi: feature error</b>" in page
    assert '<td class="cell-ok">completed</td>' in page


def _chromium(*args, tmp):
    return subprocess.run(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", f"--user-data-dir={tmp / 'profile'}", *args],
        capture_output=True, text=True, timeout=120)


#: Appended to a copy of the page under test: what the page's images and video decoded to, as JSON.
_CHECK = """<script>
window.addEventListener('load', () => {
  const v = document.querySelector('video');
  const done = () => { const d = document.createElement('pre'); d.id = 'medvs-check';
    d.textContent = JSON.stringify({images: document.images.length,
      decoded: [...document.images].filter(i => i.complete && i.naturalWidth > 0).length,
      video: v ? v.videoWidth : null});
    document.body.appendChild(d); };
  if (v && v.readyState < 1) { v.addEventListener('loadedmetadata', done); v.addEventListener('error', done); }
  else done();
});
</script>"""


def test_report_renders_in_headless_chromium(run_folder, tmp_path):
    if not CHROMIUM.exists():
        reason = f"{CHROMIUM} is absent (Debian's chromium package; .ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(reason)
        pytest.skip(reason)
    page = write_report(run_folder)
    text = page.read_text()
    checked = tmp_path / "checked.html"
    checked.write_text(text.replace("</body>", _CHECK + "</body>"))
    shot = tmp_path / "shot.png"  # one browser start: the page's DOM after load and its screenshot
    r = _chromium("--virtual-time-budget=10000", "--dump-dom", f"--screenshot={shot}", "--window-size=1280,2400",
                  checked.as_uri(), tmp=tmp_path)
    found = re.search(r'<pre id="medvs-check">([^<]*)</pre>', r.stdout)
    assert found, r.stderr[-2000:]
    check = json.loads(found.group(1))
    assert check["images"] == check["decoded"] == text.count("<img") > 0
    assert check["video"] == cv2.VideoCapture(str(run_folder / "video.mp4")).get(cv2.CAP_PROP_FRAME_WIDTH)
    img = cv2.imread(str(shot))
    assert img is not None, r.stderr[-2000:]
    assert img.shape[:2] == (2400, 1280)
    q = img.astype(np.int32) // 16  # 4-bit levels: anti-aliasing noise merged
    colours = np.unique(q[..., 0] << 8 | q[..., 1] << 4 | q[..., 2])
    assert img.std() > 20 and len(colours) > 50, (img.std(), len(colours))


def test_sweep_report_renders_in_headless_chromium(tmp_path):
    """A sweep folder's page (medvs sweep --report): every plot decodes in a browser, the tables are there."""
    if not CHROMIUM.exists():
        reason = f"{CHROMIUM} is absent (Debian's chromium package; .ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(reason)
        pytest.skip(reason)
    import medvs

    out = tmp_path / "sweep"
    medvs.sweep({"scenario": str(ROOT / "scenarios/quickstart.yaml"), "seeds": 2,
                 "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}, "run.duration": {"values": [1.0]}}},
                out=out, workers=1, report=True)
    text = (out / "report.html").read_text()
    checked = tmp_path / "checked.html"
    checked.write_text(text.replace("</body>", _CHECK + "</body>"))
    r = _chromium("--virtual-time-budget=10000", "--dump-dom", checked.as_uri(), tmp=tmp_path)
    found = re.search(r'<pre id="medvs-check">([^<]*)</pre>', r.stdout)
    assert found, r.stderr[-2000:]
    check = json.loads(found.group(1))
    assert check["images"] == check["decoded"] == len(list((out / "plots").glob("*.png"))) == 2
    assert "<h2>Summary of final_feature_error</h2>" in r.stdout and 'download="runs.csv"' in r.stdout
