"""Camera and hand-eye calibration from rendered checkerboard views (``medvs calibrate``, lab 5)."""
