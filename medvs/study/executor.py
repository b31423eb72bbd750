"""Where a study's runs run: the local process pool, or a Dask cluster (docs/sweeps.md).

An executor has ``map(fn, jobs, progress) -> list``: ``fn`` over ``jobs``, the results in job
order, ``progress(fraction)`` after each finished job; ``workers``, how many jobs run at once
(the chunk size follows it); and ``close()``. Ctrl-C or SIGTERM during ``map`` stops the jobs in
flight and raises :class:`~medvs.errors.Interrupted`. :func:`open_executor` reads the
``--executor`` string and checks it, and for Dask the scheduler, before anything is written.
"""
from __future__ import annotations

import os
import signal
from urllib.parse import urlsplit

from ..errors import ConfigError, Interrupted, describe

__all__ = ["LocalExecutor", "DaskExecutor", "open_executor", "parse_executor"]

#: the port ``dask scheduler`` listens on by default
DASK_PORT = 8786
#: seconds a scheduler (and then one of its workers) has to answer
CONNECT_TIMEOUT = 5.0


class _Executor:
    """What both executors share: ``with executor:`` closes it on leaving."""

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalExecutor(_Executor):
    """The pool of ``medvs compare`` (:func:`medvs.comparison.run_all`): a forked process per job.

    Parameters
    ----------
    workers : int, optional
        Jobs at once (default: one per core).

    Examples
    --------
    >>> LocalExecutor(2).map(abs, [-1, 2, -3], None)
    [1, 2, 3]
    """

    #: the study's first run runs in this process, so that every forked worker starts warm
    warms_here = True

    def __init__(self, workers=None):
        self.workers = workers or os.cpu_count() or 1

    def map(self, fn, jobs, progress=None):
        from ..comparison import run_all

        return run_all(jobs, min(self.workers, len(jobs)), progress, fn) if jobs else []

    def __repr__(self):
        return f"<LocalExecutor {self.workers} workers>"


class DaskExecutor(_Executor):
    """Jobs submitted to a running ``distributed`` scheduler; results gathered in job order.

    Parameters
    ----------
    address : str
        The scheduler, ``tcp://HOST:PORT``.
    where : (str, str)
        The file and field a :class:`ConfigError` names (``("--executor", "")`` for the CLI).
    timeout : float, optional
        Seconds the scheduler, then a first worker, has to answer (default :data:`CONNECT_TIMEOUT`).

    Raises
    ------
    ConfigError
        ``distributed`` is not installed, no scheduler answers, it has no worker, or its workers
        cannot import this medvs (another version would give other results).

    Notes
    -----
    ``fn`` and its jobs are pickled to the workers, which must have medvs installed, and the
    files the jobs name (phantoms, recorded motion) at the same paths.
    """

    warms_here = False  # the workers are long-lived processes: nothing to warm here

    def __init__(self, address, where=("--executor", ""), timeout=None):
        timeout = CONNECT_TIMEOUT if timeout is None else timeout
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError(*where, "the package distributed for a Dask executor", address,
                              hint="pip install 'medvs[dask]'") from None
        from ..version import __version__

        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(*where, f"a Dask scheduler answering at {address} within {timeout:g} s",
                              describe(exc), hint="start one with `dask scheduler` and `dask worker "
                              f"{address}` (docs/sweeps.md)") from None
        try:
            self.client.wait_for_workers(1, timeout=timeout)
            versions = set(self.client.run(_medvs_version).values())
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ConfigError(*where, f"a Dask scheduler at {address} with at least one worker", describe(exc),
                              hint=f"start workers with `dask worker {address}`") from None
        except Exception as exc:  # noqa: BLE001 - a worker that cannot unpickle medvs' function
            self.close()
            raise ConfigError(*where, f"Dask workers that can import medvs {__version__}", describe(exc)) from None
        if versions != {__version__}:
            self.close()
            raise ConfigError(*where, f"Dask workers running medvs {__version__}, as here", sorted(versions))
        self.address = address
        self.workers = max(1, sum(self.client.nthreads().values()))

    def map(self, fn, jobs, progress=None):
        from distributed import as_completed

        futures = self.client.map(fn, jobs, pure=False)  # two equal jobs are two runs
        main = _main_thread()
        # Ctrl-C and SIGTERM end the wait for the futures here; the finally cancels those left.
        handlers = {s: signal.signal(s, _raise) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        try:
            for n, _ in enumerate(as_completed(futures, loop=self.client.loop), 1):
                if progress:
                    progress(n / len(futures))
            return self.client.gather(futures)
        except BaseException:
            self.client.cancel(futures)
            raise
        finally:
            for s, h in handlers.items():
                signal.signal(s, h)

    def close(self):
        self.client.close()

    def __repr__(self):
        return f"<DaskExecutor {self.address}, {self.workers} worker threads>"


def _medvs_version():
    from medvs.version import __version__

    return __version__


def _main_thread():
    import threading

    return threading.current_thread() is threading.main_thread()


def _raise(signum, frame):
    raise Interrupted(signum)


def parse_executor(text, where=("--executor", "")):
    """``"local"`` → None; ``"dask://HOST[:PORT]"`` → the scheduler's address ``"tcp://HOST:PORT"``.

    Raises
    ------
    ConfigError
        Another scheme, no host, a port that is not 1–65535, or a path or query.

    Examples
    --------
    >>> parse_executor("local") is None, parse_executor("dask://10.0.0.5:8786"), parse_executor("dask://node7")
    (True, 'tcp://10.0.0.5:8786', 'tcp://node7:8786')
    >>> parse_executor("dask://node7:0")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: --executor: expected local or dask://HOST:PORT (a port from 1 to 65535), found ...
    """
    if text in (None, "local"):
        return None
    expected = "local or dask://HOST:PORT"
    try:
        url = urlsplit(str(text))
        port = url.port
    except ValueError:
        raise ConfigError(*where, f"{expected} (a port from 1 to 65535)", text) from None
    if url.scheme != "dask":
        raise ConfigError(*where, expected, text, hint="the scheme is local or dask")
    if not url.hostname or url.path not in ("", "/") or url.query or url.fragment or url.username:
        raise ConfigError(*where, f"{expected} (a host, no path)", text)
    if port == 0:
        raise ConfigError(*where, f"{expected} (a port from 1 to 65535)", text)
    host = f"[{url.hostname}]" if ":" in url.hostname else url.hostname
    return f"tcp://{host}:{port or DASK_PORT}"


def open_executor(text=None, workers=None, where=("--executor", ""), workers_where=("--workers", "")):
    """The executor ``text`` names (default local), connected and checked; close it after the study.

    Parameters
    ----------
    text : str, optional
        ``local`` (default) or ``dask://HOST:PORT``.
    workers : int, optional
        The local pool's size; refused with Dask, whose workers are the cluster's.
    where, workers_where : (str, str)
        The file and field an error names for each (the CLI's flags by default).

    Examples
    --------
    >>> with open_executor("local", 2) as ex:
    ...     ex.map(len, ["a", "bc"], None)
    [1, 2]
    """
    address = parse_executor(text, where)
    if address and workers is not None:
        raise ConfigError(*workers_where, f"no worker count with {text} (its cluster's workers run the study)",
                          workers)
    return DaskExecutor(address, where) if address else LocalExecutor(workers)
