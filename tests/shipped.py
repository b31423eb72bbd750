"""Each shipped scenario run once per test session, the way a user runs it: ``medvs run``.

The run writes its whole results folder (metrics.json, timeseries.csv, plots)
into a temporary folder, and every saved matplotlib figure is checked on the way
for text that lies outside the figure (cut off in the PNG). Tests that need a
shipped scenario's metrics, files, terminal output or figures share that one run.
"""
from __future__ import annotations

import atexit
import contextlib
import functools
import io
import json
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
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
    from matplotlib.text import Text

    drawn, draw = [], Text.draw

    def record(self, renderer):
        draw(self, renderer)
        drawn.append(self)

    Text.draw = record
    try:
        fig.canvas.draw()
    finally:
        Text.draw = draw
    renderer, box = fig.canvas.get_renderer(), fig.bbox
    out = []
    for t in drawn:
        if not t.get_visible() or not t.get_text().strip():
            continue
        bb = t.get_window_extent(renderer)
        clip = t.get_clip_box() if t.get_clip_on() else None
        if clip is not None and not bb.overlaps(clip):
            continue
        if (bb.x0 < box.x0 - margin_px or bb.y0 < box.y0 - margin_px
                or bb.x1 > box.x1 + margin_px or bb.y1 > box.y1 + margin_px):
            out.append(t.get_text())
    return out


@contextlib.contextmanager
def _checking_figures(found):
    from matplotlib.figure import Figure

    save = Figure.savefig

    def checked(fig, fname, *args, **kwargs):
        result = save(fig, fname, *args, **kwargs)  # laid out as written
        found.extend(f"{Path(str(fname)).name}: {t!r}" for t in texts_outside(fig))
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
    from medvs.cli import main

    out = _ROOT / "-".join((name, *(o.replace("/", "_") for o in overrides)))[:120]
    argv = ["run", str(SCENARIOS / f"{name}.yaml"), "--out", str(out)]
    for o in overrides:
        argv += ["--set", o]
    cut, text = [], io.StringIO()
    with _checking_figures(cut), contextlib.redirect_stdout(text):
        code = main(argv)
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").is_file() else {}
    return Shipped(out, metrics, text.getvalue(), code, tuple(cut))
