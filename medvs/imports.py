"""Heavy libraries imported on first use, quietly: shared by every part that needs them.

It sits at the bottom of the package (beside the errors) so that the robots and
the phantom's ray scene, which may not import each other, share one pybullet.
"""
from __future__ import annotations

__all__ = ["import_pybullet"]


def import_pybullet():
    """Import pybullet without the build banner it prints to stderr (fd 2) from C.

    Examples
    --------
    >>> import_pybullet().DIRECT
    2
    """
    import os
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet
