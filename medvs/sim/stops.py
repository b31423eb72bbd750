"""The ``status_detail`` lines a run ends with: one formatting for the loop and the batched engine.

Examples
--------
>>> converged(1.234e-4, 1e-3, 2.5)
'‖e‖ = 0.000123 < 0.001 at t = 2.500 s'
"""
from __future__ import annotations

__all__ = ["END", "at", "converged", "grew", "singular", "non_finite"]

#: the detail of a run that ran its whole duration
END = "reached the end of the duration"


def at(detail: str, t: float) -> str:
    """``detail`` at time ``t`` (s), as every stop but the end of the duration says it.

    Examples
    --------
    >>> at("point P1: outside the image", 0.1)
    'point P1: outside the image at t = 0.100 s'
    """
    return f"{detail} at t = {t:.3f} s"


def converged(enorm: float, stop_error: float, t: float) -> str:
    """‖e‖ fell under ``run.stop_error`` at ``t``."""
    return at(f"‖e‖ = {enorm:.3g} < {stop_error:.3g}", t)


def grew(enorm: float, factor: float, e0: float, t: float) -> str:
    """‖e‖ grew past ``run.divergence_factor`` × its first value ``e0`` at ``t``.

    Examples
    --------
    >>> grew(2.5, 2.0, 1.0, 0.2)
    '‖e‖ grew to 2.5, over 2 × 1 at t = 0.200 s'
    """
    return at(f"‖e‖ grew to {enorm:.3g}, over {factor:g} × {e0:.3g}", t)


def singular(cond: float, max_cond: float, t: float) -> str:
    """cond(Ĵ) exceeded ``run.max_cond`` at ``t``."""
    return at(f"cond(Ĵ) = {cond:.3g} > {max_cond:.3g}", t)


def non_finite(t: float) -> str:
    """A non-finite error, command or pose at ``t``."""
    return at("non-finite error, command or pose", t)
