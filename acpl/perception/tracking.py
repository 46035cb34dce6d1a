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
from acpl.sim.scene import PERCEPTION_CAMERAS
from acpl.sim.world import body_of_site, site_in_object  # noqa: F401  (re-exported)

#: Two of the scene's perception cameras: in front of the robot, and at the table's left.
TWO_CAMERAS = PERCEPTION_CAMERAS[:2]
#: The image size (width, height) :class:`ArucoTracker` renders each camera at. The side camera's wider view
#: (60 deg, 0.6-0.7 m from the OOD region, looking 36 deg down) draws a 2 cm sticker about 7 pixels tall at
#: 640x480, too few to decode: it saw the cup in 0-6% of the steps of three of four scripted OOD pushes there,
#: and in 76-100% at 1280x960 (docs/chains, session 25). Any other camera: 640x480.
ARUCO_IMAGE_SIZE = {"perception": (640, 480), "perception_side": (1280, 960), "perception_right": (1280, 960)}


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
    """Object poses from ArUco stickers seen by one or more cameras of a world built with markers.

    Each update renders every camera in ``cameras`` and keeps, for each object seen, the pose
    posed from its largest marker in any of them (the nearest and most squarely seen). An object
    the arm hides from one camera is often still seen by another: with the scene's three
    (:data:`acpl.sim.scene.PERCEPTION_CAMERAS`) the cup's push at OOD lost no episode to tracking,
    against 9 of 20 with the front camera alone (docs/chains, session 25)."""

    name = "aruco"

    def __init__(self, world, cameras: tuple[str, ...] = ("perception",),
                 sizes: dict[str, tuple[int, int]] | None = None):
        if not any("/marker" in world.model.geom(i).name for i in range(world.model.ngeom)):
            raise InputError("ArucoTracker needs a world built with markers=True (World(..., markers=True))")
        if isinstance(cameras, str) or not cameras:
            raise InputError(f"ArucoTracker needs a tuple of one or more camera names, got {cameras!r}")
        known = [world.model.camera(i).name for i in range(world.model.ncam)]
        unknown = [c for c in cameras if c not in known]
        if unknown:
            raise InputError(f"no camera named {', '.join(map(repr, unknown))} in the world; it has {', '.join(known)}")
        sizes = {**ARUCO_IMAGE_SIZE, **(sizes or {})}
        self.world = world
        self.cameras = [Camera(world.model, world.data, c, *sizes.get(c, (640, 480))) for c in cameras]
        self.detectors = [ArucoDetector(world.objects, cam.K) for cam in self.cameras]
        self.reset()

    @property
    def camera(self) -> Camera:
        """The first (main) camera."""
        return self.cameras[0]

    @property
    def detector(self) -> ArucoDetector:
        """The first camera's detector."""
        return self.detectors[0]

    def update(self) -> dict[str, np.ndarray]:
        """Render, detect, and store the poses seen now (world frame); returns them."""
        best: dict[str, tuple[np.ndarray, float]] = {}
        for cam, detector in zip(self.cameras, self.detectors):
            T_world_cam = cam.T_world_cam()
            up = T_world_cam[:3, :3].T @ np.array([0.0, 0.0, 1.0])
            for name, (T_cam_obj, area) in detector.detect_sized(cam.rgb(), cam.depth(), up).items():
                if area > best.get(name, (None, 0.0))[1]:
                    best[name] = (T_world_cam @ T_cam_obj, area)
        t = self.world.time
        for name, (T_world_obj, _) in best.items():
            self.T_world_obj[name] = T_world_obj
            self.seen_at[name] = t
        return {name: T for name, (T, _) in best.items()}

    def affordance(self, site: str) -> np.ndarray | None:
        """``T_world_afford`` of a site from its object's latest estimate (None: never seen)."""
        obj = self.object_of(site)
        if obj not in self.T_world_obj:
            return None
        return self.T_world_obj[obj] @ site_in_object(self.world.model, site)

    def close(self) -> None:
        for cam in self.cameras:
            cam.close()


def object_sites(model, body: str) -> list[str]:
    bid = model.body(body).id
    return [model.site(i).name for i in range(model.nsite) if model.site_bodyid[i] == bid]


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(position error in mm, rotation error in degrees) between two poses."""
    d = invert_pose(T_true) @ T_est
    return float(1000 * np.linalg.norm(d[:3, 3])), float(np.rad2deg(rotation_angle(d[:3, :3])))
