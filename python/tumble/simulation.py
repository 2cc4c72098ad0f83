"""Simulations: stepped and read between steps, or run to the end of their scene."""

import json

import numpy as np

from . import _progress, _tumble
from .scene import Scene


def _array(value):
    """Lists become float64 arrays; arrays are passed as they are (their dtype is checked)."""
    return value if isinstance(value, np.ndarray) else np.asarray(value, dtype=np.float64)


def _progress_callback(progress, total, desc):
    """(callback for the engine, display to close) for ``progress``: True (a bar), a
    callable (called with step, steps, strain, S2, pressure), or False/None."""
    if progress is True:
        bar = _progress.display(total, desc)
        return bar, bar
    if callable(progress):
        return progress, None
    return None, None


class Simulation:
    """A simulation of a scene, in 2D or 3D as its particles are.

    ``sim.step(n)`` takes steps in memory (observers sample at the scene's cadence:
    ``timeseries()``, ``results()``); ``sim.run()`` runs the scene from step 0 to its end and
    writes its output folder as ``tumble run`` does. Results are bitwise the same for any
    number of ``threads`` and the same as ``tumble run`` of the same scene.

    State arrays (``positions``, ``orientations``, ``axes``, ``velocities``, ``forces``,
    ``torques``, ``angular_velocities``, ``box``) are read-only float64 arrays that always
    show the current state: the same array object is updated in place after every step
    (a copy of the engine's numbers, since the engine swaps its buffers each step). Take
    ``.copy()`` to keep a snapshot. Setting ``positions``, ``orientations`` or ``axes``
    between steps is validated (shape, float64, finite, inside the box, unit vectors).
    """

    def __init__(self, scene, threads=1):
        if not isinstance(scene, Scene):
            raise TypeError(f"Simulation needs a tumble.Scene, got {type(scene).__name__}")
        self.scene = scene
        self._native = _tumble.Simulation(scene._native, threads)

    # --- stepping and running -----------------------------------------------------------

    def step(self, n=1):
        """Takes ``n`` steps (Ctrl-C stops at a step boundary, raising KeyboardInterrupt;
        ``step_count`` says where). A failing step raises ``SimulationError`` and leaves
        the state before it."""
        self._native.step(int(n))

    def run(self, progress=True, output=None, overwrite=False):
        """Runs the scene from step 0 to its end, writing its output folder (``output``, else
        the scene's ``output.dir``, else ``out/<name>``); returns the summary (the dict of
        ``summary.json``).

        ``progress``: True for a progress bar (tqdm.auto when installed, else a plain line),
        a callable ``f(step, steps, strain, S2, pressure)``, or False. Ctrl-C stops the run
        at the next step with a checkpoint and raises KeyboardInterrupt, whose cause is the
        ``tumble.Stopped`` naming the checkpoint; ``tumble.resume(dir)`` continues it.
        """
        callback, bar = _progress_callback(progress, self.run_steps, self.scene_name)
        try:
            text = self._native.run(
                None if output is None else str(output), bool(overwrite), callback
            )
        finally:
            if bar is not None:
                bar.close(self.step_count)
        return json.loads(text)

    # --- where it is --------------------------------------------------------------------

    @property
    def scene_name(self):
        """The scene's name (the default output folder is out/<name>)."""
        return self._native.name

    @property
    def dimension(self):
        """2 or 3."""
        return self._native.dimension

    @property
    def N(self):
        """Number of particles."""
        return len(self._native)

    def __len__(self):
        return len(self._native)

    @property
    def step_count(self):
        """Steps taken."""
        return self._native.step_count

    @property
    def run_steps(self):
        """Steps the scene's run takes."""
        return self._native.run_steps

    @property
    def strain(self):
        """Accumulated strain."""
        return self._native.strain

    @property
    def time(self):
        """Simulated time."""
        return self._native.time

    @property
    def threads(self):
        return self._native.threads

    @property
    def output_dir(self):
        """The folder ``run()`` writes without ``output``."""
        return self._native.output_dir

    @property
    def resolved_ron(self):
        """The scene with every default filled in."""
        return self._native.resolved_ron

    # --- state --------------------------------------------------------------------------

    @property
    def positions(self):
        """Centre positions, (N, d), in the box [-L/2, L/2)."""
        return self._native.positions

    @positions.setter
    def positions(self, value):
        self._native.set_positions(_array(value))

    @property
    def orientations(self):
        """2D: the unwrapped angle of each axis from +x (radians, counter-clockwise), (N,).
        3D: unit quaternions (w, x, y, z) taking the body frame (symmetry axis along body x)
        to the lab, (N, 4)."""
        return self._native.orientations

    @orientations.setter
    def orientations(self, value):
        self._native.set_orientations(_array(value))

    @property
    def axes(self):
        """Unit symmetry axes, (N, d)."""
        return self._native.axes

    @axes.setter
    def axes(self, value):
        self._native.set_axes(_array(value))

    @property
    def velocities(self):
        """Centre velocities, (N, d)."""
        return self._native.velocities

    @property
    def angular_velocities(self):
        """Angular velocities: (N,) in 2D (z), (N, 3) in 3D."""
        return self._native.angular_velocities

    @property
    def forces(self):
        """Forces of the current configuration, (N, d)."""
        return self._native.forces

    @property
    def torques(self):
        """Torques: (N,) in 2D (z), (N, 3) in 3D."""
        return self._native.torques

    @property
    def box(self):
        """Lattice vectors, one row each (d, d): (L_x, 0), (offset, L_y), (0, 0, L_z), with
        the Lees-Edwards offset of the image above."""
        return self._native.box

    @property
    def species(self):
        """0 small, 1 big, (N,)."""
        return self._native.species

    def contacts(self):
        """Every contact of the current configuration: a dict of arrays ``i``, ``j``
        (uint32), ``point`` (M, d) in the box, ``normal`` (M, d) from j toward i,
        ``overlap`` (M,) = 1 - xi, ``force`` (M, d) on i (j feels minus it)."""
        return self._native.contacts()

    def observables(self):
        """The observables of the current configuration: every time-series column by name
        (``step``, ``time``, ``strain``, ``S2``, ``theta2``, ``pressure``, ...) and
        ``director`` (the unit eigenvector of S2, sign arbitrary)."""
        return self._native.observables()

    def results(self):
        """Steady-state estimates of the samples so far, as in ``summary.json``:
        name -> {"mean", "error", "samples"}."""
        return self._native.results()

    @property
    def summary(self):
        """The summary of the last finished ``run()``, or None."""
        text = self._native.summary
        return None if text is None else json.loads(text)

    def timeseries(self):
        """The samples so far as the rows of ``timeseries.csv``: a pandas DataFrame, or a
        dict of arrays without pandas."""
        columns, rows = self._native.timeseries()
        try:
            import pandas as pd
        except ImportError:
            return {c: rows[:, k] for k, c in enumerate(columns)}
        frame = pd.DataFrame(rows, columns=columns)
        frame["step"] = frame["step"].astype("int64")
        return frame

    def __repr__(self):
        return (
            f"<tumble.Simulation {self.dimension}D, {self.N} particles, "
            f"step {self.step_count} of {self.run_steps}, strain {self.strain:.4g}>"
        )


def resume(outdir, threads=1, progress=True):
    """Continues the stopped run in ``outdir`` from its newest good checkpoint, as ``tumble
    run --resume`` does (bit for bit the run straight through); returns its summary."""
    callback, bar = _progress_callback(progress, 0, str(outdir))
    try:
        text = _tumble.resume(str(outdir), threads, callback)
    finally:
        if bar is not None:
            bar.close()
    return json.loads(text)
