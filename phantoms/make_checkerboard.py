"""Regenerate checkerboard.yaml from the board of medvs.calibration.board (run from this folder:
``python make_checkerboard.py``); tests/test_calibration.py checks that the two agree."""
from pathlib import Path

from medvs.calibration.board import BOARD

Path(__file__).with_name("checkerboard.yaml").write_text(BOARD.phantom_yaml())
