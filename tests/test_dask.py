"""medvs sweep on a real Dask cluster (two worker processes on loopback): the local executor's tables, bit for bit."""
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

import medvs
from medvs.cli import main
from medvs.errors import ConfigError

# The test extra installs it: under CI a missing one fails, elsewhere it skips.
distributed = __import__("distributed") if os.environ.get("CI") else pytest.importorskip("distributed")

# One xdist worker for the module: one cluster and one local reference, not one per worker.
pytestmark = pytest.mark.xdist_group("dask")
ROOT = Path(__file__).resolve().parents[1]
# 2 gains × 2 starts × 3 seeds of the noisy 4-point IBVS; the start 400 mm off to the side loses the dots at
# once (target_lost: failure rows, their metrics mostly missing, must travel and type the same way).
STUDY = {"scenario": str(ROOT / "scenarios" / "ibvs_4points.yaml"), "seeds": 3,
         "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}, "start.cMo.t_mm.0": {"values": [40, 400]},
                        "device.pixel_noise": {"values": [0.5]}, "run.duration": {"values": [0.4]}}}


@pytest.fixture(scope="module")
def cluster():
    environ = dict(os.environ)
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=":0") as c:
            yield c.scheduler_address.replace("tcp://", "dask://")
    finally:  # its nannies leave OMP_NUM_THREADS=1, PYTHONHASHSEED, … in os.environ for the tests after
        os.environ.clear()
        os.environ.update(environ)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The study file and the local executor's tables, one by one (``pool``) and on the batched engine
    (``batch``): each engine's Dask tables must equal its local ones bit for bit."""
    folder = tmp_path_factory.mktemp("local")
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(STUDY))
    tables = {}
    for engine in ("pool", "batch"):
        medvs.sweep(path, out=folder / engine, workers=2, engine=engine, plots=False)
        runs, summary = (pd.read_parquet(folder / engine / f) for f in ("runs.parquet", "summary.parquet"))
        assert list(runs["status"]).count("target_lost") == 6 and list(runs["status"]).count("completed") == 6
        tables[engine] = runs, summary
    return path, tables


def _same_tables(out, local, engine):
    runs, summary = local[1][engine]
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), runs, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "summary.parquet"), summary, check_exact=True)


def _sweep_cli(*args):
    return subprocess.run([sys.executable, "-m", "medvs.cli", "sweep", *map(str, args), "-q"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_the_cli_on_dask_gives_the_local_tables_bit_for_bit(cluster, local, tmp_path):
    done = _sweep_cli(local[0], "--executor", cluster, "--out", tmp_path / "d", "--no-plots")
    assert done.returncode == 0, done.stderr
    parts = sorted((tmp_path / "d" / "chunks").glob("part-*.parquet"))
    assert [len(pd.read_parquet(p)) for p in parts] == [3, 3, 3, 3]  # a (point, gain) group a batch on a worker
    _same_tables(tmp_path / "d", local, "batch")


def test_the_api_on_dask_gives_the_local_tables_and_resumes_a_partial_dask_run(cluster, local, tmp_path):
    out = tmp_path / "d"
    runs = medvs.sweep(local[0], out=out, executor=cluster, engine="pool", plots=False)
    pd.testing.assert_frame_equal(runs, local[1]["pool"][0], check_exact=True)
    parts = sorted((out / "chunks").glob("part-*.parquet"))
    assert [len(pd.read_parquet(p)) for p in parts] == [8, 4]  # four runs per worker thread in a chunk
    parts[-1].unlink()  # as a kill during the second chunk leaves the folder
    (out / "runs.parquet").unlink()
    done = _sweep_cli(local[0], "--executor", cluster, "--out", out, "--resume", "--engine", "pool", "--no-plots")
    assert done.returncode == 0, done.stderr
    _same_tables(out, local, "pool")
    assert len(pd.read_parquet(sorted((out / "chunks").glob("part-*.parquet"))[-1])) == 4  # only those ran


def _nobody_listens():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"dask://127.0.0.1:{s.getsockname()[1]}"


@pytest.mark.parametrize("flags, found", [
    (["--executor", "tcp://127.0.0.1:8786"], "the scheme is local or dask"),
    (["--executor", "dask://127.0.0.1:86000"], "a port from 1 to 65535"),
    (["--executor", "dask://127.0.0.1:8786", "--workers", "2"], "--workers: expected no worker count"),
    (["--executor", None], "a Dask scheduler answering at"),
])
def test_a_bad_executor_exits_2_naming_it_and_writes_nothing(local, tmp_path, capsys, monkeypatch, flags, found):
    monkeypatch.setattr("medvs.study.executor.CONNECT_TIMEOUT", 1.0)
    waits = None in flags  # for nobody: checked once, from the CLI
    flags = [f or _nobody_listens() for f in flags]
    t0 = time.monotonic()
    assert main(["sweep", str(local[0]), "--out", str(tmp_path / "o"), "-q", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"medvs: error: {'--workers' if '--workers' in flags else '--executor'}: ") and found in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()
    assert time.monotonic() - t0 < 10  # a second's wait for a scheduler, not a hang
    if waits:
        return
    with pytest.raises(ConfigError, match="medvs.sweep: (executor|workers): "):
        medvs.sweep(local[0], out=tmp_path / "o", executor=flags[1], workers=2 if "--workers" in flags else None)


def test_ctrl_c_cancels_the_dask_runs_at_once(cluster):
    from medvs.errors import Interrupted
    from medvs.study.executor import open_executor

    with open_executor(cluster) as ex:
        timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
        t0 = time.monotonic()
        timer.start()
        with pytest.raises(Interrupted):
            ex.map(time.sleep, [1.0] * 20, None)  # 10 s of work for two workers
        assert time.monotonic() - t0 < 3
        deadline = time.monotonic() + 10  # the scheduler forgets the cancelled runs (those in flight end first)
        while ex.client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) and \
                time.monotonic() < deadline:
            time.sleep(0.1)
        assert ex.client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) == 0


def test_sigterm_stops_a_dask_sweep_at_once_and_keeps_its_chunks(cluster, tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump({"scenario": str(ROOT / "scenarios" / "quickstart.yaml"), "seeds": 40,
                                    "parameters": {"run.duration": {"values": [0.5]},
                                                   "run.stop_error": {"values": [0.0]}}}))
    out = tmp_path / "s"
    proc = subprocess.Popen([sys.executable, "-m", "medvs.cli", "sweep", str(path), "--executor", cluster,
                             "--out", str(out), "-q", "--engine", "pool"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    first = out / "chunks" / "part-00001.parquet"
    deadline = time.monotonic() + 60
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    t0 = time.monotonic()
    proc.terminate()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert time.monotonic() - t0 < 5 and "--resume" in err  # not after the runs of the chunk in flight
    assert not (out / "runs.parquet").exists() and len(pd.read_parquet(first)) == 8


def test_without_distributed_the_dask_executor_says_what_to_install(monkeypatch):
    from medvs.study.executor import open_executor

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed: its import fails
    with pytest.raises(ConfigError, match=r"--executor: expected the package distributed .*pip install 'medvs\[dask\]'"):
        open_executor("dask://127.0.0.1:8786")


def test_a_scheduler_without_workers_or_with_another_medvs_is_refused(cluster, monkeypatch):
    from medvs.study.executor import open_executor

    monkeypatch.setattr("medvs.study.executor.CONNECT_TIMEOUT", 1.0)
    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=":0") as idle:
        with pytest.raises(ConfigError, match="--executor: expected a Dask scheduler at .* with at least one worker"):
            open_executor(idle.scheduler_address.replace("tcp://", "dask://"))
    monkeypatch.setattr("medvs.version.__version__", "0.0.1")  # here; the workers import the real one
    with pytest.raises(ConfigError, match=r"--executor: expected Dask workers running medvs 0\.0\.1, as here, found \['"):
        open_executor(cluster)
