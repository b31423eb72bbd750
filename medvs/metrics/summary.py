"""Summary metrics of a run (the keys of metrics.json)."""
from __future__ import annotations

import math

import numpy as np

from ..geometry import inverse

__all__ = ["summarize", "pose_error", "pose_errors", "settling_time", "run_metrics", "metrics_row", "steady_start",
           "run_task", "error_by_unit", "TASKS", "SUMMARY_KEYS", "TRACKING_KEYS"]


def pose_error(cTo, cdTo):
    """Translation (m) and rotation (rad) between the current and desired device poses.

    Parameters
    ----------
    cTo, cdTo : ndarray, shape (4, 4)
        Phantom pose in the current and in the desired device frames.

    Returns
    -------
    (float, float)
        ``‖c*t_c‖`` in metres and the angle of ``c*Rc`` in radians.

    Examples
    --------
    >>> from medvs.geometry import T_from_pose
    >>> pose_error(T_from_pose([0, 0, 0.3], [0, 0, 0]), T_from_pose([0, 0, 0.2], [0, 0, 0]))
    (0.09999999999999998, 0.0)
    """
    t, angle = pose_errors(cTo[None], cdTo[None])
    return float(t[0]), float(angle[0])


def settling_time(t, y, fraction=0.02):
    """First time after which ``y`` stays below ``fraction · y[0]``; None if it never does.

    Examples
    --------
    >>> settling_time(np.arange(5.0), np.array([1.0, 0.5, 0.01, 0.01, 0.01]))
    2.0
    """
    if len(y) == 0:
        return None
    y = np.asarray(y, dtype=float)[None]
    return _float(_time_below(np.asarray(t, dtype=float)[None], y, np.ones(y.shape, bool), fraction * y[:, 0])[0])


def _time_below(t, y, valid, threshold):
    """Per run, the first logged time after which ``y`` stays ≤ ``threshold``; NaN if it never does.

    ``t, y, valid`` are (N, T) (``valid``: the run's logged rows), ``threshold`` is (N,). A run never
    above it settles at its first time; one above it at its last row never settles.
    """
    above = (y > threshold[:, None]) & valid
    T = y.shape[1]
    k = T - np.argmax(above[:, ::-1], axis=1)  # one past the last row above
    n = valid.sum(axis=1)
    rows = np.arange(len(y))
    return np.where(~above.any(axis=1), t[:, 0], np.where(k < n, t[rows, np.minimum(k, T - 1)], np.nan))


def pose_errors(cTo, cdTo):
    """Vectorised :func:`pose_error` over a time series: (k, 4, 4) → two arrays (m, rad).

    The angle is ``atan2(sin θ, cos θ)`` from the antisymmetric part and the trace
    of ``c*Rc``: ``arccos`` of the trace alone loses ``1e-16 / θ`` near θ = 0, so a
    converged run's last digits would depend on how the CPU rounds.

    Examples
    --------
    >>> from medvs.geometry import T_from_pose
    >>> T = np.stack([T_from_pose([0, 0, 0.1], [0, 0, a]) for a in (1e-9, 0.5, 3.0)])
    >>> t, a = pose_errors(T, np.eye(4)[None]); np.round(a, 15).tolist()
    [1e-09, 0.5, 3.0]
    """
    cdTc = cdTo @ inverse(cTo)
    R = cdTc[:, :3, :3]
    c = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    return np.linalg.norm(cdTc[:, :3, 3], axis=1), np.arctan2(0.5 * np.linalg.norm(w, axis=1), c)


TRACKING_KEYS = ("steady_window_s", "tracking_rms_error", "tracking_max_error", "tracking_rms_error_mm",
                 "tracking_max_error_mm", "tracking_settling_time_s", "control_effort_rms",
                 "rms_linear_velocity_mm_s", "rms_angular_velocity_deg_s")


#: The kinds of task a run does (docs/results.md#the-terminal-summary).
TASKS = ("positioning", "scanning", "insertion", "sweep")


def run_task(layout, robot, controller, features):
    """What a run's scenario asks for, which decides the rows of its terminal summary.

    The rule, first match wins:

    - ``"sweep"``: the robot inserts a needle and the law ignores the target
      (a fixed duty cycle): no target to miss;
    - ``"insertion"``: the robot inserts a needle towards a target;
    - ``"scanning"``: no feature pins a place (every ``s*`` is a relation that
      holds along a path: a force, a centring, an image quality), so the
      desired pose is no goal;
    - ``"positioning"``: the rest, tracking a moving target included.

    Parameters
    ----------
    layout : Layout
        Where the reference device is, and which robot is commanded.
    robot : Robot
        The commanded robot (:attr:`~medvs.robot.base.Robot.inserts`).
    controller : Controller
        Its law (:attr:`~medvs.controller.base.Controller.aims`).
    features : list of Feature
        Every feature of the run (:attr:`~medvs.feature.base.Feature.pins_place`).

    Returns
    -------
    (str, bool)
        One of :data:`TASKS`, and whether the reference device moves: False
        when the commanded robot does not carry it (fixed in the world or on
        a robot held still, as an eye-to-hand camera).

    Examples
    --------
    >>> from medvs.scenario.load import validate_scenario
    >>> from medvs.sim.build import build
    >>> scn = {"phantom": "planar_4dots", "device": {"type": "endoscope", "mode": "ideal"},
    ...        "features": [{"type": "point", "markers": ["P1", "P2", "P3", "P4"]}],
    ...        "controller": {"type": "p", "lambda": 0.8},
    ...        "start": {"cMo": {"t_mm": [0, 0, 450], "rpy_deg": [180, 0, 0]}},
    ...        "desired": {"cMo": {"t_mm": [0, 0, 300], "rpy_deg": [180, 0, 0]}}}
    >>> sim = build(validate_scenario(scn))          # shipped phantoms only: any cwd, any install
    >>> run_task(sim.layout, sim.robot, sim.controller, sim.stack.features)
    ('positioning', True)
    """
    moves = layout.placements[layout.reference].on == layout.robot
    if robot.inserts:
        return ("insertion" if controller.aims else "sweep"), moves
    if not any(f.pins_place for f in features):
        return "scanning", moves
    return "positioning", moves


def error_by_unit(log):
    """‖e‖₂ of each unit's components, initial, final and RMS over the run, in the unit the plots draw.

    A norm adding newtons and radians has no unit; one per unit does.

    Parameters
    ----------
    log : Log
        Its ``units`` (one SI unit per component) and ``e``, shape (k, m).

    Returns
    -------
    list of (str, float, float, float)
        ``(unit, initial, final, rms)`` per unit in order of first appearance
        (:func:`medvs.report.plots.unit_groups`: m as mm, rad as deg).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> log = SimpleNamespace(units=["N", "rad"], e=np.array([[2.0, 0.1], [0.5, 0.0]]))
    >>> [(u, a, b, round(r, 3)) for u, a, b, r in error_by_unit(log)]
    [('N', 2.0, 0.5, 1.458), ('deg', 5.729577951308233, 0.0, 4.051)]
    """
    from ..report.plots import unit_groups

    out = []
    for unit, k, idx in unit_groups(log.units):
        n = np.linalg.norm(log.e[:, idx], axis=1) * k
        out.append((unit, float(n[0]), float(n[-1]), float(math.sqrt(np.mean(n**2)))))
    return out


def summarize(log, *, scenario, controller, robot, look_axis) -> dict:
    """Metrics of a finished run.

    Parameters
    ----------
    log : Log
    scenario : Scenario
        Its ``desired.cMo`` and steady window (``run.steady_after``, ``run.duration``).
    controller : Controller
        Its own facts (:meth:`~medvs.controller.base.Controller.info`).
    robot : Robot
        The commanded robot: its facts and metrics (:meth:`~medvs.robot.base.Robot.info`,
        :meth:`~medvs.robot.base.Robot.metrics`).
    look_axis : int
        The reference device's viewing axis (0, 1, 2: x, y, z of its frame), along which
        ``max_retreat_mm`` is measured.

    Returns
    -------
    dict
        JSON-ready, every value finite or None. Keys are documented in
        docs/results.md.
    """
    with np.errstate(all="ignore"):  # a diverged run's overflow becomes null in metrics.json
        return _summarize(log, scenario, controller, robot, look_axis)


#: the metrics of :func:`run_metrics` before ``controller_info``, in metrics.json's order
SUMMARY_KEYS = ("convergence_time_s", "settling_time_s", "initial_feature_error", "final_feature_error",
                "rms_feature_error", "final_pose_error_mm", "final_pose_error_deg", "device_path_length_mm",
                "device_straight_line_mm", "path_ratio", "max_retreat_mm", "max_linear_velocity_mm_s",
                "max_angular_velocity_deg_s", "max_cond_J")


def _masked(x, mask, how):
    """``how`` (np.sum or np.max) of (N, T) ``x`` over each run's ``mask``ed rows."""
    return how(np.where(mask, x, 0.0 if how is np.sum else -np.inf), axis=1)


def run_metrics(t, n, enorm, pos, axis0, v, u, cond, cTo, converged, cdTo, steady_after):
    """The numeric metrics of N runs at once, each of its own length: arrays (N,), NaN where a run's metric is None.

    One implementation for both engines: :func:`summarize` calls it with N = 1, the batched
    engine (:mod:`medvs.batch`) with its runs. Each run ``i`` logged ``n[i] ≥ 1`` rows; the rows past
    them are ignored whatever they hold.

    Parameters
    ----------
    t : ndarray, shape (N, T) or (1, T)
        Time of each logged row (s).
    n : ndarray of int, shape (N,)
    enorm, cond : ndarray, shape (N, T)
        ‖e‖ and cond(Ĵ) of each row.
    pos : ndarray, shape (N, T, 3)
        The reference device's position in the world (m).
    axis0 : ndarray, shape (N, 3)
        Its viewing axis at the first row, in the world.
    v, u : ndarray, shape (N, T, 6) and (N, T, ndof)
        The device's velocity ``W u`` and the command.
    cTo : ndarray, shape (N, T, 4, 4)
        The phantom's true pose in the device frame.
    converged : ndarray of bool, shape (N,)
    cdTo : ndarray, shape (4, 4)
        ``desired.cMo``.
    steady_after : float
        Start of the tracking window (s).

    Returns
    -------
    dict of str to ndarray, shape (N,)
        ``simulated_time_s``, :data:`SUMMARY_KEYS`, ``steady_window_end`` and :data:`TRACKING_KEYS`
        but ``steady_window_s``.

    Examples
    --------
    >>> t = np.array([[0.0, 0.1, 0.2]]); e = np.array([[1.0, 0.5, 0.0], [2.0, 1.0, 9.0]])
    >>> T = np.broadcast_to(np.eye(4), (2, 3, 4, 4))
    >>> m = run_metrics(t, np.array([3, 2]), e, np.zeros((2, 3, 3)), np.zeros((2, 3)), np.zeros((2, 3, 6)),
    ...                 np.zeros((2, 3, 6)), np.ones((2, 3)), T, np.array([True, False]), np.eye(4), 0.0)
    >>> m["final_feature_error"].tolist(), m["convergence_time_s"].tolist(), m["settling_time_s"].tolist()
    ([0.0, 1.0], [0.2, nan], [0.2, nan])
    """
    N, T = enorm.shape
    t = np.broadcast_to(t, (N, T))
    rows, last = np.arange(N), n - 1
    valid = np.arange(T) < n[:, None]
    t_last = t[rows, last]
    terr, rerr = pose_errors(cTo[rows, last], cdTo[None])
    path = _masked(np.linalg.norm(np.diff(pos, axis=1), axis=2), valid[:, 1:], np.sum)
    straight = np.linalg.norm(pos[rows, last] - pos[:, 0], axis=1)
    # Excursion along the initial viewing axis (a camera's optical axis, a probe's depth axis),
    # positive when the device backs away.
    retreat = _masked(-np.einsum("ntk,nk->nt", pos - pos[:, :1], axis0), valid, np.max)
    e2 = enorm**2
    out = {
        "simulated_time_s": t_last,
        "convergence_time_s": np.where(converged, t_last, np.nan),
        "settling_time_s": _time_below(t, enorm, valid, 0.02 * enorm[:, 0]),
        "initial_feature_error": enorm[:, 0],
        "final_feature_error": enorm[rows, last],
        "rms_feature_error": np.sqrt(_masked(e2, valid, np.sum) / n),
        "final_pose_error_mm": terr * 1e3,
        "final_pose_error_deg": np.degrees(rerr),
        "device_path_length_mm": path * 1e3,
        "device_straight_line_mm": straight * 1e3,
        # A ratio to a near-zero straight line (pure rotation) says nothing.
        "path_ratio": np.where(straight > 1e-3, path / np.where(straight > 1e-3, straight, 1.0), np.nan),
        "max_retreat_mm": np.round(np.maximum(0.0, retreat) * 1e3, 9) + 0.0,  # no 1e-30 of rounding noise, no −0
        "max_linear_velocity_mm_s": _masked(np.linalg.norm(v[..., :3], axis=2), valid, np.max) * 1e3,
        "max_angular_velocity_deg_s": np.degrees(_masked(np.linalg.norm(v[..., 3:], axis=2), valid, np.max)),
        "max_cond_J": _masked(cond, valid, np.max),
    }
    # Tracking quality over the steady window t ≥ steady_after: RMS and max of ‖e‖ (feature units) and of
    # the 3D error ‖c*t_c‖ (mm), RMS control effort, and the settling time: the first time after which ‖e‖
    # stays below max(2 % of its peak, 1.2 × its steady-window maximum), i.e. inside the envelope of the
    # steady (possibly periodic) error. A run that ended before the window has no values.
    w = (t >= steady_after - 1e-9) & valid
    nw = w.sum(axis=1)
    has = nw > 0
    err_m = np.zeros((N, T))
    err_m[w] = pose_errors(cTo[w], cdTo[None])[0]
    emax_w = _masked(enorm, w, np.max)
    threshold = np.maximum(0.02 * _masked(enorm, valid, np.max), 1.2 * emax_w)
    with np.errstate(invalid="ignore", divide="ignore"):
        tracking = {
            "steady_window_end": t_last,
            "tracking_rms_error": np.sqrt(_masked(e2, w, np.sum) / nw),
            "tracking_max_error": emax_w,
            "tracking_rms_error_mm": np.sqrt(_masked(err_m**2, w, np.sum) / nw) * 1e3,
            "tracking_max_error_mm": _masked(err_m, w, np.max) * 1e3,
            "tracking_settling_time_s": _time_below(t, enorm, valid, threshold),
            "control_effort_rms": np.sqrt(_masked(np.sum(u**2, axis=2), w, np.sum) / nw),
            "rms_linear_velocity_mm_s": np.sqrt(_masked(np.sum(v[..., :3] ** 2, axis=2), w, np.sum) / nw) * 1e3,
            "rms_angular_velocity_deg_s": np.degrees(np.sqrt(_masked(np.sum(v[..., 3:] ** 2, axis=2), w, np.sum)
                                                             / nw)),
        }
    out.update({k: np.where(has, x, np.nan) for k, x in tracking.items()})
    return out


def _float(x):
    """A metric's value: a float, or None for NaN or infinity (a metric without a value)."""
    x = float(x)
    return x if math.isfinite(x) else None


def metrics_row(m, i, steady_after) -> dict:
    """Run ``i``'s metrics of :func:`run_metrics`' arrays ``m``, as :func:`summarize` writes them."""
    row = {k: _float(x[i]) for k, x in m.items()}
    end = row.pop("steady_window_end")
    row["steady_window_s"] = None if row["tracking_max_error"] is None else [float(steady_after), end]
    return row


def steady_start(scenario) -> float:
    """The start of the tracking window (s): ``run.steady_after``, by default half the duration."""
    steady = scenario.run.steady_after
    return 0.5 * scenario.run.duration if steady is None else steady


def _summarize(log, scenario, controller, robot, look_axis) -> dict:
    k = log.n
    out = {"status": log.status, "status_detail": log.status_detail, "iterations": int(k),
           "simulated_time_s": float(log.t[-1]) if k else 0.0}
    if k == 0:
        return out
    cdTo, steady = scenario.desired.cMo.T(), steady_start(scenario)
    wTc = log.wTc[:k]
    m = run_metrics(log.t[None, :k], np.array([k]), log.enorm[None, :k], wTc[None, :, :3, 3],
                    wTc[None, 0, :3, look_axis], log.v[None, :k], log.u[None, :k], log.cond[None, :k],
                    log.cTo[None, :k], np.array([log.status == "converged"]), cdTo, steady)
    row = metrics_row(m, 0, steady)
    out.update((key, row[key]) for key in SUMMARY_KEYS)
    out["controller_info"] = controller.info()
    robot_info = robot.info()
    if robot_info:  # a robot's own facts: a needle's insertion depth and spins
        out["robot_info"] = robot_info
    out.update(robot.metrics(log.cTo[k - 1], cdTo))  # a needle's targeting error
    out.update((key, row[key]) for key in TRACKING_KEYS)
    return out
