"""ArUco stickers on the tea set, and their detection and pose by PnP.

Each object carries flat stickers (visual only: it has no mass and no
contact, so the physics is the same with and without markers) with a 4x4 ArUco
marker and a white quiet zone. :func:`stickers` gives each one's id, the side of
its black square and its centre in the object frame; its face points along the object's
+z and its texture's up along the object's +y, so ``T_obj_marker`` is a pure
translation. A detected marker gives ``T_cam_marker`` by PnP (IPPE for squares);
the object pose follows by the fixed offset, and every affordance frame of the
object by the site offsets of the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from acpl.geometry import invert_pose, make_pose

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


class ArucoDetector:
    """Detects the tea set's markers in an RGB image and poses each by PnP."""

    def __init__(self, objects: dict, K: np.ndarray):
        self.by_id = {s.marker_id: (name, s) for name, ss in stickers(objects).items() for s in ss}
        self.K = K
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARY), params)

    def detect(self, rgb: np.ndarray, depth: np.ndarray | None = None,
               up: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """``T_cam_obj`` (OpenCV camera frame) of every object whose marker is seen.

        ``up``: world +z in the camera frame, to pick the upright one of PnP's two
        solutions for a square (without it, the one with the smaller error).

        With a ``depth`` image the marker's distance comes from the depth at its
        centre instead of from its apparent size: PnP on a 20-pixel marker puts it
        centimetres off along the ray, the depth camera to a few millimetres."""
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        out, size = {}, {}
        if ids is None or len(ids) == 0:  # OpenCV 5 returns an empty array, older ones None
            return out
        for c, i in zip(corners, ids.ravel()):
            if int(i) not in self.by_id:
                continue
            name, s = self.by_id[int(i)]
            px = float(cv2.contourArea(c.reshape(4, 2).astype(np.float32)))
            if px <= size.get(name, 0.0):  # an object seen twice: keep its larger marker
                continue
            h = s.side / 2
            square = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(square, c.reshape(4, 2).astype(np.float64), self.K, None,
                                                     flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if n == 0:
                continue
            # A small square seen obliquely has two poses that fit almost equally well
            # (mirrored about the viewing ray); stickers face up, so take the one more upright.
            Rs = [cv2.Rodrigues(r)[0] for r in rvecs]
            k = 0 if up is None else int(np.argmax([R[:, 2] @ up for R in Rs]))
            T_cam_marker = make_pose(Rs[k], tvecs[k].ravel())
            if depth is not None:
                p = self._centre_from_depth(c.reshape(4, 2), depth)
                if p is not None:
                    T_cam_marker[:3, 3] = p
            out[name] = T_cam_marker @ invert_pose(make_pose(np.eye(3), s.centre))
            size[name] = px
        return out

    def _centre_from_depth(self, corners: np.ndarray, depth: np.ndarray) -> np.ndarray | None:
        """The marker centre (camera frame, m) back-projected at the median depth near it."""
        u, v = corners.mean(0)
        r = max(1, int(0.15 * np.linalg.norm(corners[0] - corners[2])))
        iu, iv = int(round(u)), int(round(v))
        patch = depth[max(0, iv - r): iv + r + 1, max(0, iu - r): iu + r + 1]
        if patch.size == 0 or not np.isfinite(patch).any():
            return None
        z = float(np.median(patch))
        return z * np.linalg.solve(self.K, np.array([u, v, 1.0]))
