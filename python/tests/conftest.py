"""Shared fixtures: the `tumble` binary the Python results are compared with, small scenes."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# 48 sheared spherocylinders: 1000 steps, a sample every 20 steps, a frame every 100.
SCENE_2D = """(
    name: "py2d",
    seed: 5,
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.5), count: 48, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    run: (duration: Steps(1000), sample_every: Steps(20)),
    output: (trajectory: (every: Steps(100))),
)
"""

# 64 inertial ellipsoids.
SCENE_3D = """(
    name: "py3d",
    seed: 2,
    particles: Bidisperse(shape: Ellipsoid(alpha: 0.5), count: 64, phi: 0.4),
    box: LeesEdwards(strain_rate: 1e-2),
    run: (duration: Steps(200), sample_every: Steps(10)),
    output: (trajectory: (every: Steps(50))),
)
"""


def _binary():
    given = os.environ.get("TUMBLE_BIN")
    if given:
        return given
    for profile in ("release", "debug"):
        candidate = ROOT / "target" / profile / "tumble"
        if candidate.is_file():
            return str(candidate)
    return shutil.which("tumble")


@pytest.fixture(scope="session")
def tumble_bin():
    """The `tumble` command (TUMBLE_BIN, else a build in target/, else the PATH's)."""
    found = _binary()
    if found is None:
        pytest.fail("no tumble binary: set TUMBLE_BIN or `cargo build --release`")
    return found


@pytest.fixture
def cli(tumble_bin):
    """Runs `tumble ARGS...`; returns the completed process (not checked)."""

    def run(*args):
        return subprocess.run(
            [tumble_bin, *map(str, args)], capture_output=True, text=True, timeout=600
        )

    return run


@pytest.fixture
def scene_file(tmp_path):
    """Writes scene text to a file in the test's folder; returns its path."""

    def write(text, name="scene.ron"):
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
