"""Chaining sub-policies by self-progress: composition starts, hand-over, failures."""

import numpy as np
import pytest

from acpl.chain import (COMPOSITIONS, FOOTPRINT, check_chain, composition_objects, evaluate_chain, load_chain, make_env,
                        run_chain, sample_start)
from acpl.runtime import HoldPolicy, ScriptedPolicy
from acpl.sim.tasks import OOD_MIN_DISTANCE, TABLE_LAYOUT


@pytest.mark.parametrize("name", list(COMPOSITIONS))
def test_composition_start_places_every_object(name):
    rng = np.random.default_rng(0)
    for split in ("train", "ood"):
        start = sample_start(name, split, rng)
        on_table = [o for o in composition_objects(name) if o != "spoon"]
        assert sorted(start.objects) == sorted(on_table)
        assert start.held is None and start.gripper == 0.0
        if "spoon" in composition_objects(name):
            assert "spoon" in start.poses


def test_ood_composition_varies_relative_placements_without_overlap():
    rng = np.random.default_rng(1)
    gaps = []
    for _ in range(30):
        objs = sample_start("serve-tea", "ood", rng).objects
        xy = {o: np.array(v[:2]) for o, v in objs.items()}
        for o, p in xy.items():
            nominal = TABLE_LAYOUT[o]
            assert np.linalg.norm(p - nominal) >= OOD_MIN_DISTANCE
            for k, q in xy.items():
                if k != o:
                    assert np.linalg.norm(p - q) >= FOOTPRINT[o] + FOOTPRINT[k]
        gaps.append(xy["saucer"] - xy["cup"])
    assert np.std(np.array(gaps), axis=0).min() > 0.03  # the cup-to-saucer offset varies


def test_unknown_composition_is_named():
    with pytest.raises(ValueError, match="unknown composition 'tea-party'"):
        sample_start("tea-party", "train", np.random.default_rng(0))


def test_scripted_chain_completes_by_itself():
    """Two scripted sub-policies hand over on their own progress; no key press."""
    env = make_env("cup-rearrangement", "train")
    policies = [ScriptedPolicy(env, t, seed=2) for t in COMPOSITIONS["cup-rearrangement"]]
    r = run_chain(env, "cup-rearrangement", policies, seed=2)
    assert r.success, r.failure
    assert r.reached == r.done == list(COMPOSITIONS["cup-rearrangement"])


def test_stuck_sub_policy_ends_the_episode_naming_it():
    env = make_env("cup-rearrangement", "train")
    policies = [HoldPolicy(env, gripper=0.0), HoldPolicy(env, gripper=1.0)]
    r = run_chain(env, "cup-rearrangement", policies, seed=0)
    assert not r.success
    assert r.failure == "out_of_distribution@rotate-grasp-cup" and r.reason == "timed_out@rotate-grasp-cup"
    assert r.reached == ["rotate-grasp-cup"] and r.done == []


def test_thresholds_load_from_checkpoints(tmp_path):
    from acpl.data import Normaliser
    from acpl.policy import DiffusionPolicy, PolicyConfig

    for task, thr in zip(COMPOSITIONS["cup-rearrangement"], (0.83, 0.91)):
        cfg = PolicyConfig(frame="oriented", down_dims=(8, 16), step_embed_dim=8, groups=4)
        norm = Normaliser(np.zeros(16), np.ones(16))
        pol = DiffusionPolicy(cfg, norm, Normaliser(np.zeros(11), np.ones(11)))
        pol.progress_threshold, pol.task = thr, task
        pol.save(str(tmp_path / task / "oriented"))
    loaded = load_chain(str(tmp_path), "cup-rearrangement")
    assert [p.progress_threshold for p in loaded] == [0.83, 0.91]
    with pytest.raises(FileNotFoundError, match="global"):
        load_chain(str(tmp_path), "cup-rearrangement", frame="global")


def test_evaluate_chain_reports_reach_rates():
    env = make_env("cup-rearrangement", "train")
    policies = [ScriptedPolicy(env, "rotate-grasp-cup", seed=0), HoldPolicy(env, gripper=1.0)]
    policies[1].progress_threshold = 0.9
    out = evaluate_chain("cup-rearrangement", policies, "train", 1, seed=0, progress=False, env=env)
    assert out["success_rate"] == 0.0
    assert out["reach_rate"] == {"rotate-grasp-cup": 1.0, "place-cup-on-saucer": 1.0}
    assert out["done_rate"]["rotate-grasp-cup"] == 1.0
    assert out["failures"] == {"out_of_distribution@place-cup-on-saucer": 1}


def _tiny_policy(task, arm="kitchen", start_mode="approach"):
    from acpl.data import Normaliser
    from acpl.policy import DiffusionPolicy, PolicyConfig

    cfg = PolicyConfig(frame="oriented", down_dims=(8, 16), step_embed_dim=8, groups=4)
    pol = DiffusionPolicy(cfg, Normaliser(np.zeros(16), np.ones(16)), Normaliser(np.zeros(11), np.ones(11)))
    pol.task, pol.arm, pol.start_mode = task, arm, start_mode
    return pol


def test_chain_refuses_policies_that_do_not_fit():
    tasks = COMPOSITIONS["cup-rearrangement"]
    assert check_chain("cup-rearrangement", [_tiny_policy(t) for t in tasks]) == tasks
    with pytest.raises(ValueError, match="'place-cup-on-saucer' was given a policy trained on 'rotate-grasp-cup'"):
        check_chain("cup-rearrangement", [_tiny_policy(tasks[0]), _tiny_policy(tasks[0])])
    with pytest.raises(ValueError, match=r"mix arms \(rotate-grasp-cup: kitchen, place-cup-on-saucer: stiff\)"):
        check_chain("cup-rearrangement", [_tiny_policy(tasks[0]), _tiny_policy(tasks[1], arm="stiff")])
    with pytest.raises(ValueError, match="mix start modes"):
        check_chain("cup-rearrangement", [_tiny_policy(tasks[0]), _tiny_policy(tasks[1], start_mode="home")])
    env = make_env("cup-rearrangement", "train", arm="stiff")
    with pytest.raises(ValueError, match="the environment: stiff, rotate-grasp-cup: kitchen"):
        run_chain(env, "cup-rearrangement", [_tiny_policy(t) for t in tasks], seed=0)
    with pytest.raises(ValueError, match="has 2 sub-tasks, got 1"):
        check_chain("cup-rearrangement", [_tiny_policy(tasks[0])])
