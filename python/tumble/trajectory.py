"""Trajectories: the frames of a run's MCAP segments as numpy arrays, and freud boxes."""

import numpy as np

from . import _tumble


class Frame:
    """One frame of a trajectory: the particle state at one step.

    Arrays are float64 copies the frame owns: ``positions`` (N, d), ``orientations`` (2D:
    angles (N,); 3D: quaternions (w, x, y, z), (N, 4)), ``axes`` (N, d), ``velocities``
    (N, d), ``angular_velocities`` ((N,) in 2D, (N, 3) in 3D), ``sizes`` (spherocylinders:
    cap diameter and spine length; ellipsoids: semi-axes), ``species`` (0 small, 1 big),
    ``box`` (lattice vectors, one row each).
    """

    __slots__ = ("_native",)

    def __init__(self, native):
        self._native = native

    def __getattr__(self, name):
        if name in _FIELDS:
            return getattr(self._native, name)
        raise AttributeError(name)

    def __len__(self):
        return len(self._native)

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(_FIELDS))

    def to_freud(self):
        """``(freud.box.Box, points)`` for freud's analyses: the box with this frame's
        lattice (the Lees-Edwards offset as the tilt ``xy``; 2D boxes are freud 2D boxes) and
        the centres as (N, 3) float64 points inside it (z = 0 in 2D)."""
        import freud

        lattice = self.box
        d = lattice.shape[0]
        lx, ly = lattice[0, 0], lattice[1, 1]
        xy = lattice[1, 0] / ly
        if d == 2:
            box = freud.box.Box(Lx=lx, Ly=ly, xy=xy, is2D=True)
        else:
            box = freud.box.Box(Lx=lx, Ly=ly, Lz=lattice[2, 2], xy=xy)
        points = np.zeros((len(self), 3))
        points[:, :d] = self.positions
        # The engine keeps centres in the rectangle [-L/2, L/2); freud's cell is the
        # parallelogram of the lattice. Same lattice, so only x moves, by whole periods.
        fx = (points[:, 0] - xy * points[:, 1]) / lx
        points[:, 0] -= lx * np.floor(fx + 0.5)
        return box, points

    def __repr__(self):
        return f"<tumble.Frame step {self.step}, strain {self.strain:.4g}, {len(self)} particles>"


_FIELDS = (
    "dimension", "step", "time", "strain", "box", "positions", "velocities",
    "angular_velocities", "orientations", "axes", "sizes", "species",
)


class Trajectory:
    """The frames of a trajectory, in step order: ``Trajectory("out/run/trajectory.mcap")``,
    or a run's folder, whose segments (``trajectory.mcap``, ``trajectory-001.mcap``, ... of
    a resumed run) are read in order, each frame once. A segment whose writer was killed is
    read up to its last whole chunk. Read with the engine's own MCAP reader."""

    def __init__(self, path):
        self._native = _tumble.Trajectory(str(path))
        self._len = None

    @property
    def files(self):
        """The files read, in order."""
        return self._native.files

    def __iter__(self):
        for native in iter(self._native):
            yield Frame(native)

    def __len__(self):
        if self._len is None:
            self._len = sum(1 for _ in iter(self._native))
        return self._len

    def __getitem__(self, k):
        if not isinstance(k, int):
            raise TypeError("frames are indexed by an int")
        n = len(self)
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(f"frame {k} of a trajectory of {n} frames")
        for j, frame in enumerate(self):
            if j == k:
                return frame
        raise IndexError(k)

    def __repr__(self):
        return f"<tumble.Trajectory {', '.join(self.files)}>"
