"""Simulation benchmark: splits, success predicates, scripted demonstrations, recording."""

import json
import os

import numpy as np
import pytest

from acpl.collect import collect, record_episode
from acpl.data import DatasetError, load_store
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import OOD_MIN_DISTANCE, TASKS, get_task
from acpl.sim.world import World


@pytest.fixture(scope="module")
def world():
    return World()


@pytest.mark.parametrize("name", list(TASKS))
def test_ood_placements_avoid_the_training_place(name):
    """Fig. 7: OOD starts put the object at least 8 cm from the training place."""
    task = get_task(name)
    rng = np.random.default_rng(0)
    for _ in range(200):
        start = task.sample_start("ood", rng)
        obj = "cup" if name == "rotate-grasp-cup" else "saucer"
        xy = np.array(start.objects[obj][:2])
        assert np.linalg.norm(xy - np.array(task.nominal)) >= OOD_MIN_DISTANCE


@pytest.mark.parametrize("name", list(TASKS))
def test_train_placements_stay_at_the_nominal_place(name):
    """Fig. 3/7: training starts rotate the object in place (a few mm of jitter)."""
    task = get_task(name)
    rng = np.random.default_rng(1)
    obj = "cup" if name == "rotate-grasp-cup" else "saucer"
    for _ in range(50):
        xy = np.array(task.sample_start("train", rng).objects[obj][:2])
        assert np.linalg.norm(xy - np.array(task.nominal)) < 0.01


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
def test_scripted_demo_succeeds_and_idle_robot_fails(name, world):
    """Each success predicate accepts a scripted demonstration and rejects a robot
    that holds still until the time limit."""
    env = TeaEnv(name, "train", world=world)
    ep = record_episode(env, seed=3)
    assert ep["attrs"]["success"], f"demonstration of {name} failed: {ep['attrs']['failure']}"
    env.reset(seed=3)
    T0 = env.world.robot.tool_pose()
    grip = env.start.gripper
    for _ in range(30):
        env.step_pose(T0, grip)
    assert not env.task.success(env.world)
    env.steps = int(env.task.time_limit / 0.1)
    assert env.outcome().failure == "out_of_distribution"


def test_collect_writes_store_and_summary(tmp_path):
    out = str(tmp_path / "demos")
    summary = collect("place-cup-on-saucer", 2, "train", 7, out, progress=False)
    with open(os.path.join(out, "summary.json")) as f:
        on_disk = json.load(f)
    assert on_disk == summary
    assert set(summary) == {"task", "split", "episodes", "seed", "success_rate"}
    eps = load_store(out)
    assert len(eps) == 2 and eps[0].attrs["seed"] == 7
    assert eps[0].T_world_tool.shape[1:] == (4, 4)
    assert eps[0].progress[0] == 0.0 and eps[0].progress[-1] == 1.0
    assert not os.path.exists(out + ".partial")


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
