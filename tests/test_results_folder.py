"""Results touch only what medvs wrote: slugs, the marker file, --force, checks before the run."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from medvs.cli import main
from medvs.report.folder import MARKER, slug

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "scenarios" / "quickstart.yaml"
SHORT = ["--set", "run.duration=0.2", "--set", "output.plots=false", "--quiet"]


def scenario(tmp_path, **fields):
    """quickstart with some top-level fields changed, written beside the test's files."""
    raw = yaml.safe_load(QUICK.read_text())
    raw.update(phantom="liver", **fields)  # the shipped phantom, by name: the file moves
    path = tmp_path / "scn.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def user_folder(path):
    path.mkdir(parents=True)
    (path / "thesis.tex").write_text("years of work")
    return path


@pytest.mark.parametrize("name, folder", [("/some/dir", "some_dir"), ("../x", "x"), ("a b.c", "a_b_c"),
                                          ("$x^$", "x")])
def test_the_default_folder_is_a_slug_of_the_name(tmp_path, monkeypatch, name, folder):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(scenario(tmp_path, name=name)), *SHORT]) == 0
    assert (tmp_path / "results" / folder / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results", "scn.yaml"]


@pytest.mark.parametrize("name", ["", ".", "..", "///", "ééé"])
def test_a_name_without_a_slug_is_refused(tmp_path, monkeypatch, capsys, name):
    monkeypatch.chdir(tmp_path)
    user_folder(tmp_path / "results" / "mine")
    assert main(["run", str(scenario(tmp_path, name=name)), *SHORT]) == 2
    assert "name" in capsys.readouterr().err
    assert (tmp_path / "results" / "mine" / "thesis.tex").read_text() == "years of work"
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["mine"]


def test_a_folder_medvs_did_not_write_is_left_untouched_unless_forced(tmp_path, capsys):
    out = user_folder(tmp_path / "mine")
    assert main(["run", str(QUICK), "--out", str(out), *SHORT]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]
    assert main(["run", str(QUICK), "--out", str(out), "--force", *SHORT]) == 0
    assert (out / "metrics.json").is_file() and not (out / "thesis.tex").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # nothing left beside it


def test_a_plain_file_is_left_untouched_unless_forced(tmp_path):
    out = tmp_path / "notes.txt"
    out.write_text("keep me")
    assert main(["run", str(QUICK), "--out", str(out), *SHORT]) == 2
    assert out.read_text() == "keep me"
    assert main(["run", str(QUICK), "--out", str(out), "--force", *SHORT]) == 0
    assert (out / "metrics.json").is_file()


def test_a_medvs_folder_is_replaced_and_hidden_neighbours_survive(tmp_path):
    out = tmp_path / "r"
    assert main(["run", str(QUICK), "--out", str(out), *SHORT]) == 0
    assert (out / MARKER).is_file()
    (tmp_path / ".r.old").write_text("a user's file with the name of an old scheme")
    first = (out / "metrics.json").stat().st_mtime_ns
    assert main(["run", str(QUICK), "--out", str(out), *SHORT, "--set", "run.duration=0.3"]) == 0
    assert (out / "metrics.json").stat().st_mtime_ns != first
    assert (tmp_path / ".r.old").read_text().startswith("a user's file")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".r.old", "r"]


def test_an_unusable_output_location_fails_before_the_simulation(tmp_path, monkeypatch, capsys):
    import medvs.sim.build as build

    def no_build(*a, **k):
        raise AssertionError("the output location must be checked before the world is built")

    monkeypatch.setattr(build, "build", no_build)
    (tmp_path / "file").write_text("x")
    for out in (tmp_path / "file" / "sub", "/proc/medvs-cannot-write-here", tmp_path / ("n" * 240)):
        assert main(["run", str(QUICK), "--out", str(out), *SHORT]) == 2
        assert "--out" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_sigterm_cleans_up_like_ctrl_c(tmp_path):
    p = _start_long_run(tmp_path / "long")
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=20)
    assert p.returncode == 143 and "Traceback" not in err and "terminated" in err  # 128 + SIGTERM
    assert list(tmp_path.iterdir()) == []


def _start_long_run(out):
    p = subprocess.Popen([sys.executable, "-m", "medvs.cli", "run", str(QUICK), "--out", str(out),
                          "--set", "run.duration=3600", "--set", "run.stop_error=0", "--quiet"],
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    # The marker, not the folder: a kill between mkdtemp and the marker's write would leave a folder
    # that rightly is not ours to remove.
    while not list(out.parent.glob(f".*.partial/{MARKER}")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert list(out.parent.glob(f".*.partial/{MARKER}")), "the run never started"
    return p


def test_a_killed_runs_partial_folder_is_removed_by_the_next_run_only_when_its_process_is_gone(tmp_path):
    import json

    p = _start_long_run(tmp_path / "long")
    p.kill()  # SIGKILL: no handler runs, the .partial stays
    p.communicate(timeout=20)
    (stale,) = tmp_path.glob(".*.partial")
    assert json.loads((stale / MARKER).read_text())["pid"] == p.pid
    alive = tmp_path / ".mine.alive.partial"  # a run still going (this process), whatever its name
    alive.mkdir()
    (alive / MARKER).write_text(json.dumps({"written_by": "medvs", "pid": os.getpid(),
                                            "host": __import__("socket").gethostname()}))
    users = user_folder(tmp_path / ".notes.partial")  # no marker: not ours
    assert main(["run", str(QUICK), "--out", str(tmp_path / "next"), *SHORT]) == 0
    assert not stale.exists()
    assert alive.is_dir() and (users / "thesis.tex").read_text() == "years of work"


def test_slug_is_a_single_safe_path_component():
    for name in ("a/../../b", "\x00x", "C:\\evil", "-rf", "x" * 500):
        s = slug(name)
        assert os.sep not in s and s not in (".", "..") and 0 < len(s) <= 100 and not s.startswith("-")


def test_user_strings_in_plot_titles_are_text_not_mathtext(tmp_path):
    path = scenario(tmp_path, name="$x^$ {\\frac")
    out = tmp_path / "r"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--set", "run.duration=0.3"]) == 0
    assert (out / "plots" / "error_norm.png").stat().st_size > 10_000
    assert "warnings" not in (out / "metrics.json").read_text()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("delay", [0.0, 1.0])  # while the runs start, and while they run
def test_compare_stops_at_once_on_ctrl_c_or_sigterm(tmp_path, sig, delay):
    out = tmp_path / "cmp"
    p = subprocess.Popen([sys.executable, "-m", "medvs.cli", "compare", str(ROOT / "scenarios" / "endoscope_breathing.yaml"),
                          "--controllers", "p,pi", "--out", str(out), "--set", "run.duration=3600", "--quiet"],
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".*.partial")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(delay)
    t0 = time.monotonic()
    os.killpg(p.pid, sig)  # as a terminal's Ctrl-C: the whole process group
    _, err = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 10.0  # < 1 s here; the runs would last an hour
    assert p.returncode == 128 + sig and "Traceback" not in err  # 130 for Ctrl-C, 143 for SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_compare_refuses_an_empty_controller_list(capsys):
    for names in ("", ",", " , "):
        assert main(["compare", str(QUICK), "--controllers", names]) == 2
        assert "--controllers" in capsys.readouterr().err


def _dies_or_sleeps(job):
    if job == "dies":
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(3600)


def test_compare_run_killed_ends_the_comparison_and_its_other_runs(monkeypatch):
    import multiprocessing

    from medvs import comparison as compare

    monkeypatch.setattr(compare, "_one_run", _dies_or_sleeps)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="exit code -9"):
        compare.run_all(["sleeps", "dies"], 2, None)
    assert time.monotonic() - t0 < 10 and multiprocessing.active_children() == []


def test_compare_ctrl_c_taken_by_another_thread_while_a_run_starts_leaves_no_run(monkeypatch):
    # The kernel gives a process-directed signal to any thread not blocking it; the main thread
    # then runs the handler at its next bytecode, which may be inside Process.start after the fork.
    import threading

    from medvs import comparison as compare

    monkeypatch.setattr(compare, "_one_run", _dies_or_sleeps)
    idle = threading.Event()
    other = threading.Thread(target=idle.wait)
    other.start()
    forked, fork = [], os.fork

    def fork_then_ctrl_c():
        pid = fork()
        if pid:
            forked.append(pid)
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)  # the other thread takes it; this one meets it here, mid-start
        return pid

    monkeypatch.setattr(os, "fork", fork_then_ctrl_c)
    try:
        with pytest.raises(KeyboardInterrupt):
            compare.run_all(["sleeps", "sleeps"], 2, None)
        left = []
        for pid in forked:
            try:
                os.kill(pid, 0)
                left.append(pid)
            except ProcessLookupError:
                pass
        assert forked and left == []
    finally:
        idle.set()
        other.join()
        for pid in forked:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
