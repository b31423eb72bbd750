"""Heavy libraries imported on first use, quietly: shared by every part that needs them.

It sits at the bottom of the package (beside the errors) so that the robots and
the phantom's ray scene, which may not import each other, share one pybullet.
"""
from __future__ import annotations

import contextlib

__all__ = ["import_pybullet", "quiet_c_output"]


@contextlib.contextmanager
def quiet_c_output(fds=(1, 2)):
    """Silence what C code writes to the file descriptors ``fds`` (stdout, stderr) inside the block:
    pybullet's banner and its URDF parser's messages, which medvs reports in its own words.

    Examples
    --------
    >>> with quiet_c_output():
    ...     pass
    """
    import os
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        for fd, s in zip(fds, saved):
            os.dup2(s, fd)
            os.close(s)


def import_pybullet():
    """Import pybullet without the build banner it prints to stderr (fd 2) from C.

    Examples
    --------
    >>> import_pybullet().DIRECT
    2
    """
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with quiet_c_output((2,)):
        import pybullet
    return pybullet
