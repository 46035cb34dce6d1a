"""Procedural tea-set objects as MJCF bodies, each with named affordance sites.

Objects are built from a few size parameters so that other instances of a
category come from other numbers. Every object body has a free joint, its
origin on the table-contact plane at its centre, z up. Affordance sites (Fig. 5
of the paper) are named ``<object>/<affordance>``; their frames are fixed in the
object (axes parallel to the object's), so they turn with it. Handles stick out
along the object's +x. All lengths in metres, masses in kg.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np


def _fmt(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.atleast_1d(v))


def _body(name: str, geoms: list[str], sites: list[str]) -> str:
    inner = "\n      ".join(geoms + sites)
    return f'<body name="{name}" pos="0 0 0">\n      <freejoint name="{name}/free"/>\n      {inner}\n    </body>'


def _site(name: str, pos, rgba: str) -> str:
    return f'<site name="{name}" pos="{_fmt(pos)}" size="0.006" rgba="{rgba}"/>'


def _vessel(radius: float, height: float, wall: float, mass: float, segments: int, rgba: str) -> list[str]:
    """A disk bottom and a ring of wall boxes: an open vessel that really holds things."""
    n, r, h, w = segments, radius, height, wall
    seg_half = np.pi * r / n * 1.05  # slight overlap so the wall has no gaps
    geoms = [
        f'<geom type="cylinder" size="{r:.4g} {w / 2:.4g}" pos="0 0 {w / 2:.4g}" mass="{mass * 0.2:.4g}" rgba="{rgba}"/>'
    ]
    for i in range(n):
        a = 2 * np.pi * (i + 0.5) / n
        c = (r - w / 2) * np.array([np.cos(a), np.sin(a)])
        geoms.append(
            f'<geom type="box" size="{w / 2:.4g} {seg_half:.4g} {h / 2:.4g}" pos="{c[0]:.5g} {c[1]:.5g} {h / 2:.4g}"'
            f' euler="0 0 {a:.5f}" mass="{mass * 0.8 / n:.4g}" rgba="{rgba}"/>'
        )
    return geoms


def _d_handle(name: str, x0: float, x1: float, zc: float, half: float, t: float, mass: float, rgba: str) -> list[str]:
    """A D-shaped handle along +x: two struts and an outer vertical bar (the grasped part)."""
    geoms = [
        f'<geom type="capsule" size="{t:.4g}" fromto="{x0:.4g} 0 {z:.4g} {x1:.4g} 0 {z:.4g}" mass="{mass / 3:.4g}" rgba="{rgba}"/>'
        for z in (zc - half, zc + half)
    ]
    geoms.append(
        f'<geom name="{name}/handle_bar" type="capsule" size="{t:.4g}" fromto="{x1:.4g} 0 {zc - half:.4g} {x1:.4g} 0 {zc + half:.4g}"'
        f' mass="{mass / 3:.4g}" rgba="{rgba}"/>'
    )
    return geoms


def _disk(radius: float, thickness: float, rim: float, mass: float, segments: int, rgba: str) -> list[str]:
    """A flat disk with a low rim of boxes (saucer, coaster)."""
    r, t, n = radius, thickness, segments
    geoms = [f'<geom type="cylinder" size="{r:.4g} {t / 2:.4g}" pos="0 0 {t / 2:.4g}" mass="{mass * 0.8:.4g}" rgba="{rgba}"/>']
    for i in range(n if rim > 0 else 0):
        a = 2 * np.pi * (i + 0.5) / n
        c = (r - 0.004) * np.array([np.cos(a), np.sin(a)])
        geoms.append(
            f'<geom type="box" size="0.004 {np.pi * r / n:.4g} {rim / 2:.4g}"'
            f' pos="{c[0]:.5g} {c[1]:.5g} {t + rim / 2:.4g}" euler="0 0 {a:.5f}"'
            f' mass="{mass * 0.2 / n:.4g}" rgba="{rgba}"/>'
        )
    return geoms


@dataclass(frozen=True)
class Cup:
    """A teacup with a D-shaped handle along +x. Sites: ``handle`` (middle of the
    handle's outer bar), ``rim`` (centre of the opening)."""

    radius: float = 0.038
    height: float = 0.07
    wall: float = 0.004
    handle_reach: float = 0.028  # from the wall outwards
    handle_height: float = 0.04
    handle_thickness: float = 0.0055  # capsule radius
    mass: float = 0.2
    segments: int = 16
    rgba: str = "0.92 0.92 0.86 1"

    @property
    def handle_centre(self) -> np.ndarray:
        """Handle affordance position in the cup frame: the middle of the outer bar."""
        return np.array([self.radius + self.handle_reach, 0.0, self.height * 0.5])

    @property
    def top(self) -> float:
        """Height (m) of the cup's highest point above its base: the rim."""
        return self.height

    def mjcf(self, name: str) -> str:
        geoms = _vessel(self.radius, self.height, self.wall, self.mass * 0.9, self.segments, self.rgba)
        x0, x1 = self.radius - self.wall, self.radius + self.handle_reach
        geoms += _d_handle(name, x0, x1, self.height * 0.5, self.handle_height / 2, self.handle_thickness,
                           self.mass * 0.1, self.rgba)
        sites = [_site(f"{name}/handle", self.handle_centre, "1 0 0 1"), _site(f"{name}/rim", [0, 0, self.height], "0 0 1 1")]
        return _body(name, geoms, sites)


@dataclass(frozen=True)
class Saucer:
    """A saucer: a flat disk with a low rim. Site ``centre`` on its top surface."""

    radius: float = 0.075
    thickness: float = 0.008
    rim: float = 0.006
    mass: float = 0.15
    segments: int = 16
    rgba: str = "0.85 0.88 0.95 1"

    def mjcf(self, name: str) -> str:
        geoms = _disk(self.radius, self.thickness, self.rim, self.mass, self.segments, self.rgba)
        return _body(name, geoms, [_site(f"{name}/centre", [0, 0, self.thickness], "0 1 0 1")])


@dataclass(frozen=True)
class Coaster(Saucer):
    """The teapot's coaster: a thin flat disk (no rim). Site ``centre`` on top."""

    radius: float = 0.08
    thickness: float = 0.006
    rim: float = 0.0
    mass: float = 0.1
    rgba: str = "0.35 0.25 0.2 1"


@dataclass(frozen=True)
class Teapot:
    """A teapot: solid round body, lid with knob, D-handle along +x, spout along -x.

    Sites: ``handle`` (middle of the handle's outer bar), ``spout`` (the spout's
    tip), ``lid`` (top of the knob). The body is solid: pouring is judged by the
    spout's pose over the cup, no fluid is simulated.
    """

    radius: float = 0.055
    height: float = 0.1
    handle_reach: float = 0.03
    handle_height: float = 0.05
    handle_thickness: float = 0.006
    spout_length: float = 0.07
    spout_angle: float = 0.7  # rad above horizontal
    spout_radius: float = 0.008
    spout_base: float = 0.3  # spout root height as a fraction of the body height
    lid_radius: float = 0.035
    mass: float = 0.3
    LID_THICKNESS: ClassVar[float] = 0.01
    KNOB_RADIUS: ClassVar[float] = 0.008
    KNOB_SINK: ClassVar[float] = 0.002  # how far the knob's sphere sits into the lid
    rgba: str = "0.75 0.85 0.8 1"

    @property
    def handle_centre(self) -> np.ndarray:
        return np.array([self.radius + self.handle_reach, 0.0, self.height * 0.55])

    @property
    def top(self) -> float:
        """Height (m) of the teapot's highest point above its base: the top of the lid's knob."""
        return self.height + self.LID_THICKNESS + 2 * self.KNOB_RADIUS - self.KNOB_SINK

    @property
    def spout_root(self) -> np.ndarray:
        return np.array([-(self.radius - 0.01), 0.0, self.height * self.spout_base])

    @property
    def spout_tip(self) -> np.ndarray:
        a, L = self.spout_angle, self.spout_length
        return np.array([-(self.radius + L * np.cos(a)), 0.0, self.height * self.spout_base + L * np.sin(a)])

    def mjcf(self, name: str) -> str:
        r, h, rgba = self.radius, self.height, self.rgba
        lid_top = h + self.LID_THICKNESS
        geoms = [
            f'<geom type="cylinder" size="{r:.4g} {h / 2:.4g}" pos="0 0 {h / 2:.4g}" mass="{self.mass * 0.8:.4g}" rgba="{rgba}"/>',
            f'<geom name="{name}/lid" type="cylinder" size="{self.lid_radius:.4g} {self.LID_THICKNESS / 2:.4g}" pos="0 0 {h + self.LID_THICKNESS / 2:.4g}" mass="{self.mass * 0.05:.4g}" rgba="{rgba}"/>',
            f'<geom type="sphere" size="{self.KNOB_RADIUS:.4g}" pos="0 0 {lid_top + self.KNOB_RADIUS - self.KNOB_SINK:.4g}" mass="{self.mass * 0.02:.4g}" rgba="{rgba}"/>',
            f'<geom name="{name}/spout" type="capsule" size="{self.spout_radius:.4g}" fromto="{_fmt(self.spout_root)} {_fmt(self.spout_tip)}"'
            f' mass="{self.mass * 0.05:.4g}" rgba="{rgba}"/>',
        ]
        geoms += _d_handle(name, r - 0.005, r + self.handle_reach, self.handle_centre[2], self.handle_height / 2,
                           self.handle_thickness, self.mass * 0.08, rgba)
        sites = [
            _site(f"{name}/handle", self.handle_centre, "1 0 0 1"),
            _site(f"{name}/spout", self.spout_tip, "1 0.5 0 1"),
            _site(f"{name}/lid", [0, 0, self.top], "0 0 1 1"),
        ]
        return _body(name, geoms, sites)


@dataclass(frozen=True)
class SugarBasin:
    """An open sugar basin (a cup without a handle). Site ``centre``: the centre of its opening."""

    radius: float = 0.045
    height: float = 0.075
    wall: float = 0.005
    mass: float = 0.4
    segments: int = 16
    rgba: str = "0.95 0.9 0.8 1"

    def mjcf(self, name: str) -> str:
        geoms = _vessel(self.radius, self.height, self.wall, self.mass, self.segments, self.rgba)
        return _body(name, geoms, [_site(f"{name}/centre", [0, 0, self.height], "0 1 0 1")])


@dataclass(frozen=True)
class Teaspoon:
    """A teaspoon with a bent neck: the bowl at the bottom, a vertical neck and a
    horizontal handle along +x. Standing in the basin, the bowl lies on the floor
    and the handle rests on the rim, like a spoon left in a sugar bowl.

    The body origin is under the bowl's centre. Sites: ``bowl`` (top centre of
    the bowl, z along the bowl's opening), ``handle`` (the grasp point).
    """

    bowl_length: float = 0.024
    bowl_width: float = 0.016
    bowl_thickness: float = 0.006
    neck: float = 0.074  # bowl bottom to the handle's axis
    handle_length: float = 0.11
    handle_radius: float = 0.004
    grasp_at: float = 0.09  # grasp point from the neck along the handle
    mass: float = 0.03
    rgba: str = "0.75 0.75 0.78 1"

    @property
    def handle_centre(self) -> np.ndarray:
        return np.array([self.bowl_length / 2 + self.grasp_at, 0.0, self.neck])

    def mjcf(self, name: str) -> str:
        L, W, T, rh = self.bowl_length, self.bowl_width, self.bowl_thickness, self.handle_radius
        x_neck = L / 2
        geoms = [
            f'<geom name="{name}/bowl" type="box" size="{L / 2:.4g} {W / 2:.4g} {T / 2:.4g}" pos="0 0 {T / 2:.4g}"'
            f' mass="{self.mass * 0.3:.4g}" rgba="{self.rgba}"/>',
            f'<geom type="capsule" size="{rh:.4g}" fromto="{x_neck:.4g} 0 {T:.4g} {x_neck:.4g} 0 {self.neck:.4g}"'
            f' mass="{self.mass * 0.2:.4g}" rgba="{self.rgba}"/>',
            f'<geom name="{name}/handle_bar" type="capsule" size="{rh:.4g}"'
            f' fromto="{x_neck:.4g} 0 {self.neck:.4g} {x_neck + self.handle_length:.4g} 0 {self.neck:.4g}"'
            f' mass="{self.mass * 0.5:.4g}" rgba="{self.rgba}"/>',
        ]
        sites = [_site(f"{name}/bowl", [0, 0, T], "0 0 1 1"), _site(f"{name}/handle", self.handle_centre, "1 0 0 1")]
        return _body(name, geoms, sites)


#: The tea set: body name -> object. Every world holds a subset of these.
TEA_SET = {
    "cup": Cup(),
    "saucer": Saucer(),
    "teapot": Teapot(),
    "coaster": Coaster(),
    "basin": SugarBasin(),
    "spoon": Teaspoon(),
}
#: Which site a held object is grasped at (tool z down, x towards the object's origin).
GRASP_SITES = {"cup": "cup/handle", "teapot": "teapot/handle", "spoon": "spoon/handle"}
