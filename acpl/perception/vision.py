"""Affordance frames from vision: detect once, then track by mesh registration.

The paper's pipeline (Sec. 4.1) with maintained parts:

1. **Detect** (first sight of an object): a segmenter turns a text prompt and
   an RGB image into the object's mask (:class:`~acpl.perception.models.GroundedSam`:
   Grounding DINO's box, then SAM's mask; or :class:`SimulatorMasks`, the
   simulator's own labels, for tests and ablations). The masked depth of every
   camera is back-projected and the object's mesh registered to it
   (:func:`~acpl.perception.registration.detect_pose`), giving ``T_world_obj``.
2. **Affordance point**: features (:mod:`acpl.perception.features`) of the
   object's pixels are matched against stored reference points of each
   affordance; each match votes for the affordance's centre through the offset
   it had in the reference view, and the median vote (object frame) is kept.
   The affordance frame is the object's pose moved to that point, as in the paper.
3. **Track** (every step): the mesh is registered again from its last pose to
   the depth points near it (:func:`~acpl.perception.registration.track_pose`).
   The robot's own pixels are removed from its known geometry (rendered here),
   as a real system's self-filter does.

A fit with too few points or too few inliers is refused: the object's pose is
then stale, detection is tried again every ``REDETECT_EVERY`` s once it has been
stale for ``REDETECT_AFTER`` s, and the runtime's tracking-loss rule applies (hold after
``HOLD_AFTER`` s, ``tracking_error`` after ``LOST_TIMEOUT`` s; see
:mod:`acpl.runtime`). Rotationally symmetric objects (saucer,
coaster, basin) have no observable yaw; only their position and tilt mean anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from acpl.errors import InputError
from acpl.geometry import invert_pose, make_pose, transform_points
from acpl.perception.camera import Camera
from acpl.perception.features import Features
from acpl.perception.meshes import object_mesh
from acpl.perception.registration import MeshModel, back_project, detect_pose, sphere_roi, thin, track_pose
from acpl.perception.tracking import TWO_CAMERAS, Tracker, object_sites, site_in_object

CAMERAS = TWO_CAMERAS
#: What the segmenter is asked for, by object class.
PROMPTS = {"Cup": "a tea cup", "Saucer": "a saucer", "Coaster": "a coaster", "Teapot": "a teapot",
           "SugarBasin": "a sugar bowl", "Teaspoon": "a teaspoon"}
TABLE_CLEARANCE = 0.003  # m, points lower than this are the table
MIN_POINTS = 30  # thinned points a fit needs
GATE_MARGIN = 0.01  # m beyond the object's radius: where its points may be now
MIN_INLIERS = 0.6  # fraction of them it must explain
REFERENCE_RADIUS = 0.02  # m, reference points lie this near the affordance site (or its nearest surface)
VOTE_RADIUS = 0.015  # m, votes this near the median are kept
MIN_VOTES = 3
REDETECT_AFTER = 0.25  # s unregistered before detection is tried again
REDETECT_EVERY = 0.5  # s between detection attempts (each costs about a second of CPU)


@dataclass
class View:
    """One camera's images now. ``robot``: pixels showing the robot."""

    camera: str
    rgb: np.ndarray | None
    depth: np.ndarray
    labels: np.ndarray  # geom id per pixel (-1: none)
    robot: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray


def object_prompts(objects: dict) -> dict[str, str]:
    """The text prompt of each body, from its object class."""
    return {b: PROMPTS.get(type(o).__name__, b) for b, o in objects.items()}


def body_mask(model: mujoco.MjModel, labels: np.ndarray, body: str) -> np.ndarray:
    """Pixels whose geom (from a segmentation image) belongs to ``body``."""
    return (labels >= 0) & (model.geom_bodyid[np.maximum(labels, 0)] == model.body(body).id)


class SimulatorMasks:
    """The simulator's labels as the segmenter: the exact mask of the prompted object."""

    name = "simulator"

    def __init__(self, model: mujoco.MjModel, prompts: dict[str, str]):
        self.model = model
        self.body_of_prompt = {p: b for b, p in prompts.items()}

    def segment(self, view: View, prompt: str) -> np.ndarray | None:
        mask = body_mask(self.model, view.labels, self.body_of_prompt[prompt])
        return mask if mask.any() else None


@dataclass
class Reference:
    """Reference points of one affordance: descriptors and the offset from each point to the site."""

    descriptors: np.ndarray  # (N, D)
    p_point_site: np.ndarray  # (N, 3), object frame, m
    R_obj_site: np.ndarray  # (3, 3)


def build_references(objects: dict, features: Features, camera: str = "perception") -> dict[str, Reference]:
    """Reference points for every affordance site of ``objects``, from one rendered view each:
    the object alone at (0.5, 0) on the table, turned so that the site faces the camera."""
    from acpl.sim.tasks import R_TOOL_DOWN, TOOL_HOME
    from acpl.sim.world import StartState, World

    world = World(objects)
    m = world.model
    cam = Camera(m, world.data, camera)
    refs: dict[str, Reference] = {}
    try:
        for body in world.bodies:
            for site in object_sites(m, body):
                p_obj_site = site_in_object(m, site)[:3, 3]
                yaw = -np.arctan2(p_obj_site[1], p_obj_site[0]) if np.linalg.norm(p_obj_site[:2]) > 0.01 else 0.0
                world.reset(StartState(make_pose(R_TOOL_DOWN, TOOL_HOME), 1.0, {body: (0.5, 0.0, yaw)}))
                mujoco.mj_forward(m, world.data)
                rgb, depth, labels = cam.rgb(), cam.depth(), cam.segmentation()
                mask = body_mask(m, labels, body)
                v, u = np.nonzero(mask)
                p_world = back_project(depth, cam.K, cam.T_world_cam(), mask)
                T_obj_world = invert_pose(world.object_pose(body))
                p_obj = p_world @ T_obj_world[:3, :3].T + T_obj_world[:3, 3]
                dist = np.linalg.norm(p_obj - p_obj_site, axis=1)
                if len(dist) < MIN_VOTES:
                    continue
                # a site off the surface (a rim's centre) takes the surface nearest to it
                near = np.flatnonzero(dist < max(REFERENCE_RADIUS, dist.min() + 0.01))
                near = near[np.linspace(0, len(near) - 1, min(64, len(near))).astype(int)]
                desc = features.describe(rgb, np.stack([u[near], v[near]], axis=1))
                refs[site] = Reference(desc, p_obj_site - p_obj[near], site_in_object(m, site)[:3, :3])
    finally:
        cam.close()
    return refs


def vote_affordance(ref: Reference, features: Features, views: list[View], masks: list[np.ndarray],
                    T_world_obj: np.ndarray, stride: int = 3) -> np.ndarray | None:
    """The affordance centre in the object frame from feature matches, or None (too few agree)."""
    T_obj_world = invert_pose(T_world_obj)
    descs, points = [], []
    for view, mask in zip(views, masks):
        if mask is None or view.rgb is None:
            continue
        m = mask & np.isfinite(view.depth) & (view.depth > 0)
        v, u = np.nonzero(m[::stride, ::stride])
        v, u = v * stride, u * stride
        if len(u) == 0:
            continue
        sel = np.zeros_like(m)
        sel[v, u] = True
        descs.append(features.describe(view.rgb, np.stack([u, v], axis=1)))
        p_world = back_project(view.depth, view.K, view.T_world_cam, sel)
        # back_project walks pixels in row-major order, as np.nonzero does
        points.append(p_world @ T_obj_world[:3, :3].T + T_obj_world[:3, 3])
    if not descs:
        return None
    D, P = np.concatenate(descs), np.concatenate(points)
    sim = ref.descriptors @ D.T  # (N_ref, N_query) cosine similarities
    best_q = sim.argmax(axis=1)
    mutual = sim.argmax(axis=0)[best_q] == np.arange(len(best_q))
    votes = P[best_q[mutual]] + ref.p_point_site[mutual]
    if len(votes) < MIN_VOTES:
        return None
    med = np.median(votes, axis=0)
    keep = np.linalg.norm(votes - med, axis=1) < VOTE_RADIUS
    return votes[keep].mean(axis=0) if keep.sum() >= MIN_VOTES else None


class VisionTracker(Tracker):
    """Object poses and affordance frames from RGB-D cameras, meshes and features.

    ``segmenter``: has ``segment(view, prompt) -> mask | None`` (GroundedSam or
    SimulatorMasks). ``features``: a :class:`~acpl.perception.features.Features`
    (unused with ``affordance="mesh"``).
    ``meshes``: body -> trimesh mesh in the object frame (e.g. from
    :func:`~acpl.perception.meshes.load_mesh`; default: exported from the
    world's objects). ``affordance``: ``"features"`` finds each
    affordance point by matching ``references`` (site -> :class:`Reference`;
    default: built from rendered views with ``features``), the paper's way;
    ``"mesh"`` takes it from the site offsets marked on the mesh (here: the
    model's sites), which skips the feature stage. ``depth_noise``: see
    :class:`~acpl.perception.camera.Camera` (m at 1 m).
    """

    name = "vision"

    def __init__(self, world, segmenter, features: Features, cameras=CAMERAS, width: int = 320, height: int = 240,
                 detect_size: tuple[int, int] = (640, 480),
                 meshes: dict | None = None, references: dict[str, Reference] | None = None,
                 affordance: str = "features", depth_noise: float = 0.0):
        if affordance not in ("features", "mesh"):
            raise InputError(f"unknown affordance source {affordance!r}; choose features or mesh")
        self.world, self.segmenter, self.features = world, segmenter, features
        self.affordance_source = affordance
        m = world.model
        # detection looks once, closely; tracking looks every step, at a lower resolution
        self.cameras = [Camera(m, world.data, c, width, height, depth_noise, seed=i) for i, c in enumerate(cameras)]
        self.detect_cameras = [Camera(m, world.data, c, *detect_size, depth_noise, seed=10 + i)
                               for i, c in enumerate(cameras)]
        meshes = meshes or {}  # a body without a given mesh uses the one exported from the simulator
        self.models = {b: MeshModel(meshes[b] if b in meshes else object_mesh(m, b)) for b in world.bodies}
        self.prompts = object_prompts(world.objects)
        if affordance == "features" and references is None:
            references = build_references(world.objects, features)
        self.references = references or {}
        object_bodies = {m.body(b).id for b in world.bodies}
        self._robot_geom = np.array([m.geom_bodyid[g] != 0 and m.geom_bodyid[g] not in object_bodies
                                     for g in range(m.ngeom)])
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.T_obj_afford: dict[str, np.ndarray] = {}
        self.fits: dict[str, object] = {}
        self.tried_at: dict[str, float] = {}  # sim time of the last detection attempt

    def views(self, detect: bool) -> list[View]:
        """What every camera shows now (RGB only when detecting, at the detection resolution)."""
        out = []
        for cam in self.detect_cameras if detect else self.cameras:
            labels = cam.segmentation()
            robot = (labels >= 0) & self._robot_geom[np.maximum(labels, 0)]
            out.append(View(cam.name, cam.rgb() if detect else None, cam.depth(), labels, robot, cam.K, cam.T_world_cam()))
        return out

    def update(self) -> dict[str, np.ndarray]:
        """Detect objects not yet found, track the others; returns the poses updated now."""
        done = {}
        if any(b in self.T_world_obj for b in self.world.bodies):
            views = self.views(detect=False)
            for b in self.world.bodies:
                if b in self.T_world_obj:
                    T = self._track(b, views)
                    if T is not None:
                        done[b] = T
        # never found, or lost for a while (it may have moved beyond ICP's reach): look again
        t = self.world.time
        again = [b for b in self.world.bodies if b not in done and t - self.tried_at.get(b, -np.inf) >= REDETECT_EVERY
                 and (b not in self.T_world_obj or self.age(b) >= REDETECT_AFTER)]
        if again:
            views = self.views(detect=True)
            for b in again:
                self.tried_at[b] = t
                T = self._detect(b, views)
                if T is not None:
                    done[b] = T
        return done

    def _points_near(self, body: str, views: list[View], T_world_obj: np.ndarray) -> np.ndarray:
        """Depth points of all views (not robot, above the table) within the object's reach, thinned,
        less those another tracked object explains better."""
        model = self.models[body]
        c = transform_points(T_world_obj, model.centroid)
        reach = model.radius + GATE_MARGIN
        parts = []
        for view in views:
            roi = sphere_roi(c, reach, view.K, view.T_world_cam, view.depth.shape)
            if roi is not None:
                parts.append(back_project(view.depth, view.K, view.T_world_cam, ~view.robot, roi))
        p = np.concatenate(parts) if parts else np.zeros((0, 3))
        p = thin(p[(p[:, 2] > TABLE_CLEARANCE) & (np.linalg.norm(p - c, axis=1) < reach)])
        if len(p):
            T_ow = invert_pose(T_world_obj)
            d_self = model.distance(transform_points(T_ow, p))
            for other, T_other in self.T_world_obj.items():
                c_o = transform_points(T_other, self.models[other].centroid)
                if other == body or np.linalg.norm(c_o - c) > reach + self.models[other].radius:
                    continue
                T_o = invert_pose(T_other)
                d_other = self.models[other].distance(p @ T_o[:3, :3].T + T_o[:3, 3])
                p, d_self = p[d_self <= d_other], d_self[d_self <= d_other]
        return p

    def _detect(self, body: str, views: list[View]) -> np.ndarray | None:
        masks = [self.segmenter.segment(v, self.prompts[body]) for v in views]
        pts = [back_project(v.depth, v.K, v.T_world_cam, mk & ~v.robot) for v, mk in zip(views, masks) if mk is not None]
        pts = np.concatenate(pts) if pts else np.zeros((0, 3))
        pts = thin(pts[pts[:, 2] > TABLE_CLEARANCE])
        if len(pts) < MIN_POINTS:
            return None
        # a mask that spills over the table or onto other things is not this object: keep what lies
        # within the object's size of the median point, and refuse a mask that is mostly elsewhere
        near = np.linalg.norm(pts - np.median(pts, axis=0), axis=1) < 1.5 * self.models[body].radius
        if near.mean() < 0.5:
            return None
        fit = detect_pose(self.models[body], pts[near], cameras=[v.T_world_cam[:3, 3] for v in views])
        if fit.inliers < MIN_INLIERS:
            return None
        for site in object_sites(self.world.model, body):
            if self.affordance_source == "mesh":
                self.T_obj_afford[site] = site_in_object(self.world.model, site)
            elif site in self.references:
                p = vote_affordance(self.references[site], self.features, views, masks, fit.T_world_obj)
                if p is not None:
                    self.T_obj_afford[site] = make_pose(self.references[site].R_obj_site, p)
        self._accept(body, fit)
        return fit.T_world_obj

    def _track(self, body: str, views: list[View]) -> np.ndarray | None:
        T_prev = self.T_world_obj[body]
        pts = self._points_near(body, views, T_prev)
        fit = track_pose(self.models[body], pts, T_prev, cameras=[v.T_world_cam[:3, 3] for v in views])
        if fit.points < MIN_POINTS or fit.inliers < MIN_INLIERS:
            return None
        self._accept(body, fit)
        return fit.T_world_obj

    def _accept(self, body: str, fit) -> None:
        self.T_world_obj[body] = fit.T_world_obj
        self.seen_at[body] = self.world.time
        self.fits[body] = fit

    def affordance(self, site: str) -> np.ndarray | None:
        """``T_world_afford``: the object's pose moved to the affordance point found at detection."""
        obj = self.object_of(site)
        if obj not in self.T_world_obj or site not in self.T_obj_afford:
            return None
        return self.T_world_obj[obj] @ self.T_obj_afford[site]

    def close(self) -> None:
        for cam in self.cameras + self.detect_cameras:
            cam.close()


def make_tracker(world, kind: str, depth_noise: float = 0.0):
    """The trackers behind ``--perception``: ``vision`` (Grounding DINO + SAM masks,
    DINOv2 reference points; needs the weights, see :mod:`acpl.perception.models`)
    or ``vision-oracle`` (the simulator's masks, affordance offsets from the mesh:
    registration and tracking alone)."""
    if kind == "vision":
        from acpl.perception.features import Dinov2Features
        from acpl.perception.models import GroundedSam

        return VisionTracker(world, GroundedSam(), Dinov2Features(), depth_noise=depth_noise)
    if kind == "vision-oracle":
        masks = SimulatorMasks(world.model, object_prompts(world.objects))
        return VisionTracker(world, masks, None, affordance="mesh", depth_noise=depth_noise)
    raise InputError(f"unknown vision tracker {kind!r}; choose vision or vision-oracle")
