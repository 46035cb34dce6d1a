"""Detection of the tea set's ArUco stickers (:mod:`acpl.sim.markers`) and their pose by PnP.

A detected marker gives ``T_cam_marker`` by PnP (IPPE for squares); the object
pose follows by the sticker's fixed offset, and every affordance frame of the
object by the site offsets of the model.
"""

from __future__ import annotations

import cv2
import numpy as np

from acpl.geometry import invert_pose, make_pose
from acpl.sim.markers import DICTIONARY, stickers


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
        """``T_cam_obj`` (OpenCV camera frame) of every object whose marker is seen
        (:meth:`detect_sized` without the markers' sizes)."""
        return {name: T for name, (T, _) in self.detect_sized(rgb, depth, up).items()}

    def detect_sized(self, rgb: np.ndarray, depth: np.ndarray | None = None,
                     up: np.ndarray | None = None) -> dict[str, tuple[np.ndarray, float]]:
        """``(T_cam_obj, area)`` of every object whose marker is seen: its pose in the OpenCV
        camera frame and the area of the marker it was posed from (pixels), the larger the nearer
        and the more squarely seen.

        ``up``: world +z in the camera frame, to pick the upright one of PnP's two
        solutions for a square (without it, the one with the smaller error).

        With a ``depth`` image the marker's distance comes from the depth at its
        centre instead of from its apparent size: PnP on a 20-pixel marker puts it
        centimetres off along the ray, the depth camera to a few millimetres."""
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        out: dict[str, tuple[np.ndarray, float]] = {}
        if ids is None or len(ids) == 0:  # OpenCV 5 returns an empty array, older ones None
            return out
        for c, i in zip(corners, ids.ravel()):
            if int(i) not in self.by_id:
                continue
            name, s = self.by_id[int(i)]
            px = float(cv2.contourArea(c.reshape(4, 2).astype(np.float32)))
            if px <= out.get(name, (None, 0.0))[1]:  # an object seen twice: keep its larger marker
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
            out[name] = (T_cam_marker @ invert_pose(make_pose(np.eye(3), s.centre)), px)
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
