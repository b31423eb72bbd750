"""Running a study on an executor (:mod:`.executor`), in chunks committed atomically, and its two tables.

A results folder of a sweep holds ``chunks/part-NNNNN.parquet`` (each written to a
temporary name, then renamed: a kill loses no finished chunk and leaves no half
one), ``study.json`` (the study and the hash ``--resume`` must find again), and at
the end ``runs.parquet`` and ``summary.parquet``, assembled from the chunks in run
order, so a resumed study gives the table an uninterrupted one gives.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

from ..errors import ConfigError
from ..version import __version__
from .batched import run_group, scenario_hash, split

__all__ = ["run_study", "runs_table", "summary_table", "progress_counter"]

#: the runs table's first columns; then the parameters, then the metrics (sorted by name)
FIRST = ["run", "run_id", "point", "controller", "seed", "status"]
#: metrics that are not one number of the run (or repeat a column, or change from one run to the next);
#: steady_window_s is a pair, or None for a run that ended before the window
_SKIP = {"seed", "wall_time_s", "medvs_version", "status", "steady_window_s"}
#: each statistic of the summary, on the grouped metrics: one vectorised call each (a lambda per column costs
#: a Python call per group and column, a third of a second for a 1000-run study)
_STATS = {"mean": lambda g: g.mean(), "std": lambda g: g.std(ddof=0), "median": lambda g: g.median(),
          "p95": lambda g: g.quantile(0.95)}


def _source(base):
    """The base scenario as a worker makes it again: its mapping (named), file name and folder.

    The mapping travels rather than the file, so a Dask worker needs only the files it names.
    """
    return {"name": base.name, **base.mapping()}, base.file, str(base.base_dir)


def _one(job):
    """Worker: one run of the study → its row. A failure is the row's status, never the end of the study."""
    from ..api import load

    (raw, file, base_dir), run, controller = job
    row = {"run": run["index"], "run_id": run["run_id"], "point": run["point_index"],
           "controller": run["controller"], "seed": run["seed"], **run["point"]}
    try:
        # The law first, then the point: a swept controller.* field applies to every law compared.
        scn = load(raw, set={**controller, **run["point"], "seed": run["seed"]}, base_dir=base_dir, file=file)
        metrics = scn.run().metrics
        row["scenario_hash"] = scenario_hash(scn.model)
    except Exception as exc:  # noqa: BLE001 - this run's status
        from ..errors import describe

        metrics = {"status": "error", "status_detail": describe(exc)}
    row["status"] = metrics["status"]
    row.update({k: v for k, v in metrics.items() if k not in _SKIP and (v is None or isinstance(v, (int, float, str)))})
    row["medvs_version"] = __version__
    return row


def _write_atomic(df, path: Path):
    tmp = path.with_name(f".{path.name}.tmp")
    df.to_parquet(tmp, engine="pyarrow", index=False)
    os.replace(tmp, path)


def _chunks(folder: Path) -> list[Path]:
    return sorted((folder / "chunks").glob("part-*.parquet"))


def _reopen(out: Path, digest: str) -> set:
    """The ids of the runs a folder of the same study (``--resume``) already holds; it writes nothing."""
    from ..report.folder import MARKER

    stamp = out / "study.json"
    if not (out / MARKER).is_file() or not stamp.is_file():
        raise ConfigError("--resume", str(out), "a folder an earlier medvs sweep of this study wrote",
                          "no such folder" if not out.exists() else "a folder medvs sweep did not write")
    if json.loads(stamp.read_text()).get("hash") != digest:
        raise ConfigError("--resume", str(out), "the same study and base scenario as when it started",
                          "a changed study (start again without --resume)")
    import pandas as pd

    return {i for p in _chunks(out) for i in pd.read_parquet(p, columns=["run_id"])["run_id"]}


def _create(out: Path, digest: str, study_dump: dict) -> None:
    """Make the folder of a new study (``check_out`` has allowed ``out``)."""
    from ..report.folder import MARKER

    stamp = out / "study.json"
    if os.path.lexists(out):
        shutil.rmtree(out) if out.is_dir() and not out.is_symlink() else out.unlink()
    (out / "chunks").mkdir(parents=True)
    (out / MARKER).write_text(json.dumps({"written_by": "medvs sweep", "version": __version__}) + "\n")
    stamp.write_text(json.dumps({"hash": digest, "study": study_dump}, indent=1, default=str) + "\n")


def progress_counter(total, stream=None):
    """A line ``runs 12/40, 1 failed, ~8 s left`` on standard error, rewritten after each run.

    The time left is estimated from the runs since the first call (a resumed study starts midway).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO(); show = progress_counter(4, stream=out); show(2, 1)
    >>> out.getvalue().split(",")[:2]
    ['\\r  runs 2/4', ' 1 failed']
    """
    import sys

    since = []  # (time, runs done) at the first call

    def show(n, failed):
        since[:] = since or [(time.perf_counter(), n)]
        rate = (n - since[0][1]) / max(time.perf_counter() - since[0][0], 1e-9)
        left = f"~{(total - n) / rate:.0f} s left" if rate > 0 and n < total else "done" if n >= total else "…"
        print(f"\r  runs {n}/{total}, {failed} failed, {left}   ", end="", file=stream or sys.stderr, flush=True)

    return show


def run_study(study, file, base, runs, out: Path, *, workers=None, resume=False, force=False, chunk=None,
              progress=None, engine="auto", say=None, executor=None):
    """Run the ``runs`` of ``study`` not yet in ``out``; write runs.parquet and summary.parquet there.

    Parameters
    ----------
    workers : int, optional
        Parallel runs of the default executor (default: one per core).
    chunk : int, optional
        Runs per committed chunk (default four per worker, at least 8).
    executor : optional
        Where the runs run (:mod:`.executor`; default the local pool of ``workers``); the caller closes it.
    progress : callable(done, failed), optional
    engine : {"auto", "batch", "pool"}
        Which groups of runs go to the batched engine (:func:`medvs.study.batched.split`).
    say : callable(str), optional
        Told once which runs go where.

    Returns
    -------
    pandas.DataFrame
        The runs table (:func:`runs_table`); ``.attrs["ran"]``: how many ran now.
    """
    from .. import registry
    from ..comparison import controller_variants
    from ..report.folder import check_out
    from ..status import FAILED
    from .executor import LocalExecutor
    from .study import study_hash

    import pandas as pd

    executor = executor or LocalExecutor(workers)
    workers = executor.workers
    chunk = chunk or max(8, 4 * workers)
    out, digest = Path(out), study_hash(study, base)
    if not resume:
        check_out(out, force)
    done = _reopen(out, digest) if resume else set()
    params = {name: {"controller": p.model_dump(by_alias=True)}
              for name, p in controller_variants(base.model, study.controllers, file)}
    todo = [r for r in runs if r.run_id not in done]
    ran = len(todo)
    # Which engine runs what, before anything is written: a refusal (--engine batch) leaves no folder.
    jobs, todo_pool, line = split(base, todo, params, workers, engine, file, _source(base))
    if not resume:
        _create(out, digest, study.model_dump(mode="json"))
    for p in params.values():
        registry.get("controller", p["controller"]["type"]).cls.prepare()
    parts = _chunks(out)
    number = int(parts[-1].stem.split("-")[1]) if parts else 0
    failed = sum(int(pd.read_parquet(p, columns=["status"])["status"].isin(FAILED).sum()) for p in parts)
    if say and line:
        say(line)
    # The batched groups first, through the same pool: a round of a job a worker, each job's rows one chunk
    # committed as its round ends (a stopped sweep keeps the rounds done).
    done_now = len(runs) - len(todo)
    for k in range(0, len(jobs), workers):
        part = jobs[k:k + workers]
        n = sum(len(j[2]) for j in part)
        tick = (lambda f, start=done_now, n=n: progress(start + round(f * n), failed)) if progress else None
        for df in executor.map(run_group, part, tick):
            failed += int(df["status"].isin(FAILED).sum())
            number += 1
            _write_atomic(df, Path(out) / "chunks" / f"part-{number:05d}.parquet")
        done_now += n
    todo = todo_pool
    for k in range(0, len(todo), chunk):
        jobs = [(_source(base), r.model_dump(), params.get(r.controller, {})) for r in todo[k:k + chunk]]
        first = len(runs) - len(todo) + k
        # The first run of the study runs here: its imports and first-call costs (0.6 s for the 4-point IBVS) are
        # then paid once, and every worker forked afterwards starts warm.
        rows = [_one(jobs.pop(0))] if k == 0 and executor.warms_here else []
        start, n = first + len(rows), len(jobs)
        tick = (lambda f, start=start, n=n: progress(start + round(f * n), failed)) if progress else None
        if tick:
            tick(0.0)
        rows += executor.map(_one, jobs, tick) if jobs else []
        failed += sum(r["status"] in FAILED for r in rows)
        number += 1
        _write_atomic(pd.DataFrame(rows), Path(out) / "chunks" / f"part-{number:05d}.parquet")
        if progress:
            progress(first + len(rows), failed)
    table = runs_table(out, runs, list(study.parameters))
    _write_atomic(table, Path(out) / "runs.parquet")
    _write_atomic(summary_table(table, list(study.parameters)), Path(out) / "summary.parquet")
    table.attrs["ran"] = ran  # the others were in the folder already (--resume)
    return table


def runs_table(out, runs, parameters):
    """The chunks of ``out``, one row per run of ``runs`` in run order, typed the same whatever the chunking."""
    import pandas as pd

    want = {r.run_id for r in runs}
    table = pd.concat([pd.read_parquet(p) for p in _chunks(out)], ignore_index=True)
    table = table[table["run_id"].isin(want)].drop_duplicates("run_id").sort_values("run").reset_index(drop=True)
    metrics = sorted(c for c in table.columns if c not in {*FIRST, *parameters})
    table = table[[*FIRST, *parameters, *metrics]].convert_dtypes()
    empty = [c for c in metrics if table[c].isna().all()]  # e.g. no run converged: None or NaN, a float column
    return table.astype({c: "Float64" for c in empty})


def summary_table(table, parameters):
    """Per controller and point: runs, failures, and mean, std, median, p95 of every numeric metric.

    Failed runs count in ``failed`` and give their metrics too when they have any (a diverged run's
    error is part of the picture); statistics skip the missing values.
    """
    import pandas as pd

    from ..status import FAILED

    keys = ["point", "controller"]
    numeric = [c for c in table.columns if c not in {*FIRST, *parameters, "run_id"}
               and pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c])]
    groups = table.groupby(keys, sort=True)
    out = groups[parameters].first() if parameters else groups.size().to_frame()[[]]
    out["runs"] = groups.size()
    out["failed"] = table["status"].isin(FAILED).groupby([table[k] for k in keys], sort=True).sum().astype(int)
    data = table[keys + numeric].astype({c: "float64" for c in numeric}).groupby(keys, sort=True)[numeric]
    parts = {name: stat(data) for name, stat in _STATS.items()}
    stats = pd.concat([parts[name][c].rename(f"{c}_{name}") for c in numeric for name in _STATS], axis=1)
    # copy(): one block per dtype (a column per Series would make reset_index warn of a fragmented frame).
    return out.join(stats).copy().reset_index().convert_dtypes()
