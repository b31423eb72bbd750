"""Preallocated time series of a run (one row a control tick)."""
from __future__ import annotations

import copy

import numpy as np

__all__ = ["Log"]

#: the per-tick arrays of a log
_SERIES = ("t", "s", "s_star", "e", "enorm", "v", "u", "wTc", "cTo", "cond", "px")


class Log:
    """Time series of one run, written in place (no allocation in the loop).

    Attributes (after :meth:`finish`, trimmed to the ticks run)
    ----------
    t : (k,) s
    s, s_star, e : (k, m) feature units
    enorm : (k,) ‖e‖₂
    v : (k, 6) commanded device twist in the device frame (m/s, rad/s)
    u : (k, n) robot command
    wTc : (k, 4, 4) true device pose in the world frame
    cTo : (k, 4, 4) true phantom pose in the device frame
    cond : (k,) cond(Ĵ)
    px : (k, p, 2) measured pixels of every point marker (NaN when invisible)
    status, status_detail : str
    """

    def __init__(self, n, labels, n_points, ndof):
        m = len(labels)
        self.labels = list(labels)
        self.n = 0
        self.t = np.zeros(n)
        self.s = np.zeros((n, m))
        self.s_star = np.zeros((n, m))
        self.e = np.zeros((n, m))
        self.enorm = np.zeros(n)
        self.v = np.zeros((n, 6))
        self.u = np.zeros((n, ndof))
        self.wTc = np.zeros((n, 4, 4))
        self.cTo = np.zeros((n, 4, 4))
        self.cond = np.zeros(n)
        self.px = np.full((n, n_points, 2), np.nan)
        self.status = "error"
        self.status_detail = ""

    def record(self, t, s, s_star, e, enorm, v, u, wTc, cTo, cond, px, visible):
        """Append one control tick."""
        k = self.n
        self.t[k] = t
        self.s[k] = s
        self.s_star[k] = s_star
        self.e[k] = e
        self.enorm[k] = enorm
        self.v[k] = v
        self.u[k] = u
        self.wTc[k] = wTc
        self.cTo[k] = cTo
        self.cond[k] = cond
        self.px[k][visible] = px[visible]
        self.n = k + 1

    def thinned(self, max_rows: int) -> "Log":
        """A copy holding at most about ``max_rows`` evenly spaced rows, the first and last kept.

        Plots draw it: a line of a million points shows nothing that 20 000
        do not, and costs matplotlib memory per point.

        Examples
        --------
        >>> log = Log(10, ["x"], 0, 1); log.n = 10; log.finish("completed", "")
        >>> log.thinned(4).n
        5
        """
        if self.n <= max_rows:
            return self
        rows = np.unique(np.r_[0:self.n:-(-self.n // max_rows), self.n - 1])
        out = copy.copy(self)
        for name in _SERIES:
            setattr(out, name, getattr(self, name)[rows])
        out.n = len(rows)
        return out

    def finish(self, status, detail):
        """Trim to the recorded ticks and set the final status."""
        k = self.n
        for name in _SERIES:
            setattr(self, name, getattr(self, name)[:k])
        self.status, self.status_detail = status, detail
