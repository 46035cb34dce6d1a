"""A recorded episode as a robot and a perception source: the second implementation of
:mod:`acpl.interface`, and a dry run of a policy on data from any arm.

:class:`ReplayRobot` plays the recorded tool poses back one control period at a time
and keeps every command it is sent without moving; :class:`ReplayPerception` plays the
recorded affordance back. :func:`dry_run` drives a policy through a whole episode this
way (open loop: the recording does not react) and compares its commands with the
recorded ones, which is how a policy can be checked on a LeRobot dataset recorded on
another arm before it runs there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acpl.data import Episode, site_track
from acpl.geometry import invert_pose, rotation_angle
from acpl.interface import GRIPPER_CLOSED
from acpl.runtime import Policy, Rollout, SafetyFilter, drive


class ReplayRobot:
    """Tool poses and gripper from ``episode``, one step per command; commands are kept
    in ``commands`` (T_world_target, gripper), the arm does not follow them."""

    def __init__(self, episode: Episode):
        self.ep, self.k = episode, 0
        self.commands: list[tuple[np.ndarray, float]] = []
        self.stopped = False

    def tool_pose(self) -> np.ndarray:
        return self.ep.T_world_tool[self.k]

    def gripper(self) -> float:
        return float(self.ep.gripper[self.k])

    def last_command(self) -> np.ndarray:
        return self.commands[-1][0] if self.commands else self.tool_pose()

    def command(self, T_world_target: np.ndarray, gripper: float) -> bool:
        self.commands.append((np.array(T_world_target), float(gripper)))
        self.k = min(self.k + 1, len(self.ep) - 1)
        return True

    def stop(self) -> None:
        self.stopped = True


class ReplayPerception:
    """The recorded affordance frame at the robot's current step (always fresh)."""

    def __init__(self, robot: ReplayRobot):
        self.robot = robot

    def affordance(self) -> np.ndarray | None:
        return self.robot.ep.T_world_afford[self.robot.k]

    def age(self) -> float:
        return 0.0

    def site(self, name: str) -> np.ndarray | None:
        return site_track(self.robot.ep, name)[self.robot.k]


@dataclass
class DryRun:
    rollout: Rollout
    position_error: np.ndarray  # (T,) m, |commanded - recorded command| at each step
    rotation_error: np.ndarray  # (T,) rad
    gripper_agreement: float  # share of steps whose gripper command matches the recording


def dry_run(policy: Policy, episode: Episode, seed: int = 0, safety: SafetyFilter | None = None) -> DryRun:
    """Drive ``policy`` through ``episode`` open loop (see the module's docstring) and
    measure its commands against the recorded commands, step by step."""
    robot = ReplayRobot(episode)
    rollout = drive(robot, ReplayPerception(robot), policy, episode.p_world_tool_start, episode.p_world_reference,
                    max_steps=len(episode) - 1, safety=safety or SafetyFilter(), seed=seed)
    n = len(robot.commands)
    T_cmd = np.stack([c[0] for c in robot.commands])
    T_rec = episode.T_world_cmd[:n]
    pos = np.linalg.norm(T_cmd[:, :3, 3] - T_rec[:, :3, 3], axis=1)
    rot = np.array([rotation_angle((invert_pose(a) @ b)[:3, :3]) for a, b in zip(T_cmd, T_rec)])
    grip = float(np.mean([c[1] for c in robot.commands] == (episode.gripper_cmd[:n] >= GRIPPER_CLOSED)))
    return DryRun(rollout, pos, rot, grip)
