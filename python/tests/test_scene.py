"""Scenes built in Python are the scenes of RON files; their errors are the CLI's."""

import pytest
from conftest import SCENE_2D

import tumble
from tumble.ron import Bidisperse, LeesEdwards, Spherocylinder, Steps


def built_2d():
    return tumble.Scene(
        name="py2d",
        seed=5,
        particles=Bidisperse(shape=Spherocylinder(alpha=1.5), count=48, phi=0.8),
        box=LeesEdwards(strain_rate=1e-2),
        run=dict(duration=Steps(1000), sample_every=Steps(20)),
        output=dict(trajectory=dict(every=Steps(100))),
    )


def test_a_built_scene_is_its_ron_file(scene_file):
    from_file = tumble.Scene.load(scene_file(SCENE_2D))
    built = built_2d()
    assert built.to_dict() == from_file.to_dict()
    assert built.check()["resolved_ron"] == from_file.check()["resolved_ron"]
    assert tumble.Scene.from_ron(built.to_ron()) == built
    assert tumble.Scene.from_dict(built.to_dict()) == built
    assert built["particles"]["Bidisperse"]["count"] == 48
    checked = built.check()
    assert (checked["steps"], checked["sample_steps"]) == (1000, 20)


def test_replace_returns_a_new_scene():
    scene = built_2d()
    changed = scene.replace(phi=0.83, seed=2, dt=0.01, duration=tumble.Strain(0.05), name="x")
    assert scene["seed"] == 5 and changed["seed"] == 2
    assert changed["particles"]["Bidisperse"]["phi"] == 0.83
    assert changed["name"] == "x"
    # A strain of 0.05 at 1e-2 per unit time and dt = 0.01: 500 steps.
    assert changed.check()["steps"] == 500
    assert "dt: 0.01" in changed.check()["resolved_ron"]
    with pytest.raises(tumble.SceneError, match="cannot set `colour`"):
        scene.replace(colour=1)
    with pytest.raises(tumble.SceneError, match="a whole number"):
        scene.replace(seed=-1)


def test_a_scene_error_carries_what_tumble_check_prints(scene_file, cli):
    path = scene_file(SCENE_2D.replace("phi: 0.8", "phi: 1.5").replace("count: 48", "count: 47"))
    with pytest.raises(tumble.SceneError) as raised:
        tumble.Scene.load(path).check()
    e = raised.value
    printed = cli("check", path)
    assert printed.returncode == 2 == e.exit_status
    assert str(e) + "\n" == printed.stderr
    assert [x["field"] for x in e.errors] == ["particles.count", "particles.phi"]
    phi = e.errors[1]
    line = SCENE_2D.splitlines()[phi["line"] - 1]
    assert (phi["file"], phi["line"]) == (str(path), 4)
    assert line[phi["column"] - 1 :].startswith("phi")
    assert "strictly between 0 and 1" in phi["message"]
    assert isinstance(e, ValueError)


def test_bad_fields_and_numbers_are_refused_with_their_name():
    with pytest.raises(tumble.SceneError, match="sead"):
        tumble.Scene.from_ron(SCENE_2D.replace("seed", "sead"))
    with pytest.raises(tumble.SceneError, match="unknown field `phii`"):
        tumble.Scene(particles=Bidisperse(shape=Spherocylinder(alpha=1.0), count=4, phii=0.8))
    with pytest.raises(tumble.SceneError, match=r"particles\.Bidisperse\.phi: nan"):
        tumble.Scene(particles=Bidisperse(shape=Spherocylinder(alpha=1.0), count=4, phi=float("nan")))
    with pytest.raises(tumble.SceneError) as raised:
        built_2d().replace(phi=1.2).check()
    assert raised.value.errors[0]["field"] == "particles.phi"
    assert str(raised.value).startswith("error: <scene>:")
    with pytest.raises(tumble.SceneError, match="cannot read the scene file"):
        tumble.Scene.load("/nonexistent/scene.ron")
