"""Results on disk read into pandas: the CSV's values bit for bit."""

import json

import numpy as np
import pytest
from conftest import SCENE_2D

import tumble

pd = pytest.importorskip("pandas")


def test_load_run_returns_the_csv_values_bit_for_bit(tmp_path, scene_file, cli):
    out = tmp_path / "out"
    done = cli("run", "-q", "-o", out, scene_file(SCENE_2D))
    assert done.returncode == 0, done.stderr
    run = tumble.load_run(out)
    lines = (out / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert list(run.timeseries.columns) == header
    exact = np.array([[float(c) for c in line.split(",")] for line in lines[1:]])
    assert run.timeseries.to_numpy(dtype=float).tobytes() == exact.tobytes()
    assert run.timeseries["step"].dtype == np.int64
    assert run.summary == json.loads((out / "summary.json").read_text())
    assert run.estimates["S2"]["samples"] > 0
    assert set(run.tables) == {"contact_angles", "spectrum"}
    angles = run.tables["contact_angles"]
    cells = (out / "contact_angles.csv").read_text().splitlines()
    assert list(angles.columns) == cells[0].split(",")
    assert angles.to_numpy().tobytes() == np.array(
        [[float(c) for c in line.split(",")] for line in cells[1:]]
    ).tobytes()
    assert 'name: "py2d"' in run.scene
    with pytest.raises(FileNotFoundError, match="holds no run"):
        tumble.load_run(tmp_path)


def test_load_sweep_reads_the_tables_of_a_sweep(tmp_path, scene_file, cli):
    text = SCENE_2D.replace(
        "output: (trajectory: (every: Steps(100))),",
        f'output: (dir: "{tmp_path / "sweep"}"),\n    sweep: (over: (seed: [1, 2])),',
    ).replace("Steps(1000)", "Steps(200)")
    done = cli("sweep", "--jobs", "1", scene_file(text))
    assert done.returncode == 0, done.stderr
    sweep = tumble.load_sweep(tmp_path / "sweep")
    assert list(sweep.results["seed"]) == [1, 2]
    assert list(sweep.results["status"]) == ["done", "done"]
    assert len(sweep.combined) == 1 and sweep.combined["seeds"].iloc[0] == 2
    assert [p["key"] for p in sweep.sweep["point_list"]] == ["seed=1", "seed=2"]
    point = sweep.run("seed=2")
    assert point.summary["seed"] == 2
    assert sweep.results["S2"].iloc[1] == point.estimates["S2"]["mean"]
    with pytest.raises(FileNotFoundError, match="no sweep results"):
        tumble.load_sweep(tmp_path)
