"""Trajectories read with the engine's reader: every segment, each frame once; freud."""

import numpy as np
import pytest
from conftest import SCENE_2D, SCENE_3D

import tumble


def test_frames_of_every_segment_each_once(tmp_path, scene_file, cli):
    path = scene_file(SCENE_2D)
    out = tmp_path / "out"
    assert cli("run", "-q", "--stop-after-steps", "350", "-o", out, path).returncode == 5
    assert cli("run", "-q", "--resume", out).returncode == 0
    traj = tumble.Trajectory(out)
    assert [f.rsplit("/", 1)[-1] for f in traj.files] == ["trajectory.mcap", "trajectory-001.mcap"]
    steps = [f.step for f in traj]
    assert steps == list(range(0, 1001, 100)) and len(traj) == 11
    sim = tumble.Simulation(tumble.Scene.load(path))
    for frame in traj:
        if frame.step:
            sim.step(frame.step - sim.step_count)
        assert frame.positions.tobytes() == sim.positions.tobytes()
        assert frame.orientations.tobytes() == sim.orientations.tobytes()
        assert frame.box.tobytes() == sim.box.tobytes()
    f = traj[5]
    assert f.sizes.shape == (48, 2) and (f.species == 1).sum() == 24
    with pytest.raises(tumble.TrajectoryError, match="not an MCAP file"):
        tumble.Trajectory(path)
    with pytest.raises(tumble.TrajectoryError, match="holds no trajectory"):
        tumble.Trajectory(tmp_path)


def test_to_freud_gives_the_frame_s_box_and_points(tmp_path, scene_file, cli):
    freud = pytest.importorskip("freud")
    out = tmp_path / "out"
    assert cli("run", "-q", "-o", out, scene_file(SCENE_2D)).returncode == 0
    frame = tumble.Trajectory(out)[-1]
    box, points = frame.to_freud()
    lattice = frame.box
    assert box.is2D and (box.Lx, box.Ly) == pytest.approx((lattice[0, 0], lattice[1, 1]))
    assert box.xy == pytest.approx(lattice[1, 0] / lattice[1, 1])
    assert points.shape == (48, 3) and (points[:, 2] == 0).all()
    # The points are the centres (up to whole lattice periods) and lie in freud's cell.
    np.testing.assert_allclose(box.wrap(points), points, atol=1e-4)
    shift = points[:, 0] - frame.positions[:, 0]
    np.testing.assert_allclose(shift / lattice[0, 0], np.round(shift / lattice[0, 0]), atol=1e-12)
    rdf = freud.density.RDF(bins=20, r_max=3.0)
    rdf.compute(system=(box, points))
    assert rdf.rdf.shape == (20,) and rdf.rdf[-5:].mean() == pytest.approx(1.0, abs=0.5)
    # The distances freud finds are the engine's minimum images: a pair in contact is
    # closer than the sum of the particles' reaches.
    nq = freud.locality.AABBQuery(box, points)
    pairs = nq.query(points, dict(r_max=1.0, exclude_ii=True)).toNeighborList()
    d = np.linalg.norm(box.wrap(points[pairs.point_indices] - points[pairs.query_point_indices]), axis=1)
    np.testing.assert_allclose(d, pairs.distances, atol=1e-5)


def test_a_3d_frame_for_freud(tmp_path, scene_file, cli):
    freud = pytest.importorskip("freud")
    out = tmp_path / "out"
    assert cli("run", "-q", "-o", out, scene_file(SCENE_3D)).returncode == 0
    frame = tumble.Trajectory(out)[-1]
    box, points = frame.to_freud()
    assert not box.is2D and box.Lz == pytest.approx(frame.box[2, 2])
    nematic = freud.order.Nematic()
    nematic.compute(frame.axes)
    sim = tumble.Simulation(tumble.Scene.from_ron(SCENE_3D))
    sim.step(frame.step)
    assert frame.axes.tobytes() == sim.axes.tobytes()
    assert abs(nematic.order - sim.observables()["S2"]) < 1e-6
