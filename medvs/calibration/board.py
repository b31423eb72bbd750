"""The calibration checkerboard: its geometry, its shipped phantom, and its corners found in an image.

Board frame (the phantom frame of ``phantoms/checkerboard.yaml``): origin at the
board's centre, x along its 10 squares, y along its 7, z up out of the printed
face (z = 0). Square (i, j) is black when i + j is even. The inner corners are
numbered row by row, ``k = j · 9 + i``, as :func:`cv2.findChessboardCorners`
numbers them with ``patternSize = (9, 6)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Checkerboard", "BOARD"]


@dataclass(frozen=True)
class Checkerboard:
    """A checkerboard of ``cols × rows`` squares of side ``square`` (m) on a white pad with a one-square border.

    Examples
    --------
    >>> BOARD.pattern, BOARD.object_points().shape
    ((9, 6), (54, 3))
    >>> BOARD.object_points()[[0, 1, 9]] * 1000          # mm: x grows along a row, y from row to row
    array([[-60. , -37.5,   0. ],
           [-45. , -37.5,   0. ],
           [-60. , -22.5,   0. ]])
    """

    cols: int = 10
    rows: int = 7
    square: float = 0.015

    @property
    def pattern(self) -> tuple:
        """Inner corners per row and per column, OpenCV's ``patternSize``."""
        return self.cols - 1, self.rows - 1

    def _edge(self, i, n):
        return (i - n / 2) * self.square

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame (m), shape (n, 3), in OpenCV's order."""
        nx, ny = self.pattern
        i, j = np.meshgrid(np.arange(1, nx + 1), np.arange(1, ny + 1))
        return np.column_stack([self._edge(i.ravel(), self.cols), self._edge(j.ravel(), self.rows),
                                np.zeros(nx * ny)])

    def phantom_yaml(self) -> str:
        """The text of the shipped phantom ``checkerboard.yaml`` (mm in the file)."""
        mm = 1000 * self.square
        w, h = 1000 * self.square * (self.cols + 2), 1000 * self.square * (self.rows + 2)
        lines = [
            "# Written by phantoms/make_checkerboard.py from medvs.calibration.board.BOARD: do not edit by hand.",
            "name: checkerboard",
            "description: >",
            f"  A {self.cols} x {self.rows} checkerboard of {mm:g} mm squares on a white pad with a one-square",
            f"  border, {self.pattern[0]} x {self.pattern[1]} inner corners, for camera and hand-eye calibration",
            "  (medvs calibrate, lab 5). Phantom frame: centre of the board, x along its rows, z up out of the",
            "  printed face (z = 0).",
            "meshes:",
            "  - name: pad",
            f"    primitive: {{type: box, extents_mm: [{w:g}, {h:g}, 5]}}",
            "    pose: {t_mm: [0, 0, -2.55]}",
            "    tissue: {name: card, stiffness: 1.0e5, color: [245, 245, 245]}",
            "markers:",
            "  patches:",
        ]
        for j in range(self.rows):
            for i in range(self.cols):
                if (i + j) % 2 == 0:
                    x0, x1 = 1000 * self._edge(i, self.cols), 1000 * self._edge(i + 1, self.cols)
                    y0, y1 = 1000 * self._edge(j, self.rows), 1000 * self._edge(j + 1, self.rows)
                    lines.append(f"    - {{name: S{i}_{j}, color: [20, 20, 20], vertices_mm: "
                                 f"[[{x0:g}, {y0:g}, 0], [{x1:g}, {y0:g}, 0], [{x1:g}, {y1:g}, 0], "
                                 f"[{x0:g}, {y1:g}, 0]]}}")
        return "\n".join(lines) + "\n"

    def find_corners(self, image: np.ndarray):
        """The inner corners in an RGB image (px, shape (n, 2), in :meth:`object_points`' order), or None.

        ``cv2.findChessboardCorners`` then ``cv2.cornerSubPix``. OpenCV may number
        the grid from any of its four corners, with either handedness; the
        order is made the board's: rows are reversed when the first row and
        column turn the wrong way round in the image (a camera sees the
        printed face, never its mirror), and the whole list when the first
        cell is white (square (1, 1) is black).
        """
        import cv2

        gray = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
        found, corners = cv2.findChessboardCorners(
            gray, self.pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            return None
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
        uv = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit).reshape(-1, 2).astype(float)
        nx, ny = self.pattern
        grid = uv.reshape(ny, nx, 2)
        a, b = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
        # Seen from +z (the printed face), x then y turn counter-clockwise: a × b < 0 with v down.
        if a[0] * b[1] - a[1] * b[0] > 0:
            grid = grid[::-1]
        cell = grid[:2, :2].reshape(-1, 2).mean(0)
        if gray[int(round(cell[1])), int(round(cell[0]))] > 127:
            grid = grid[::-1, ::-1]
        return np.ascontiguousarray(grid.reshape(-1, 2))


#: The board of the shipped ``checkerboard`` phantom.
BOARD = Checkerboard()
