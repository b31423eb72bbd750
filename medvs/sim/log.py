"""Preallocated time series of a run (one row a control tick)."""
from __future__ import annotations

import copy

import numpy as np

__all__ = ["Log"]

#: the per-tick arrays of a log
_SERIES = ("t", "s", "s_star", "e", "enorm", "v", "u", "wTc", "cTo", "cond", "robots_wTe", "q", "measured")


class Log:
    """Time series of one run, written in place (no allocation in the loop).

    Parameters
    ----------
    n : int
        Ticks to hold.
    labels : list of str
        Labels of the task components.
    ndof : int
        Size of the robot command.
    columns : dict
        Device name → names of the columns it adds (:meth:`Modality.log_columns`).
    robots : list of str
        Names of the robots whose effector poses are logged.
    reference : str
        The device whose pose ``wTc`` and view ``cTo`` are logged; the others'
        views are in :attr:`device_poses` too.
    s_star : ndarray, shape (m,), optional
        The desired features, the same at every tick.
    units : list of str, optional
        The SI unit of each task component (:meth:`~medvs.feature.base.Feature.component_units`;
        default ``""``, none).
    n_joints : int, optional
        Joints of the commanded robot whose positions are logged (0, the default: a free carrier).

    Attributes (after :meth:`finish`, trimmed to the ticks run)
    ----------
    t : (k,) s
    s, s_star, e : (k, m) in each component's unit (:attr:`units`)
    enorm : (k,) ‖e‖₂ over all components, whatever their units (the stop test)
    v : (k, 6) commanded twist of the reference device in its frame (m/s, rad/s)
    u : (k, n) robot command
    wTc : (k, 4, 4) true pose of the reference device in the world frame
    cTo : (k, 4, 4) true phantom pose in the reference device's frame
    cond : (k,) cond(Ĵ)
    robots_wTe : (k, r, 4, 4) true effector pose of every robot
    q : (k, n_joints) the commanded robot's joint positions (rad), none for a free carrier
    device_poses : dict
        Device name → (k, 4, 4) true phantom pose in its frame (the
        reference device's is ``cTo`` itself).
    device_columns : dict
        Device name → (k, c) array of its own columns (NaN where it had nothing).
    status, status_detail : str

    Examples
    --------
    >>> log = Log(3, ["x"], 1, {"cam": ["px_P1_u"]}, ["arm"])
    >>> log.device_columns["cam"].shape
    (3, 1)
    """

    def __init__(self, n, labels, ndof, columns=None, robots=("robot",), reference="device", s_star=None,
                 units=None, n_joints=0):
        m = len(labels)
        self.labels = list(labels)
        self.units = list(units) if units is not None else [""] * m
        self.robots = list(robots)
        self.n = 0
        self.t = np.zeros(n)
        self.s = np.zeros((n, m))
        self.s_star = np.zeros((n, m))
        if s_star is not None:  # constant over a run: written once, not every tick
            self.s_star[:] = s_star
        self.e = np.zeros((n, m))
        self.measured = np.ones((n, m), bool)  # False: an optional feature's row not measured (s = s*, e = 0)
        self.enorm = np.zeros(n)
        self.v = np.zeros((n, 6))
        self.u = np.zeros((n, ndof))
        self.wTc = np.zeros((n, 4, 4))
        self.cTo = np.zeros((n, 4, 4))
        self.cond = np.zeros(n)
        self.robots_wTe = np.zeros((n, len(self.robots), 4, 4))
        self.q = np.zeros((n, n_joints))
        self.reference = reference
        self.column_names = {name: list(cols) for name, cols in (columns or {}).items()}
        self.device_poses = {name: self.cTo if name == reference else np.zeros((n, 4, 4))
                             for name in [reference, *self.column_names]}
        self.device_columns = {name: np.full((n, len(cols)), np.nan) for name, cols in self.column_names.items()}
        self.status = "error"
        self.status_detail = ""

    @staticmethod
    def row_bytes(dim: int, ndof: int, n_columns: int, n_robots: int = 1, n_devices: int = 1,
                  n_joints: int = 0) -> int:
        """Bytes one tick takes in a log (float64 everywhere).

        Examples
        --------
        >>> Log.row_bytes(8, 6, 10)
        784
        """
        return 8 * (1 + 3 * dim + 1 + 6 + ndof + 32 + 1 + 16 * n_robots + 16 * (n_devices - 1) + n_columns
                    + n_joints) + dim

    def record(self, *, t, s, e, enorm, v, u, wTc, cTo, cond, robots_wTe, views=(), q=None, valid=None,
               s_star=None):
        """Append one control tick, each series by its name (the attributes above, one row of each).

        Keyword-only: eleven same-shaped arrays by position were one swap away
        from a wrong log, and a call by names costs the loop nothing measurable
        (no record object is built each tick).

        Parameters
        ----------
        t, s, e, enorm, v, u, wTc, cTo, cond
            This tick's row of the series of the same name.
        robots_wTe : sequence of ndarray (4, 4)
            Every robot's effector pose, in :attr:`robots` order.
        views : iterable of (str, ndarray (4, 4))
            ``(device, cTo)`` of the devices other than the reference.
        q : ndarray, shape (n_joints,), optional
            The commanded robot's joints, for a log that holds them.
        valid : ndarray of bool, shape (m,), optional
            Which task rows were measured (``TaskState.valid``); None: all of them.
        s_star : ndarray, shape (m,), optional
            The desired features of this tick's error, for a moving reference; None: the constant
            ``s*`` given at construction.

        The device columns are filled in place by their modality.

        Examples
        --------
        >>> log = Log(2, ["x"], 1, robots=["arm"])
        >>> log.record(t=0.0, s=[1.0], e=[0.5], enorm=0.5, v=np.zeros(6), u=[0.1], wTc=np.eye(4),
        ...            cTo=np.eye(4), cond=1.0, robots_wTe=[np.eye(4)])
        >>> log.n, log.e[0].tolist()
        (1, [0.5])
        """
        k = self.n
        self.t[k] = t
        self.s[k] = s
        if s_star is not None:
            self.s_star[k] = s_star
        self.e[k] = e
        self.enorm[k] = enorm
        self.v[k] = v
        self.u[k] = u
        self.wTc[k] = wTc
        self.cTo[k] = cTo
        self.cond[k] = cond
        for j, wTe in enumerate(robots_wTe):
            self.robots_wTe[k, j] = wTe
        for name, view in views:
            self.device_poses[name][k] = view
        if q is not None:
            self.q[k] = q
        if valid is not None:
            self.measured[k] = valid
        self.n = k + 1

    def _rows(self, rows):
        out = copy.copy(self)
        for name in _SERIES:
            setattr(out, name, getattr(self, name)[rows])
        out.device_columns = {name: a[rows] for name, a in self.device_columns.items()}
        out.device_poses = {name: out.cTo if name == self.reference else a[rows]
                            for name, a in self.device_poses.items()}
        return out

    def thinned(self, max_rows: int) -> "Log":
        """A copy holding at most about ``max_rows`` evenly spaced rows, the first and last kept.

        Plots draw it: a line of a million points shows nothing that 20 000
        do not, and costs matplotlib memory per point.

        Examples
        --------
        >>> log = Log(10, ["x"], 1); log.n = 10; log.finish("completed", "")
        >>> log.thinned(4).n    # rows 0, 3, 6 and 9
        4
        """
        if self.n <= max_rows:
            return self
        rows = np.unique(np.r_[0:self.n:-(-self.n // max_rows), self.n - 1])
        out = self._rows(rows)
        out.n = len(rows)
        return out

    def finish(self, status, detail):
        """Trim to the recorded ticks and set the final status."""
        trimmed = self._rows(slice(0, self.n))
        self.__dict__.update(trimmed.__dict__)
        self.status, self.status_detail = status, detail
