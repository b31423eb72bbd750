"""One acquisition path: the video shows what the loop measured; clocks resolved once; --video-device."""
import numpy as np
import pytest

from medvs.cli import main
from medvs.errors import ConfigError
from medvs.report.video import video_device, video_frame
from medvs.scenario.load import load_scenario
from medvs.sim.build import build
from medvs.sim.loop import run
from shipped import SCENARIOS

NEEDLE = SCENARIOS / "needle_steering_3dus.yaml"


def _needle_sim(duration=0.8):
    return build(load_scenario(NEEDLE, [f"run.duration={duration}"]), SCENARIOS, str(NEEDLE))


def test_the_video_frame_at_an_acquisition_tick_is_the_loops_with_the_needle_in_it():
    sim = _needle_sim()
    probe = sim.devices["probe"]
    loop_frames, acq = {}, probe.modality.acquire

    def kept(cTo, t, ideal=False, instruments=None):  # the loop's frames, by tick
        frame = acq(cTo, t, ideal, instruments=instruments)
        loop_frames[int(round(t / sim.dt))] = frame
        return frame

    probe.modality.acquire = kept
    log = run(sim)
    probe.modality.acquire = acq
    ticks = np.rint(log.t[:log.n] / sim.dt).astype(int)
    checked = 0
    for row, k in enumerate(ticks):
        if k % probe.clock.every or k == 0:  # at t = 0 the needle is still in its guide, out of the volume
            continue
        ours, theirs = video_frame(log, probe, row), loop_frames[k]
        labels = ours.image("labels")
        assert np.count_nonzero(labels == ours.instrument_label) > 10          # the needle is in the volume
        assert np.array_equal(labels, theirs.image("labels"))
        assert np.array_equal(ours.image("bmode"), theirs.image("bmode"))
        checked += 1
    assert checked == 3  # the volumes at 0.25, 0.5 and 0.75 s


def test_the_video_shows_the_first_device_with_pictures_when_the_reference_has_none():
    sim = _needle_sim()
    assert not sim.reference.modality.pictured
    assert video_device(sim.devices, sim.reference.name).name == "probe"
    assert video_device(sim.devices, sim.reference.name, "probe").name == "probe"


def test_a_video_device_without_pictures_is_a_config_error_naming_those_that_have(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"--video-device.*pictures \(probe\), found 'tip'"):
        sim = _needle_sim()
        video_device(sim.devices, sim.reference.name, "tip")
    code = main(["run", str(NEEDLE), "--video-device", "tipp", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "probe" in err and "tipp" in err
    assert not (tmp_path / "r").exists()  # failed before the run


def test_video_device_writes_the_named_devices_video(tmp_path):
    out = tmp_path / "r"
    assert main(["run", str(NEEDLE), "--video-device", "probe", "--set", "run.duration=0.3", "--quiet",
                 "--out", str(out)]) == 0
    assert (out / "video.mp4").stat().st_size > 1000


@pytest.mark.parametrize("overrides, latency, believed", [
    ((), 0, 0),
    (("timing.delay_frames=2",), 2, 2),                                       # timing
    (("timing.delay_frames=2", "controller.model.delay_frames=0"), 2, 0),     # controller.model
    (("timing.processing_time=0.05", "controller.model.delay_frames=1"), 2, 3),
])
def test_each_source_of_the_latency_is_resolved_in_the_devices_clock(overrides, latency, believed):
    scn = load_scenario(SCENARIOS / "quickstart.yaml", ["device.rate_hz=30", "timing.control_rate_hz=30",
                                                        *overrides])
    sim = build(scn, SCENARIOS)
    clock = sim.reference.clock
    assert (clock.every, clock.delay) == (1, latency)        # 50 ms at 30 Hz: 2 ticks (1.5 rounded up)
    assert sim.believed()[0] == believed
