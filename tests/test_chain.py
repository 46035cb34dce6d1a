"""Chaining sub-policies by self-progress: composition starts, hand-over, failures."""

import numpy as np
import pytest

from acpl import frames as F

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
    # the cup's grasp as the placing sub-policy takes over: its handle in the hand, within a finger's width
    assert [t for t, _ in r.in_hand] == ["place-cup-on-saucer"]
    assert np.linalg.norm(r.in_hand[0][1][:3, 3]) < 0.02


def test_a_chain_sees_every_sub_task_through_one_tracker():
    """perception="aruco": stickers on all the composition's objects, one tracker through the
    chain, and each sub-task's affordance frame is the tracker's estimate (mm off the truth)."""
    from acpl.perception.tracking import ArucoTracker, pose_error

    env = make_env("cup-rearrangement", "train", perception="aruco")
    assert isinstance(env.tracker, ArucoTracker)
    errors: dict[str, list[float]] = {}

    def compare(e, task):
        seen = e.observation()["T_world_afford"]
        if seen is not None:
            errors.setdefault(task, []).append(pose_error(seen, e.world.site(e.task.afford))[0])

    policies = [ScriptedPolicy(env, t, seed=2) for t in COMPOSITIONS["cup-rearrangement"]]
    run_chain(env, "cup-rearrangement", policies, seed=2, on_step=compare)
    assert sorted(errors) == sorted(COMPOSITIONS["cup-rearrangement"])
    for task, mm in errors.items():
        # estimated, not read from the simulator: a handle's frame from the cup's sticker is 2-10 mm off here
        assert 0.0 < np.median(mm) < 12.0, (task, np.median(mm))
    env.tracker.close()
    with pytest.raises(ValueError, match="give an environment or a perception"):
        evaluate_chain("cup-rearrangement", policies, "train", 1, 0, env=env, perception="aruco")
    with pytest.raises(ValueError, match="unknown perception 'sonar'"):
        make_env("cup-rearrangement", "train", perception="sonar")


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
        cfg = PolicyConfig(frame="oriented", down_dims=(8, 16), step_embed_dim=8, groups=4, held_site=None, tool_site=None)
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
    ep = out["per_episode"][0]
    assert len(ep["segment_steps"]) == len(ep["reached"]) == 2 and min(ep["segment_steps"]) > 0
    grasp = ep["in_hand"]["place-cup-on-saucer"]  # where the pushed and grasped cup sits in the hand, stored plainly
    assert list(ep["in_hand"]) == ["place-cup-on-saucer"] and len(grasp["p_mm"]) == len(grasp["rotvec_deg"]) == 3
    assert np.linalg.norm(grasp["p_mm"]) < 20.0


def _tiny_policy(task, arm="kitchen", start_mode="approach"):
    from acpl.data import Normaliser
    from acpl.policy import DiffusionPolicy, PolicyConfig

    cfg = PolicyConfig(frame="oriented", down_dims=(8, 16), step_embed_dim=8, groups=4, held_site=None, tool_site=None)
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


class _SpikePolicy(HoldPolicy):
    """Holds still; its first ``spike`` actions of every chunk predict progress 1, the rest 0."""

    def __init__(self, env, spike: int):
        super().__init__(env, gripper=0.0)
        self.spike = spike

    def predict(self, states, seed=None):
        chunk = super().predict(states, seed)
        chunk[: self.spike, -1] = 1.0  # the progress entry (ActionLayout.PROGRESS, the last)
        return chunk


@pytest.mark.parametrize("spike, hold, handed_over_at", [(1, 1, 1), (1, 2, None), (2, 2, 2), (3, 8, None)])
def test_a_hold_needs_that_many_actions_in_a_row_past_the_threshold(spike, hold, handed_over_at):
    from acpl.frames import ActionLayout
    from acpl.runtime import run_policy

    assert ActionLayout.PROGRESS == 10
    env = make_env("cup-rearrangement", "train")
    env.reset(seed=0)
    r = run_policy(env, _SpikePolicy(env, spike), seed=0, reset=False, max_steps=24, progress_stop=0.9,
                   progress_hold=hold, stop_on_success=False)
    if handed_over_at is None:
        assert not r.handed_over and len(r.progress) == 24
    else:
        assert r.handed_over and len(r.progress) == handed_over_at  # executed actions


class _SlowingPolicy(HoldPolicy):
    """Predicts progress 1 throughout; for its first ``moving`` chunks each target steps 1 cm along x
    from the last (the tool still on its way), then it holds still."""

    def __init__(self, env, moving: int):
        super().__init__(env, gripper=0.0)
        self.moving, self.chunks = moving, 0

    def predict(self, states, seed=None):
        from acpl.frames import ActionLayout

        T = np.repeat(self.env.cmd[None], self.cfg.horizon, axis=0)
        if self.chunks < self.moving:
            T[:, 0, 3] += 0.01 * np.arange(1, self.cfg.horizon + 1)
        self.chunks += 1
        chunk = F.encode_action(np.eye(4), T, np.zeros(self.cfg.horizon), np.ones(self.cfg.horizon))
        assert chunk.shape[1] == ActionLayout.PROGRESS + 1
        return chunk


@pytest.mark.parametrize("rest, handed_over_at", [(None, 8), (0.005, 23), (0.2, 8)])
def test_a_rest_makes_the_hand_over_wait_until_the_tool_stops(rest, handed_over_at):
    """Past its threshold from the first action, a sub-policy that moves 1 cm a step for two
    chunks hands over after one chunk by the hold alone, and with a 5 mm rest only once eight
    executed targets in a row stand still (the moving chunk's last, where the still third chunk
    holds, and seven of the third's); a rest wider than its motion does not wait."""
    from acpl.runtime import run_policy

    env = make_env("cup-rearrangement", "train")
    env.reset(seed=0)
    r = run_policy(env, _SlowingPolicy(env, moving=2), seed=0, reset=False, max_steps=40, progress_stop=0.9,
                   progress_hold=8, stop_on_success=False, progress_rest=rest)
    assert r.handed_over and len(r.progress) == handed_over_at


def test_a_delay_runs_the_sub_policy_that_many_actions_past_the_hold():
    """Past its threshold from the first action, a still sub-policy meets the hold of 8 at its
    eighth action; with a delay of 5 it hands over at its thirteenth."""
    from acpl.runtime import run_policy

    env = make_env("cup-rearrangement", "train")
    env.reset(seed=0)
    r = run_policy(env, _SlowingPolicy(env, moving=0), seed=0, reset=False, max_steps=40, progress_stop=0.9,
                   progress_hold=8, stop_on_success=False, progress_delay=5)
    assert r.handed_over and len(r.progress) == 13
    env.reset(seed=0)  # a delay that runs into the step budget still hands over: the condition was met
    r = run_policy(env, _SlowingPolicy(env, moving=0), seed=0, reset=False, max_steps=10, progress_stop=0.9,
                   progress_hold=8, stop_on_success=False, progress_delay=5)
    assert r.handed_over and len(r.progress) == 10 and r.outcome.failure is None


class _SawtoothPolicy(HoldPolicy):
    """Holds still; each chunk's predicted progress rises 0.01 an action from 0.88 (executed: 0.88 ... 0.95),
    as a learnt chunk's does once its sub-task is done."""

    def predict(self, states, seed=None):
        T = np.repeat(self.env.cmd[None], self.cfg.horizon, axis=0)
        return F.encode_action(np.eye(4), T, np.zeros(self.cfg.horizon), 0.88 + 0.01 * np.arange(self.cfg.horizon))


@pytest.mark.parametrize("margin, handed_over_at", [(0.0, None), (0.05, 10), (0.01, None)])
def test_a_margin_lets_the_hold_ride_a_chunks_sawtooth(margin, handed_over_at):
    """Against a threshold of 0.9, no eight executed actions in a row of the sawtooth pass (each chunk
    starts at 0.88); with a margin of 0.05 the hold starts at the chunk's third action (0.90) and its
    next seven need only 0.85, met at the tenth; a margin of 0.01 still drops at each chunk's first."""
    from acpl.runtime import run_policy

    env = make_env("cup-rearrangement", "train")
    env.reset(seed=0)
    policy = _SawtoothPolicy(env, gripper=0.0)
    assert policy.cfg.n_action_steps == 8
    r = run_policy(env, policy, seed=0, reset=False, max_steps=40, progress_stop=0.9, progress_hold=8,
                   stop_on_success=False, progress_margin=margin)
    assert r.handed_over == (handed_over_at is not None)
    assert len(r.progress) == (handed_over_at or 40)


def test_at_rest_needs_every_target_near_the_first_with_one_gripper_command():
    from acpl.runtime import at_rest

    still = [(np.array([0.5, 0.0, 0.2]) + [0.001 * i, 0, 0], 1.0) for i in range(8)]
    assert at_rest(still, 0.008) and not at_rest(still, 0.005)
    assert not at_rest(still[:-1] + [(still[-1][0], 0.0)], 0.01)  # the gripper changed
    assert not at_rest([], 0.01)


def test_oracle_hand_over_chains_sub_policies_whose_progress_never_passes():
    """A scripted chain whose thresholds cannot be reached hands over under the oracle rule
    (the simulator's success check) and stalls under the progress rule, naming the sub-task."""
    from acpl.chain import Handover

    env = make_env("cup-rearrangement", "train")

    def scripted():
        pols = [ScriptedPolicy(env, t, seed=2) for t in COMPOSITIONS["cup-rearrangement"]]
        for p in pols:
            p.progress_threshold = 1.5  # progress is at most 1
        return pols

    r = run_chain(env, "cup-rearrangement", scripted(), seed=2, handover=Handover("oracle"))
    assert r.success and r.done == list(COMPOSITIONS["cup-rearrangement"]), r.failure
    r = run_chain(env, "cup-rearrangement", scripted(), seed=2)
    assert not r.success and r.reason == "no_hand_over@rotate-grasp-cup"  # done, never said so


def test_the_default_hand_over_holds_one_chunk_then_two_more_and_the_papers_rule_stays_available():
    from acpl.chain import DEFAULT_DELAY, DEFAULT_HOLD, DEFAULT_MARGIN, PAPER_DELAY, PAPER_HOLD, PAPER_MARGIN, Handover

    assert Handover().hold == DEFAULT_HOLD == 8 and Handover().delay == DEFAULT_DELAY == 16
    assert Handover().margin == DEFAULT_MARGIN == 0.05 and Handover().describe() == "progress x8 margin 0.05 +16 lift"
    paper = Handover(hold=PAPER_HOLD, delay=PAPER_DELAY)
    assert paper.describe() == "progress" and (PAPER_HOLD, PAPER_DELAY, PAPER_MARGIN) == (1, 0, 0.0)
    assert paper.margin == PAPER_MARGIN  # a hold of one action leaves a margin nothing to act on
    assert Handover(hold=PAPER_HOLD).delay == DEFAULT_DELAY  # only the delay given is the delay run
    # the oracle takes no hold, no delay and no margin, so it is not given the default's
    assert (Handover("oracle").hold, Handover("oracle").delay, Handover("oracle").margin) == (1, 0, 0.0)
    assert Handover(rest=0.005, delay=0, margin=0, repose=False, lift=False).describe() == "progress x8 rest 5 mm"
    assert Handover().rest is None
    assert Handover("done").delay == DEFAULT_DELAY and Handover("done").margin == DEFAULT_MARGIN
    assert Handover(margin=0.1).describe() == "progress x8 margin 0.1 +16 lift" and Handover(margin=0).margin == 0.0


def test_the_repose_is_an_option_and_never_the_papers_rule():
    from acpl.chain import DEFAULT_REPOSE, PAPER_REPOSE, Handover

    assert Handover().repose is DEFAULT_REPOSE is False and Handover("done").repose is False
    assert Handover(hold=1, delay=0).repose is PAPER_REPOSE is False
    assert Handover(repose=True, lift=False).describe() == "progress x8 margin 0.05 +16 repose"
    assert Handover(hold=1, delay=0, repose=True).describe() == "progress repose"  # only where asked
    assert Handover("oracle", repose=True, lift=False).describe() == "oracle repose"
    assert Handover("oracle", lift=False).describe() == "oracle"
    with pytest.raises(ValueError, match="hand-over repose must be true or false, got 'yes'"):
        Handover(repose="yes")


def test_the_lift_is_the_default_and_never_the_papers_rule():
    from acpl.chain import DEFAULT_LIFT, PAPER_LIFT, Handover

    assert Handover().lift is DEFAULT_LIFT is True and Handover(hold=1, delay=0).lift is PAPER_LIFT is False
    assert Handover("done").lift is True and Handover("oracle").lift is True  # how a sub-task starts, not when
    assert Handover(lift=False).describe() == "progress x8 margin 0.05 +16"
    assert Handover(repose=True).describe() == "progress x8 margin 0.05 +16 repose lift"
    assert Handover(hold=1, delay=0, lift=True).describe() == "progress lift"  # only where asked
    assert Handover("oracle").describe() == "oracle lift"
    with pytest.raises(ValueError, match="hand-over lift must be true or false, got 1"):
        Handover(lift=1)


@pytest.mark.parametrize("kw, match", [
    (dict(rule="clock"), "hand-over rule 'clock' is not one of progress, done, oracle"),
    (dict(hold=0), "at least 1, got 0"),
    (dict(hold=2.5), "whole number"),
    (dict(rule="oracle", hold=3), "oracle hand-over takes no hold"),
    (dict(rest=0.0), "rest must be a distance in metres, above 0 and below 1, got 0.0"),
    (dict(rest="5mm"), "got '5mm'"),
    (dict(rule="oracle", rest=0.005), "oracle hand-over takes no rest"),
    (dict(delay=-1), "delay must be a whole number of actions, 0 or more, got -1"),
    (dict(rule="oracle", delay=8), "oracle hand-over takes no delay"),
    (dict(margin=1.0), "margin must be a progress level, 0 or more and below 1, got 1.0"),
    (dict(margin="0.05"), "got '0.05'"),
    (dict(rule="oracle", margin=0.05), "oracle hand-over takes no margin"),
])
def test_hand_over_rule_names_the_bad_setting(kw, match):
    from acpl.chain import Handover

    with pytest.raises(ValueError, match=match):
        Handover(**kw)
