"""Simulation benchmark: splits, success predicates, scripted demonstrations, recording."""

import json
import os

import numpy as np
import pytest

from acpl.collect import collect, record_episode
from acpl.data import DatasetError, load_store
from acpl.geometry import make_pose, rot_z
from acpl.sim.env import TeaEnv
from acpl.sim.objects import TEA_SET
from acpl.sim.tasks import OOD_MIN_DISTANCE, TASKS, get_task
from acpl.sim.world import World


@pytest.fixture(scope="module")
def world():
    return World()


def _table_xy(start, task):
    """Where the task's object was put on the table."""
    return np.array(start.objects[task.obj][:2])


@pytest.mark.parametrize("name", list(TASKS))
def test_ood_placements_avoid_the_training_place(name):
    """Fig. 7: OOD starts put the object at least 8 cm from the training place."""
    task = get_task(name)
    rng = np.random.default_rng(0)
    for _ in range(200):
        xy = _table_xy(task.sample_start("ood", rng), task)
        assert np.linalg.norm(xy - np.array(task.nominal)) >= OOD_MIN_DISTANCE


@pytest.mark.parametrize("name", list(TASKS))
def test_train_placements_stay_at_the_nominal_place(name):
    """Fig. 3/7: training starts rotate the object in place (a few mm of jitter)."""
    task = get_task(name)
    rng = np.random.default_rng(1)
    for _ in range(50):
        xy = _table_xy(task.sample_start("train", rng), task)
        assert np.linalg.norm(xy - np.array(task.nominal)) < 0.01


@pytest.mark.parametrize("name", list(TASKS))
def test_fig3_training_sets_spread_the_object_over_the_table_with_one_or_any_yaw(name):
    from acpl.sim.tasks import OOD_REGION

    task = get_task(name)
    rng = np.random.default_rng(2)
    (x0, x1), (y0, y1) = OOD_REGION
    for split in ("spread-fixed", "spread-any"):
        starts = [task.sample_start(split, rng) for _ in range(40)]
        xy = np.array([_table_xy(s, task) for s in starts])
        assert np.all((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
        assert np.ptp(xy[:, 0]) > 0.15 and np.ptp(xy[:, 1]) > 0.3  # spread over the region
        assert np.min(np.linalg.norm(xy - np.array(task.nominal), axis=1)) < 0.08  # near the training place too
        yaws = np.array([_start_yaw_of(s, task) for s in starts])
        spread = np.ptp(np.unwrap(yaws))
        if split == "spread-fixed":
            assert spread < 1e-9, (name, spread)  # one world yaw
        else:
            assert spread > 0.5, (name, spread)


def _start_yaw_of(start, task):
    if "spoon" in start.poses:
        T = start.poses["spoon"]
        return float(np.arctan2(T[1, 0], T[0, 0]))
    return start.objects[task.obj][2]


def test_same_seed_same_start():
    env = TeaEnv("rotate-grasp-cup", "ood")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    np.testing.assert_allclose(a["T_world_afford"], b["T_world_afford"])


def test_unknown_task_and_split_are_named():
    with pytest.raises(ValueError, match="unknown task 'pour'"):
        get_task("pour")
    with pytest.raises(ValueError, match="unknown split 'test'"):
        get_task("rotate-grasp-cup").sample_start("test", np.random.default_rng(0))


@pytest.mark.parametrize("name", list(TASKS))
def test_scripted_demo_succeeds_and_idle_robot_fails(name):
    """Each success predicate accepts a scripted demonstration and rejects a robot
    that holds still until the time limit."""
    env = TeaEnv(name, "train")
    ep = record_episode(env, seed=3)
    assert ep["attrs"]["success"], f"demonstration of {name} failed: {ep['attrs']['failure']}"
    env.reset(seed=3)
    T0 = env.world.robot.tool_pose()
    grip = env.start.gripper
    for _ in range(30):
        env.step_pose(T0, grip)
    assert not env.task.success(env.world, env.memo)
    env.steps = env.approach_steps + int(env.task.time_limit / 0.1)  # the limit starts after the approach
    assert env.outcome().failure == "out_of_distribution" and env.outcome().reason == "timed_out"


def test_collect_writes_store_and_summary(tmp_path):
    out = str(tmp_path / "demos")
    summary = collect("place-cup-on-saucer", 2, "train", 7, out, progress=False)
    with open(os.path.join(out, "summary.json")) as f:
        on_disk = json.load(f)
    assert on_disk == summary
    assert set(summary) == {"task", "split", "start_mode", "arm", "spread", "episodes", "seed", "success_rate"}
    assert summary["start_mode"] == "approach" and summary["arm"] == "kitchen"
    eps = load_store(out)
    assert len(eps) == 2 and eps[0].attrs["seed"] == 7
    assert eps[0].T_world_tool.shape[1:] == (4, 4)
    assert eps[0].progress[0] == 0.0 and eps[0].progress[-1] == 1.0
    # the success predicate after every step: false at the start, true at the end of a successful demonstration
    assert eps[0].success.shape == (len(eps[0]),) and eps[0].success[0] == 0 and eps[0].success[-1] == 1
    assert not os.path.exists(out + ".partial") and not os.path.exists(out + ".recorded")


def test_an_interrupted_collect_writes_nothing_and_resumes_with_the_same_episodes(tmp_path, monkeypatch):
    import acpl.collect as C

    real, calls = C.record_episode, []

    def interrupted(env, seed, quantile=None, **grasp):
        if len(calls) == 1:
            raise KeyboardInterrupt
        calls.append(seed)
        return real(env, seed, quantile, **grasp)

    out = str(tmp_path / "demos")
    monkeypatch.setattr(C, "record_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        collect("place-cup-on-saucer", 2, "train", 7, out, progress=False)
    assert not os.path.exists(out) and calls == [7]  # no store, one episode kept aside
    calls.clear()
    monkeypatch.setattr(C, "record_episode", lambda env, seed, q=None, **g: calls.append(seed) or real(env, seed, q, **g))
    collect("place-cup-on-saucer", 2, "train", 7, out, progress=False)
    assert calls == [8] and not os.path.exists(out + ".recorded")  # only the missing one recorded
    whole = str(tmp_path / "whole")
    collect("place-cup-on-saucer", 2, "train", 7, whole, progress=False)
    for a, b in zip(load_store(out), load_store(whole)):
        assert a.attrs == b.attrs
        np.testing.assert_array_equal(a.T_world_tool, b.T_world_tool)
        np.testing.assert_array_equal(a.T_world_cmd, b.T_world_cmd)
        assert a.extras.keys() == b.extras.keys()
    calls.clear()  # a cache from other settings is not used
    C._EpisodeCache(out, {"task": "other"}).put(7, {"attrs": {}})
    collect("place-cup-on-saucer", 1, "train", 7, out, progress=False)
    assert calls == [7]


def test_missing_or_empty_store_errors(tmp_path):
    with pytest.raises(DatasetError, match="no dataset"):
        load_store(str(tmp_path / "nothing"))
    import zarr

    zarr.open_group(str(tmp_path / "empty" / "episodes.zarr"), mode="w")
    with pytest.raises(DatasetError, match="no episodes"):
        load_store(str(tmp_path / "empty"))


def test_joint_limit_is_detected(world):
    """Fig. 8's joint-limit failure: a target the arm cannot reach with a joint at its
    limit is reported as joint_limit, not hidden."""
    env = TeaEnv("place-cup-on-saucer", "train", world=world)
    env.reset(seed=0)
    T = env.world.robot.tool_pose().copy()
    T[:3, 3] = [0.35, 0.0, -0.3]  # beyond reach: the elbow straightens onto joint 4's limit
    ok = True
    for _ in range(120):
        ok = env.world.robot.act(T, 1.0) and ok
    assert not ok


def test_unknown_object_is_named():
    with pytest.raises(ValueError, match="unknown objects \\['kettle'\\]"):
        World(("cup", "kettle"))


def test_each_task_world_holds_its_objects_and_affordances():
    """Fig. 5's affordance frames exist as sites on the objects of each task's world."""
    expected = {"cup/handle", "cup/rim", "saucer/centre", "teapot/handle", "teapot/spout", "teapot/lid",
                "spoon/handle", "spoon/bowl", "basin/centre", "coaster/centre"}
    seen = set()
    for task in TASKS.values():
        env = TeaEnv(task, "train")
        assert set(env.world.bodies) == set(task.objects)
        env.reset(seed=0)
        names = set(env.world.affordances())
        assert task.afford in names
        seen |= names
    assert seen == expected


def _pose_teapot_pouring(world, tilt_deg, tip_offset=(0.0, 0.0, 0.04)):
    """Put the teapot (no physics step) so that its spout tip sits at the cup rim + offset."""
    teapot = TEA_SET["teapot"]
    t = np.deg2rad(tilt_deg)
    R = np.array([[np.cos(t), 0, -np.sin(t)], [0, 1, 0], [np.sin(t), 0, np.cos(t)]])  # spout (-x) goes down
    rim = world.site("cup/rim")[:3, 3]
    world.set_object_pose("teapot", make_pose(R, rim + np.array(tip_offset) - R @ teapot.spout_tip))
    import mujoco

    mujoco.mj_forward(world.model, world.data)


def test_pour_needs_a_tilted_spout_over_the_cup_for_a_second():
    task = get_task("pour-tea")
    env = TeaEnv(task, "train")
    env.reset(seed=0)
    w = env.world
    _pose_teapot_pouring(w, 40)
    assert task.pouring(w)
    assert np.rad2deg(w.tilt("teapot")) == pytest.approx(40, abs=0.5)
    memo = {}
    for _ in range(9):  # 0.9 s: not yet
        task.track(w, memo)
    assert not memo.get("poured")
    _pose_teapot_pouring(w, 20)  # too little tilt breaks the pour: the clock restarts
    task.track(w, memo)
    assert memo["pour_time"] == 0.0
    _pose_teapot_pouring(w, 40, tip_offset=(0.04, 0.0, 0.04))  # spout beside the cup
    assert not task.pouring(w)
    _pose_teapot_pouring(w, 40)
    for _ in range(10):
        task.track(w, memo)
    assert memo["poured"]
    # Poured, but the teapot is neither upright nor held here: no success yet.
    assert not task.success(w, memo)


def _put_bowl(world, xy, z):
    """Spoon pose (no physics step) with its bowl site at ``xy`` and height ``z``."""
    import mujoco

    spoon = TEA_SET["spoon"]
    world.set_object_pose("spoon", make_pose(np.eye(3), [xy[0], xy[1], z - spoon.bowl_thickness]))
    mujoco.mj_forward(world.model, world.data)


@pytest.mark.parametrize("turns,inside,stirred", [(0.9, True, False), (1.1, True, True), (1.1, False, False)])
def test_stirring_counts_revolutions_of_the_bowl_inside_the_cup(turns, inside, stirred):
    task = get_task("stir-spoon")
    env = TeaEnv(task, "train")
    env.reset(seed=0)
    w = env.world
    rim = w.site("cup/rim")[:3, 3]
    z = rim[2] - 0.04 if inside else rim[2] + 0.03
    memo = {}
    for a in np.linspace(0, 2 * np.pi * turns, 60):
        _put_bowl(w, rim[:2] + 0.01 * np.array([np.cos(a), np.sin(a)]), z)
        task.track(w, memo)
    assert bool(memo.get("stirred")) == stirred
    if inside:
        assert abs(memo["turned"]) == pytest.approx(2 * np.pi * turns, rel=0.02)


def test_spoon_tipped_past_spill_angle_fails():
    task = get_task("pick-spoon")
    env = TeaEnv(task, "train")
    env.reset(seed=0)
    assert task.failure(env.world) is None
    T = env.world.object_pose("spoon")
    env.world.set_object_pose("spoon", T @ make_pose(rot_z(0.0) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), np.zeros(3)))
    import mujoco

    mujoco.mj_forward(env.world.model, env.world.data)
    assert task.failure(env.world) == "spilt" and task.failure(env.world).failure_class == "out_of_distribution"


@pytest.mark.parametrize("name", ["pour-tea", "place-teapot", "stir-spoon"])
def test_held_object_starts_in_the_gripper(name):
    env = TeaEnv(name, "ood")
    env.reset(seed=4)
    task = env.task
    assert env.world.touching(task.held, "panda0_")
    assert not task.held_dropped(env.world)


def _tool_in_facing_frame(env: TeaEnv) -> np.ndarray:
    """The tool's pose relative to the task's object, in a frame at the object that faces the base."""
    from acpl.geometry import invert_pose
    from acpl.sim.tasks import facing_yaw
    from acpl.sim.world import site_in_object

    T_obj = env.world.site(env.task.afford) @ invert_pose(site_in_object(env.world.model, env.task.afford))
    c = T_obj[:3, 3] * np.array([1.0, 1.0, 0.0])
    return invert_pose(make_pose(rot_z(facing_yaw(c)), c)) @ env.world.robot.tool_pose()


@pytest.mark.parametrize("name", ["place-cup-on-saucer", "rotate-grasp-cup"])
def test_approach_starts_the_tool_the_same_relative_to_the_object_everywhere(name):
    """With the approach start the tool reaches the pre-pose at every placement: seen from
    the object's base-facing frame, its start differs only by the 1 cm home jitter, at
    the training place and at OOD places 8 cm or more away."""
    starts = []
    for split, seed in (("train", 0), ("ood", 200000), ("ood", 200001), ("ood", 200002)):
        env = TeaEnv(name, split)
        env.reset(seed=seed)
        assert env.approach_failure is None
        assert env.approach_steps > 0 and env.steps == env.approach_steps
        T = _tool_in_facing_frame(env)
        np.testing.assert_allclose(env.p_world_tool_start, env.world.robot.tool_pose()[:3, 3], atol=1e-9)
        starts.append(T)
    for T in starts[1:]:
        assert np.linalg.norm(T[:3, 3] - starts[0][:3, 3]) < 0.03
        assert np.rad2deg(np.arccos(np.clip((np.trace(T[:3, :3].T @ starts[0][:3, :3]) - 1) / 2, -1, 1))) < 3.0


def _approach_path(env, lift):
    """The approach's commanded positions from the state ``env`` is in now (the simulation restored after)."""
    import mujoco

    model, data, spec = env.world.model, env.world.data, mujoco.mjtState.mjSTATE_INTEGRATION
    mujoco.mj_forward(model, data)  # the kinematics of this state, as after the restore below
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    cmd, path, step = env.cmd.copy(), [], env._approach_step

    def recorded(T, gripper):
        path.append(T[:3, 3].copy())
        return step(T, gripper)

    env._approach_step = recorded
    try:
        env.approach(lift=lift)
    finally:
        del env._approach_step
        mujoco.mj_setState(model, data, state, spec)
        mujoco.mj_forward(model, data)
        env.cmd = cmd
    return np.array(path)


def test_a_lifted_approach_rises_first_from_below_and_is_the_straight_line_from_home():
    """With ``lift`` an approach that starts low (a chain's hand-over) first rises straight up to the pre-pose's
    height, then goes there; from home, at that height already, it is the straight line, step for step."""
    env = TeaEnv("pick-spoon", "ind", start="home")  # no approach at the reset: the tool at home
    env.reset(seed=3)
    from_home = _approach_path(env, False)
    assert len(from_home) > 5
    np.testing.assert_array_equal(_approach_path(env, True), from_home)  # single sub-tasks: unchanged
    low = env.cmd.copy()
    low[0, 3] += 0.05
    low[2, 3] = 0.12
    for _ in range(25):
        env.step_pose(low, 0.0)
    straight, lifted = _approach_path(env, False), _approach_path(env, True)
    z_pre = straight[-1, 2]
    assert straight[0, 2] < z_pre - 0.05 and np.linalg.norm(straight[1, :2] - straight[0, :2]) > 1e-3  # across at once
    rising = lifted[lifted[:, 2] < z_pre - 0.005]
    assert len(rising) >= 5 and np.ptp(rising[:, 0]) < 1e-9 and np.ptp(rising[:, 1]) < 1e-9  # straight up
    np.testing.assert_allclose(lifted[-1], straight[-1], atol=1e-9)  # to the same pre-pose
    assert len(lifted) > len(straight)


def test_home_start_leaves_the_tool_where_the_split_put_it():
    """``start="home"`` (the paper's setting) runs no approach: at OOD the tool's pose
    relative to the object varies with the placement."""
    rel = []
    for seed in (200000, 200001):
        env = TeaEnv("place-cup-on-saucer", "ood", start="home")
        env.reset(seed=seed)
        assert env.approach_steps == 0 and env.steps == 0
        np.testing.assert_allclose(env.world.robot.tool_pose()[:3, 3], env.start.T_world_tool[:3, 3], atol=0.01)
        rel.append(_tool_in_facing_frame(env)[:3, 3])
    assert np.linalg.norm(rel[0] - rel[1]) > 0.05


def test_arm_gains_scale_the_position_actuators_and_are_recorded(tmp_path):
    """``stiff`` doubles kp (and the matching bias) of joints 1-4 and leaves the wrist and
    the fingers alone; the arm a demonstration ran on is in its attributes."""
    kitchen, stiff = World(arm="kitchen").model, World(arm="stiff").model
    for i in range(1, 8):
        a, b = kitchen.actuator(f"panda0_joint{i}"), stiff.actuator(f"panda0_joint{i}")
        factor = 2.0 if i <= 4 else 1.0
        assert b.gainprm[0] == pytest.approx(factor * a.gainprm[0]) and b.biasprm[1] == pytest.approx(factor * a.biasprm[1])
        assert b.biasprm[1] == pytest.approx(-b.gainprm[0])  # still a position servo
    assert kitchen.actuator("panda0_joint1").gainprm[0] == pytest.approx(870.0)
    assert stiff.actuator("r_gripper_finger_joint").gainprm[0] == kitchen.actuator("r_gripper_finger_joint").gainprm[0]
    out = str(tmp_path / "demos")
    summary = collect("place-cup-on-saucer", 1, "train", 0, out, progress=False, arm="stiff")
    assert summary["arm"] == "stiff" and load_store(out)[0].attrs["arm"] == "stiff"
    with pytest.raises(ValueError, match="unknown arm 'soft'; choose from kitchen, stiff"):
        World(arm="soft")
    with pytest.raises(ValueError, match="arm 'stiff' differs from the given world's 'kitchen'"):
        TeaEnv("place-cup-on-saucer", "ind", world=World(arm="kitchen"), arm="stiff")
    assert TeaEnv("place-cup-on-saucer", "ind", world=World(("cup", "saucer"), arm="stiff")).arm == "stiff"


def test_unknown_start_mode_is_named():
    with pytest.raises(ValueError, match="unknown start mode 'teleport'; choose one of approach, home"):
        TeaEnv("place-cup-on-saucer", "ood", start="teleport")


def test_time_limit_starts_after_the_approach():
    env = TeaEnv("place-cup-on-saucer", "ood")
    env.reset(seed=200000)
    assert env.approach_steps > 0
    env.steps = env.approach_steps + int(env.task.time_limit / 0.1) - 1
    assert env.outcome().failure is None
    env.steps += 1
    assert env.outcome().failure == "out_of_distribution" and env.outcome().reason == "timed_out"


def test_a_tipped_cup_is_out_of_distribution_because_it_tipped():
    import json

    import mujoco

    from acpl.outcome import FailureClass, Outcome, Reason

    env = TeaEnv("rotate-grasp-cup", "train")
    env.reset(seed=0)
    T = env.world.object_pose("cup")
    env.world.set_object_pose("cup", T @ make_pose(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), np.zeros(3)))
    mujoco.mj_forward(env.world.model, env.world.data)
    out = env.outcome()
    assert (out.success, out.failure, out.reason) == (False, FailureClass.OUT_OF_DISTRIBUTION, Reason.TIPPED)
    # results files hold the plain strings
    assert json.loads(json.dumps({"failure": out.failure, "reason": out.reason})) == {
        "failure": "out_of_distribution", "reason": "tipped"}
    assert Outcome.failed(Reason.JOINT_LIMIT, 3).failure == "joint_limit"
    assert Reason.TRACKING_LOST.failure_class == "tracking_error"


def test_even_spread_puts_one_demonstration_in_each_part_of_the_yaw_range(tmp_path):
    """``--spread even``: episode i of n starts with its handle in the i-th of n equal parts of
    the range the task samples (here +-90 deg from facing the robot); ``random`` draws as before."""
    from acpl.collect import spread_quantiles
    from acpl.sim.env import TeaEnv
    from acpl.sim.tasks import RotateGrasp

    out = str(tmp_path / "even")
    summary = collect("rotate-grasp-cup", 3, "train", 0, out, progress=False, spread="even")
    assert summary["spread"] == "even"
    env = TeaEnv("rotate-grasp-cup", "train")
    errors = []
    for ep in load_store(out):
        q = ep.attrs["yaw_quantile"]
        env.reset(seed=ep.attrs["seed"], options={"quantile": q})
        errors.append(env.task.handle_error(env.world) / RotateGrasp.YAW_RANGE)  # in [-1, 1)
        np.testing.assert_allclose(env.world.robot.tool_pose(), ep.T_world_tool[0], atol=1e-9)  # that start recorded
    parts = np.floor((np.array(errors) + 1.0) / 2.0 * 3).astype(int)
    assert sorted(parts) == [0, 1, 2], errors
    assert spread_quantiles("random", 2, 0) == [None, None]
    env.reset(seed=5, options={"quantile": None})
    drawn = env.start
    env.reset(seed=5)
    assert drawn.objects == env.start.objects  # no quantile: the very draw of before
    with pytest.raises(ValueError, match="unknown spread 'grid'; choose one of random, even, ends"):
        collect("rotate-grasp-cup", 2, "train", 0, str(tmp_path / "x"), progress=False, spread="grid")
    with pytest.raises(ValueError, match=r"quantile must be in \[0, 1\], got 1.5"):
        env.reset(seed=0, options={"quantile": 1.5})


def test_ends_spread_puts_the_first_and_last_demonstration_at_the_range_ends():
    """``--spread ends``: episode i of n at i / (n - 1) of the closed range, so three pushes
    start with the handle at -90, 0 and +90 deg from facing the robot."""
    from acpl.collect import spread_quantiles
    from acpl.sim.env import TeaEnv
    from acpl.sim.tasks import RotateGrasp

    assert spread_quantiles("ends", 3, 0) == [0.0, 0.5, 1.0]
    assert spread_quantiles("ends", 1, 0) == [0.5]
    env = TeaEnv("rotate-grasp-cup", "train")
    errors = []
    for q in spread_quantiles("ends", 3, 7):
        env.reset(seed=4, options={"quantile": q})
        errors.append(env.task.handle_error(env.world) / RotateGrasp.YAW_RANGE)
    np.testing.assert_allclose(np.abs(errors), [1.0, 0.0, 1.0], atol=0.02)
    assert errors[0] * errors[2] < 0  # the two ends, not one twice


def test_ood_place_keeps_its_distance_and_the_free_test_and_gives_up_after_its_tries():
    from acpl.sim.tasks import OOD_REGION, ood_place

    nominal, rng = np.array([0.45, 0.0]), np.random.default_rng(0)
    for _ in range(50):
        p = ood_place(nominal, rng, free=lambda p: p[1] > 0.0)
        (x0, x1), (y0, y1) = OOD_REGION
        assert np.linalg.norm(p - nominal) >= OOD_MIN_DISTANCE and p[1] > 0.0 and x0 <= p[0] <= x1 and y0 <= p[1] <= y1
    assert ood_place(nominal, rng, free=lambda p: False, tries=20) is None


def test_the_pour_demonstrator_does_not_rest_on_a_cup_handle_under_the_teapot():
    """Demonstration 2 of ten spread evenly has the cup's handle under the descending teapot:
    the hand tilts after PourTeaDemo.SETTLE instead of resting there until the move times out
    (it rested 9 s, 227 steps against 130-149 for the others, and policies learnt to hover;
    docs/generalisation)."""
    from acpl.collect import spread_quantiles
    from acpl.sim.demo import PourTeaDemo
    from acpl.sim.tasks import STEP_DT

    ep = record_episode(TeaEnv("pour-tea", "train"), 2, spread_quantiles("even", 10, 0)[2])
    assert ep["attrs"]["success"]
    assert len(ep["progress"]) <= 150 + PourTeaDemo.SETTLE / STEP_DT


def test_the_pick_demonstrator_reaches_the_handle_slowly():
    """The last PickSpoonDemo.SLOW_HEIGHT is covered at a fraction of the speed, so the tool
    moves a few mm a step where the gripper closes (3-8 mm at full speed)."""
    ep = record_episode(TeaEnv("pick-spoon", "train"), 0)
    assert ep["attrs"]["success"]
    k = int(np.argmax(ep["gripper_cmd"] >= 0.5))  # the first closing command
    steps = np.abs(np.diff(ep["T_world_tool"][k - 4: k + 1, 2, 3]))
    assert steps.max() < 0.0035, steps


def test_the_pick_demonstrator_never_rests_before_its_end():
    """The fingers close while the hand creeps up (PickSpoonDemo.CREEP): no command repeats
    until the final half-second hold, so no still pose leads on in two ways."""
    from acpl.sim.tasks import STEP_DT

    ep = record_episode(TeaEnv("pick-spoon", "train"), 1)
    assert ep["attrs"]["success"]
    c = ep["T_world_cmd"][: -int(round(0.5 / STEP_DT)) - 1]
    same = np.all(np.isclose(c[1:], c[:-1], atol=1e-9), axis=(1, 2))
    assert not same.any(), np.flatnonzero(same)


def test_a_held_grasp_turns_in_the_fingers_about_their_axis_and_shifts_along_them():
    """StartState.held_turn (reset option ``held_turn``): the held object starts turned by that
    angle about the tool's y-axis through the grasp point, still held; a sub-task that starts
    holding nothing refuses it."""
    from acpl.errors import InputError
    from acpl.geometry import axis_angle, invert_pose, rotation_angle
    from acpl.sim.objects import GRASP_SITES

    env = TeaEnv("pour-tea", "train", start="home")
    poses = {}
    for deg in (0.0, 10.0):
        env.reset(seed=3, options={"held_turn": np.deg2rad(deg)})
        T_tool = env.world.robot.tool_pose()
        poses[deg] = invert_pose(T_tool) @ env.world.object_pose("teapot")
        gap = np.linalg.norm(env.world.site(GRASP_SITES["teapot"])[:3, 3] - T_tool[:3, 3])
        assert gap < 0.01 and env.world.touching("teapot", "panda0_")
        assert env.start.held_turn == pytest.approx(np.deg2rad(deg))
    R_turn = poses[10.0][:3, :3] @ poses[0.0][:3, :3].T
    assert np.rad2deg(rotation_angle(R_turn)) == pytest.approx(10.0, abs=1.5)
    assert np.rad2deg(rotation_angle(R_turn @ axis_angle(np.array([0.0, 1.0, 0.0]), np.deg2rad(-10.0)))) < 1.5
    # held_depth: the grasp point sits that much further towards the fingertips (the tool's z)
    env.reset(seed=3, options={"held_depth": 0.012})
    p_tool_grasp = (invert_pose(env.world.robot.tool_pose()) @ env.world.site(GRASP_SITES["teapot"]))[:3, 3]
    env.reset(seed=3)
    p_canonical = (invert_pose(env.world.robot.tool_pose()) @ env.world.site(GRASP_SITES["teapot"]))[:3, 3]
    assert (p_tool_grasp - p_canonical)[2] == pytest.approx(0.012, abs=0.003)
    assert env.world.touching("teapot", "panda0_")
    with pytest.raises(InputError, match="held_turn 0.1 needs .* rotate-grasp-cup starts with nothing in the gripper"):
        TeaEnv("rotate-grasp-cup", "train").reset(seed=0, options={"held_turn": 0.1})


def test_a_held_spoon_tilts_about_the_tools_x_axis_and_its_bowl_swings_sideways():
    """StartState.held_tilt (reset option ``held_tilt``): the held object starts turned by that angle
    about the tool's x-axis through the grasp point, still held: the spoon's bowl, 10 cm along the
    handle and 7 cm below it, swings along the tool's y."""
    from acpl.geometry import axis_angle, invert_pose, rotation_angle
    from acpl.sim.objects import GRASP_SITES

    env = TeaEnv("stir-spoon", "train", start="home")
    seen = {}
    for deg in (0.0, 10.0):
        env.reset(seed=3, options={"held_tilt": np.deg2rad(deg)})
        T_tool = env.world.robot.tool_pose()
        seen[deg] = (invert_pose(T_tool) @ env.world.object_pose("spoon"), invert_pose(T_tool) @ env.world.site("spoon/bowl"))
        assert np.linalg.norm(env.world.site(GRASP_SITES["spoon"])[:3, 3] - T_tool[:3, 3]) < 0.01
        assert env.world.touching("spoon", "panda0_") and env.start.held_tilt == pytest.approx(np.deg2rad(deg))
    R_tilt = seen[10.0][0][:3, :3] @ seen[0.0][0][:3, :3].T
    assert np.rad2deg(rotation_angle(R_tilt)) == pytest.approx(10.0, abs=1.5)
    assert np.rad2deg(rotation_angle(R_tilt @ axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(-10.0)))) < 1.5
    shift = (seen[10.0][1] - seen[0.0][1])[:3, 3]
    assert shift[1] == pytest.approx(-np.sin(np.deg2rad(10.0)) * seen[0.0][1][2, 3], abs=0.003)


def test_held_turns_and_depths_spread_over_their_range_one_in_each_part():
    from acpl.collect import held_depths, held_turns
    from acpl.errors import InputError

    turns = np.rad2deg(held_turns((0.0, 12.0), 10, 0))
    assert sorted(np.floor(turns / 1.2).astype(int).tolist()) == list(range(10))  # one in each tenth
    assert list(np.argsort(turns)) != list(range(10))  # not in episode order (the yaws are)
    assert held_turns((0.0, 12.0), 10, 0) == held_turns((0.0, 12.0), 10, 0)
    assert held_turns(None, 3, 0) == [0.0, 0.0, 0.0]
    depths = np.array(held_depths((0.0, 15.0), 10, 0)) * 1000
    assert sorted(np.floor(depths / 1.5).astype(int).tolist()) == list(range(10))
    assert list(np.argsort(depths)) != list(np.argsort(turns))  # an order of its own
    for bad in [(5.0, 5.0), (12.0, 0.0), (0.0, 90.0), (0.0, float("nan"))]:
        with pytest.raises(InputError, match=r"a held object's turn \(degrees\) range must be two finite numbers"):
            held_turns(bad, 10, 0)


def test_a_collect_follows_the_sub_tasks_declared_grasps_and_sites(tmp_path):
    """By default acpl collect spreads a held object's grasps over the sub-task's declared ranges
    (SubTask.held_turn, held_depth) and records its tool and held sites, which PolicyConfig's 'declared'
    tool_site and held_site then take; None gives the canonical grasp, and a sub-task declaring none
    shows none."""
    from acpl.policy import PolicyConfig, PolicyConfigError, resolve_config, state_dim

    pour = get_task("pour-tea")  # the spout is the pour's tool (session 37), and nothing is shown beside it
    assert pour.held_turn is not None and pour.held_depth is not None
    assert pour.tool_site == "teapot/spout" and pour.held_site is None
    summary = collect("pour-tea", 2, "train", 0, str(tmp_path / "varied"), progress=False)
    assert summary["held_turn_deg"] == list(pour.held_turn) and summary["held_depth_mm"] == list(pour.held_depth)
    assert "held_tilt_deg" not in summary  # the pour declares no tilt
    eps = load_store(str(tmp_path / "varied"))
    for ep in eps:
        assert pour.held_turn[0] <= ep.attrs["held_turn_deg"] <= pour.held_turn[1]
        assert pour.held_depth[0] <= ep.attrs["held_depth_mm"] <= pour.held_depth[1]
        assert ep.attrs["tool_site"] == "teapot/spout" and ep.attrs["held_site"] is None
    assert len({ep.attrs["held_depth_mm"] for ep in eps}) == 2  # spread, not one value
    cfg = resolve_config(PolicyConfig(), eps)
    assert cfg.tool_site == "teapot/spout" and cfg.held_site is None
    assert state_dim(cfg) == state_dim(PolicyConfig(held_site=None, tool_site=None))  # a tool site is the tool's pose: no entries more
    assert resolve_config(PolicyConfig(tool_site=None), eps).tool_site is None  # chosen beats declared
    assert resolve_config(PolicyConfig(held_site="teapot/spout"), eps).held_site == "teapot/spout"
    for key in ("tool_site", "held_site"):
        with pytest.raises(PolicyConfigError, match=f"{key} .declared. takes the site a recording declares"):
            state_dim(PolicyConfig(**{k: None for k in ("tool_site", "held_site") if k != key}))
    canonical = collect("pour-tea", 1, "train", 0, str(tmp_path / "canonical"), progress=False,
                        held_turn=None, held_depth=None)
    assert "held_turn_deg" not in canonical
    (ep,) = load_store(str(tmp_path / "canonical"))
    assert ep.attrs["held_turn_deg"] == 0.0 and ep.attrs["held_depth_mm"] == 0.0
    collect("place-cup-on-saucer", 1, "train", 0, str(tmp_path / "cup"), progress=False)
    cup = resolve_config(PolicyConfig(), load_store(str(tmp_path / "cup")))
    assert cup.held_site is None and cup.tool_site is None
    stir = get_task("stir-spoon")  # the spoon's grasps tilt (its bowl swings sideways); the bowl is its tool, and shown
    assert stir.held_tilt is not None and stir.held_turn is None and stir.held_site == stir.tool_site == "spoon/bowl"
    from acpl.collect import CANONICAL_GRASP  # what acpl reproduce's paper setting collects with

    one = collect("stir-spoon", 1, "train", 0, str(tmp_path / "stir"), progress=False, **CANONICAL_GRASP)
    (ep,) = load_store(str(tmp_path / "stir"))
    cfg = resolve_config(PolicyConfig(), [ep])
    assert (cfg.held_site, cfg.tool_site) == ("spoon/bowl", "spoon/bowl")
    assert state_dim(cfg) == state_dim(PolicyConfig(held_site=None, tool_site=None)) + 9  # the held site's entries
    assert not any(k in one for k in ("held_turn_deg", "held_tilt_deg", "held_depth_mm"))
    assert ep.attrs["held_tilt_deg"] == 0.0 and ep.attrs["held_depth_mm"] == 0.0


def test_a_push_that_dwells_stays_still_where_it_stopped_before_it_backs_away(monkeypatch):
    """RotateGraspDemo.DWELL (session 25's still stop): the push's commands hold still DWELL s longer before
    the fingers open for the grasp, and the demonstration still succeeds; by default (0) there is no such hold."""
    from acpl.sim.demo import RotateGraspDemo

    def still_before_the_grasp(ep):
        p, g = ep["T_world_cmd"][:, :3, 3], ep["gripper_cmd"]
        first_open = int(np.argmax(g < 0.5))
        return int((np.linalg.norm(np.diff(p[:first_open + 1], axis=0), axis=1) < 1e-9).sum())

    assert RotateGraspDemo.DWELL == 0.0
    base = record_episode(TeaEnv("rotate-grasp-cup", "train"), seed=2, quantile=0.95)
    monkeypatch.setattr(RotateGraspDemo, "DWELL", 0.8)
    dwell = record_episode(TeaEnv("rotate-grasp-cup", "train"), seed=2, quantile=0.95)
    assert base["attrs"]["success"] and dwell["attrs"]["success"]
    assert still_before_the_grasp(dwell) - still_before_the_grasp(base) >= 7


def test_repose_brings_the_arm_to_the_posture_of_a_start_from_home():
    """The 7-joint arm reaches the pre-pose in many postures. From another one (joints 1 and 3
    turned 15 deg, the tool where it was), an approach with ``repose`` ends in the posture a
    start from home has there, the tool kept at the pre-pose; without, the arm stays as it was;
    a repose whose joint path would move the tool too far is not made."""
    import mujoco

    import acpl.sim.env as E

    env = TeaEnv("rotate-grasp-teapot", "ood")
    env.reset(seed=200000)
    robot = env.world.robot
    T_pre = robot.tool_pose()
    q_home = robot.home_posture(T_pre)
    q_other = robot.solve_ik(T_pre, q_home + np.array([0.5, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0]), 300)

    def put(q):
        robot.data.qpos[robot.qadr] = q
        robot.data.qvel[:] = 0.0
        robot.data.ctrl[:7] = q
        mujoco.mj_forward(robot.model, robot.data)
        env.cmd = robot.tool_pose()

    put(q_other)
    assert np.linalg.norm(robot.tool_pose()[:3, 3] - T_pre[:3, 3]) < 1e-4
    assert np.max(np.abs(np.rad2deg(q_other - q_home))) > 10.0
    assert robot.joint_path_deviation(q_home, T_pre) < 0.01
    env.begin(env.task, repose=True)
    assert env.reposed == pytest.approx(np.max(np.abs(q_other - q_home)), abs=0.01)
    assert np.max(np.abs(np.rad2deg(robot.q - q_home))) < 4.0
    assert np.linalg.norm(robot.tool_pose()[:3, 3] - T_pre[:3, 3]) < 0.003
    assert env.steps == env.approach_steps > E.APPROACH_SETTLE
    put(q_other)
    env.begin(env.task)
    assert env.reposed is None and np.max(np.abs(np.rad2deg(robot.q - q_other))) < 1.0
    put(q_other)
    E.REPOSE_MAX_DEVIATION, kept = 0.0, E.REPOSE_MAX_DEVIATION
    try:
        env.begin(env.task, repose=True)
    finally:
        E.REPOSE_MAX_DEVIATION = kept
    assert env.reposed is None and np.max(np.abs(np.rad2deg(robot.q - q_other))) < 1.0


def _stir_count(offsets_m):
    """StirSpoon.track over bowl offsets (x, y from the cup's axis, m) with the bowl inside the cup."""
    task = get_task("stir-spoon")
    env = TeaEnv(task, "train")
    env.reset(seed=0)
    w = env.world
    rim = w.site("cup/rim")[:3, 3]
    memo = {}
    for d in offsets_m:
        _put_bowl(w, rim[:2] + np.asarray(d), rim[2] - 0.04)
        task.track(w, memo)
    return memo


def test_a_bowl_jumping_about_inside_the_cup_is_not_a_stir():
    """Session 39: random jumps inside the cup summed a revolution as a random walk; a jump turns the count
    back to zero. Three hundred uniform draws over the cup's floor (a 30 s episode) never count one."""
    rng = np.random.default_rng(0)
    r, a = rng.uniform(0.006, 0.03, 300), rng.uniform(-np.pi, np.pi, 300)
    memo = _stir_count(np.stack([r * np.cos(a), r * np.sin(a)], axis=1))
    assert not memo.get("stirred")
    # the same count as before session 39 (every step's change summed) makes a revolution of these draws
    steps = np.angle(np.exp(1j * np.diff(a)))
    assert np.abs(np.cumsum(steps)).max() >= 2 * np.pi


def test_a_stir_that_turns_back_starts_its_count_again():
    """0.9 of a turn, back by 0.6 rad, then 0.9 more: no revolution in one sense (the old sum had 1.7 turns less
    0.6 rad); a turn back of 0.3 rad within a stir does not stop its count."""
    def circle(a0, a1, n):
        a = np.linspace(a0, a1, n)
        return list(0.012 * np.stack([np.cos(a), np.sin(a)], axis=1))

    t = 2 * np.pi * 0.9
    back = _stir_count(circle(0, t, 50) + circle(t, t - 0.6, 6) + circle(t - 0.6, 2 * t - 0.6, 50))
    assert not back.get("stirred")
    small = _stir_count(circle(0, t, 50) + circle(t, t - 0.3, 3) + circle(t - 0.3, t + 1.0, 10))
    assert small.get("stirred")
