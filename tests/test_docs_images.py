"""docs/images/make_images.py lists every picture the docs show, and only those, and each one is there.

Not a pixel comparison: fonts and rounding differ between machines; the script makes them again.
"""
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"


def _listed():
    spec = importlib.util.spec_from_file_location("make_images", IMAGES / "make_images.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return set(module.IMAGES)


def _referenced():
    """Each picture under docs/images/ that a page of docs/ or the README shows (a Markdown image)."""
    found = set()
    for page in [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")]:
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", page.read_text()):
            path = (page.parent / target).resolve()
            if IMAGES in path.parents:
                found.add(path.relative_to(IMAGES).as_posix())
    return found


def test_every_picture_shown_is_made_by_the_script_and_every_one_made_is_shown():
    listed, shown = _listed(), _referenced()
    assert len(shown) > 50
    assert sorted(shown - listed) == [], "shown by a page, not made by make_images.py"
    assert sorted(listed - shown) == [], "made by make_images.py, shown by no page"


def test_every_listed_picture_is_there_and_no_other():
    on_disk = {p.relative_to(IMAGES).as_posix() for p in IMAGES.rglob("*.png")}
    assert sorted(_listed() - on_disk) == [], "listed, not committed"
    assert sorted(on_disk - _listed()) == [], "committed, made by nothing"
