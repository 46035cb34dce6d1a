"""Tracking affordance frames in the loop, and what happens when tracking is lost.

:class:`ArucoTracker` renders the ``perception`` camera (RGB and depth, 640x480),
detects the objects' stickers and keeps the latest ``T_world_obj`` of each
object with the time it was seen. An affordance frame is the object's estimate
times the site's fixed offset in the object (read from the model).

A tracker reports how old each estimate is; what the robot does with a stale one
is the runtime's rule (:data:`acpl.runtime.HOLD_AFTER`, :data:`acpl.runtime.LOST_TIMEOUT`).
"""

from __future__ import annotations

import numpy as np

from acpl.errors import InputError
from acpl.geometry import invert_pose, rotation_angle
from acpl.perception.camera import Camera
from acpl.perception.markers import ArucoDetector
from acpl.sim.world import body_of_site, site_in_object  # noqa: F401  (re-exported)


class Tracker:
    """What every tracker keeps: the latest ``T_world_obj`` of each object and when it was seen."""

    name = "tracker"

    def reset(self) -> None:
        self.T_world_obj: dict[str, np.ndarray] = {}
        self.seen_at: dict[str, float] = {}

    def age(self, obj: str) -> float:
        """Seconds since ``obj`` was last seen (inf: never)."""
        return self.world.time - self.seen_at[obj] if obj in self.seen_at else float("inf")

    def object_of(self, site: str) -> str:
        return body_of_site(self.world.model, site)


class ArucoTracker(Tracker):
    """Object poses from ArUco stickers seen by one camera of a world built with markers."""

    name = "aruco"

    def __init__(self, world, camera: str = "perception", width: int = 640, height: int = 480):
        if not any("/marker" in world.model.geom(i).name for i in range(world.model.ngeom)):
            raise InputError("ArucoTracker needs a world built with markers=True (World(..., markers=True))")
        self.world = world
        self.camera = Camera(world.model, world.data, camera, width, height)
        self.detector = ArucoDetector(world.objects, self.camera.K)
        self.reset()

    def update(self) -> dict[str, np.ndarray]:
        """Render, detect, and store the poses seen now (world frame)."""
        T_world_cam = self.camera.T_world_cam()
        up = T_world_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        seen = self.detector.detect(self.camera.rgb(), self.camera.depth(), up)
        t = self.world.time
        for name, T_cam_obj in seen.items():
            self.T_world_obj[name] = T_world_cam @ T_cam_obj
            self.seen_at[name] = t
        return seen

    def affordance(self, site: str) -> np.ndarray | None:
        """``T_world_afford`` of a site from its object's latest estimate (None: never seen)."""
        obj = self.object_of(site)
        if obj not in self.T_world_obj:
            return None
        return self.T_world_obj[obj] @ site_in_object(self.world.model, site)

    def close(self) -> None:
        self.camera.close()


def object_sites(model, body: str) -> list[str]:
    bid = model.body(body).id
    return [model.site(i).name for i in range(model.nsite) if model.site_bodyid[i] == bid]


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(position error in mm, rotation error in degrees) between two poses."""
    d = invert_pose(T_true) @ T_est
    return float(1000 * np.linalg.norm(d[:3, 3])), float(np.rad2deg(rotation_angle(d[:3, :3])))
