"""ArUco perception: stickers, detection and pose on rendered images, tracking loss."""

import numpy as np
import pytest

from acpl.collect import record_episode
from acpl.errors import InputError
from acpl.sim.markers import marker_texture
from acpl.perception.tracking import pose_error
from acpl.perception.sources import make_env
from acpl.runtime import HOLD_AFTER, LOST_TIMEOUT, ScriptedPolicy, run_policy
from acpl.sim.env import TeaEnv


def test_marker_texture_decodes_to_its_id():
    import cv2

    img = marker_texture(7)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    _, ids, _ = det.detectMarkers(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    assert ids is not None and ids.ravel().tolist() == [7]


@pytest.mark.parametrize("task", ["place-cup-on-saucer", "rotate-grasp-cup", "place-teapot"])
def test_detected_affordance_is_within_stated_errors(task):
    """Rendered stickers at OOD placements: the affordance frame within 6 mm and 6 degrees."""
    env = make_env(task, "ood", perception="aruco")
    seen = 0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        if obs["T_world_afford"] is None:
            continue
        seen += 1
        mm, deg = pose_error(obs["T_world_afford"], env.world.site(env.task.afford))
        assert mm < 6.0 and deg < 6.0, (seed, mm, deg)
    assert seen >= 2
    env.tracker.close()


def test_markers_do_not_change_the_physics():
    # Home start: the approach would aim at the tracked pose, which is off by a few mm.
    a = record_episode(TeaEnv("place-cup-on-saucer", "train", start="home"), seed=1)
    b = record_episode(make_env("place-cup-on-saucer", "train", perception="aruco", start="home"), seed=1)
    np.testing.assert_allclose(a["T_world_tool"], b["T_world_tool"], atol=1e-9)
    np.testing.assert_allclose(a["afford/cup/rim"], b["afford/cup/rim"], atol=1e-9)


def _look_away(env, away: bool):
    cid = env.world.model.camera("perception").id
    if not hasattr(env, "_cam0"):
        env._cam0 = env.world.model.cam_pos[cid].copy()
    env.world.model.cam_pos[cid] = env._cam0 + (np.array([0.0, 3.0, 0.0]) if away else 0.0)


def test_lost_tracking_holds_still_then_reports_tracking_error():
    env = make_env("rotate-grasp-cup", "train", perception="aruco")
    env.reset(seed=0)
    _look_away(env, True)  # the camera sees no marker from here on
    r = run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False)
    assert r.outcome.failure == "tracking_error" and r.outcome.reason == "tracking_lost"
    assert r.outcome.steps - env.approach_steps <= int(LOST_TIMEOUT / 0.1) + 2
    # It may act on the last estimate for HOLD_AFTER, then holds still: no wild motion.
    held = r.tool_path[int(np.ceil(HOLD_AFTER / 0.1)) + 1:]
    assert len(held) >= 10 and np.abs(held - held[0]).max() < 0.005


def test_tracking_that_recovers_lets_the_policy_go_on():
    env = make_env("rotate-grasp-cup", "train", perception="aruco")
    env.reset(seed=0)
    _look_away(env, True)
    steps = {"n": 0}

    def back_after_half_a_second(e):
        steps["n"] += 1
        if steps["n"] == 5:
            _look_away(e, False)

    r = run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False, max_steps=40,
                   on_step=back_after_half_a_second)
    assert r.outcome.failure != "tracking_error"
    assert np.linalg.norm(r.tool_path[-1] - r.tool_path[0]) > 0.02  # it moved on once the cup was seen again


def test_a_second_camera_keeps_tracking_when_the_first_sees_nothing():
    """aruco-2cam: the main camera turned away, the side camera still sees the cup, so the
    push that one camera loses (test above) runs on."""
    env = make_env("rotate-grasp-cup", "train", perception="aruco-2cam")
    env.reset(seed=0)
    _look_away(env, True)
    r = run_policy(env, ScriptedPolicy(env, "rotate-grasp-cup"), seed=0, reset=False, max_steps=40)
    assert r.outcome.failure != "tracking_error"
    assert np.linalg.norm(r.tool_path[-1] - r.tool_path[0]) > 0.02
    assert not env.tracker.detectors[0].detect(env.tracker.cameras[0].rgb())  # the main camera saw nothing
    assert env.tracker.age("cup") < 0.2  # the side camera did
    env.tracker.close()


def test_several_cameras_keep_each_objects_largest_marker():
    from acpl.perception.tracking import ArucoTracker
    from acpl.sim.scene import PERCEPTION_CAMERAS

    env = make_env("place-cup-on-saucer", "ood", perception="aruco")
    env.reset(seed=1)
    both = ArucoTracker(env.world, cameras=PERCEPTION_CAMERAS)
    seen = [dict(d.detect_sized(c.rgb(), c.depth(), c.T_world_cam()[:3, :3].T @ np.array([0.0, 0.0, 1.0])))
            for c, d in zip(both.cameras, both.detectors)]
    poses = both.update()
    assert set(poses) == set().union(*seen) and len(poses) >= 2
    for name, T_world_obj in poses.items():
        k = int(np.argmax([s[name][1] if name in s else 0.0 for s in seen]))
        np.testing.assert_allclose(T_world_obj, both.cameras[k].T_world_cam() @ seen[k][name][0], atol=1e-12)
        mm, deg = pose_error(T_world_obj, env.world.object_pose(name))
        assert mm < 8.0 and deg < 8.0, (name, mm, deg)
    both.close()
    with pytest.raises(InputError, match="no camera named 'overhead'"):
        ArucoTracker(env.world, cameras=("perception", "overhead"))
    env.tracker.close()
