"""Stepping and running from Python: bitwise the CLI's, state arrays, validation, Ctrl-C."""

import os
import signal
import sys
import threading
import time
import types

import numpy as np
import pytest
from conftest import SCENE_2D, SCENE_3D
from test_scene import built_2d

import tumble


def cli_run(cli, path, out, *extra):
    done = cli("run", "-q", "-o", out, *extra, path)
    assert done.returncode == 0, done.stderr
    return out


def test_a_built_scene_and_its_ron_file_write_the_same_timeseries(tmp_path, scene_file, cli):
    path = scene_file(SCENE_2D)
    from_file = tumble.Simulation(tumble.Scene.load(path))
    from_dict = tumble.Simulation(built_2d())
    s1 = from_file.run(progress=False, output=tmp_path / "file")
    s2 = from_dict.run(progress=False, output=tmp_path / "dict")
    cli_run(cli, path, tmp_path / "cli")
    ts = (tmp_path / "file" / "timeseries.csv").read_bytes()
    assert ts == (tmp_path / "dict" / "timeseries.csv").read_bytes()
    assert ts == (tmp_path / "cli" / "timeseries.csv").read_bytes()
    assert s1["steady_state"]["estimates"] == s2["steady_state"]["estimates"]
    assert from_dict.summary == s2
    assert from_dict.step_count == 1000


def test_steps_in_pieces_are_one_go_and_the_cli(tmp_path, scene_file, cli):
    path = scene_file(SCENE_2D)
    scene = tumble.Scene.load(path)
    pieces = tumble.Simulation(scene)
    for _ in range(10):
        pieces.step(100)
    whole = tumble.Simulation(scene, threads=2)
    whole.step(1000)
    for name in ("positions", "orientations", "velocities", "forces", "torques", "box"):
        assert getattr(pieces, name).tobytes() == getattr(whole, name).tobytes(), name
    out = cli_run(cli, path, tmp_path / "cli")
    last = tumble.Trajectory(out)[-1]
    assert last.step == pieces.step_count == 1000
    for name in ("positions", "orientations", "axes", "velocities", "angular_velocities", "box"):
        assert getattr(last, name).tobytes() == getattr(pieces, name).tobytes(), name
    # The samples stepping took are the CLI's rows, bit for bit.
    ts = pieces.timeseries()
    cli_rows = tumble.load_run(out).timeseries
    assert list(ts.columns) == list(cli_rows.columns)
    assert ts.to_numpy().tobytes() == cli_rows.to_numpy(dtype=float).tobytes()


def test_state_arrays_follow_every_step_and_cannot_be_written():
    sim = tumble.Simulation(built_2d())
    other = tumble.Simulation(built_2d())
    p, f = sim.positions, sim.forces
    assert p.shape == (48, 2) and p.dtype == np.float64 and sim.torques.shape == (48,)
    assert not p.flags.writeable
    with pytest.raises(ValueError):
        p[0, 0] = 1.0
    for k in range(3):
        before = p.copy()
        sim.step(7)
        other.step(7)
        assert sim.positions is p
        assert not np.array_equal(p, before)
        assert p.tobytes() == other.positions.tobytes()
        assert f.tobytes() == other.forces.tobytes()
    # The forces are those of the configuration held: they sum to zero (pair forces).
    assert np.allclose(f.sum(axis=0), 0.0, atol=1e-12)
    c = sim.contacts()
    assert c["point"].shape == (len(c["i"]), 2) and (c["overlap"] > 0).all()
    total = np.zeros((48, 2))
    np.add.at(total, c["i"], c["force"])
    np.add.at(total, c["j"], -c["force"])
    np.testing.assert_allclose(total, f, atol=1e-12)


def test_setting_state_is_validated():
    sim = tumble.Simulation(built_2d())
    p = sim.positions.copy()
    bad = p.copy()
    bad[3, 1] = np.nan
    with pytest.raises(tumble.StateError, match="particle 3 .* not finite"):
        sim.positions = bad
    outside = p.copy()
    outside[5, 0] = 1e3
    with pytest.raises(tumble.StateError, match="particle 5 .* outside the box"):
        sim.positions = outside
    with pytest.raises(tumble.StateError, match=r"shape \[48, 3\] .* needs shape \[48, 2\]"):
        sim.positions = np.zeros((48, 3))
    with pytest.raises(ValueError, match="shape"):
        sim.positions = p[:10]
    with pytest.raises(TypeError, match="dtype is int64, float64 is needed"):
        sim.positions = p.astype(np.int64)
    with pytest.raises(TypeError, match="dtype is float32"):
        sim.orientations = sim.orientations.astype(np.float32)
    with pytest.raises(tumble.StateError, match="unit"):
        sim.axes = sim.axes * 1.1
    assert sim.positions.tobytes() == p.tobytes()
    # A valid change is applied and evaluated: moving a particle in contact changes the
    # forces.
    moved = p.copy()
    moved[sim.contacts()["i"][0], 0] += 0.01
    forces = sim.forces.copy()
    sim.positions = moved
    assert sim.positions.tobytes() == moved.tobytes()
    assert not np.array_equal(sim.forces, forces)
    sim.orientations = np.zeros(48)
    np.testing.assert_array_equal(sim.axes, np.tile([1.0, 0.0], (48, 1)))
    assert sim.observables()["S2"] == pytest.approx(1.0, abs=1e-15)


def test_observables_agree_with_freud_on_a_3d_frame(tmp_path, scene_file):
    freud = pytest.importorskip("freud")
    sim = tumble.Simulation(tumble.Scene.from_ron(SCENE_3D))
    sim.step(100)
    obs = sim.observables()
    axes = np.array(sim.axes)
    nematic = freud.order.Nematic()
    nematic.compute(axes)
    # freud computes in single precision: its order and director agree to its rounding.
    assert abs(obs["S2"] - nematic.order) < 1e-6
    assert abs(abs(np.dot(obs["director"], nematic.director)) - 1.0) < 1e-6
    # The tensor freud defines, Q = 3/2 <u u> - I/2, in double precision: to 1e-12.
    q = 1.5 * axes.T @ axes / len(axes) - 0.5 * np.eye(3)
    np.testing.assert_allclose(q, nematic.nematic_tensor, atol=1e-6)
    values, vectors = np.linalg.eigh(q)
    assert abs(obs["S2"] - values[-1]) < 1e-12
    assert abs(abs(np.dot(obs["director"], vectors[:, -1])) - 1.0) < 1e-12
    # The quaternions (w, x, y, z) turn the body x axis onto the axes.
    w, x, y, z = sim.orientations.T
    body_x = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=1)
    np.testing.assert_allclose(body_x, axes, atol=1e-14)
    assert sim.observables()["step"] == 100


def test_results_are_the_summary_estimates(tmp_path):
    stepped = tumble.Simulation(built_2d())
    stepped.step(1000)
    ran = tumble.Simulation(built_2d())
    summary = ran.run(progress=False, output=tmp_path / "run")
    estimates = summary["steady_state"]["estimates"]
    results = stepped.results()
    assert set(results) == set(estimates)
    for name, e in results.items():
        assert e["samples"] == estimates[name]["samples"]
        assert e["mean"] == estimates[name]["mean"] or np.isnan(e["mean"])
    with pytest.raises(tumble.UsageError, match="at step 1000"):
        stepped.run(progress=False)


def test_progress_reaches_the_callback_and_the_bar(tmp_path, capsys, monkeypatch):
    scene = built_2d().replace(count=400, duration=tumble.Steps(6000), trajectory=None)
    seen = []
    tumble.Simulation(scene).run(progress=lambda *a: seen.append(a), output=tmp_path / "a")
    assert seen, "the callback was never called"
    step, steps, strain, s2, pressure = seen[-1]
    assert steps == 6000 and 0 < step <= 6000 and 0 < s2 < 1 and pressure > 0
    assert [a[0] for a in seen] == sorted(a[0] for a in seen)
    # Without tqdm: a plain line on standard error, ending at the last step.
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    tumble.Simulation(scene).run(progress=True, output=tmp_path / "b")
    assert "py2d: step 6000/6000 (100%)" in capsys.readouterr().err


class FakeTqdm:
    """What the bar uses of tqdm's interface, recorded."""

    made = []

    def __init__(self, total, desc, unit, unit_scale):
        self.total, self.n, self.closed, self.postfix = total, 0, False, ""
        FakeTqdm.made.append(self)

    def update(self, k):
        self.n += k

    def set_postfix_str(self, text, refresh):
        self.postfix = text

    def close(self):
        self.closed = True


def test_the_tqdm_bar_ends_at_the_last_step(tmp_path, monkeypatch):
    scene = built_2d().replace(count=400, duration=tumble.Steps(6000), trajectory=None)
    fake = types.ModuleType("tqdm.auto")
    fake.tqdm = FakeTqdm
    monkeypatch.setitem(sys.modules, "tqdm", types.ModuleType("tqdm"))
    monkeypatch.setitem(sys.modules, "tqdm.auto", fake)
    tumble.Simulation(scene).run(progress=True, output=tmp_path / "run")
    (bar,) = FakeTqdm.made
    assert (bar.total, bar.n, bar.closed) == (6000, 6000, True)
    assert bar.postfix.startswith("strain ") and "S2 " in bar.postfix


def interrupt_after(seconds):
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


@pytest.fixture(autouse=True)
def ctrl_c_raises():
    # Python turns SIGINT into KeyboardInterrupt only if SIGINT was not ignored when it
    # started; a process started in the background by a non-interactive shell (`cmd &`,
    # nohup, many CI runners) inherits it ignored, and the Ctrl-C tests would then wait for
    # an interrupt that never comes. What they test is tumble's answer to Python's handler.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_stops_a_run_with_a_checkpoint_and_resume_finishes_it(tmp_path):
    scene = built_2d().replace(count=400, duration=tumble.Steps(30000), trajectory=None)
    straight = tumble.Simulation(scene)
    straight.run(progress=False, output=tmp_path / "straight")
    stopped = tumble.Simulation(scene)
    timer = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt) as raised:
        stopped.run(progress=False, output=tmp_path / "stopped")
    timer.join()
    cause = raised.value.__cause__
    assert isinstance(cause, tumble.Stopped), repr(cause)
    assert 0 < cause.step < 30000 and os.path.exists(cause.checkpoint)
    assert stopped.step_count == cause.step
    summary = tumble.resume(tmp_path / "stopped", progress=False)
    assert summary["performance"]["segments"] == 2
    for f in ("timeseries.csv", "contact_angles.csv"):
        assert (tmp_path / "stopped" / f).read_bytes() == (tmp_path / "straight" / f).read_bytes()


def test_ctrl_c_stops_stepping_at_a_step_boundary():
    sim = tumble.Simulation(built_2d().replace(count=400))
    timer = interrupt_after(0.3)
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        sim.step(10**9)
    timer.join()
    assert time.monotonic() - started < 5
    reached = sim.step_count
    assert 0 < reached < 10**9
    again = tumble.Simulation(built_2d().replace(count=400))
    again.step(reached)
    assert again.positions.tobytes() == sim.positions.tobytes()
    sim.step(1)
    assert sim.step_count == reached + 1


def test_faults_and_bad_calls_raise_clear_exceptions():
    crossing = tumble.Scene.from_ron(
        """(particles: Explicit(shape: Spherocylinder(alpha: 2.0), box_size: [20.0, 20.0],
            particles: [(size: Small, position: [0.0, 0.0], angle: 0.5),
                        (size: Small, position: [0.0, 0.0], angle: -0.5)]),
            box: Still, run: (duration: Steps(10)))"""
    )
    with pytest.raises(tumble.SimulationError, match="cross") as raised:
        tumble.Simulation(crossing)
    assert raised.value.step == 0 and raised.value.exit_status == 3
    with pytest.raises(tumble.UsageError, match="threads"):
        tumble.Simulation(built_2d(), threads=0)
    with pytest.raises(TypeError, match="tumble.Scene"):
        tumble.Simulation("scenes/quickstart.ron")
    with pytest.raises(tumble.SceneError):
        tumble.Simulation(built_2d().replace(phi=2.0))
