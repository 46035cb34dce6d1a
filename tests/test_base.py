"""A moving robot base (Fig. 10): the documented motion, poses in the base's frame."""

import numpy as np
import pytest

from acpl.errors import InputError
from acpl.geometry import make_pose
from acpl.perception.sources import make_env
from acpl.sim.base import BaseSway
from acpl.sim.demo import make_demonstrator
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import get_task
from acpl.sim.world import World


def test_the_sway_starts_at_the_origin_and_peaks_at_its_speed():
    sway = BaseSway(0.05)
    assert np.allclose(sway.offset(0.0), 0.0)
    t = np.linspace(0.0, 2 * np.pi / sway.omega, 2001)
    speeds = [np.linalg.norm(sway.velocity(x)) for x in t]
    assert max(speeds) == pytest.approx(0.05, rel=1e-3)
    offsets = np.array([sway.offset(x) for x in t])
    assert np.abs(offsets[:, 1]).max() == pytest.approx(0.05, rel=1e-3)  # sideways amplitude
    assert np.abs(offsets[:, 0]).max() == pytest.approx(0.025, rel=1e-3)  # half of it forward
    # finite differences agree with the velocity
    assert np.allclose((sway.offset(1.0 + 1e-6) - sway.offset(1.0)) / 1e-6, sway.velocity(1.0), atol=1e-5)


@pytest.mark.parametrize("bad", [-0.01, float("nan"), "fast", True])
def test_bad_speeds_are_refused(bad):
    with pytest.raises(InputError, match="speed"):
        BaseSway(bad)


def _demonstrate(env, seed, steps):
    env.reset(seed=seed)
    demo = make_demonstrator(env.task, env.world, seed)
    for i, (T, g) in enumerate(demo.run()):
        if i == steps:
            break
        env.step_pose(T, g)
    return env


def test_a_base_that_stands_still_on_its_joints_behaves_as_the_fixed_base():
    task = get_task("rotate-grasp-cup")
    fixed = _demonstrate(TeaEnv(task, "ood"), 1002, 40)
    still = _demonstrate(TeaEnv(task, "ood", world=World(task.objects, base_motion=BaseSway(0.0))), 1002, 40)
    assert np.allclose(fixed.world.robot.base_pose(), np.eye(4))
    assert np.allclose(still.world.robot.base_pose(), np.eye(4), atol=1e-4)
    # mid-push the servoed base's extra joints change the arm's dynamics by a few mm (its lag is 8 mm)
    assert np.linalg.norm(fixed.world.robot.tool_pose()[:3, 3] - still.world.robot.tool_pose()[:3, 3]) < 0.005
    assert np.linalg.norm(fixed.world.object_pose("cup")[:3, 3] - still.world.object_pose("cup")[:3, 3]) < 0.005


def test_on_a_moving_base_the_base_follows_the_sway_and_the_world_is_seen_from_it():
    env = make_env("pick-spoon", "ood", base_speed=0.05)
    env.reset(seed=1001)
    robot, sway = env.world.robot, env.world.base_motion
    # the basin stands still on the table: its pose in the simulator's fixed frame
    T_sim_basin = robot.base_pose() @ env.world.object_pose("basin")
    for _ in range(30):
        env.step_pose(env.cmd, 0.0)
        base = robot.base_pose()[:2, 3]
        assert np.linalg.norm(base - sway.offset(env.world.time)) < 0.003
    assert np.linalg.norm(base) > 0.02  # it really moved
    # seen from the base, the basin moved by the base's travel the other way
    assert np.allclose(env.world.object_pose("basin")[:2, 3], T_sim_basin[:2, 3] - base, atol=0.002)
    assert np.allclose(robot.base_pose() @ env.world.object_pose("basin"), T_sim_basin, atol=0.002)
    with pytest.raises(InputError, match="truth"):
        make_env("pick-spoon", "ood", perception="aruco", base_speed=0.05)


class _DriftingRobot:
    """A stub arm whose base drifts 1 cm along x per command; it records the commands."""

    def __init__(self):
        self.x, self.commands = 0.0, []

    def tool_pose(self):
        return make_pose(np.eye(3), [0.3, 0.0, 0.2])

    def gripper(self):
        return 0.0

    def last_command(self):
        return self.commands[-1] if self.commands else self.tool_pose()

    def command(self, T, g):
        self.commands.append(T.copy())
        self.x += 0.01
        return True

    def stop(self):
        pass

    def base_odometry(self):
        return make_pose(np.eye(3), [self.x, 0.0, 0.0])


class _StillObject:
    def affordance(self):
        return make_pose(np.eye(3), [0.5, 0.0, 0.0])

    def age(self):
        return 0.0


def test_queued_targets_are_carried_along_with_the_bases_motion():
    from acpl.runtime import ReplayPolicy, drive

    class _Held:  # a recording that commands one pose throughout
        T_world_cmd = np.stack([make_pose(np.eye(3), [0.3, 0.0, 0.2])] * 40)
        gripper_cmd, progress = np.zeros(40), np.zeros(40)

        def __len__(self):
            return 40

    ep = _Held()
    ends = {}
    for comp in (True, False):
        robot = _DriftingRobot()
        drive(robot, _StillObject(), ReplayPolicy(ep), np.zeros(3), np.zeros(3), max_steps=8, base_compensation=comp)
        ends[comp] = np.array([c[0, 3] for c in robot.commands])
    # one chunk of 8: without compensation the same base-frame target; with, it moves back 1 cm per command
    assert np.allclose(ends[False], 0.3)
    assert np.allclose(ends[True], 0.3 - 0.01 * np.arange(8))


@pytest.mark.parametrize("compensate, feedforward", [(True, True), (True, False), (False, True)])
def test_with_compensation_the_arm_holds_a_target_in_the_room_while_the_base_drives(compensate, feedforward):
    env = make_env("pick-spoon", "ood", base_speed=0.05, base_compensation=compensate)
    env.base_feedforward = feedforward
    env.reset(seed=1001)
    robot = env.world.robot
    T_sim_target = robot.base_pose() @ env.cmd  # where the tool is, in the room
    drift = []
    for _ in range(40):
        # the command the loop would give: the room-fixed target in the base's frame now
        env.step_pose(np.linalg.inv(robot.base_pose()) @ T_sim_target if compensate else env.cmd, 0.0)
        drift.append(np.linalg.norm((robot.base_pose() @ robot.tool_pose())[:3, 3] - T_sim_target[:3, 3]))
    if compensate and feedforward:  # led by the base's motion over the servos' lag: under a millimetre
        assert np.median(drift) < 0.001 and max(drift) < 0.002
    elif compensate:  # the kitchen arm's servos trail the base (about 4 mm at 5 cm/s, 6 at the sway's peak)
        assert 0.002 < np.median(drift) < 0.008 and max(drift) < 0.015
    else:  # the targets ride along with the base: the tool travels with it
        assert max(drift) > 0.03


def test_the_servo_lag_is_the_shoulder_servos_damping_over_their_gain_and_a_tick():
    from acpl.sim.robot import CONTROL_DT, servo_lag
    from acpl.sim.scene import build_model

    # the kitchen_franka model: kp 870 N m/rad and damping 100 N m s/rad on joints 1-4; the stiff arm doubles kp
    assert servo_lag(build_model()) == pytest.approx(100 / 870 + CONTROL_DT)
    assert servo_lag(build_model(arm="stiff")) == pytest.approx(100 / 1740 + CONTROL_DT)


class _RoomRobot(_DriftingRobot):
    """A stub arm whose base drifts ``drift`` m along x per command while its tool stays still in the room."""

    def __init__(self, drift):
        super().__init__()
        self.drift = drift

    def tool_pose(self):
        return make_pose(np.eye(3), [0.3 - self.x, 0.0, 0.2])

    def command(self, T, g):
        self.commands.append(T.copy())
        self.x += self.drift
        return True


class _RoomObject:
    """An affordance still in the room (turned 30 deg), seen from the drifting base."""

    def __init__(self, robot):
        self.robot = robot

    def affordance(self):
        c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
        return make_pose(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]), [0.5 - self.robot.x, 0.05, 0.0])

    def age(self):
        return 0.0


def test_on_a_moving_base_each_chunk_sees_what_a_fixed_base_would():
    from acpl import frames as F
    from acpl.policy import NO_SITES, PolicyConfig
    from acpl.runtime import drive

    class _Recording:  # an oriented-frame policy that records the states it is given
        cfg = PolicyConfig(frame="oriented", n_obs=3, horizon=16, n_action_steps=8, **NO_SITES)

        def __init__(self):
            self.states = []

        def predict(self, states, seed=None):
            self.states.append(states.copy())
            return F.encode_action(np.eye(4), np.stack([np.eye(4)] * 16), np.zeros(16), np.zeros(16))

    seen = {}
    for drift, comp in ((0.0, True), (0.005, True), (0.005, False)):
        robot, policy = _RoomRobot(drift), _Recording()
        drive(robot, _RoomObject(robot), policy, robot.tool_pose()[:3, 3], np.zeros(3), max_steps=24,
              base_compensation=comp)
        seen[drift, comp] = np.stack(policy.states)
    assert len(seen[0.0, True]) == 3  # three chunks, the last two after the base moved 4 and 8 cm
    # compensated, the history, the anchor and the affordance stay in the room: a fixed base's states
    assert np.allclose(seen[0.005, True], seen[0.0, True], atol=1e-9)
    # without, the frame faces a start that rode along with the base, and the history mixes base frames
    assert not np.allclose(seen[0.005, False][1:], seen[0.0, True][1:], atol=1e-3)
