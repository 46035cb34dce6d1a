"""Pinhole cameras of the MuJoCo world, in OpenCV's convention.

``T_world_cam`` here is the OpenCV camera frame (x right, y down, z along the
optical axis); MuJoCo's camera frame looks along its -z with y up, so the two
differ by diag(1, -1, -1).
"""

from __future__ import annotations

import mujoco
import numpy as np

from acpl.geometry import make_pose

R_MJCAM_CV = np.diag([1.0, -1.0, -1.0])


def intrinsics(model: mujoco.MjModel, camera: str, width: int, height: int) -> np.ndarray:
    """3x3 camera matrix K (pixels) of a MuJoCo camera rendered at ``width`` x ``height``, in
    OpenCV's convention: pixel (u, v) has its centre at (u, v), so the optical axis passes
    through ((width - 1) / 2, (height - 1) / 2) (half a pixel off is 1 mm at 0.55 m, 320x240)."""
    fovy = np.deg2rad(model.cam_fovy[model.camera(camera).id])
    f = 0.5 * height / np.tan(0.5 * fovy)
    return np.array([[f, 0.0, 0.5 * (width - 1)], [0.0, f, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> np.ndarray:
    """``T_world_cam`` (OpenCV convention) of a MuJoCo camera now."""
    cid = model.camera(camera).id
    return make_pose(data.cam_xmat[cid].reshape(3, 3) @ R_MJCAM_CV, data.cam_xpos[cid])


class Camera:
    """Renders RGB, depth and segmentation images of one named camera (shadows off: perception loops need speed)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, name: str = "perception",
                 width: int = 640, height: int = 480, depth_noise: float = 0.0, seed: int = 0):
        """``depth_noise``: standard deviation (m) of Gaussian depth noise at 1 m, growing with the
        square of the distance as a stereo depth camera's does (0: the exact depth)."""
        self.model, self.data, self.name = model, data, name
        self.depth_noise = depth_noise
        self._rng = np.random.default_rng(seed)
        self.width, self.height = width, height
        self.K = intrinsics(model, name, width, height)
        self._renderer = mujoco.Renderer(model, height, width)
        # A real camera sees no sites: hide the affordance markers drawn for people.
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0

    def rgb(self) -> np.ndarray:
        self._renderer.update_scene(self.data, camera=self.name, scene_option=self._option)
        return self._renderer.render()

    def depth(self) -> np.ndarray:
        """Metric depth along the optical axis (m), as an RGB-D camera gives it."""
        self._renderer.enable_depth_rendering()
        try:
            self._renderer.update_scene(self.data, camera=self.name, scene_option=self._option)
            depth = self._renderer.render().copy()
        finally:
            self._renderer.disable_depth_rendering()
        if self.depth_noise > 0:
            depth += (self.depth_noise * depth**2 * self._rng.standard_normal(depth.shape)).astype(depth.dtype)
        return depth

    def segmentation(self) -> np.ndarray:
        """Geom id seen at each pixel (-1: background), the simulator's own labels."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._renderer.update_scene(self.data, camera=self.name, scene_option=self._option)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        ids = seg[..., 0].copy()
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1  # an int: comparing to the enum is 100x slower
        return ids

    def T_world_cam(self) -> np.ndarray:
        return camera_pose(self.model, self.data, self.name)

    def close(self) -> None:
        self._renderer.close()
