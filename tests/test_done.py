"""The done detector: whether a sub-task is done from its state history, not from the clock."""

import os

import numpy as np
import pytest

from acpl import done as D
from acpl.data import make_episode, write_store
from acpl.errors import InputError, MissingError
from acpl.geometry import make_pose, rot_z

LIFT = 0.06  # m the synthetic task lifts its object; done once it is 4 cm up


def lift_episode(seed: int, T: int = 50) -> dict:
    """Reach down to a handle (first 60% of the steps), close, lift it ``LIFT`` with the hand;
    the success predicate holds once the handle is 4 cm above where it started. ``T`` sets
    the speed: the same motion in more steps is a slower run of it."""
    rng = np.random.default_rng(seed)
    p_aff0 = np.array([0.5, 0.0, 0.05]) + rng.uniform(-0.02, 0.02, 3)
    R_aff = rot_z(rng.uniform(-1, 1))
    p0 = np.array([0.35, 0.0, 0.25])
    s = np.linspace(0, 1, T)
    reach, lift = np.clip(s / 0.6, 0, 1)[:, None], np.clip((s - 0.6) / 0.4, 0, 1)[:, None]
    up = np.array([0.0, 0.0, LIFT]) * lift
    p_tool = (1 - reach) * p0 + reach * p_aff0 + up
    T_tool = make_pose(np.broadcast_to(np.diag([1.0, -1.0, -1.0]), (T, 3, 3)), p_tool)
    T_aff = make_pose(np.broadcast_to(R_aff, (T, 3, 3)), p_aff0 + up)
    grip = (s >= 0.6).astype(float)
    success = (up[:, 2] >= 0.04).astype(float)
    return {"T_world_tool": T_tool, "T_world_afford": T_aff, "T_world_cmd": np.concatenate([T_tool[1:], T_tool[-1:]]),
            "gripper": grip, "gripper_cmd": grip, "progress": s, "success": success,
            "attrs": {"task": "synthetic-lift", "seed": seed, "success": True, "p_world_tool_start": p0.tolist(),
                      "p_world_reference": [0.0, 0.0, 0.0]}}


def episode(seed: int, T: int = 50):
    d = lift_episode(seed, T)
    return make_episode({k: v for k, v in d.items() if k != "attrs"}, d["attrs"], f"synthetic {seed}")


@pytest.fixture(scope="module")
def detector():
    return D.fit([episode(i) for i in range(4)], D.DoneConfig(steps=400))


def test_the_detector_reads_the_state_not_the_clock(detector):
    """Trained on runs of 50 steps, it says 'not done' all through a run three times slower
    until the lift, and 'done' once lifted: a clock would have called it done at step 50."""
    slow = episode(9, T=150)
    p = detector.probability(D.episode_features(slow, "oriented"))
    first = int(np.argmax(slow.success))
    assert first > 100  # the slow run is done long after the trained runs' length
    assert p[:first - 5].max() < 0.5, p[:first - 5].max()
    assert p[first + 5:].min() > 0.5, p[first + 5:].min()


def test_a_tracker_follows_a_segment_as_the_features_of_the_whole_episode(detector, tmp_path):
    ep = episode(7, T=60)
    tracker = detector.tracker(ep.anchor("oriented"))
    online = [tracker.update(ep.T_world_tool[t], ep.T_world_afford[t], ep.gripper[t]) for t in range(len(ep))]
    batch = detector.probability(D.episode_features(ep, "oriented"))
    np.testing.assert_allclose(online, batch, atol=1e-6)
    detector.save(str(tmp_path))
    np.testing.assert_allclose(D.load_detector(str(tmp_path)).probability(D.episode_features(ep, "oriented")), batch,
                               atol=1e-7)


def test_a_missing_or_broken_detector_is_named(tmp_path, detector):
    with pytest.raises(MissingError, match="holds no done detector.*acpl fit-done"):
        D.load_detector(str(tmp_path))
    detector.save(str(tmp_path))
    with open(tmp_path / D.WEIGHTS, "wb") as f:
        f.write(b"not safetensors")
    with pytest.raises(InputError, match="the done detector cannot be read"):
        D.load_detector(str(tmp_path))


@pytest.mark.parametrize("kw, match", [(dict(frame="tool"), "tool"), (dict(hidden=0), "hidden"),
                                       (dict(threshold=1.0), "strictly between 0 and 1"), (dict(noise=-1.0), "noise")])
def test_a_bad_detector_setting_is_named(kw, match):
    with pytest.raises(InputError, match=match):
        D.DoneConfig(**kw)


def test_demonstrations_without_a_per_step_success_cannot_teach_it():
    ep = episode(0)
    ep.success = None
    with pytest.raises(InputError, match="no per-step success record"):
        D.fit([ep], D.DoneConfig(steps=5))


class _Constant:
    """A detector stand-in whose P(done) is ``p`` after every step."""

    threshold = 0.5

    def __init__(self, p: float):
        self.p = p

    def tracker(self, anchor):
        p = self.p

        class T:
            def update(self, *a):
                return p
        return T()


@pytest.mark.parametrize("p, handed_over", [(1.0, True), (0.0, False)])
def test_with_a_detector_the_hand_over_follows_it_and_not_the_policys_progress(p, handed_over):
    from acpl.chain import make_env
    from acpl.runtime import HoldPolicy, run_policy

    class Done(HoldPolicy):  # predicts progress 1 on every action: the progress rule would hand over at once
        def predict(self, states, seed=None):
            chunk = super().predict(states, seed)
            chunk[:, -1] = 1.0
            return chunk

    env = make_env("cup-rearrangement", "train")
    env.reset(seed=0)
    r = run_policy(env, Done(env, gripper=0.0), seed=0, reset=False, max_steps=20, progress_stop=0.5, progress_hold=4,
                   stop_on_success=False, done_detector=_Constant(p))
    assert r.handed_over == handed_over
    assert len(r.done) == (4 if handed_over else 20) and set(r.done) == {p}


def test_the_done_hand_over_refuses_sub_policies_without_a_detector():
    from acpl.chain import Handover, make_env, run_chain
    from acpl.runtime import HoldPolicy

    env = make_env("cup-rearrangement", "train")
    policies = [HoldPolicy(env, gripper=0.0), HoldPolicy(env, gripper=1.0)]
    with pytest.raises(InputError, match="rotate-grasp-cup has no done detector.*acpl fit-done"):
        run_chain(env, "cup-rearrangement", policies, seed=0, handover=Handover("done"))
    assert Handover("done").hold == 8 and Handover("done").describe() == "done x8 margin 0.05 +16 lift"


def test_training_fits_the_detector_and_fit_done_refits_it(tmp_path):
    from acpl.cli import main
    from acpl.policy import PolicyConfig, load, train

    data = str(tmp_path / "lift")
    write_store(data, [lift_episode(i) for i in range(3)], {"task": "synthetic-lift"})
    ck = str(tmp_path / "ck")
    cfg = PolicyConfig(frame="oriented", steps=30, down_dims=(16, 32), step_embed_dim=16, groups=4, batch_size=32,
                       warmup_steps=5, noise_copies=1, save_every=30, plateau_restarts=0, val_fraction=0.0)
    hist = train(data, cfg, ck, progress=False)
    assert hist["done_detector"]["steps"] == 30  # as many steps as the policy, at most DoneConfig.steps
    pol = load(ck)
    assert pol.done_detector is not None and pol.done_detector.cfg.frame == "oriented"
    os.remove(os.path.join(ck, D.SETTINGS))
    assert load(ck).done_detector is None
    assert main(["fit-done", ck, data]) == 0
    assert load(ck).done_detector is not None
