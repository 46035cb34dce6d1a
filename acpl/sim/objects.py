"""Procedural tea-set objects as MJCF bodies, each with named affordance sites.

Objects are built from a few size parameters so that other instances of a
category come from other numbers. Every object body has a free joint, its
origin on the table-contact plane at its centre, z up. Affordance sites (Fig. 5
of the paper) are named ``<object>/<affordance>``; their frames are fixed in the
object, so they turn with it. All lengths in metres, masses in kg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cup:
    """A teacup: disk bottom, a ring of wall boxes, a D-shaped 3-capsule handle along +x."""

    radius: float = 0.038
    height: float = 0.07
    wall: float = 0.004
    handle_reach: float = 0.028  # from the wall outwards
    handle_height: float = 0.04
    handle_thickness: float = 0.0055  # capsule radius
    mass: float = 0.2
    segments: int = 16

    @property
    def handle_centre(self) -> np.ndarray:
        """Handle affordance position in the cup frame: the middle of the outer bar."""
        return np.array([self.radius + self.handle_reach, 0.0, self.height * 0.5])


@dataclass(frozen=True)
class Saucer:
    """A saucer: a flat disk with a low rim, centre site on its top surface."""

    radius: float = 0.075
    thickness: float = 0.008
    rim: float = 0.006
    mass: float = 0.15
    segments: int = 16


def _fmt(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.atleast_1d(v))


def cup_body(name: str, cup: Cup, rgba: str = "0.92 0.92 0.86 1") -> str:
    """MJCF ``<body>`` for a cup; sites ``name/handle`` and ``name/rim``."""
    n, r, h, w = cup.segments, cup.radius, cup.height, cup.wall
    seg_half = np.pi * r / n * 1.05  # slight overlap so the wall has no gaps
    m_wall = cup.mass * 0.7 / n
    geoms = [
        f'<geom name="{name}/bottom" type="cylinder" size="{r:.4g} {w / 2:.4g}" pos="0 0 {w / 2:.4g}"'
        f' mass="{cup.mass * 0.2:.4g}" rgba="{rgba}"/>'
    ]
    for i in range(n):
        a = 2 * np.pi * (i + 0.5) / n
        c = (r - w / 2) * np.array([np.cos(a), np.sin(a)])
        geoms.append(
            f'<geom type="box" size="{w / 2:.4g} {seg_half:.4g} {h / 2:.4g}" pos="{c[0]:.5g} {c[1]:.5g} {h / 2:.4g}"'
            f' euler="0 0 {a:.5f}" mass="{m_wall:.4g}" rgba="{rgba}"/>'
        )
    # Handle: two struts from the wall and an outer vertical bar (the grasped part).
    x0, x1 = r - w, r + cup.handle_reach
    zc, hh, t = h * 0.5, cup.handle_height / 2, cup.handle_thickness
    m_h = cup.mass * 0.1 / 3
    for z in (zc - hh, zc + hh):
        geoms.append(
            f'<geom type="capsule" size="{t:.4g}" fromto="{x0:.4g} 0 {z:.4g} {x1:.4g} 0 {z:.4g}" mass="{m_h:.4g}" rgba="{rgba}"/>'
        )
    geoms.append(
        f'<geom name="{name}/handle_bar" type="capsule" size="{t:.4g}" fromto="{x1:.4g} 0 {zc - hh:.4g} {x1:.4g} 0 {zc + hh:.4g}"'
        f' mass="{m_h:.4g}" rgba="{rgba}"/>'
    )
    sites = [
        f'<site name="{name}/handle" pos="{_fmt(cup.handle_centre)}" size="0.006" rgba="1 0 0 1"/>',
        f'<site name="{name}/rim" pos="0 0 {h:.4g}" size="0.006" rgba="0 0 1 1"/>',
    ]
    return _body(name, geoms, sites)


def saucer_body(name: str, saucer: Saucer, rgba: str = "0.85 0.88 0.95 1") -> str:
    """MJCF ``<body>`` for a saucer; site ``name/centre`` on its top surface."""
    r, t = saucer.radius, saucer.thickness
    geoms = [
        f'<geom type="cylinder" size="{r:.4g} {t / 2:.4g}" pos="0 0 {t / 2:.4g}" mass="{saucer.mass * 0.8:.4g}" rgba="{rgba}"/>'
    ]
    n = saucer.segments
    for i in range(n):
        a = 2 * np.pi * (i + 0.5) / n
        c = (r - 0.004) * np.array([np.cos(a), np.sin(a)])
        geoms.append(
            f'<geom type="box" size="0.004 {np.pi * r / n:.4g} {saucer.rim / 2:.4g}"'
            f' pos="{c[0]:.5g} {c[1]:.5g} {t + saucer.rim / 2:.4g}" euler="0 0 {a:.5f}"'
            f' mass="{saucer.mass * 0.2 / n:.4g}" rgba="{rgba}"/>'
        )
    sites = [f'<site name="{name}/centre" pos="0 0 {t:.4g}" size="0.006" rgba="0 1 0 1"/>']
    return _body(name, geoms, sites)


def _body(name: str, geoms: list[str], sites: list[str]) -> str:
    inner = "\n      ".join(geoms + sites)
    return f'<body name="{name}" pos="0 0 0">\n      <freejoint name="{name}/free"/>\n      {inner}\n    </body>'
