"""The closed loop on robots other than the simulator (acpl.interface, acpl.replay)."""

import numpy as np
import pytest
from test_policy import TINY, synthetic_episode

from acpl.data import load_store, write_store
from acpl.outcome import Reason
from acpl.policy import PolicyConfig, load, train
from acpl.replay import ReplayPerception, ReplayRobot, dry_run
from acpl.runtime import HOLD_AFTER, LOST_TIMEOUT, ReplayPolicy, SafetyFilter, drive


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("ep") / "d")
    write_store(path, [synthetic_episode(i, T=40) for i in range(3)], {})
    return load_store(path)


def test_replaying_commands_on_a_replay_robot_reproduces_them(episode):
    """The loop's encode -> policy -> decode -> safety filter path, on a robot that is
    not the simulator: a policy that replays the recorded commands sends them unchanged."""
    ep = episode[0]
    run = dry_run(ReplayPolicy(ep), ep)
    assert len(run.position_error) == len(ep) - 1
    assert run.position_error.max() < 1e-9 and run.rotation_error.max() < 1e-6
    assert run.gripper_agreement == 1.0
    assert run.rollout.outcome.reason == Reason.TIMED_OUT  # no judge: only the step budget ended it


def test_a_trained_policy_runs_on_a_replayed_episode(episode, tmp_path):
    cfg = PolicyConfig(steps=30, **TINY).validate()
    train(episode, cfg, str(tmp_path / "ck"), progress=False)
    pol = load(str(tmp_path / "ck"))
    run = dry_run(pol, episode[1])
    assert np.isfinite(run.position_error).all() and len(run.position_error) == len(episode[1]) - 1
    # the safety filter bounds every command's step from the last one (2.5 cm)
    robot = ReplayRobot(episode[1])
    drive(robot, ReplayPerception(robot), pol, episode[1].p_world_tool_start, episode[1].p_world_reference,
          max_steps=20)
    p = np.stack([c[0][:3, 3] for c in robot.commands])
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= SafetyFilter().max_step + 1e-9
    assert robot.stopped


class RefusingRobot(ReplayRobot):
    def command(self, T_world_target, gripper):
        super().command(T_world_target, gripper)
        return len(self.commands) < 5


def test_a_refused_command_ends_the_episode_as_a_joint_limit(episode):
    ep = episode[0]
    robot = RefusingRobot(ep)
    r = drive(robot, ReplayPerception(robot), ReplayPolicy(ep), ep.p_world_tool_start, ep.p_world_reference, 30)
    assert r.outcome.reason == Reason.JOINT_LIMIT and len(robot.commands) == 5 and robot.stopped


class BlindPerception(ReplayPerception):
    """Sees the affordance for the first 3 steps, then never again."""

    def age(self):
        return max(0.0, (self.robot.k - 3) * 0.1)


def test_lost_tracking_holds_then_ends_the_episode(episode):
    ep = episode[0]
    robot = ReplayRobot(ep)
    r = drive(robot, BlindPerception(robot), ReplayPolicy(ep), ep.p_world_tool_start, ep.p_world_reference, 30)
    assert r.outcome.reason == Reason.TRACKING_LOST
    held = [c[0] for c in robot.commands[int(3 + HOLD_AFTER / 0.1) + 1:]]
    assert len(held) >= 2 and all(np.array_equal(h, held[0]) for h in held)  # holding still on its last command
    assert len(robot.commands) <= 3 + LOST_TIMEOUT / 0.1 + 1


class RecordingPolicy:
    """A trained policy whose every input is kept."""

    def __init__(self, policy):
        self.policy, self.cfg, self.seen = policy, policy.cfg, []

    def predict(self, states, seed=None):
        self.seen.append(np.array(states))
        return self.policy.predict(states, seed=seed)


def test_a_clocked_policy_sees_in_the_loop_the_states_it_was_trained_on(episode, tmp_path):
    """One encoding path: the clock the loop appends is the one in the training windows
    (seconds since the sub-task began, the first observation repeated at 0 s)."""
    from acpl.data import episode_windows

    cfg = PolicyConfig(steps=5, clock=True, **TINY).validate()
    train(episode, cfg, str(tmp_path / "ck"), progress=False)
    rec = RecordingPolicy(load(str(tmp_path / "ck")))
    assert rec.policy.state_dim == 17
    ep = episode[2]
    robot = ReplayRobot(ep)
    drive(robot, ReplayPerception(robot), rec, ep.p_world_tool_start, ep.p_world_reference, max_steps=30)
    windows, _ = episode_windows(ep, cfg.frame, cfg.n_obs, cfg.horizon, clock=True)
    assert len(rec.seen) == 4  # chunks at steps 0, 8, 16, 24
    for k, seen in enumerate(rec.seen):
        np.testing.assert_allclose(seen, windows[8 * k], atol=1e-9)
    np.testing.assert_allclose(rec.seen[1][:, -1], [0.6, 0.7, 0.8])
    np.testing.assert_allclose(rec.seen[0][:, -1], 0.0)
