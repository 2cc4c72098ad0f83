"""The exceptions of tumble: each carries the message the ``tumble`` command prints."""


class TumbleError(Exception):
    """Base class of every tumble error.

    ``exit_status`` is the status the ``tumble`` command exits with for the same problem
    (2 bad input, 3 the run failed, 4 output folder unusable, 5 stopped, 6 nothing to
    resume, 7 folder in use, 64 bad usage).
    """

    exit_status = 1


class SceneError(TumbleError, ValueError):
    """A scene that cannot be accepted.

    ``errors`` lists every problem as a dict with ``file``, ``line``, ``column`` (``None``
    when unknown), ``field`` (a dotted path such as ``particles.phi``) and ``message`` (what
    is wrong and what would be accepted), as ``tumble check`` prints them.
    """

    errors = ()


class StateError(TumbleError, ValueError):
    """A value handed to a simulation was refused (wrong shape, not finite, outside the
    box, not a unit vector); nothing was changed."""


class SimulationError(TumbleError, RuntimeError):
    """The simulation failed (NaN, crossing spines, a step that moved particles too far).

    The message says what happened and what to change. ``step`` is the step it was found
    at (for a stepped simulation, which keeps the state before the failing step); ``dir``
    the folder of a failed run (with ``error.txt`` and ``last_good_state.csv``).
    """

    step = None
    dir = None


class RunError(TumbleError, RuntimeError):
    """A run could not use its output folder, found it in use, or could not resume."""


class Stopped(RunError):
    """A run was stopped and wrote a checkpoint: ``tumble.resume(dir)`` continues it.

    ``dir`` is the output folder, ``step`` the step the checkpoint holds, ``checkpoint``
    its file.
    """

    dir = None
    step = None
    checkpoint = None


class TrajectoryError(TumbleError, ValueError):
    """A trajectory could not be read (not an MCAP file, no trajectory in a folder, a
    malformed frame)."""


class UsageError(TumbleError, RuntimeError):
    """A call that does not fit the simulation's state, with what to do instead."""


class InternalError(TumbleError, RuntimeError):
    """A bug in tumble (a Rust panic caught at the boundary); please report it."""
