"""The statuses a run ends with (light: the CLI reads them without importing numpy).

Examples
--------
>>> "target_lost" in FAILED and "converged" not in FAILED
True
"""
from __future__ import annotations

__all__ = ["STATUSES", "FAILED"]

#: Every run ends with exactly one of these (docs/results.md says when).
STATUSES = ("converged", "completed", "diverged", "target_lost", "singular", "error")

#: Statuses of a run that did not do its job: ``run --check`` exits 1 on them, ``compare`` counts them.
FAILED = ("diverged", "target_lost", "singular", "error")
