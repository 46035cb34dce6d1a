"""Gymnasium environment for one sub-task, and episode recording.

``TeaEnv(task, split)`` follows the gymnasium API. An action is a world-frame
end-effector target: position (3), 6-D rotation (6), gripper command (1), sent
at 10 Hz; each step runs 5 IK ticks that move the target linearly from the
previous command. Observations are world-frame poses (the truth source).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import gymnasium as gym
import numpy as np

from acpl.errors import InputError
from acpl.geometry import interpolate_pose, invert_pose, make_pose, rebase, rotation_angle, rotation_from_6d, rotation_to_6d, step_towards
from acpl.frames import ActionLayout as ACTION
from acpl.interface import GRIPPER_CLOSED
from acpl.outcome import Outcome, Reason
from acpl.sim.tasks import STEP_DT, TOOL_HOME, SubTask, approach_pose, check_start_mode, get_task
from acpl.sim.scene import DEFAULT_ARM, check_arm
from acpl.sim.world import World, site_in_object

TICKS_PER_STEP = 5  # 10 Hz commands, 50 Hz IK
APPROACH_SPEED = 0.1  # m/s, the scripted approach to a sub-task's pre-pose
APPROACH_TURN = np.deg2rad(45.0)  # rad/s
APPROACH_TIMEOUT = 10.0  # s
APPROACH_TOL = 0.005  # m between the tool and the pre-pose when the approach is done
APPROACH_SETTLE = 3  # steps held at the pre-pose (a held object stops swinging)
APPROACH_WAIT = 1.5  # s the approach waits for an affordance not seen yet
#: With ``lift``, an approach that starts lower than its pre-pose by more than this first rises straight up to the
#: pre-pose's height (m). A start from home is at that height already, so only a chain's hand-overs rise.
LIFT_TOL = 0.005
REPOSE_SPEED = 0.5  # rad/s, the fastest joint of the repose's joint-space move
#: m: a repose whose straight joint-space path would take the tool further than this from the pre-pose
#: is not made (the two postures lie on different branches of the arm; the path would sweep the tool about)
REPOSE_MAX_DEVIATION = 0.05




class TeaEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: str | SubTask, split: str = "train", world: World | None = None,
                 perception: Callable | None = None, start: str = "approach", arm: str | None = None,
                 base_compensation: bool = True, base_feedforward: bool = True):
        """``perception``: where the affordance frame in the observations comes from:
        None (the simulator's truth) or a callable ``world -> tracker`` (an object with
        ``update()``, ``estimate(site)`` and ``age(site)``). The named trackers
        (``aruco``, ``vision``, ...) are built by :func:`acpl.perception.sources.make_env`.
        ``start``: ``approach`` (each sub-task begins with a scripted move from where the
        tool is to the sub-task's pre-pose, computed from the observed affordance; see
        ``acpl.sim.tasks.approach_pose``) or ``home`` (the policy starts where the tool is).
        The approach's steps are simulated and counted in ``steps``; a sub-task's time
        limit starts after it. ``arm``: the arm's joint gains (``acpl.sim.scene.ARM_GAINS``;
        default: ``world``'s, else ``kitchen``); it must match a given ``world``'s.
        A ``world`` built with a moving base (``World(base_motion=...)``; observations and
        actions stay in the base's frame, and the approach re-aims at the drifting object
        every step) takes truth perception only. With ``base_compensation`` the arm's
        controller then holds each step's targets where they are in the room (see
        :meth:`_drive`); without, they ride along with the base. ``base_feedforward`` (with
        ``base_compensation``) leads each target by the base's velocity over the arm's servo lag,
        so the tool does not trail the base's motion (:meth:`_base_ahead`); without it the tool
        trails 4 mm at 5 cm/s (``benchmarks/bench_base.py``)."""
        self.task = get_task(task) if isinstance(task, str) else task
        self.split = split
        self.start_mode = check_start_mode(start)
        if perception == "truth":
            perception = None
        if perception is not None and not callable(perception):
            raise InputError(f"perception must be a callable world -> tracker or None, not {perception!r}; "
                             f"build an environment with a named tracker by acpl.perception.sources.make_env")
        if world is not None and arm is not None and check_arm(arm) != world.arm:
            raise InputError(f"arm {arm!r} differs from the given world's {world.arm!r}; build the world with "
                             f"World(..., arm={arm!r}) or leave arm out")
        if world is not None and world.base_motion is not None and perception is not None:
            raise InputError("a moving base observes by the simulator's truth (the perception cameras stand on "
                             "the floor, not on the base): give no perception")
        self.world = world or World(self.task.objects, arm=arm or DEFAULT_ARM)
        self.base_compensation = base_compensation
        self.base_feedforward = base_feedforward
        self.arm = self.world.arm
        self.tracker = None if perception is None else perception(self.world)
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (10,), np.float64)
        pose = gym.spaces.Box(-np.inf, np.inf, (4, 4), np.float64)
        self.observation_space = gym.spaces.Dict(
            {"T_world_tool": pose, "T_world_afford": pose, "gripper": gym.spaces.Box(0.0, 1.0, (), np.float64)}
        )
        self._renderer = None

    # ---- gymnasium API ------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options={"start": StartState}`` starts from that state
        instead of sampling the task's split (a composition places all its objects);
        ``options={"quantile": q}`` samples it with the yaw at ``q`` of its range
        (``SubTask.sample_start``); ``options={"held_turn": a, "held_tilt": b, "held_depth": d}`` turns a
        held object's grasp by ``a`` (rad) about the fingers' axis, tilts it by ``b`` (rad) about the tool's
        x-axis and shifts it ``d`` (m) towards the fingertips (``StartState.held_turn``, ``held_tilt``,
        ``held_depth``; refused for a sub-task that starts holding nothing)."""
        super().reset(seed=seed)
        options = options or {}
        self.start = options.get("start") or self.task.sample_start(self.split, self.np_random,
                                                                    quantile=options.get("quantile"))
        grasp = {k: float(options[k]) for k in ("held_turn", "held_tilt", "held_depth") if options.get(k)}
        if grasp:
            if self.start.held is None:
                raise InputError(f"{', '.join(f'{k} {v:g}' for k, v in grasp.items())} needs a sub-task that starts "
                                 f"holding an object; {self.task.name} starts with nothing in the gripper")
            self.start = dataclasses.replace(self.start, **grasp)
        self.world.reset(self.start)
        self.cmd = self.world.robot.tool_pose()
        if self.tracker is not None:
            self.tracker.reset()
            self.tracker.update()
        self.begin(self.task)
        return self.observation(), {}

    def begin(self, task: SubTask, repose: bool = False, lift: bool = False) -> None:
        """Hand over to ``task`` in the world as it stands (chaining): its own clock and
        memory, the approach to its pre-pose (start mode ``approach``), then its anchors
        (the tool's position now and the task's reference point). ``repose``: the approach
        ends by bringing the arm, in joint space, to the posture it has at the pre-pose when
        it came there from the episode's start (:meth:`repose`). ``lift``: the approach first
        rises to the pre-pose's height (:meth:`approach`)."""
        self.task = task
        self.steps = 0
        self.approach_steps = 0
        self.approach_failure: Reason | None = None
        self.reposed: float | None = None  # rad the repose moved the furthest joint; None: none made
        self.memo: dict = {}  # what the task remembers during this episode
        self.t_begin = self.world.time
        if self.start_mode == "approach":
            self.approach(repose, lift)
        self.p_world_tool_start = self.world.robot.tool_pose()[:3, 3].copy()
        self.p_world_reference = self.task.reference_point(self.world)

    def pre_pose(self) -> np.ndarray | None:
        """The sub-task's pre-pose in front of the affordance's object, from the observed
        affordance (None while it is unseen); see ``approach_pose``."""
        T_world_afford = self.observation()["T_world_afford"]
        if T_world_afford is None:
            return None
        site = self.task.afford
        T_world_obj = T_world_afford @ invert_pose(site_in_object(self.world.model, site))
        home = self.start.meta.get("T_world_home", self.start.T_world_tool)
        return approach_pose(T_world_obj[:3, 3], offset=home[:3, 3] - TOOL_HOME)

    def approach(self, repose: bool = False, lift: bool = False) -> None:
        """Move the tool to the sub-task's pre-pose at ``APPROACH_SPEED``, the gripper as
        it is. The pre-pose is computed once, from the first observation of the
        affordance (held still while it is not seen yet, at most ``APPROACH_WAIT``), or
        every step while the base moves (the object drifts in the base's frame). A
        joint limit on the way is kept as the episode's failure; an affordance never
        seen ends the approach where the tool is (the policy's tracking rules apply).
        With ``repose``, a pre-pose reached is followed by :meth:`repose`.

        The path is a straight line, or with ``lift``, when the tool starts more than ``LIFT_TOL`` below the
        pre-pose, a rise straight up to its height, the tool not turning, and then the straight line. A chain hands
        over with the tool at the last sub-task's object, low: the straight line from there drags the tool, and
        what it holds, through what stands between (docs/chains, session 38: a held teapot swept serve-tea's
        basin 4 cm and its spoon 23 cm)."""
        grip = float(self.world.robot.gripper_state() >= GRIPPER_CLOSED)
        T_pre = None
        rising = lift
        for _ in range(int(APPROACH_TIMEOUT / STEP_DT)):
            if T_pre is None or self.world.base_motion is not None:  # a moving base: re-aim every step
                T_pre = self.pre_pose()
            if T_pre is None:
                if self.tracker is None or self.world.time - self.t_begin > APPROACH_WAIT:
                    break
                T = self.cmd  # wait for the object to be seen
            elif self._reached(T_pre):
                if repose:
                    self.repose(T_pre, grip)
                break
            else:
                goal = T_pre
                rising = rising and self.cmd[2, 3] < T_pre[2, 3] - LIFT_TOL
                if rising:  # straight up first: the command where it is, at the pre-pose's height
                    goal = self.cmd.copy()
                    goal[2, 3] = T_pre[2, 3]
                T = step_towards(self.cmd, goal, APPROACH_SPEED * STEP_DT, APPROACH_TURN * STEP_DT)
            if not self._approach_step(T, grip):
                return
        for _ in range(APPROACH_SETTLE if self.approach_steps else 0):
            if not self._approach_step(self.cmd, grip):
                return

    def repose(self, T_pre: np.ndarray, gripper: float) -> None:
        """At the pre-pose ``T_pre``, move the arm in joint space to the posture it has there when it came
        from the episode's start (``Panda.home_posture``), the tool staying put, at ``REPOSE_SPEED`` for the
        fastest joint; its steps count as the approach's. A chain's earlier sub-tasks leave the 7-joint arm
        in other postures for the same tool pose (docs/chains, session 34: at serve-tea's teapot push the
        first joints differ by 10-100 deg from a start at home), where the demonstrated motion runs a joint
        into its limit. Not made on a moving base (the pre-pose drifts) or when the straight joint path
        would take the tool more than ``REPOSE_MAX_DEVIATION`` from the pre-pose; ``self.reposed`` records
        the largest joint move (rad), None when none was made."""
        robot = self.world.robot
        if self.world.base_motion is not None:
            return
        q_from, q_to = robot.q, robot.home_posture(T_pre)
        if robot.joint_path_deviation(q_to, T_pre) > REPOSE_MAX_DEVIATION:
            return
        span = float(np.max(np.abs(q_to - q_from)))
        ticks = max(1, int(np.ceil(span / (REPOSE_SPEED * STEP_DT)))) * TICKS_PER_STEP
        for k in range(1, ticks + 1):
            robot.act_joints(q_from + (k / ticks) * (q_to - q_from), gripper)
            if k % TICKS_PER_STEP == 0:
                self.steps += 1
                self.approach_steps += 1
                if self.tracker is not None:
                    self.tracker.update()
        self.reposed = span

    def _reached(self, T_pre: np.ndarray) -> bool:
        """The command is at the pre-pose and the tool within ``APPROACH_TOL`` of it. On a
        moving base the pre-pose drifts a step ahead of the command, so both are allowed
        ``APPROACH_TOL`` more (about the base's travel in one step at 5 cm/s)."""
        moving = self.world.base_motion is not None
        cmd_tol, turn_tol = (APPROACH_TOL, np.deg2rad(2.0)) if moving else (1e-6, 1e-3)
        return bool(np.linalg.norm(self.cmd[:3, 3] - T_pre[:3, 3]) < cmd_tol
                    and rotation_angle(self.cmd[:3, :3].T @ T_pre[:3, :3]) < turn_tol
                    and np.linalg.norm(self.world.robot.tool_pose()[:3, 3] - T_pre[:3, 3]) < APPROACH_TOL * (1 + moving))

    def _approach_step(self, T_world_target: np.ndarray, gripper: float) -> bool:
        """One step of the approach; False (and the failure kept) on a joint limit."""
        ok = self._drive(T_world_target, gripper)
        self.approach_steps += 1
        if self.tracker is not None:
            self.tracker.update()
        if not ok:
            self.approach_failure = Reason.JOINT_LIMIT
        return ok

    def _drive(self, T_world_target: np.ndarray, gripper: float) -> bool:
        """Move the command linearly to the target over one 10 Hz step of IK ticks;
        False if a joint reached its limit. On a moving base the step's targets (base
        frame when it began) are held where they are in the room: each tick re-expresses
        them in the base frame of that tick, led by the base's motion over the arm's lag
        (:meth:`_base_ahead`), as a mobile manipulator's arm controller holds an odometry-frame
        target, and the command ends in the base frame of the step's end."""
        robot, ok = self.world.robot, True
        moving = self.world.base_motion is not None and self.base_compensation
        T_sim_base0 = robot.base_pose() if moving else None
        for k in range(1, TICKS_PER_STEP + 1):
            T = interpolate_pose(self.cmd, T_world_target, k / TICKS_PER_STEP)
            ok = robot.act(rebase(T_sim_base0, self._base_ahead(), T) if moving else T, gripper) and ok
        self.cmd = rebase(T_sim_base0, robot.base_pose(), T_world_target) if moving else T_world_target
        self.steps += 1
        return ok

    def _base_ahead(self) -> np.ndarray:
        """``T_sim_base`` where the base will be when the arm's servos catch up with a target
        given now: its pose moved on by its odometry's velocity over the arm's lag
        (:func:`acpl.sim.robot.servo_lag`), or the pose now without ``base_feedforward``.
        Expressing a room-fixed target in that frame leads it by the base's motion, so the tool
        stays in the room where a target given in the base frame of now would trail it."""
        robot = self.world.robot
        T_sim_base = robot.base_pose()
        if self.base_feedforward:
            T_sim_base[:2, 3] += robot.base_velocity() * robot.lag
        return T_sim_base

    def step(self, action: np.ndarray):
        """``action``: a world-frame target laid out as the first 10 entries of
        :class:`acpl.frames.ActionLayout` (position, 6-D rotation, gripper)."""
        action = np.asarray(action, dtype=np.float64)
        target = make_pose(rotation_from_6d(action[ACTION.ROTATION]), action[ACTION.POSITION])
        return self.step_pose(target, float(action[ACTION.GRIPPER]))

    def step_pose(self, T_world_target: np.ndarray, gripper: float):
        """Like :meth:`step`, with the target as a 4x4 pose."""
        ok = self._drive(T_world_target, gripper)
        self.task.track(self.world, self.memo)
        if self.tracker is not None:
            self.tracker.update()
        outcome = self.outcome(joint_limit=not ok)
        terminated = outcome.success or outcome.failure is not None
        return self.observation(), float(outcome.success), terminated, False, {"outcome": outcome}

    def outcome(self, joint_limit: bool = False) -> Outcome:
        if joint_limit:
            return Outcome.failed(Reason.JOINT_LIMIT, self.steps)
        if self.approach_failure is not None:
            return Outcome.failed(self.approach_failure, self.steps)
        if self.task.success(self.world, self.memo):
            return Outcome.succeeded(self.steps)
        reason = self.task.failure(self.world)
        if reason is None and (self.steps - self.approach_steps) * STEP_DT >= self.task.time_limit:
            reason = Reason.TIMED_OUT
        return Outcome.running(self.steps) if reason is None else Outcome.failed(reason, self.steps)

    def observation(self) -> dict:
        """Tool pose and gripper from the robot; the affordance frame from the perception
        source (None until it is first seen)."""
        if self.tracker is None:
            T_world_afford = self.world.site(self.task.afford)
        else:
            T_world_afford = self.tracker.affordance(self.task.afford)
        return {
            "T_world_tool": self.world.robot.tool_pose(),
            "T_world_afford": T_world_afford,
            "gripper": self.world.robot.gripper_state(),
        }

    def site_pose(self, name: str) -> np.ndarray | None:
        """``T_world_site`` of any site of the scene from the perception source (the
        simulator's truth, or the tracker's estimate: None until first seen)."""
        if self.tracker is None:
            return self.world.site(name)
        return self.tracker.affordance(name)

    def tracking_age(self) -> float:
        """Seconds since the task's affordance was last seen (0 with the truth source,
        and for a static target once it has been seen: see ``SubTask.afford_moves``);
        for one not seen yet, the seconds since the sub-task began."""
        if self.tracker is None:
            return 0.0
        age = self.tracker.age(self.tracker.object_of(self.task.afford))
        if not np.isfinite(age):  # never seen: the tracker has had since the sub-task began to find it
            return self.world.time - self.t_begin
        return age if self.task.afford_moves else 0.0

    def render(self):
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.world.model, 480, 640)
        return self.world.render(self._renderer)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def pose_to_action(T_world_target: np.ndarray, gripper: float) -> np.ndarray:
    """A 10-D env action from a 4x4 target and a gripper command."""
    return np.concatenate([T_world_target[:3, 3], rotation_to_6d(T_world_target[:3, :3]), [gripper]])


class SimRobot:
    """The simulated Panda of a :class:`TeaEnv` as an :class:`acpl.interface.Robot`.
    Each command steps the simulation; ``outcome`` is the episode's outcome after it
    (the simulator's judgement, which a real robot does not have)."""

    def __init__(self, env: TeaEnv):
        self.env = env
        self.outcome: Outcome = env.outcome()

    def tool_pose(self) -> np.ndarray:
        return self.env.world.robot.tool_pose()

    def gripper(self) -> float:
        return self.env.world.robot.gripper_state()

    def last_command(self) -> np.ndarray:
        return self.env.cmd

    def base_odometry(self) -> np.ndarray | None:
        """``T_sim_base``: the moving base in the simulator's fixed frame (None on a fixed base,
        and when the environment does not compensate the base's motion)."""
        moving = self.env.world.base_motion is not None and self.env.base_compensation
        return self.env.world.robot.base_pose() if moving else None

    def command(self, T_world_target: np.ndarray, gripper: float) -> bool:
        _, _, _, _, info = self.env.step_pose(T_world_target, gripper)
        self.outcome = info["outcome"]
        return self.outcome.reason != Reason.JOINT_LIMIT

    def stop(self) -> None:
        """The simulation simply is not stepped any more."""


class SimPerception:
    """A :class:`TeaEnv`'s source of the sub-task's affordance (truth or a tracker) as an
    :class:`acpl.interface.Perception`."""

    def __init__(self, env: TeaEnv):
        self.env = env

    def affordance(self) -> np.ndarray | None:
        return self.env.observation()["T_world_afford"]

    def age(self) -> float:
        return self.env.tracking_age()

    def site(self, name: str) -> np.ndarray | None:
        return self.env.site_pose(name)
