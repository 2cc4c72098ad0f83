"""Readable constructors for the dict form of a scene's fields.

A scene's fields mirror its RON file: ``Bidisperse(shape: Spherocylinder(alpha: 1.0),
count: 1024, phi: 0.84)`` in RON is ``{"Bidisperse": {"shape": {"Spherocylinder":
{"alpha": 1.0}}, "count": 1024, "phi": 0.84}}`` as a dict, which these functions write::

    from tumble.ron import Bidisperse, Spherocylinder, LeesEdwards, Steps
    particles = Bidisperse(shape=Spherocylinder(alpha=1.0), count=1024, phi=0.84)
    box = LeesEdwards(strain_rate=1e-5)
    run = dict(duration=Steps(100000))

A variant with fields takes them as keywords, a span its one number (``Strain(2.0)`` is
``{"Strain": 2.0}``), and a variant without fields is its name (``Still()`` is ``"Still"``,
and ``"Still"`` may be written directly).
"""


def _variant(name, doc):
    def make(*args, **fields):
        if args and fields:
            raise TypeError(f"{name}() takes either one value or fields, not both")
        if len(args) > 1:
            raise TypeError(f"{name}() takes one value, got {len(args)}")
        if args:
            return {name: args[0]}
        if fields:
            return {name: dict(fields)}
        return name

    make.__name__ = make.__qualname__ = name
    make.__doc__ = doc
    return make


_VARIANTS = {
    # particles
    "Bidisperse": "Equal numbers of small and big particles: shape, count, phi, size_ratio.",
    "Explicit": "Particles placed one by one: shape, box_size, particles, size_ratio.",
    # shapes
    "Spherocylinder": "2D spherocylinder: alpha (spine length over cap diameter).",
    "Ellipsoid": "3D prolate ellipsoid: alpha (axis ratio minus 1).",
    # sizes of explicit particles
    "Small": "The small species (diameter 1).",
    "Big": "The big species (size_ratio times larger).",
    "Diameter": "Any size: Diameter(1.2).",
    # boxes
    "LeesEdwards": "Simple shear with Lees-Edwards boundaries: strain_rate.",
    "PureShear": "Pure shear in a deforming box (2D): strain_rate, aspect.",
    "Still": "A periodic box with no flow.",
    # systems
    "CellList": "Broadphase: skin.",
    "SpineContacts": "Narrowphase of 2D spherocylinders.",
    "PerramWertheim": "Narrowphase of 3D ellipsoids.",
    "HarmonicRepulsion": "Harmonic contact force: k_e.",
    "MeanFieldDrag": "Overdamped mobility (2D): k_d.",
    "ContactDamping": "Collisional dissipation (inertial): k_d or Q.",
    "Heun": "Heun integrator (overdamped): dt.",
    "VelocityVerlet": "Velocity Verlet (inertial): dt.",
    # observers
    "Nematic": "S2 and theta2.",
    "Rotation": "-<omega_z>/gammadot.",
    "Stress": "Virial stress.",
    "Energy": "Elastic energy and contacts per particle.",
    "ContactAngles": "P(vartheta): bins.",
    "Spectrum": "Spectra of S2 and theta2.",
    "DensityCorrelation": "Transverse density correlation: layer.",
    # spans and cadences
    "Strain": "A span of accumulated strain: Strain(2.0).",
    "Steps": "A span of integration steps: Steps(1000).",
    "Seconds": "A checkpoint cadence in wall-clock seconds: Seconds(1800).",
}

for _name, _doc in _VARIANTS.items():
    globals()[_name] = _variant(_name, _doc)

__all__ = sorted(_VARIANTS)
