"""Other instances of the tea set's objects (Fig. 9 of the paper): families of sizes.

Every object of :mod:`acpl.sim.objects` is built from a few size parameters, so
another cup or teapot is the same class with other numbers. A family gives each
varied parameter a range; instance ``k`` of a category draws every one of them
uniformly from its range with a generator seeded by the category's name and
``k``, so an instance is the same on every machine. **Instance 0 is the nominal
tea set** (:data:`acpl.sim.objects.TEA_SET`), the only one any demonstration in
acpl uses, so every ``k >= 1`` is held out. Affordance sites are computed from
the parameters, so an instance carries them at the corresponding places (the
handle's grasp point, the rim's centre, the spout's tip).

The ranges keep every sub-task feasible for its scripted demonstrator
(``benchmarks/bench_instances.py`` measures that, instance by instance): the
cup's opening stays wide enough for the stirring spoon's spiral, a handle stays
inside its body's height and thin enough for the fingers. The sugar basin has no
family (the spoon's start is computed from the nominal basin). Lengths in metres,
masses in kg, angles in radians.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Iterable

import numpy as np

from acpl.errors import InputError
from acpl.sim.objects import TEA_SET

#: Category (a tea-set body name) -> parameter -> (low, high) of the uniform draw.
FAMILIES: dict[str, dict[str, tuple[float, float]]] = {
    "cup": {
        "radius": (0.035, 0.044),  # the stir's spiral needs an inner radius >= 31 mm
        "height": (0.06, 0.085),
        "handle_reach": (0.022, 0.034),
        "handle_height": (0.032, 0.048),
        "handle_thickness": (0.0045, 0.0065),
        "mass": (0.15, 0.28),
    },
    "teapot": {
        "radius": (0.048, 0.062),
        "height": (0.085, 0.115),
        "handle_reach": (0.025, 0.036),
        "handle_height": (0.04, 0.058),
        "handle_thickness": (0.005, 0.007),
        "spout_length": (0.055, 0.085),
        "spout_angle": (0.55, 0.85),
        "spout_base": (0.25, 0.38),
        "mass": (0.24, 0.38),
    },
    "spoon": {
        "bowl_length": (0.02, 0.027),
        "bowl_width": (0.014, 0.018),
        "neck": (0.07, 0.078),  # the handle rests on the basin's 75 mm rim
        "handle_length": (0.1, 0.125),
        "grasp_at": (0.08, 0.095),
        "handle_radius": (0.0035, 0.0045),
    },
    "saucer": {"radius": (0.065, 0.085), "rim": (0.004, 0.008)},
    "coaster": {"radius": (0.07, 0.09)},
}


def _whole(n) -> bool:
    return not isinstance(n, bool) and isinstance(n, (int, np.integer)) and n >= 0


def check_instance(k: int) -> int:
    """``k`` if it is an instance number (an int >= 0), else an :class:`InputError`."""
    if not _whole(k):
        raise InputError(f"an instance number is an integer >= 0 (0: the nominal tea set), got {k!r}")
    return int(k)


def check_instance_count(n: int) -> int:
    """``n`` if it is a number of held-out instances to evaluate on (an int >= 0), else an :class:`InputError`."""
    if not _whole(n):
        raise InputError(f"instances must be an integer >= 0 (0: the nominal tea set), got {n!r}")
    return int(n)


def instance(category: str, k: int):
    """Instance ``k`` of ``category``: the nominal object for 0, otherwise its family's
    parameters drawn with a generator seeded by ``(category, k)``. A category without a
    family (the basin) is the nominal object for every ``k``."""
    if category not in TEA_SET:
        raise InputError(f"unknown object {category!r}; the tea set has {', '.join(TEA_SET)}")
    k = check_instance(k)
    nominal = TEA_SET[category]
    family = FAMILIES.get(category)
    if k == 0 or family is None:
        return nominal
    rng = np.random.default_rng([zlib.crc32(category.encode()), k])
    return dataclasses.replace(nominal, **{p: float(rng.uniform(lo, hi)) for p, (lo, hi) in family.items()})


def instance_objects(names: Iterable[str], k: int) -> dict[str, object]:
    """Body name -> instance ``k`` of it, for a world holding ``names`` (``acpl.sim.world.World``)."""
    return {name: instance(name, k) for name in names}


def describe(obj) -> dict[str, float]:
    """The varied parameters of an object (its family's), by name: what a report prints."""
    category = next((c for c, o in TEA_SET.items() if type(o) is type(obj)), None)
    return {p: round(float(getattr(obj, p)), 5) for p in FAMILIES.get(category, {})}
