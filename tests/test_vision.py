"""Vision perception: meshes, registration, reference-point votes, tracking, tiny foundation models."""

import numpy as np
import pytest

from acpl.geometry import invert_pose, make_pose, rot_z
from acpl.perception.meshes import export_meshes, load_mesh, object_mesh
from acpl.perception.registration import MeshModel, back_project, detect_pose, refine, thin
from acpl.perception.tracking import pose_error, site_in_object
from acpl.perception.vision import (PROMPTS, Reference, SimulatorMasks, VisionTracker, object_prompts,
                                   vote_affordance)
from acpl.perception.sources import make_env
from acpl.runtime import HOLD_AFTER, LOST_TIMEOUT, ScriptedPolicy, run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.world import World


@pytest.fixture(scope="module")
def tea_world():
    return World(["cup", "saucer", "teapot", "coaster", "basin", "spoon"])


@pytest.mark.parametrize("fmt", ["obj", "stl", "glb"])
def test_exported_meshes_load_back_unchanged(tea_world, tmp_path, fmt):
    paths = export_meshes(tea_world.model, ["cup", "teapot", "spoon"], tmp_path, fmt)
    for body, path in paths.items():
        a, b = object_mesh(tea_world.model, body), load_mesh(path)
        np.testing.assert_allclose(a.bounds, b.bounds, atol=1e-5)
        assert abs(a.area - b.area) < 1e-3 * a.area


def test_mesh_files_are_checked(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_mesh(tmp_path / "none.obj")
    (tmp_path / "cup.ply").write_text("ply\n")
    with pytest.raises(ValueError, match="obj, stl, glb"):
        load_mesh(tmp_path / "cup.ply")


def test_registration_recovers_a_known_pose_from_a_partial_view(tea_world):
    """A one-sided view (the half of the surface facing a camera) posed at a known pose."""
    model = MeshModel(object_mesh(tea_world.model, "teapot"))
    T_world_obj = make_pose(rot_z(2.0), np.array([0.5, -0.1, 0.0]))
    p_cam = np.array([0.9, 0.2, 0.5])
    R, t = T_world_obj[:3, :3], T_world_obj[:3, 3]
    p_world, n_world = model.points @ R.T + t, model.normals @ R.T
    pts = p_world[((p_cam - p_world) * n_world).sum(axis=1) > 0]
    pts = thin(pts + np.random.default_rng(0).normal(0.0, 0.0005, pts.shape))  # 0.5 mm depth noise
    fit = detect_pose(model, pts, cameras=[p_cam])
    mm, deg = pose_error(fit.T_world_obj, T_world_obj)
    assert mm < 2.0 and deg < 2.0, (mm, deg)
    assert fit.inliers > 0.95
    # from a start 1 cm and 10 degrees off, ICP comes back
    T0 = T_world_obj @ make_pose(rot_z(0.17), np.array([0.01, 0.0, 0.0]))
    assert pose_error(refine(model, pts, T0).T_world_obj, T_world_obj)[0] < 2.0


@pytest.mark.parametrize("task", ["rotate-grasp-cup", "pour-tea", "pick-spoon"])
def test_detected_objects_on_rendered_scenes_are_within_stated_errors(task):
    """Simulator masks + rendered depth of two cameras: every object's pose within 3 mm and
    3 degrees at OOD placements (yaw of the rotationally symmetric basin left out)."""
    env = make_env(task, "ood", perception="vision-oracle")
    for seed in range(2):
        env.reset(seed=seed)
        for body in env.world.bodies:
            T_est, T_true = env.tracker.T_world_obj[body], env.world.object_pose(body)
            mm = pose_error(T_est, T_true)[0]
            tilt = np.rad2deg(np.arccos(np.clip(T_est[:3, 2] @ T_true[:3, 2], -1, 1)))
            deg = tilt if body == "basin" else pose_error(T_est, T_true)[1]
            assert mm < 3.0 and deg < 3.0, (task, seed, body, mm, deg)
    env.tracker.close()


def test_a_mesh_file_serves_registration(tmp_path):
    """The user's way in: a mesh file (here the cup exported as STL and read back) for one object."""
    env = TeaEnv("rotate-grasp-cup", "ood")
    path = export_meshes(env.world.model, ["cup"], tmp_path, "stl")["cup"]
    env.tracker = VisionTracker(env.world, SimulatorMasks(env.world.model, object_prompts(env.world.objects)), None,
                                meshes={"cup": load_mesh(path)}, affordance="mesh")
    env.reset(seed=2)
    mm, deg = pose_error(env.tracker.T_world_obj["cup"], env.world.object_pose("cup"))
    assert mm < 3.0 and deg < 3.0, (mm, deg)
    env.tracker.close()


def test_detection_tolerates_depth_noise():
    """3 mm of depth noise at 1 m (about 1 mm at the table): poses still within 3 mm and 3 degrees."""
    from acpl.perception.vision import make_tracker

    env = TeaEnv("rotate-grasp-cup", "ood", perception=lambda w: make_tracker(w, "vision-oracle", depth_noise=0.003))
    env.reset(seed=4)
    mm, deg = pose_error(env.tracker.T_world_obj["cup"], env.world.object_pose("cup"))
    assert mm < 3.0 and deg < 3.0, (mm, deg)
    depth = env.tracker.cameras[0].depth()
    assert np.std(depth - env.tracker.cameras[0].depth()) > 1e-4  # the noise is really there
    env.tracker.close()


def test_tracking_follows_a_pushed_cup():
    # Home start, as this test was written. With the approach start the same seed loses the
    # cup at step 55 of the push (72 mm off; seed 4 tracks within 3 mm): an open issue.
    env = make_env("rotate-grasp-cup", "ood", perception="vision-oracle", start="home")
    env.reset(seed=3)
    errors, moved = [], []
    p0 = env.world.site("cup/handle")[:3, 3].copy()

    def check(e):
        errors.append(pose_error(e.tracker.affordance("cup/handle"), e.world.site("cup/handle")))
        moved.append(np.linalg.norm(e.world.site("cup/handle")[:3, 3] - p0))

    run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False, max_steps=90, on_step=check)
    errors = np.array(errors)
    assert max(moved) > 0.03  # the handle really moved
    assert errors[:, 0].max() < 5.0 and errors[:, 1].max() < 5.0, errors.max(axis=0)
    env.tracker.close()


class PositionFeatures:
    """A perfect descriptor for testing the vote: each pixel's object-frame position, encoded
    by its closeness to fixed anchors. ``scene[id(rgb)] = (view, T_world_obj)``."""

    name = "position"

    def __init__(self, anchors: np.ndarray):
        self.anchors, self.scene = anchors, {}

    def encode(self, p_obj: np.ndarray) -> np.ndarray:
        d = np.exp(-((p_obj[:, None] - self.anchors[None]) ** 2).sum(-1) / 0.02**2)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def describe(self, rgb, pixels):
        view, T_world_obj = self.scene[id(rgb)]
        mask = np.zeros(view.depth.shape, bool)
        mask[pixels[:, 1], pixels[:, 0]] = True
        p = back_project(view.depth, view.K, view.T_world_cam, mask)
        T = invert_pose(T_world_obj)
        return self.encode(p @ T[:3, :3].T + T[:3, 3])


def test_reference_votes_find_the_affordance_point():
    """Matched reference points vote through their offsets: with descriptors that match truly,
    the handle's centre comes out within 3 mm of the site, on the registered pose."""
    env = make_env("rotate-grasp-cup", "ood", perception="vision-oracle")
    env.reset(seed=1)
    tracker, m = env.tracker, env.world.model
    views = tracker.views(detect=True)
    masks = [tracker.segmenter.segment(v, "a tea cup") for v in views]
    T_world_obj = tracker.T_world_obj["cup"]
    p_site = site_in_object(m, "cup/handle")[:3, 3]
    feats = PositionFeatures(np.random.default_rng(0).uniform([-0.05, -0.05, 0.0], [0.08, 0.05, 0.08], (200, 3)))
    for v in views:
        feats.scene[id(v.rgb)] = (v, T_world_obj)
    # reference: points around the handle (as if seen on a reference image), offsets to the site
    ring = p_site + np.random.default_rng(1).normal(0.0, 0.008, (40, 3))
    ref = Reference(feats.encode(ring), p_site - ring, np.eye(3))
    p = vote_affordance(ref, feats, views, masks, T_world_obj)
    assert p is not None
    p_world = T_world_obj[:3, :3] @ p + T_world_obj[:3, 3]
    assert np.linalg.norm(p_world - env.world.site("cup/handle")[:3, 3]) < 0.003
    # descriptors that match nothing in particular find no agreeing votes, or a point far off
    noise = np.random.default_rng(2).normal(size=ref.descriptors.shape)
    bad = vote_affordance(Reference(noise / np.linalg.norm(noise, axis=1, keepdims=True), ref.p_point_site,
                                    np.eye(3)), feats, views, masks, T_world_obj)
    assert bad is None or np.linalg.norm(bad - p_site) > 0.003
    tracker.close()


def test_every_affordance_site_gets_reference_points():
    """Reference views see every site's surroundings, a rim's centre (off the surface) included."""
    from acpl.perception.features import SiftFeatures
    from acpl.perception.vision import build_references
    from acpl.sim.objects import TEA_SET

    refs = build_references(dict(TEA_SET), SiftFeatures())
    sites = {"cup/handle", "cup/rim", "saucer/centre", "teapot/handle", "teapot/spout", "teapot/lid",
             "coaster/centre", "basin/centre", "spoon/bowl", "spoon/handle"}
    assert set(refs) == sites
    for r in refs.values():
        assert r.descriptors.shape == (len(r.p_point_site), 128) and len(r.p_point_site) >= 3


def _look_away(env, away: bool):
    for name in ("perception", "perception_side"):
        cid = env.world.model.camera(name).id
        key = f"_cam0_{name}"
        if not hasattr(env, key):
            setattr(env, key, env.world.model.cam_pos[cid].copy())
        env.world.model.cam_pos[cid] = getattr(env, key) + (np.array([0.0, 0.0, 5.0]) if away else 0.0)


def test_lost_registration_holds_still_then_reports_tracking_error():
    env = make_env("rotate-grasp-cup", "train", perception="vision-oracle")
    env.reset(seed=0)
    _look_away(env, True)  # too far up to see the cup: too few points for a fit
    r = run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False)
    assert r.outcome.failure == "tracking_error"
    assert r.outcome.steps - env.approach_steps <= int(LOST_TIMEOUT / 0.1) + 2
    held = r.tool_path[int(np.ceil(HOLD_AFTER / 0.1)) + 1:]
    assert len(held) >= 10 and np.abs(held - held[0]).max() < 0.005
    env.tracker.close()


def test_an_object_moved_while_unseen_is_found_again():
    """Lost, moved beyond ICP's reach, seen again: detection runs again and the pose is right."""
    env = make_env("rotate-grasp-cup", "train", perception="vision-oracle")
    env.reset(seed=0)
    tracker, world = env.tracker, env.world
    _look_away(env, True)
    T = world.object_pose("cup")
    T[:2, 3] += [0.0, 0.08]
    world.set_object_pose("cup", T)
    for _ in range(5):  # 0.5 s of unseen steps
        env.step_pose(env.cmd, 1.0)
    assert tracker.age("cup") > 0.3
    _look_away(env, False)
    for _ in range(6):
        env.step_pose(env.cmd, 1.0)
    assert tracker.age("cup") < 0.15
    mm, deg = pose_error(tracker.T_world_obj["cup"], world.object_pose("cup"))
    assert mm < 3.0 and deg < 3.0, (mm, deg)
    tracker.close()


def test_unknown_perception_is_refused():
    with pytest.raises(ValueError, match="vision-oracle"):
        make_env("rotate-grasp-cup", perception="lidar")
    with pytest.raises(ValueError, match="acpl.perception.sources.make_env"):  # the simulator knows no names
        TeaEnv("rotate-grasp-cup", perception="aruco")


# ---- the foundation-model pipeline with tiny random models ---------------------------


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from acpl.perception.models import save_tiny_models

    return save_tiny_models(tmp_path_factory.mktemp("tiny"))


def test_missing_weights_say_what_to_do(tmp_path):
    from transformers import Dinov2Model

    from acpl.perception.models import load_pretrained

    with pytest.raises(OSError, match="local folder"):
        load_pretrained(Dinov2Model, tmp_path / "no-such-model")


def test_model_folders_come_from_the_environment_when_not_given(tiny, monkeypatch):
    """ACPL_GROUNDING_DINO / ACPL_SAM / ACPL_DINOV2 choose the weights (read when a model is built)."""
    from acpl.perception.features import Dinov2Features
    from acpl.perception.models import GroundedSam, WeightsNotFound, model_source

    for variable, model in [("ACPL_GROUNDING_DINO", "grounding-dino"), ("ACPL_SAM", "sam"), ("ACPL_DINOV2", "dinov2")]:
        monkeypatch.setenv(variable, str(tiny[model]))
        assert model_source(model) == str(tiny[model])
    assert Dinov2Features().model.config.hidden_size == 16  # the tiny model, not facebook/dinov2-small
    assert GroundedSam().sam.config.vision_config.hidden_size == 16
    monkeypatch.setenv("ACPL_DINOV2", str(tiny["dinov2"]) + "-missing")
    with pytest.raises(WeightsNotFound, match="dinov2-missing"):
        Dinov2Features()
    with pytest.raises(ValueError, match="choose from grounding-dino, sam, dinov2"):
        model_source("clip")


def test_tiny_models_run_the_real_code_paths(tiny):
    from acpl.perception.features import Dinov2Features
    from acpl.perception.models import GroundedSam

    env = TeaEnv("rotate-grasp-cup", "ood")
    env.reset(seed=0)
    rgb = env.render()
    gs = GroundedSam(tiny["grounding-dino"], tiny["sam"], box_threshold=0.0, text_threshold=0.0)
    box, score = gs.box(rgb, "a tea cup")
    assert box.shape == (4,) and 0.0 <= score <= 1.0
    mask = gs.segment(rgb, "a tea cup")
    assert mask.shape == rgb.shape[:2] and mask.dtype == bool
    feats = Dinov2Features(tiny["dinov2"])
    d = feats.describe(rgb, np.array([[10, 10], [320, 240], [630, 470]]))
    assert d.shape == (3, 16)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)
    # the crop follows the pixels asked for (object-centred), so the same question gives the same answer
    np.testing.assert_allclose(feats.describe(rgb, np.array([[10, 10], [320, 240], [630, 470]])), d, atol=1e-6)


def test_vision_pipeline_runs_end_to_end_with_tiny_models(tiny):
    """Grounding DINO -> SAM -> registration -> DINOv2 votes -> tracking, in the closed loop.
    Random weights give random masks: the run must end in a known outcome, never crash."""
    from acpl.perception.features import Dinov2Features
    from acpl.perception.models import GroundedSam

    made, masks = {}, []

    class CountingSam(GroundedSam):
        def segment(self, image, prompt):
            masks.append(super().segment(image, prompt))
            return masks[-1]

    def tracker(world):
        made["t"] = VisionTracker(world, CountingSam(tiny["grounding-dino"], tiny["sam"], box_threshold=0.0,
                                                     text_threshold=0.0), Dinov2Features(tiny["dinov2"]))
        return made["t"]

    env = TeaEnv("rotate-grasp-cup", "train", perception=tracker)
    assert set(made["t"].references) >= {"cup/handle"}  # reference points built from a rendered view
    assert made["t"].references["cup/handle"].descriptors.shape[1] == 16
    env.reset(seed=0)
    r = run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False, max_steps=25)
    assert r.outcome.success or r.outcome.failure in (None, "tracking_error", "out_of_distribution", "joint_limit")
    assert env.tracker.name == "vision"
    # detection really went through both models: a box (threshold 0) and a mask per camera
    assert "cup" in made["t"].tried_at and len(masks) >= 2
    assert all(m is not None and m.shape == (480, 640) for m in masks)
    made["t"].close()


def test_simulator_masks_are_the_prompted_object():
    env = make_env("place-cup-on-saucer", "train", perception="vision-oracle")
    env.reset(seed=0)
    view = env.tracker.views(detect=True)[1]  # the side camera sees both
    seg = SimulatorMasks(env.world.model, object_prompts(env.world.objects))
    cup, saucer = seg.segment(view, PROMPTS["Cup"]), seg.segment(view, PROMPTS["Saucer"])
    assert cup.sum() > 100 and saucer.sum() > 100 and not (cup & saucer).any()
    bodies = env.world.model.geom_bodyid[view.labels[cup]]
    assert set(bodies) == {env.world.model.body("cup").id}
    env.tracker.close()
