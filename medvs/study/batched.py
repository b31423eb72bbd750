"""A study's runs on the batched engine: the (point, controller) groups it covers, one job per group or part.

A group is every seed of one point and one controller: one scenario, N seeds, which is what
:func:`medvs.batch.run_batch` runs together. The groups it covers become jobs of the process pool
(a big group is split so that every worker has a part); the others go to the one-by-one pool. Each
job gives the rows the one-by-one path gives for its runs (:func:`medvs.study.run._one`), the
same columns and values (tests/test_sweep.py).
"""
from __future__ import annotations

import hashlib
import json
import math

from ..errors import ConfigError, describe

__all__ = ["ENGINES", "split", "run_group", "scenario_hash"]

#: ``engine`` of :func:`medvs.sweep` and ``medvs sweep --engine``
ENGINES = ("auto", "batch", "pool")


def scenario_hash(model) -> str:
    """SHA-256 of the resolved scenario ``model`` without its seed (the runs table's seed column has it):
    the same for every seed of a point and controller, so a group computes it once.

    Examples
    --------
    >>> import medvs
    >>> a, b = (medvs.load("scenarios/quickstart.yaml", set={"seed": s}).model for s in (1, 2))
    >>> scenario_hash(a) == scenario_hash(b) != scenario_hash(medvs.load("scenarios/pbvs.yaml").model)
    True
    """
    dump = model.model_dump(mode="json", by_alias=True)
    dump.pop("seed", None)
    return hashlib.sha256(json.dumps(dump, sort_keys=True, default=str).encode()).hexdigest()


def split(base, todo, params, workers, engine="auto", file="<study>", source=None):
    """The batched jobs, the runs left to the one-by-one pool, and the line saying so.

    Parameters
    ----------
    base : medvs.Scenario
        The study's base scenario.
    todo : list of Run
        The runs to do (in run order).
    params : dict
        Controller name → its ``--set`` overrides (``{"controller": {...}}``).
    workers : int
    engine : {"auto", "batch", "pool"}
        ``batch``: every group must be covered (ConfigError naming why not); ``pool``: none is batched.
    source : tuple, optional
        ``(mapping, file, folder)`` the jobs load the base scenario from (default the base's file): its
        mapping travels, so that a Dask worker needs only the files it names.

    Returns
    -------
    jobs : list of tuple
        ``(source, overrides, runs as dicts)``, one :func:`run_group` each.
    pool : list of Run
    line : str or None
        e.g. ``batched engine: 1000 runs in 1 group; process pool: 40 runs (predictive: …)``.

    Examples
    --------
    >>> from medvs.study import expand, load_study
    >>> study, file, base = load_study("studies/ibvs4_seeds.yaml")
    >>> jobs, pool, line = split(base, expand(study, base), {}, 2)
    >>> len(jobs), len(pool), line
    (2, 0, 'batched engine: 40 runs in 2 groups')
    """
    from ..batch import batch_support

    if engine not in ENGINES:
        raise ConfigError(file, "--engine", " or ".join(ENGINES), str(engine))
    if engine == "pool":
        return [], list(todo), f"process pool: {len(todo)} runs (--engine pool)" if todo else None
    source = source or (base.file, base.file, str(base.base_dir))
    groups = {}
    for r in todo:
        groups.setdefault((r.point_index, r.controller), []).append(r)
    batched, pool, reasons = [], [], {}
    for (point, controller), runs in groups.items():
        over = {**params.get(controller, {}), **runs[0].point}  # the law first, as the one-by-one run sets them
        try:
            why = batch_support(_load(source, over))
        except Exception as exc:  # noqa: BLE001 - a point that does not load: each run's own error row, one by one
            why = f"the scenario does not load ({describe(exc)})"
        if why is None:
            batched.append((over, runs))
        elif engine == "batch":
            raise ConfigError(file, "--engine", "a study whose every run the batched engine covers",
                              f"point {point}{f' under {controller}' if controller else ''}: {why}")
        else:
            pool += runs
            reasons[why] = reasons.get(why, 0) + len(runs)
    n = sum(len(runs) for _, runs in batched)
    size = max(1, math.ceil(n / max(1, workers)))  # a part a worker, unless the groups are smaller
    jobs = []
    for over, runs in batched:
        parts = math.ceil(len(runs) / size)
        cuts = [len(runs) * i // parts for i in range(parts + 1)]  # parts of equal sizes, to one run
        dumped = [r.model_dump() for r in runs]
        jobs += [(source, over, dumped[a:b]) for a, b in zip(cuts, cuts[1:])]
    said = []
    if batched:
        said.append(f"batched engine: {n} runs in {len(batched)} group{'s' * (len(batched) > 1)}")
    if pool:
        why = "; ".join(f"{k}" if len(reasons) == 1 else f"{v} runs: {k}" for k, v in reasons.items())
        said.append(f"process pool: {len(pool)} runs ({why})")
    return jobs, sorted(pool, key=lambda r: r.index), "; ".join(said) or None


def _load(source, over):
    """The base scenario of ``source`` (its mapping or file, file name, folder) with the overrides ``over``."""
    from ..api import load

    what, file, base_dir = source
    return load(what, set=over, base_dir=base_dir, file=file)


def run_group(job):
    """Worker: one batched job → its rows as a DataFrame, the columns and values of the one-by-one rows.

    A failure of the batch is every run's status, never the end of the study.
    """
    import numpy as np
    import pandas as pd

    from ..batch import run_batch
    from ..version import __version__

    source, over, runs = job
    first = runs[0]
    cols = {"run": [r["index"] for r in runs], "run_id": [r["run_id"] for r in runs],
            "point": first["point_index"], "controller": first["controller"], "seed": [r["seed"] for r in runs],
            **first["point"]}
    try:
        scn = _load(source, over)
        res = run_batch(scn, cols["seed"])
        cols["scenario_hash"] = scenario_hash(scn.model)
        cols.update(res.columns())
    except Exception as exc:  # noqa: BLE001 - these runs' status
        cols.update(status="error", status_detail=describe(exc))
    cols["medvs_version"] = __version__
    df = pd.DataFrame({k: v if np.ndim(v) else [v] * len(runs) for k, v in cols.items()})
    return df
