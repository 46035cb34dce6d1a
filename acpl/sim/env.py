"""Gymnasium environment for one sub-task, and episode recording.

``TeaEnv(task, split)`` follows the gymnasium API. An action is a world-frame
end-effector target: position (3), 6-D rotation (6), gripper command (1), sent
at 10 Hz; each step runs 5 IK ticks that move the target linearly from the
previous command. Observations are world-frame poses (the truth source).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from acpl.geometry import interpolate_pose, make_pose, rotation_from_6d, rotation_to_6d
from acpl.sim.tasks import STEP_DT, SubTask, get_task
from acpl.sim.world import World

TICKS_PER_STEP = 5  # 10 Hz commands, 50 Hz IK


@dataclass
class Outcome:
    success: bool
    failure: str | None  # None, "joint_limit", "out_of_distribution", "tracking_error"
    steps: int


PERCEPTION = ("truth", "aruco", "vision", "vision-oracle")


class TeaEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: str | SubTask, split: str = "train", world: World | None = None,
                 perception: str = "truth"):
        """``perception``: where the affordance frame in the observations comes from:
        ``truth`` (the simulator), ``aruco`` (stickers seen by the perception camera;
        the world is then built with markers), ``vision`` (Grounding DINO, SAM, DINOv2
        and mesh registration), ``vision-oracle`` (mesh registration on the
        simulator's masks), or a callable ``world -> tracker`` (a tracker of one's own)."""
        self.task = get_task(task) if isinstance(task, str) else task
        self.split = split
        if not callable(perception) and perception not in PERCEPTION:
            raise ValueError(f"unknown perception {perception!r}; choose one of {', '.join(PERCEPTION)}")
        self.world = world or World(self.task.objects, markers=perception == "aruco")
        self.tracker = None
        if callable(perception):
            self.tracker = perception(self.world)
        elif perception == "aruco":
            from acpl.perception.tracking import ArucoTracker

            self.tracker = ArucoTracker(self.world)
        elif perception.startswith("vision"):
            from acpl.perception.vision import make_tracker

            self.tracker = make_tracker(self.world, perception)
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (10,), np.float64)
        pose = gym.spaces.Box(-np.inf, np.inf, (4, 4), np.float64)
        self.observation_space = gym.spaces.Dict(
            {"T_world_tool": pose, "T_world_afford": pose, "gripper": gym.spaces.Box(0.0, 1.0, (), np.float64)}
        )
        self._renderer = None

    # ---- gymnasium API ------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options={"start": StartState}`` starts from that state
        instead of sampling the task's split (a composition places all its objects)."""
        super().reset(seed=seed)
        options = options or {}
        self.start = options.get("start") or self.task.sample_start(self.split, self.np_random)
        self.world.reset(self.start)
        self.cmd = self.world.robot.tool_pose()
        self.begin(self.task)
        if self.tracker is not None:
            self.tracker.reset()
            self.tracker.update()
        return self.observation(), {}

    def begin(self, task: SubTask) -> None:
        """Hand over to ``task`` in the world as it stands (chaining): its own clock,
        memory and anchors (the tool's position now and the task's reference point)."""
        self.task = task
        self.steps = 0
        self.memo: dict = {}  # what the task remembers during this episode
        self.p_world_tool_start = self.world.robot.tool_pose()[:3, 3].copy()
        self.p_world_reference = self.task.reference_point(self.world)
        self.t_begin = self.world.time

    def step(self, action: np.ndarray):
        action = np.asarray(action, dtype=np.float64)
        target = make_pose(rotation_from_6d(action[3:9]), action[:3])
        return self.step_pose(target, float(action[9]))

    def step_pose(self, T_world_target: np.ndarray, gripper: float):
        """Like :meth:`step`, with the target as a 4x4 pose."""
        robot = self.world.robot
        ok = True
        for k in range(1, TICKS_PER_STEP + 1):
            T = interpolate_pose(self.cmd, T_world_target, k / TICKS_PER_STEP)
            ok = robot.act(T, gripper) and ok
        self.cmd = T_world_target
        self.steps += 1
        self.task.track(self.world, self.memo)
        if self.tracker is not None:
            self.tracker.update()
        outcome = self.outcome(joint_limit=not ok)
        terminated = outcome.success or outcome.failure is not None
        return self.observation(), float(outcome.success), terminated, False, {"outcome": outcome}

    def outcome(self, joint_limit: bool = False) -> Outcome:
        if joint_limit:
            return Outcome(False, "joint_limit", self.steps)
        if self.task.success(self.world, self.memo):
            return Outcome(True, None, self.steps)
        fail = self.task.failure(self.world)
        if fail is None and self.steps * STEP_DT >= self.task.time_limit:
            fail = "out_of_distribution"
        return Outcome(False, fail, self.steps)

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
