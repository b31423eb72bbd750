"""medvs sweep: study validation and expansion, the runs and summary tables, resume."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import medvs
from medvs.cli import main
from medvs.study import expand, load_study, run_study

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "scenarios" / "quickstart.yaml")


def _study(tmp_path, **fields):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"scenario": QUICK, **fields}))
    return path


def test_the_shipped_study_is_valid_and_has_its_40_runs():
    study, file, base = load_study(ROOT / "studies" / "ibvs4_seeds.yaml")
    runs = expand(study, base)
    assert base.name == "ibvs_4points" and len(runs) == 2 * 20
    assert {r.point["controller.lambda"] for r in runs} == {0.4, 0.8} and len({r.seed for r in runs}) == 20


def test_expansion_counts_ids_and_draws_are_deterministic():
    study = {"scenario": QUICK, "seeds": 2, "controllers": ["p", "pi"], "seed": 7,
             "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}, "run.duration": {"values": [0.2, 0.3, 0.4]},
                            "device.pixel_noise": {"uniform": [0.1, 0.5], "n": 3},
                            "run.stop_error": {"loguniform": [1e-4, 1e-2], "n": 3}}}
    runs = expand(*load_study(study)[::2])
    # grid 2 × values 3 × one axis of 3 joint draws × 2 controllers × 2 seeds
    assert len(runs) == 2 * 3 * 3 * 2 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    assert [r.index for r in runs] == list(range(len(runs)))
    assert {r.seed for r in runs} == {1, 2}  # the scenario's seed, seed + 1
    again = expand(*load_study(study)[::2])
    assert [r.model_dump() for r in again] == [r.model_dump() for r in runs]
    noise = sorted({r.point["device.pixel_noise"] for r in runs})
    assert len(noise) == 3 and all(0.1 <= x <= 0.5 for x in noise)
    stop = sorted({r.point["run.stop_error"] for r in runs})
    assert all(1e-4 <= x <= 1e-2 for x in stop)
    assert len({(r.point["device.pixel_noise"], r.point["run.stop_error"]) for r in runs}) == 3  # drawn jointly
    other = expand(*load_study({**study, "seed": 8})[::2])
    assert {r.point["device.pixel_noise"] for r in other}.isdisjoint(noise)


@pytest.mark.parametrize("fields, where", [
    ({"parameters": {"controller.lamda": {"grid": [0.5]}}}, "parameters.controller.lamda"),
    ({"parameters": {"controller.lambda": {"grid": [0.5, -1.0]}}}, "parameters.controller.lambda"),
    ({"parameters": {"controller.lambda": {"uniform": [1.0, 0.5], "n": 3}}}, "parameters.controller.lambda.uniform"),
    ({"parameters": {"controller.lambda": {"normal": [1.0, 0.1]}}}, "parameters.controller.lambda.n"),
    ({"parameters": {"controller.lambda": {"gird": [1.0]}}}, "parameters.controller.lambda"),
    ({"controllers": ["p", "nope"]}, "controllers"),
    ({"seeds": 0}, "seeds"),
    ({"parameters": {"seed": {"grid": [1, 2]}}}, "parameters.seed"),
    ({"scenario": "missing.yaml"}, "scenario"),
])
def test_bad_study_exits_2_naming_file_and_field_and_writes_nothing(tmp_path, capsys, fields, where):
    path = _study(tmp_path, **fields)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {where}:" in err, err
    assert not out.exists()


def test_table_metrics_equal_single_runs_and_summary_counts_failures(tmp_path):
    # x = 150 mm puts the fiducials out of view at once: target_lost, a failure, for every seed of that point.
    study = {"scenario": QUICK, "seeds": 2,
             "parameters": {"start.cMo.t_mm.0": {"values": [15, 150]}, "run.duration": {"values": [0.5]}}}
    runs = medvs.sweep(study, out=tmp_path / "s", workers=2)
    assert list(runs["status"]) == ["completed", "completed", "target_lost", "target_lost"]
    for i in (0, 3):
        row = runs.iloc[i]
        ref = medvs.load(QUICK, set={"start.cMo.t_mm.0": int(row["start.cMo.t_mm.0"]), "run.duration": 0.5,
                                     "seed": int(row["seed"])}).run().metrics
        scalars = {k: v for k, v in ref.items() if k not in ("wall_time_s", "controller_info", "steady_window_s")}
        assert len(scalars) > (10 if i == 0 else 3)
        for k, v in scalars.items():  # the rows come from the batched engine: equal to 1e-9 (docs/batch.md)
            assert pd.isna(row[k]) if v is None else row[k] == (pytest.approx(v, rel=1e-9, abs=1e-9)
                                                                  if isinstance(v, float) else v), k
        assert row["medvs_version"] == medvs.__version__ and len(row["scenario_hash"]) == 64
    summary = pd.read_parquet(tmp_path / "s" / "summary.parquet")
    assert list(summary["runs"]) == [2, 2] and list(summary["failed"]) == [0, 2]
    ok = runs[runs["point"] == 0]["final_feature_error"].to_numpy(float)
    assert summary.loc[0, "final_feature_error_mean"] == pytest.approx(ok.mean(), rel=1e-12)
    assert summary.loc[0, "final_feature_error_std"] == pytest.approx(ok.std(), rel=1e-12)
    assert summary.loc[0, "final_feature_error_p95"] == pytest.approx(np.quantile(ok, 0.95), rel=1e-12)


def test_a_swept_controller_field_applies_to_every_law_compared(tmp_path):
    ibvs = str(ROOT / "scenarios" / "ibvs_4points.yaml")  # no velocity limit: the gain shows
    study = {"scenario": ibvs, "controllers": ["p", "pi"],
             "parameters": {"controller.lambda": {"grid": [0.5, 2.0]}, "run.duration": {"values": [0.5]}}}
    runs = medvs.sweep(study, out=tmp_path / "s", workers=1)
    assert list(runs["controller"]) == ["p", "pi", "p", "pi"]
    p_fast = medvs.load(ibvs, set={"controller.lambda": 2.0, "run.duration": 0.5}).run().metrics
    # the p rows come from the batched engine: equal to the one-by-one run to 1e-9 (docs/batch.md)
    assert runs.loc[2, "final_feature_error"] == pytest.approx(p_fast["final_feature_error"], rel=1e-9)
    # λ reached the PI law too: ‖e‖ ∝ exp(−λt) gives a ratio exp(−0.75) ≈ 0.47 at 0.5 s; 1 if it had not
    slow, fast = runs[runs["controller"] == "pi"]["final_feature_error"]
    assert fast < 0.7 * slow


def test_resume_after_losing_the_last_chunk_gives_the_same_tables(tmp_path):
    study = {"scenario": QUICK, "seeds": 3, "controllers": ["p", "pi"],
             "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}, "run.duration": {"values": [0.2]}}}
    spec, file, base = load_study(study)
    runs = expand(spec, base)
    out = tmp_path / "s"
    first = run_study(spec, file, base, runs, out, workers=1, chunk=5, engine="pool")  # the pool's chunks
    parts = sorted((out / "chunks").glob("part-*.parquet"))
    assert len(parts) == 3  # 12 runs in chunks of 5
    summary = pd.read_parquet(out / "summary.parquet")
    parts[-1].unlink()
    (out / "runs.parquet").unlink()
    done = []
    again = run_study(spec, file, base, runs, out, workers=1, chunk=5, resume=True, engine="pool",
                      progress=lambda n, failed: done.append(n))
    assert done[-1] == 12
    assert len(pd.read_parquet(sorted((out / "chunks").glob("part-*.parquet"))[-1])) == 2  # only the lost runs ran
    pd.testing.assert_frame_equal(again, first)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), first)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "summary.parquet"), summary)
    assert not list(out.rglob(".*.tmp"))


def test_resume_refuses_a_changed_study_or_a_foreign_folder(tmp_path, capsys):
    path = _study(tmp_path, seeds=1, parameters={"run.duration": {"values": [0.2]}})
    out = tmp_path / "s"
    assert main(["sweep", str(path), "--out", str(out), "-q", "--workers", "1"]) == 0
    path.write_text(yaml.safe_dump({"scenario": QUICK, "seeds": 2, "parameters": {"run.duration": {"values": [0.2]}}}))
    assert main(["sweep", str(path), "--out", str(out), "-q", "--resume"]) == 2
    assert "a changed study" in capsys.readouterr().err
    mine = tmp_path / "mine"
    mine.mkdir()
    assert main(["sweep", str(path), "--out", str(mine), "-q", "--resume"]) == 2
    assert main(["sweep", str(path), "--out", str(mine), "-q"]) == 2  # not ours: never replaced
    assert list(mine.iterdir()) == []


def test_a_killed_sweep_keeps_its_chunks_and_resumes_to_the_uninterrupted_table(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    path = _study(tmp_path, seeds=24, parameters={"run.duration": {"values": [1.0]}, "run.stop_error": {"values": [0.0]}})
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "medvs.cli", "sweep", str(path), "--out", str(out), "--workers", "1", "-q",
           "--engine", "pool"]  # the pool's chunks (a batched job is one chunk)
    proc = subprocess.Popen(cmd, cwd=ROOT)
    first = out / "chunks" / "part-00001.parquet"
    deadline = time.monotonic() + 60
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)  # nothing can clean up after this
    proc.wait()
    assert not (out / "runs.parquet").exists(), "the sweep finished before the kill: make it longer"
    kept = sorted((out / "chunks").glob("part-*.parquet"))
    assert kept and all(len(pd.read_parquet(p)) == 8 for p in kept)  # whole chunks only (8 runs for 1 worker)
    resumed = medvs.sweep(path, out=out, workers=1, resume=True, engine="pool")
    whole = medvs.sweep(path, out=tmp_path / "whole", workers=1, engine="pool")
    pd.testing.assert_frame_equal(resumed, whole)


def test_ctrl_c_stops_the_pool_at_once_and_keeps_the_finished_chunks(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    path = _study(tmp_path, seeds=40, parameters={"run.duration": {"values": [1.0]}, "run.stop_error": {"values": [0.0]}})
    out = tmp_path / "s"
    proc = subprocess.Popen([sys.executable, "-m", "medvs.cli", "sweep", str(path), "--out", str(out), "--workers", "2",
                             "-q", "--engine", "pool"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    first = out / "chunks" / "part-00001.parquet"
    deadline = time.monotonic() + 60
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGINT, err
    assert time.monotonic() - t0 < 5  # not after the runs in flight, let alone the study
    assert "--resume" in err and not (out / "runs.parquet").exists()
    assert not list(out.rglob(".*.tmp")) and len(pd.read_parquet(first)) == 8


IBVS4 = str(ROOT / "scenarios" / "ibvs_4points.yaml")
#: two gains with pixel noise (each seed stops at its own tick), and a gain that loses the dots (target_lost)
MIXED = {"scenario": IBVS4, "seeds": 3,
         "parameters": {"controller.lambda": {"grid": [2.0, 62.0]}, "device.pixel_noise": {"values": [1.0]},
                        "run.duration": {"values": [2.5]}, "run.stop_error": {"values": [2e-2]}}}


def _same_table(a, b):
    """Equal columns, dtypes and non-float values; floats to 1e-9 relative (the engines sum in different orders),
    with an absolute floor of 1e-13 for the values that are 0 up to rounding (the metrics are ≥ 1e-6 otherwise:
    an absolute 1e-9 would let a small metric, a retreat of 0.005 mm, differ by 1e-7 relative)."""
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-9, atol=1e-13)


def test_the_batched_sweep_gives_the_one_by_one_table(tmp_path, capsys):
    batched = medvs.sweep(MIXED, out=tmp_path / "a", workers=2)
    assert "batched engine: 6 runs in 2 groups" in capsys.readouterr().err
    pool = medvs.sweep(MIXED, out=tmp_path / "b", workers=2, engine="pool")
    assert "process pool: 6 runs" in capsys.readouterr().err
    assert set(batched["status"]) == {"converged", "target_lost"}
    _same_table(batched, pool)
    _same_table(pd.read_parquet(tmp_path / "a" / "summary.parquet"), pd.read_parquet(tmp_path / "b" / "summary.parquet"))


def test_the_batched_sweep_of_a_breathing_phantom_gives_the_one_by_one_table(tmp_path):
    """Moments, motion, latency, P and PI laws: every metric, the retreat along the optical axis among them
    (non-zero here: it is rounded alike in both engines), as one by one."""
    study = {"scenario": str(ROOT / "scenarios" / "endoscope_breathing.yaml"), "seeds": 2, "controllers": ["p", "pi"],
             "parameters": {"run.duration": {"values": [2.0]}, "device.pixel_noise": {"values": [0.2]}}}
    batched = medvs.sweep(study, out=tmp_path / "a", workers=2, plots=False)
    pool = medvs.sweep(study, out=tmp_path / "b", workers=2, engine="pool", plots=False)
    assert (batched["max_retreat_mm"] > 1e-3).any()
    _same_table(batched, pool)
    # Rounded to 1e-9 mm in both: equal but where the two roundings straddle a last digit (odds ≈ 1e-7).
    assert batched["max_retreat_mm"].tolist() == pool["max_retreat_mm"].tolist()


def test_a_law_the_engine_does_not_cover_goes_to_the_pool_and_says_why(tmp_path, capsys):
    study = {**MIXED, "seeds": 2, "controllers": ["p", "repetitive"], "parameters": {**MIXED["parameters"],
                                                                            "controller.lambda": {"grid": [0.8]}}}
    auto = medvs.sweep(study, out=tmp_path / "a", workers=2)
    err = capsys.readouterr().err
    assert "batched engine: 2 runs in 1 group; process pool: 2 runs (the repetitive law with an online period estimate" in err
    _same_table(auto, medvs.sweep(study, out=tmp_path / "b", workers=2, engine="pool"))
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    assert main(["sweep", str(path), "--out", str(tmp_path / "c"), "-q", "--engine", "batch"]) == 2
    err = capsys.readouterr().err
    assert "--engine" in err and "point 0 under repetitive: the repetitive law with an online period estimate" in err
    assert not (tmp_path / "c").exists()  # refused before the folder
    with pytest.raises(medvs.ConfigError, match="medvs.sweep: engine: expected auto or batch or pool, found 'turbo'"):
        medvs.sweep(study, out=tmp_path / "d", engine="turbo")
    assert not (tmp_path / "d").exists()


def test_a_big_group_is_split_into_a_job_per_worker_and_resumes(tmp_path):
    from medvs.study.batched import split

    spec, file, base = load_study({**MIXED, "seeds": 10, "parameters": {**MIXED["parameters"],
                                                                       "controller.lambda": {"grid": [0.8]}}})
    runs = expand(spec, base)
    jobs, pool, _ = split(base, runs, {}, workers=3)
    assert [len(j[2]) for j in jobs] == [3, 3, 4] and not pool
    out = tmp_path / "s"
    first = run_study(spec, file, base, runs, out, workers=3)
    parts = sorted((out / "chunks").glob("part-*.parquet"))
    assert [len(pd.read_parquet(p)) for p in parts] == [3, 3, 4]  # a chunk a job
    parts[1].unlink()
    (out / "runs.parquet").unlink()
    again = run_study(spec, file, base, runs, out, workers=3, resume=True)
    assert again.attrs["ran"] == 3
    pd.testing.assert_frame_equal(again, first)



def test_a_group_that_does_not_load_goes_to_the_pool_whose_rows_say_why():
    """split() must not stop the study on a group whose scenario fails to validate: one by one, each of its
    runs is an error row."""
    from medvs.study.batched import split

    spec, file, base = load_study({**MIXED, "controllers": ["p"]})
    runs = expand(spec, base)
    jobs, pool, line = split(base, runs, {"p": {"controller": {"type": "p", "interaction": "bogus"}}}, workers=2)
    assert not jobs and len(pool) == len(runs)
    assert "the scenario does not load" in line and "controller.interaction" in line
