"""Figures: matplotlib set up for files, and what every device view shares."""
