"""Each shipped scenario run once per test session, the way a user runs it: ``medvs run``.

The run writes its whole results folder (metrics.json, timeseries.csv, plots)
into a temporary folder, and every saved matplotlib figure is checked on the way
for text that lies outside the figure (cut off in the PNG). Tests that need a
shipped scenario's metrics, files, terminal output or figures share that one run.

The folder is the session's (``MEDVS_SHIPPED_DIR``, which tests/conftest.py
sets before pytest-xdist starts its workers): the first worker to need a run
makes it under a file lock and records it there, the others read the record. So
the tests that share runs need not be kept on one worker.
"""
from __future__ import annotations

import atexit
import contextlib
import fcntl
import functools
import hashlib
import io
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
if os.environ.get("MEDVS_SHIPPED_DIR"):
    _ROOT = Path(os.environ["MEDVS_SHIPPED_DIR"])
else:  # outside the suite's conftest (a doctest, a script): this process' own folder
    _ROOT = Path(tempfile.mkdtemp(prefix="medvs-shipped-"))
    atexit.register(shutil.rmtree, _ROOT, ignore_errors=True)  # tens of MB a session


@dataclass(frozen=True)
class Shipped:
    """One ``medvs run`` of a shipped scenario.

    Attributes
    ----------
    folder : Path
        The results folder it wrote.
    metrics : dict
        Its metrics.json.
    stdout : str
        What it printed on the terminal.
    code : int
        Its exit code.
    cut_texts : tuple of str
        ``"<png>: '<text>'"`` for every text drawn (partly) outside its figure.
    """

    folder: Path
    metrics: dict
    stdout: str
    code: int
    cut_texts: tuple


def texts_outside(fig, margin_px=1.0):
    """The non-empty texts drawn on ``fig`` whose extent leaves the figure.

    Only texts that matplotlib actually draws count: the tick labels it keeps
    for ticks beyond an axis' limits are never drawn, nor is a clipped text
    lying wholly outside its axes.
    """
    drawn = []
    with _recording_texts(drawn):
        fig.canvas.draw()
    return _outside(drawn, margin_px)


@contextlib.contextmanager
def _recording_texts(drawn):
    """Every non-empty visible text drawn meanwhile appended to ``drawn``: (text, its extent, its clip box or
    None, the canvas' box), all in the pixels of the renderer that drew it (a PNG's, when saving one)."""
    from matplotlib.text import Text
    from matplotlib.transforms import Bbox

    draw = Text.draw

    def record(self, renderer):
        draw(self, renderer)
        if self.get_visible() and self.get_text().strip():
            clip = self.get_clip_box() if self.get_clip_on() else None
            drawn.append((self.get_text(), self.get_window_extent(renderer),
                          None if clip is None else clip.frozen(),
                          Bbox.from_bounds(0, 0, *renderer.get_canvas_width_height())))

    Text.draw = record
    try:
        yield
    finally:
        Text.draw = draw


def _outside(drawn, margin_px):
    out = []
    for text, bb, clip, box in drawn:
        if clip is not None and not bb.overlaps(clip):
            continue
        if (bb.x0 < box.x0 - margin_px or bb.y0 < box.y0 - margin_px
                or bb.x1 > box.x1 + margin_px or bb.y1 > box.y1 + margin_px):
            out.append(text)
    return out


@contextlib.contextmanager
def _checking_figures(found):
    from matplotlib.figure import Figure

    save = Figure.savefig

    def checked(fig, fname, *args, **kwargs):
        drawn = []
        with _recording_texts(drawn):  # the texts as the file draws them: no second drawing to check them
            result = save(fig, fname, *args, **kwargs)
        found.extend(f"{Path(str(fname)).name}: {t!r}" for t in _outside(drawn, 1.0))
        return result

    Figure.savefig = checked
    try:
        yield
    finally:
        Figure.savefig = save


@functools.lru_cache(maxsize=None)
def shipped(name: str, *overrides: str) -> Shipped:
    """Run ``medvs run scenarios/<name>.yaml [--set o ...]`` once, into a temporary folder.

    Examples
    --------
    >>> r = shipped("quickstart")            # doctest: +SKIP
    >>> r.metrics["status"], (r.folder / "plots").is_dir()  # doctest: +SKIP
    ('converged', True)
    """
    key = hashlib.sha256(json.dumps([(SCENARIOS / f"{name}.yaml").read_text(), overrides]).encode()).hexdigest()
    out, r = made_once("-".join((name, *(o.replace("/", "_") for o in overrides)))[:100] + "-" + key[:12],
                       lambda folder: _run(name, overrides, folder))
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").is_file() else {}
    return Shipped(out, metrics, r["stdout"], r["code"], tuple(r["cut_texts"]))


def made_once(name, make):
    """``(folder, record)``: the session's folder ``name`` and what ``make(folder)`` returned (JSON) when it
    filled it, in whichever process (xdist worker) asked first; the others wait on its lock and read the record."""
    out = _ROOT / name
    record = out.with_name(out.name + ".shipped.json")
    with open(out.with_name(out.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.is_file():
            tmp = record.with_suffix(".tmp")
            tmp.write_text(json.dumps(make(out)))
            tmp.replace(record)
        return out, json.loads(record.read_text())


def _run(name, overrides, out):
    """``medvs run`` of a shipped scenario into ``out``: its terminal output, exit code and cut texts."""
    from medvs.cli import main

    argv = ["run", str(SCENARIOS / f"{name}.yaml"), "--out", str(out)]
    for o in overrides:
        argv += ["--set", o]
    cut, text = [], io.StringIO()
    with _checking_figures(cut), contextlib.redirect_stdout(text):
        code = main(argv)
    return {"stdout": text.getvalue(), "code": code, "cut_texts": cut}
