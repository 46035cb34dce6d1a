"""Scripted demonstrators: the demonstrations a teleoperator would give.

Each demonstrator is a generator that reads the world (closed loop) and yields
``(T_world_target, gripper)`` at the recording rate (10 Hz). Waypoints are
planned in the task's affordance frame, so the same script serves every
placement. Human-like variation per episode: speed (x0.8 to x1.25), small
waypoint offsets (a few mm), pauses.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from acpl.geometry import make_pose, rot_z, step_towards
from acpl.sim.tasks import RotateGraspCup, SubTask
from acpl.sim.world import R_CUP_TOOL, World

STEP_DT = 0.1  # s, recording / command rate
Target = tuple[np.ndarray, float]


class Demonstrator:
    def __init__(self, task: SubTask, world: World, rng: np.random.Generator):
        self.task, self.world, self.rng = task, world, rng
        self.speed = 0.07 * rng.uniform(0.8, 1.25)  # m/s
        self.turn = np.deg2rad(45) * rng.uniform(0.8, 1.25)  # rad/s
        self.cmd = world.robot.tool_pose()  # last commanded target

    def move(self, goal: Callable[[], np.ndarray] | np.ndarray, gripper: float, tol: float = 0.004,
             timeout: float = 10.0) -> Iterator[Target]:
        """Go to ``goal`` (a pose, or a function giving it, re-read each step)."""
        for _ in range(int(timeout / STEP_DT)):
            T_goal = goal() if callable(goal) else goal
            self.cmd = step_towards(self.cmd, T_goal, self.speed * STEP_DT, self.turn * STEP_DT)
            yield self.cmd, gripper
            err = np.linalg.norm(self.world.robot.tool_pose()[:3, 3] - T_goal[:3, 3])
            if np.linalg.norm(self.cmd[:3, 3] - T_goal[:3, 3]) < 1e-6 and err < tol:
                return

    def hold(self, gripper: float, seconds: float) -> Iterator[Target]:
        for _ in range(int(round(seconds / STEP_DT))):
            yield self.cmd, gripper

    def offset(self, scale: float = 0.003) -> np.ndarray:
        return self.rng.uniform(-scale, scale, 3)

    def run(self) -> Iterator[Target]:
        raise NotImplementedError


class RotateGraspCupDemo(Demonstrator):
    """Push the handle round with the closed gripper along an arc about the cup's
    current centre until it faces the robot, then grasp the handle bar and lift."""

    PUSH_Z = 0.045  # tool height while pushing (pads cover the handle)
    GRASP_Z = 0.038
    SAFE_Z = 0.13
    DONE_TOL = np.deg2rad(6.0)

    def tool_at(self, angle: float, radius: float, z: float) -> np.ndarray:
        """Tool pose at ``angle`` about the cup's centre, x pointing at its axis."""
        c = self.world.object_pose("cup")[:3, 3]
        p = c + np.array([radius * np.cos(angle), radius * np.sin(angle), 0.0])
        p[2] = z
        return make_pose(rot_z(angle + np.pi) @ np.diag([1.0, -1.0, -1.0]), p)

    def handle_angle(self) -> float:
        T = self.world.object_pose("cup")
        return float(np.arctan2(T[1, 0], T[0, 0]))

    def run(self):
        task: RotateGraspCup = self.task  # type: ignore[assignment]
        cup = self.world.cup
        r_push = cup.radius + cup.handle_reach * 0.7
        beta = (cup.handle_thickness + 0.02) / r_push  # clearance beside the handle
        e = task.handle_error(self.world)
        if abs(e) > self.DONE_TOL:
            s = np.sign(e)
            start = lambda: self.tool_at(self.handle_angle() + s * (beta + 0.25), r_push, self.SAFE_Z)
            yield from self.move(start, 1.0, tol=0.01)
            down = lambda: self.tool_at(self.handle_angle() + s * (beta + 0.25), r_push, self.PUSH_Z)
            yield from self.move(down, 1.0, tol=0.006)
            for _ in range(int(20 / STEP_DT)):
                e = task.handle_error(self.world)
                if abs(e) < self.DONE_TOL:
                    break
                lead = min(0.25, abs(e)) * 0.6
                goal = self.tool_at(self.handle_angle() + s * (beta - lead), r_push, self.PUSH_Z)
                self.cmd = step_towards(self.cmd, goal, self.speed * STEP_DT, self.turn * STEP_DT)
                yield self.cmd, 1.0
            up = self.cmd.copy()
            up[2, 3] = self.SAFE_Z
            yield from self.move(up, 1.0, tol=0.01)
        # Grasp: above the handle bar, fingers open, then down, close, lift.
        T_grasp = lambda z: self.grasp_pose(z)
        yield from self.move(lambda: T_grasp(self.SAFE_Z), 0.0, tol=0.006)
        yield from self.move(lambda: T_grasp(self.GRASP_Z), 0.0, tol=0.004)
        yield from self.hold(1.0, 0.8 * self.rng.uniform(0.8, 1.2))
        lift = self.cmd.copy()
        lift[2, 3] += 0.05
        yield from self.move(lift, 1.0, tol=0.008)
        yield from self.hold(1.0, 0.5)

    def grasp_pose(self, z: float) -> np.ndarray:
        """Tool pose grasping the handle bar, from the handle's affordance frame."""
        T_world_handle = self.world.site("cup/handle")
        T_handle_tool = make_pose(R_CUP_TOOL, np.zeros(3))
        T = T_world_handle @ T_handle_tool
        # Keep the tool vertical even if the cup is slightly tilted.
        yaw = np.arctan2(T[1, 0], T[0, 0])
        out = make_pose(rot_z(yaw) @ np.diag([1.0, -1.0, -1.0]), T[:3, 3])
        out[2, 3] = z
        return out


class PlaceCupOnSaucerDemo(Demonstrator):
    """Carry the cup above the saucer's centre, lower it onto it, release, retreat."""

    def cup_over(self, height: float) -> np.ndarray:
        """Tool pose that puts the held cup's base ``height`` above the saucer centre.

        Planned in the saucer's frame: the cup's offset from the tool is the one it
        has in the gripper now, so a cup that slipped a little still lands centred.
        """
        T_world_tool = self.world.robot.tool_pose()
        T_world_cup = self.world.object_pose("cup")
        p_cup_in_tool = (np.linalg.inv(T_world_tool) @ T_world_cup)[:3, 3]
        centre = self.world.site("saucer/centre")[:3, 3]
        yaw = np.arctan2(T_world_tool[1, 0], T_world_tool[0, 0])
        R = rot_z(yaw) @ np.diag([1.0, -1.0, -1.0])
        p_tool = centre + np.array([0, 0, height]) - R @ p_cup_in_tool + self.aim
        return make_pose(R, p_tool)

    def run(self):
        self.aim = np.append(self.offset(0.003)[:2], 0.0)
        above = self.cup_over(0.06)
        yield from self.move(above, 1.0, tol=0.008)
        yield from self.move(self.cup_over(0.006), 1.0, tol=0.004)
        yield from self.hold(1.0, 0.3)
        yield from self.hold(0.0, 0.8 * self.rng.uniform(0.8, 1.2))
        up = self.cmd.copy()
        up[:3, 3] -= 0.04 * up[:3, 0]  # back out along the handle, then up
        yield from self.move(up, 0.0, tol=0.01)
        up = up.copy()
        up[2, 3] += 0.06
        yield from self.move(up, 0.0, tol=0.01)


DEMONSTRATORS: dict[str, type[Demonstrator]] = {
    "rotate-grasp-cup": RotateGraspCupDemo,
    "place-cup-on-saucer": PlaceCupOnSaucerDemo,
}
