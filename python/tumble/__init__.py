"""tumble: athermal shear of frictionless, soft-core, aspherical particles, from Python.

Build and check scenes (``Scene``), step and read simulations (``Simulation``), run them to
the end with the files ``tumble run`` writes, and read results (``load_run``,
``load_sweep``) and trajectories (``Trajectory``; ``Frame.to_freud`` for freud). Errors are
the exceptions of ``tumble.errors``, with the messages of the ``tumble`` command.
"""

from . import ron
from ._tumble import __version__
from .errors import (
    InternalError,
    RunError,
    SceneError,
    SimulationError,
    StateError,
    Stopped,
    TrajectoryError,
    TumbleError,
    UsageError,
)
from .results import Run, Sweep, load_run, load_sweep
from .ron import (
    Bidisperse,
    Ellipsoid,
    Explicit,
    LeesEdwards,
    PureShear,
    Seconds,
    Spherocylinder,
    Steps,
    Still,
    Strain,
)
from .scene import Scene
from .simulation import Simulation, resume
from .trajectory import Frame, Trajectory

__all__ = [
    "Bidisperse", "Ellipsoid", "Explicit", "Frame", "InternalError", "LeesEdwards",
    "PureShear", "Run", "RunError", "Scene", "SceneError", "Seconds", "Simulation",
    "SimulationError", "Spherocylinder", "StateError", "Steps", "Still", "Stopped", "Strain",
    "Sweep", "TrajectoryError", "TumbleError", "Trajectory", "UsageError", "load_run",
    "load_sweep", "resume", "ron", "__version__",
]
