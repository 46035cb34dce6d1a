"""ArUco stickers on the tea set: scene assets (visual only).

Each object carries flat stickers (no mass, no contact, so the physics is the
same with and without markers) with a 4x4 ArUco marker and a white quiet zone.
:func:`stickers` gives each one's id, the side of its black square and its centre
in the object frame; its face points along the object's +z and its texture's up
along the object's +y, so ``T_obj_marker`` is a pure translation.
:mod:`acpl.perception.markers` detects them.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np


DICTIONARY = cv2.aruco.DICT_4X4_50
BITS_PX = 20  # texture pixels per marker bit
MARGIN_BITS = 1  # white quiet zone around the black border, in bits


@dataclass(frozen=True)
class Sticker:
    marker_id: int
    side: float  # m, the black square
    centre: tuple[float, float, float]  # in the object frame, m


def stickers(objects: dict) -> dict[str, list[Sticker]]:
    """The stickers of each object, placed from the object's own size parameters.
    The cup has two (its handle top and a tab opposite), so that one faces a
    camera whichever way the handle turns."""
    out: dict[str, list[Sticker]] = {}
    for name, o in objects.items():
        kind = type(o).__name__
        if kind == "Cup":  # on top of the handle, like a thumb rest, and a tab on the rim opposite
            z = o.height * 0.5 + o.handle_height / 2 + o.handle_thickness + 0.001
            out[name] = [Sticker(1, 0.02, (o.radius + 0.5 * o.handle_reach, 0.0, z)),
                         Sticker(7, 0.02, (-(o.radius + 0.012), 0.0, o.height))]
        elif kind == "Coaster":
            out[name] = [Sticker(4, 0.026, (0.05, 0.0, o.thickness + 0.0005))]
        elif kind == "Saucer":  # beside where the cup stands
            out[name] = [Sticker(2, 0.02, (0.053, 0.0, o.thickness + 0.0005))]
        elif kind == "Teapot":  # on the lid's knob
            out[name] = [Sticker(3, 0.03, (0.0, 0.0, o.height + 0.01 + 0.0145))]
        elif kind == "SugarBasin":  # a tab on the rim
            out[name] = [Sticker(5, 0.02, (o.radius + 0.012, 0.0, o.height))]
        elif kind == "Teaspoon":  # near the handle's end
            x = o.bowl_length / 2 + o.handle_length - 0.012
            out[name] = [Sticker(6, 0.016, (x, 0.0, o.neck + o.handle_radius + 0.0005))]
    return out


def marker_texture(marker_id: int) -> np.ndarray:
    """RGB image (H, W, 3) of a marker with its quiet zone."""
    d = cv2.aruco.getPredefinedDictionary(DICTIONARY)
    img = cv2.aruco.generateImageMarker(d, marker_id, 6 * BITS_PX, borderBits=1)
    m = MARGIN_BITS * BITS_PX
    img = cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
    return np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))


def plate_side(s: Sticker) -> float:
    """Side of the sticker (m) with its quiet zone."""
    return s.side * (6 + 2 * MARGIN_BITS) / 6


def add_markers(spec: mujoco.MjSpec, objects: dict) -> None:
    """Put each object's sticker on its body in a compiled-to-be world spec."""
    for name, s in ((n, s) for n, ss in stickers(objects).items() for s in ss):
        tex = marker_texture(s.marker_id)
        t = spec.add_texture(name=f"aruco{s.marker_id}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                             width=tex.shape[1], height=tex.shape[0], nchannel=3)
        t.data = tex.tobytes()
        mat = spec.add_material(name=f"aruco{s.marker_id}")
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"aruco{s.marker_id}"
        half = plate_side(s) / 2
        spec.body(name).add_geom(name=f"{name}/marker{s.marker_id}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, 0.0004],
                                 pos=list(s.centre), contype=0, conaffinity=0, density=0.0,
                                 material=f"aruco{s.marker_id}", group=1)
