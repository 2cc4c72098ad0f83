"""Scenes: read from RON, built from dicts that mirror the RON file, changed, checked."""

import json
import math
from collections.abc import Mapping

from . import _tumble
from .errors import SceneError


def _plain(value, path):
    """The value as JSON-ready Python (numpy scalars and arrays included); refuses numbers
    that JSON cannot hold, naming where they are."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{path}[{k}]") for k, v in enumerate(value)]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return _plain(value.tolist(), path)
    if isinstance(value, float) and not math.isfinite(value):
        error = SceneError(
            f"error: <scene>: {path}: {value} is not accepted: numbers in a scene must be finite"
        )
        error.errors = [
            {"file": "<scene>", "line": None, "column": None, "field": path,
             "message": f"{value} is not accepted: numbers in a scene must be finite"}
        ]
        error.exit_status = 2
        raise error
    return value


class Scene:
    """A scene: the fields of a RON scene file (see the README's Scenes section).

    Build one from a file, from RON text, or from fields that mirror the RON file::

        scene = tumble.Scene.load("scenes/quickstart.ron")
        scene = tumble.Scene(
            name="demo", seed=3,
            particles=Bidisperse(shape=Spherocylinder(alpha=1.0), count=256, phi=0.82),
            box=LeesEdwards(strain_rate=1e-3),
            run=dict(duration=Strain(2.0)),
        )                                   # constructors from tumble.ron

    A scene is not changed in place: ``replace`` returns a new one. ``check`` raises
    ``tumble.SceneError`` with every problem, as ``tumble check`` reports it (the line and
    column of a scene built here or changed point into ``to_ron()``).
    """

    __slots__ = ("_native",)

    def __init__(self, **fields):
        self._native = _tumble.Scene.from_json(json.dumps(_plain(fields, "")))

    @classmethod
    def _wrap(cls, native):
        scene = cls.__new__(cls)
        scene._native = native
        return scene

    @classmethod
    def load(cls, path):
        """Reads a scene file (values are checked by ``check``)."""
        return cls._wrap(_tumble.Scene.load(str(path)))

    @classmethod
    def from_ron(cls, text):
        """Parses RON scene text."""
        return cls._wrap(_tumble.Scene.from_ron(text))

    @classmethod
    def from_dict(cls, fields):
        """A scene from a dict of its fields (the form ``to_dict`` returns)."""
        return cls(**fields)

    def to_dict(self):
        """The scene's fields as a dict, enum variants as ``{"Variant": {fields}}``."""
        return json.loads(self._native.to_json())

    def to_ron(self):
        """The scene as RON text (defaults not filled in; ``check()["resolved_ron"]`` has
        them)."""
        return self._native.to_ron()

    @property
    def path(self):
        """The file the scene was read from, or None."""
        return self._native.path

    def __getitem__(self, field):
        return self.to_dict()[field]

    def keys(self):
        return self.to_dict().keys()

    def check(self):
        """Checks every value as ``tumble check`` does. Returns a dict: ``resolved_ron``
        (every default filled in), ``steps``, ``sample_steps``, ``discard_steps``,
        ``warnings``; raises ``SceneError``."""
        return self._native.check()

    def replace(self, **changes):
        """A new scene with fields set, as a sweep sets them: ``phi``, ``alpha``, ``count``,
        ``seed``, ``strain_rate``, ``dt``, ``box`` ("LeesEdwards", "PureShear", "Still"),
        ``duration``, ``discard`` (``Strain(x)`` or ``Steps(n)``), and ``name``, ``dir``,
        ``sample_every``, ``blocks``, ``trajectory`` and ``checkpoint`` (a cadence, or
        None)."""
        pairs = [(k, json.dumps(_plain(v, k))) for k, v in changes.items()]
        return Scene._wrap(self._native.replace(pairs))

    def __eq__(self, other):
        return isinstance(other, Scene) and self._native == other._native

    def __repr__(self):
        return f"tumble.Scene.from_ron({self.to_ron()!r})"
