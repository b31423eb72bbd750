"""Several devices and robots in one world (issue 7): the stereo law, eye-to-hand with a second
robot, devices on their own clocks, and the validation of the devices form."""
import textwrap
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from fdcheck import relative_error
from medvs import cli, registry
from medvs.controller.base import TaskState
from medvs.geometry import exp_twist
from medvs.modality.base import DeviceParams, Modality
from medvs.scenario.load import load_scenario, validate_scenario
from medvs.scenario.model import scenario_model
from medvs.sim.build import build
from medvs.sim.loop import run

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
STEREO = SCENARIOS / "stereo_ibvs.yaml"
EYE_TO_HAND = SCENARIOS / "eye_to_hand_instrument.yaml"
#: The single-camera variant of the stereo page: the law on the left camera alone.
LEFT_ONLY = "features=[{type: point, device: left, markers: [P1, P2, P3, P4]}]"
#: No occlusion rays (the target is planar): the projections alone, and fast.
NO_RAYS = ("devices.left.check_occlusion=false", "devices.right.check_occlusion=false")


def _sim(path, *overrides):
    return build(load_scenario(path, overrides), path.parent, str(path))


# -- stereo: the stacked Ĵ against finite differences of both cameras --------------------------------

def _stacked_s(sim, wTe):
    """Every feature of every device, in task order, with the commanded robot's effector at ``wTe``."""
    s = np.empty(sim.stack.dim)
    for name, d in sim.devices.items():
        frame = d.modality.acquire(sim.world.view_with(name, wTe), 0.0, ideal=True)
        s[d.rows] = d.stack.measure(frame)[0]
    return s


def _fd_jacobian(sim, wTe, h=1e-6):
    """Central differences of both cameras' features w.r.t. the effector twist (effector frame).

    The ideal robot integrates ``wTe ← wTe exp(u Tc)`` with ``eJe = I``: a unit
    command along axis k moves the effector by ``exp(h e_k)`` in its own frame.
    """
    cols = []
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        cols.append((_stacked_s(sim, wTe @ exp_twist(xi)) - _stacked_s(sim, wTe @ exp_twist(-xi))) / (2 * h))
    return np.column_stack(cols)


def _spy_jacobians(sim, ticks):
    """Run ``sim``; return ``{tick: (Ĵ, wrong Ĵ, effector pose)}`` of the controller's calls at ``ticks``.

    Ĵ is what the controller builds from the loop's TaskState, taken at once (the
    loop assembles the stacked task in place, tick after tick); the wrong Ĵ maps
    both blocks by the left camera's twist transform.
    """
    ctrl, seen, calls = sim.controller, {}, [0]
    step = ctrl.step

    def spy(task):
        k = calls[0]
        calls[0] += 1
        if k in ticks:
            seen[k] = (ctrl.jacobian(task).copy(), task.L @ task.blocks[0][1], sim.robot.wTe.copy())
        return step(task)

    ctrl.step = spy
    log = run(sim)
    return log, seen


def test_stereo_stacked_jacobian_matches_finite_differences_of_both_cameras():
    """Ĵ = [L_l lVe; L_r rVe] of the loop's own TaskState, at the start and on the way (L̂ = L(s))."""
    sim = _sim(STEREO, "controller.interaction=current", *NO_RAYS)
    assert len(sim.devices) == 2 and sim.stack.dim == 16
    log, seen = _spy_jacobians(sim, {0, 30, 90})
    assert set(seen) == {0, 30, 90}, log.status_detail
    for k, (J, wrong, wTe) in seen.items():
        Jn = _fd_jacobian(sim, wTe)
        assert J.shape == (16, 6)
        assert relative_error(J, Jn) < 1e-6, (k, relative_error(J, Jn))
        # The check sees a wrong twist transform: both blocks mapped by the left camera's.
        assert relative_error(wrong, Jn) > 1e-2, k
    assert log.status == "converged", log.status_detail


def test_stereo_jacobian_at_other_poses():
    """Assembled with the blocks as the loop does, away from the run's path (tilted, off-centre)."""
    sim = _sim(STEREO, "controller.interaction=current", *NO_RAYS)
    rng = np.random.default_rng(7)
    for _ in range(4):
        xi = np.r_[rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.5, 0.5)]
        wTe = sim.robot.wTe @ exp_twist(xi)
        L = np.empty((16, 6))
        for name, d in sim.devices.items():
            _, data = d.stack.measure(d.modality.acquire(sim.world.view_with(name, wTe), 0.0, ideal=True))
            L[d.rows] = d.stack.interaction(data)
        blocks = tuple((d.rows, sim.world.W_hat(n)) for n, d in sim.devices.items())
        task = TaskState(0.0, sim.dt, np.zeros(16), L, sim.L_star, blocks[0][1], 0, None, blocks)
        assert relative_error(sim.controller.jacobian(task), _fd_jacobian(sim, wTe)) < 1e-6


def test_rows_of_each_device_stay_where_the_features_put_them():
    """Features listed right camera first, devices left first: Ĵ row i still belongs to e row i.

    (Stacking the device blocks in device order, as medvs once did, permuted the rows
    against e whenever the two orders differed.)"""
    swapped = "features=[{type: point, device: right, markers: [P1, P2, P3, P4]}, " \
              "{type: point, device: left, markers: [P1, P2, P3, P4]}]"
    sim = _sim(STEREO, "controller.interaction=current", swapped, *NO_RAYS)
    assert list(sim.devices) == ["left", "right"] and sim.stack.labels[0].startswith("right_")
    log, seen = _spy_jacobians(sim, {0, 30})
    assert set(seen) == {0, 30}, log.status_detail
    for k, (J, _, wTe) in seen.items():
        assert relative_error(J, _fd_jacobian(sim, wTe)) < 1e-6, k
    assert log.status == "converged", log.status_detail


def test_stereo_law_as_shipped_uses_the_stacked_jacobian_of_the_desired_pose():
    """The scenario's own L̂ = L(s*): Ĵ is the stacked Jacobian of both cameras at the desired pose."""
    sim = _sim(STEREO, *NO_RAYS)
    assert sim.scenario.controller.interaction == "desired"
    wTe_star = sim.world.effector_for("left", sim.scenario.desired.cMo.T())
    blocks = tuple((d.rows, sim.world.W_hat(n)) for n, d in sim.devices.items())
    L_now = np.full((16, 6), np.nan)  # not used by L(s*)
    task = TaskState(0.0, sim.dt, np.zeros(16), L_now, sim.L_star, blocks[0][1], 0, None, blocks)
    assert relative_error(sim.controller.jacobian(task), _fd_jacobian(sim, wTe_star)) < 1e-6


def test_stereo_task_rows_are_named_with_their_device():
    """The same marker in two cameras: distinct timeseries columns and legend entries."""
    labels = _sim(STEREO, *NO_RAYS).stack.labels
    assert labels[:2] == ["left_P1_x", "left_P1_y"] and labels[8:10] == ["right_P1_x", "right_P1_y"]
    assert len(set(labels)) == 16


def _margin(log, sim):
    """Closest approach (px) of a logged marker pixel to the image border, over every device."""
    m = np.inf
    for name, d in sim.devices.items():
        px = log.device_columns[name]
        if px.shape[1]:
            i = d.modality.params.intrinsics
            u, v = px[:, 0::2], px[:, 1::2]
            m = min(m, float(np.nanmin(np.minimum.reduce([u, i.width - u, v, i.height - v]))))
    return m


def test_stereo_page_claim_stereo_converges_where_the_left_camera_alone_loses_a_point():
    """docs/scenarios/stereo_ibvs.md: same start, L̂ = L(s*); only the stereo law keeps the dots in view."""
    sim = _sim(STEREO)
    log = run(sim)
    assert log.status == "converged", log.status_detail
    assert _margin(log, sim) > 10.0  # every dot of both images stays 10 px inside
    alone = run(_sim(STEREO, LEFT_ONLY))
    assert alone.status == "target_lost", alone.status_detail
    assert alone.status_detail.startswith("left: point ")


# -- eye-to-hand with a second robot -------------------------------------------------------------------

def test_eye_to_hand_instrument_reaches_the_target_and_the_camera_does_not_move():
    sim = _sim(EYE_TO_HAND)
    assert list(sim.world.robots) == ["holder", "arm"] and sim.layout.robot == "arm"
    log = run(sim)
    assert log.status == "converged", log.status_detail
    from medvs.metrics.summary import pose_error

    terr, rerr = pose_error(log.cTo[-1], sim.scenario.desired.cMo.T())
    assert terr < 1e-5 and np.degrees(rerr) < 0.01, (terr, np.degrees(rerr))
    # The laparoscope and its holder stay where they are, to rounding.
    assert np.max(np.abs(log.wTc - log.wTc[0])) < 1e-12, np.max(np.abs(log.wTc - log.wTc[0]))
    holder, arm = log.robots_wTe[:, 0], log.robots_wTe[:, 1]
    assert np.max(np.abs(holder - holder[0])) < 1e-12, np.max(np.abs(holder - holder[0]))
    np.testing.assert_allclose(holder[0], sim.layout.robots["holder"].start.T(), atol=1e-15)
    # ... while the arm carried the instrument a long way (the test is not vacuous).
    assert np.linalg.norm(arm[-1, :3, 3] - arm[0, :3, 3]) > 0.05


# -- two devices on their own clocks -------------------------------------------------------------------

def _two_clocks(fast=(30.0, 1), slow=(10.0, 2)):
    """Two eye-in-hand cameras at different rates and latencies, control at 30 Hz, a drifting target
    (so that every acquisition differs, even while the robot waits for its first measurements)."""
    cam = {"type": "endoscope", "mode": "ideal", "check_occlusion": False}
    return validate_scenario({
        "name": "two_clocks", "phantom": "planar_4dots",
        "robots": {"arm": {"type": "ideal"}},
        "devices": {"fast": {**cam, "rate_hz": fast[0], "delay_frames": fast[1], "pose": {"t_mm": [-20, 0, 0]}},
                    "slow": {**cam, "rate_hz": slow[0], "delay_frames": slow[1], "pose": {"t_mm": [20, 0, 0]}}},
        "features": [{"type": "point", "device": "fast", "markers": ["P1", "P2", "P3", "P4"]},
                     {"type": "point", "device": "slow", "markers": ["P1", "P2", "P3", "P4"]}],
        "controller": {"type": "p", "lambda": 0.5},
        "timing": {"control_rate_hz": 30.0},
        "motion": [{"type": "drift", "velocity": [0.004, -0.002, 0.0]}],
        "start": {"cMo": {"t_mm": [25, -10, 330], "rpy_deg": [175, 5, 10]}},
        "desired": {"cMo": {"t_mm": [20, 0, 300], "rpy_deg": [180, 0, 0]}},
        "run": {"duration": 2.0, "stop_error": 0.0},
    })


@pytest.mark.parametrize("fast, slow", [((30.0, 1), (10.0, 2)), ((15.0, 0), (10.0, 1))])
def test_each_measurement_reaches_the_controller_at_its_own_rate_and_latency(fast, slow):
    sim = build(_two_clocks(fast, slow))
    dt = sim.dt
    expected = {}  # device → (every, latency) in control ticks
    for name, (rate, frames) in (("fast", fast), ("slow", slow)):
        every = int(round(1 / (rate * dt)))
        expected[name] = (every, frames * every)
        assert (sim.devices[name].clock.every, sim.devices[name].clock.delay) == expected[name]
    acquired = {name: [] for name in sim.devices}  # device → [(tick, e of its rows)]
    for name, d in sim.devices.items():
        def acquire(cTo, t, ideal=False, _d=d, _name=name, _acq=d.modality.acquire):
            frame = _acq(cTo, t, ideal)
            if not ideal:
                s, _ = _d.stack.measure(frame)
                acquired[_name].append((int(round(t / dt)), _d.stack.error(s, sim.s_star[_d.rows])))
            return frame
        d.modality.acquire = acquire
    used = []  # (tick, {device: acquisition tick})
    step = sim.controller.step

    def spy(task):
        k = int(round(task.t / dt))
        which = {}
        for name, d in sim.devices.items():
            match = [ka for ka, e in acquired[name] if np.array_equal(e, task.e[d.rows])]
            assert len(match) == 1, (name, k, match)  # the drift makes every acquisition unique
            which[name] = match[0]
        used.append((k, which))
        return step(task)

    sim.controller.step = spy
    log = run(sim)
    assert log.status == "completed", log.status_detail
    for name, (every, delay) in expected.items():
        ticks = [k for k, _ in acquired[name]]
        assert ticks == list(range(0, ticks[-1] + 1, every)), (name, ticks[:8])
    first_control = max(delay for _, delay in expected.values())
    assert used[0][0] == first_control and len(used) == log.n, (used[0], first_control, len(used), log.n)
    first_use = {}
    for k, which in used:
        for name, ka in which.items():
            every, delay = expected[name]
            # The latest measurement delivered by now: acquired on its own clock, ``delay`` ticks ago.
            assert ka == (k - delay) // every * every, (name, k, ka)
            first_use.setdefault((name, ka), k)
    for (name, ka), k in first_use.items():
        assert k == max(ka + expected[name][1], first_control), (name, ka, k)
    assert sum(1 for name, _ in first_use if name == "slow") >= 15  # many slow frames were checked


# -- validation of the devices form: exit 2 naming the field --------------------------------------------

def _validate(capsys, tmp_path, text):
    f = tmp_path / "scenario.yaml"
    f.write_text(textwrap.dedent(text))
    code = cli.main(["validate", str(f)])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.err


_TWO_CAMERAS = """\
    phantom: planar_4dots
    robots:
      arm: {type: ideal}
      holder: {type: ideal}
    devices:
      lap: {type: endoscope, on: %(lap_on)s}
      aux: {type: endoscope, on: world, pose: {t_mm: [0, 0, 400], rpy_deg: [180, 0, 0]}}
    features:
      - {type: point, %(device)s markers: [P1, P2, P3, P4]}
    controller: {type: p, robot: %(robot)s}
    start: {cMo: {t_mm: [0, 0, 350], rpy_deg: [180, 0, 0]}}
    desired: {cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}}
"""
_GOOD = {"lap_on": "arm", "device": "device: lap,", "robot": "arm"}


def test_a_devices_form_scenario_written_with_plain_on_keys_is_valid(tmp_path, capsys):
    """``on:`` is a YAML 1.1 boolean; the reader takes a plain ``on`` key as the field."""
    code, err = _validate(capsys, tmp_path, _TWO_CAMERAS % _GOOD)
    assert code == 0, err


@pytest.mark.parametrize("change, field, found", [
    ({"lap_on": "arms"}, "devices.lap.on", "arms"),                    # an unknown robot
    ({"device": ""}, "features.0.device", "more than one device"),      # two devices: which one?
    ({"device": "device: scope,"}, "features.0.device", "scope"),      # an unknown device
    ({"robot": "holder"}, "controller.robot", "holder, which carries neither (devices.lap.on is arm"),
    ({"robot": "nobody"}, "controller.robot", "nobody"),
])
def test_devices_form_mistakes_exit_2_naming_the_field(tmp_path, capsys, change, field, found):
    code, err = _validate(capsys, tmp_path, _TWO_CAMERAS % {**_GOOD, **change})
    assert code == 2, err
    assert err.startswith("medvs: error: ") and field in err and found in err, err


class DummyFrame:
    """What the dummy device gives: time and truth only, no pixels."""

    def __init__(self, t, cTo):
        self.t, self.cTo = t, cTo


class DummyParams(DeviceParams):
    type: Literal["dummy"] = "dummy"
    default_rate_hz = 30.0


class Dummy(Modality):
    """A device whose frames no shipped feature reads."""

    Params = DummyParams
    frame_type = DummyFrame

    def __init__(self, params, phantom, rng):
        self.params = params

    @property
    def rate_hz(self):
        return self.params.rate_hz

    def acquire(self, cTo, t, ideal=False):
        return DummyFrame(t, cTo)


@pytest.fixture
def dummy_modality():
    registry.load_all()
    scenario_model.cache_clear()  # the schema is built from the registry, once
    registry.register("modality", "dummy")(Dummy)
    try:
        yield
    finally:
        del registry._REGISTRY["modality"]["dummy"]
        scenario_model.cache_clear()


def test_a_feature_bound_to_the_wrong_kind_of_device_exits_2_naming_the_field(tmp_path, capsys, dummy_modality):
    text = """\
        phantom: planar_4dots
        devices:
          cam: {type: endoscope}
          probe: {type: dummy}
        features:
          - {type: point, device: probe, markers: [P1, P2, P3, P4]}
          - {type: point, device: cam, markers: [P1, P2, P3, P4]}
        controller: {type: p}
        start: {cMo: {t_mm: [0, 0, 350], rpy_deg: [180, 0, 0]}, device: cam}
        desired: {cMo: {t_mm: [0, 0, 300], rpy_deg: [180, 0, 0]}}
    """
    code, err = _validate(capsys, tmp_path, text)
    assert code == 2, err
    assert "features.0.device" in err and "probe" in err and "DummyFrame" in err, err
    # The same scenario with the point feature on the camera is valid: the dummy itself is fine.
    code, err = _validate(capsys, tmp_path, text.replace("device: probe, markers", "device: cam, markers"))
    assert code == 0, err


def test_the_dummy_modality_is_gone_after_its_test():
    registry.load_all()
    assert "dummy" not in registry._REGISTRY["modality"]
    with pytest.raises(Exception):
        validate_scenario({"phantom": "planar_4dots", "devices": {"p": {"type": "dummy"}},
                           "features": [{"type": "point", "markers": ["P1"]}], "controller": {"type": "p"},
                           "start": {"cMo": {"t": [0, 0, 0.3]}}, "desired": {"cMo": {"t": [0, 0, 0.3]}}})
