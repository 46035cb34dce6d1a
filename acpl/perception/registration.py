"""Object pose from a depth image: register the object's mesh to the points it shows.

The camera's masked depth is back-projected to points in the world frame; the
mesh, sampled as points in the object frame, is aligned to them with
point-to-plane ICP (small_gicp); callers thin the points once (:func:`thin`).
ICP needs a start: :func:`detect_pose` tries
yaw hypotheses about the world's z (objects at rest stand upright or nearly),
each from the points' centroid, and keeps the best fit; :func:`track_pose`
starts from the previous pose. A fit reports how many points it used and the
fraction of them within ``INLIER_DIST`` of the mesh, so that a poor fit can be
refused instead of moving the robot. Lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import small_gicp
import trimesh
from scipy.spatial import cKDTree

from acpl.errors import InputError
from acpl.geometry import invert_pose, make_pose, rot_z, rotation_angle, transform_points
from acpl.perception.meshes import surface_points

VOXEL = 0.003  # m, observed points are thinned to one per voxel
INLIER_DIST = 0.004  # m, a point this near the mesh counts as explained
MIN_FIT_POINTS = 20
FACING_REUSE_M, FACING_REUSE_RAD = 0.02, np.deg2rad(10.0)  # the camera-facing surface changes slowly


@dataclass
class Fit:
    T_world_obj: np.ndarray
    inliers: float  # fraction of the points within INLIER_DIST of the registered mesh
    rmse: float  # m, over the inliers
    points: int  # points used


class MeshModel:
    """A mesh prepared for registration: surface points, their normals and a k-d tree (object frame)."""

    def __init__(self, mesh: trimesh.Trimesh, spacing: float = 0.002):
        self.points, self.normals = surface_points(mesh, spacing)
        self.spacing = spacing
        self.cloud, self.tree = small_gicp.preprocess_points(self.points, downsampling_resolution=spacing,
                                                             num_neighbors=10)
        self.kdtree = cKDTree(self.points)
        self._facing = None  # (T_world_obj, cameras, prepared cloud): reused while the view barely changes
        self.centroid = self.points.mean(axis=0)
        self.radius = float(np.linalg.norm(self.points - self.centroid, axis=1).max())

    def facing(self, T_world_obj: np.ndarray, p_world_cams: list[np.ndarray]):
        """The part of the surface that faces one of the cameras (no back faces), prepared for ICP.
        Thin walls seen from both sides are otherwise matched one wall thickness off."""
        if self._facing is not None:
            T0, cams0, prepared = self._facing
            d = invert_pose(T0) @ T_world_obj
            same_cams = len(cams0) == len(p_world_cams) and all(np.allclose(a, b) for a, b in zip(cams0, p_world_cams))
            if same_cams and np.linalg.norm(d[:3, 3]) < FACING_REUSE_M and rotation_angle(d[:3, :3]) < FACING_REUSE_RAD:
                return prepared
        T_obj_world = invert_pose(T_world_obj)
        keep = np.zeros(len(self.points), bool)
        for p in p_world_cams:
            p_obj_cam = transform_points(T_obj_world, p)
            keep |= np.einsum("ij,ij->i", p_obj_cam - self.points, self.normals) > 0
        prepared = small_gicp.preprocess_points(self.points[keep], downsampling_resolution=self.spacing, num_neighbors=10)
        self._facing = (T_world_obj.copy(), [np.array(p) for p in p_world_cams], prepared)
        return prepared

    def distance(self, p_obj: np.ndarray) -> np.ndarray:
        """Distance (m) from points in the object frame to the surface samples."""
        return self.kdtree.query(p_obj, k=1)[0]


def back_project(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray | None = None,
                 roi: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """World points (N, 3) of the pixels in ``mask`` with a valid depth (m, along the optical
    axis), in row-major pixel order; ``roi`` = (u0, v0, u1, v1) limits the pixels looked at."""
    u0, v0, u1, v1 = roi or (0, 0, depth.shape[1], depth.shape[0])
    d = depth[v0:v1, u0:u1]
    valid = np.isfinite(d) & (d > 0)
    if mask is not None:
        valid &= mask[v0:v1, u0:u1]
    v, u = np.nonzero(valid)
    z = d[v, u]
    p_cam = np.stack([(u + u0 - K[0, 2]) * z / K[0, 0], (v + v0 - K[1, 2]) * z / K[1, 1], z], axis=1)
    return p_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


def sphere_roi(centre_world: np.ndarray, radius: float, K: np.ndarray, T_world_cam: np.ndarray,
               shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Pixel box (u0, v0, u1, v1) that holds a sphere's image; None if it is behind the camera or outside."""
    T_cam_world = invert_pose(T_world_cam)
    c = transform_points(T_cam_world, centre_world)
    if c[2] <= radius:
        return None
    u, v = K[0, 0] * c[0] / c[2] + K[0, 2], K[1, 1] * c[1] / c[2] + K[1, 2]
    r = K[0, 0] * radius / (c[2] - radius)
    h, w = shape
    box = (max(int(u - r), 0), max(int(v - r), 0), min(int(u + r) + 1, w), min(int(v + r) + 1, h))
    return box if box[0] < box[2] and box[1] < box[3] else None


def thin(points: np.ndarray, voxel: float = VOXEL) -> np.ndarray:
    """One point per voxel (ICP cost grows with the points, not the accuracy)."""
    if len(points) == 0:
        return points
    return np.asarray(small_gicp.voxelgrid_sampling(points, voxel).points())[:, :3]


def score(model: MeshModel, points_world: np.ndarray, T_world_obj: np.ndarray) -> Fit:
    """How well the mesh at ``T_world_obj`` explains the points."""
    T_obj_world = invert_pose(T_world_obj)
    d = model.distance(points_world @ T_obj_world[:3, :3].T + T_obj_world[:3, 3])
    inl = d < INLIER_DIST
    rmse = float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else float("inf")
    return Fit(T_world_obj, float(inl.mean()) if len(d) else 0.0, rmse, len(d))


def _align(cloud, tree, source, T_obj_world: np.ndarray, max_dist: float, iterations: int) -> np.ndarray:
    res = small_gicp.align(cloud, source, tree, init_T_target_source=T_obj_world, registration_type="PLANE_ICP",
                           max_correspondence_distance=max_dist, max_iterations=iterations)
    return np.asarray(res.T_target_source)


def refine(model: MeshModel, points_world: np.ndarray, T_world_obj: np.ndarray,
           max_dists: tuple[float, ...] = (0.01, 0.005), iterations: int = 30,
           cameras: list[np.ndarray] | None = None) -> Fit:
    """ICP from ``T_world_obj``, coarse to fine correspondence distances. With ``cameras``
    (their positions, world frame) a last pass matches only the surface facing them."""
    source = small_gicp.PointCloud(points_world)
    T_obj_world = invert_pose(T_world_obj)
    for d in max_dists:
        T_obj_world = _align(model.cloud, model.tree, source, T_obj_world, d, iterations)
    if cameras is not None:
        T_obj_world = _align(*model.facing(invert_pose(T_obj_world), cameras), source, T_obj_world,
                             max_dists[-1], iterations)
    return score(model, points_world, invert_pose(T_obj_world))


def detect_pose(model: MeshModel, points_world: np.ndarray, yaws: int = 12,
                cameras: list[np.ndarray] | None = None) -> Fit:
    """Pose of an object at rest from its points alone: ``yaws`` upright starts, each from the
    points' centroid and from the same place standing on the table (z = 0); the fit that
    explains most points (then the lowest rmse) is kept and refined on the surface facing
    ``cameras`` (positions, world frame). ``points_world``: thinned (:func:`thin`)."""
    if len(points_world) < MIN_FIT_POINTS:
        raise InputError(f"too few points to register a mesh ({len(points_world)})")
    centre = points_world.mean(axis=0)
    best = None
    for yaw in np.arange(yaws) * 2 * np.pi / yaws:
        R = rot_z(yaw)
        p = centre - R @ model.centroid
        for p0 in (p, np.array([p[0], p[1], max(points_world[:, 2].min(), 0.0)])):
            fit = refine(model, points_world, make_pose(R, p0), max_dists=(0.03, 0.01, 0.005))
            if best is None or (round(fit.inliers, 2), -fit.rmse) > (round(best.inliers, 2), -best.rmse):
                best = fit
    return refine(model, points_world, best.T_world_obj, max_dists=(0.005,), cameras=cameras) if cameras else best


def track_pose(model: MeshModel, points_world: np.ndarray, T_world_obj_prev: np.ndarray,
               cameras: list[np.ndarray] | None = None) -> Fit:
    """Pose now from the previous one (objects move a few mm between frames).
    ``points_world``: thinned (:func:`thin`)."""
    if len(points_world) < MIN_FIT_POINTS:  # too few to fit (small_gicp warns below its own minimum)
        return Fit(T_world_obj_prev, 0.0, float("inf"), len(points_world))
    return refine(model, points_world, T_world_obj_prev, cameras=cameras)
