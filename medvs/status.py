"""The statuses a run ends with (light: the CLI reads them without importing numpy).

Examples
--------
>>> "target_lost" in FAILED and "converged" not in FAILED
True
"""
from __future__ import annotations

__all__ = ["STATUSES", "FAILED"]

#: Every run ends with exactly one of these (docs/results.md says when); contact_lost and
#: force_limit are raised by the ultrasound probe and the force sensor, collision and obstacle_hit
#: by the tissue guard, joint_limit by a jointed robot whose step would leave its limits, workspace_limit
#: by ICaRo leaving its workspace cube (medvs.errors.StopRun).
STATUSES = ("converged", "completed", "diverged", "target_lost", "singular", "error", "contact_lost",
            "force_limit", "collision", "obstacle_hit", "joint_limit", "workspace_limit")

#: Statuses of a run that did not do its job: ``run --check`` exits 1 on them, ``compare`` counts them.
FAILED = ("diverged", "target_lost", "singular", "error", "contact_lost", "force_limit", "collision",
          "obstacle_hit", "joint_limit", "workspace_limit")
