"""Sub-tasks of the tea-serving benchmark: start states, success, failure.

Each sub-task names its affordance frame (a site), its tool frame (the grasp
site), the reference point its ``oriented-yaw`` frame faces, a time limit, the
start-state distribution of each split and a success predicate in world terms.

Splits (a seed makes every episode reproducible):

``train``  the object at one nominal place, rotated in place over the task's
           yaw range, a few mm of jitter; the tool at home with 1 cm jitter.
``ind``    the same distribution (other seeds).
``ood``    the object anywhere in the reachable table region at least
           ``OOD_MIN_DISTANCE`` from the nominal place, any yaw in the range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acpl.geometry import make_pose, rot_z
from acpl.sim.world import StartState, World

SPLITS = ("train", "ind", "ood")
OOD_MIN_DISTANCE = 0.08  # m from the training place
#: Reachable table region used by ``ood`` placements (x, y bounds in m).
OOD_REGION = ((0.38, 0.62), (-0.25, 0.25))
TRAIN_JITTER = 0.004  # m
TOOL_JITTER = 0.01  # m
TOOL_HOME = np.array([0.35, 0.0, 0.25])
R_TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # tool z down, x forward


def facing_yaw(xy: np.ndarray) -> float:
    """World yaw of the direction from a table point towards the robot base."""
    return float(np.arctan2(-xy[1], -xy[0]))


def wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _place(split: str, nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    if split in ("train", "ind"):
        return nominal + rng.uniform(-TRAIN_JITTER, TRAIN_JITTER, 2)
    (x0, x1), (y0, y1) = OOD_REGION
    while True:
        p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if np.linalg.norm(p - nominal) >= OOD_MIN_DISTANCE:
            return p


def _tool_start(rng: np.random.Generator, yaw: float = 0.0) -> np.ndarray:
    return make_pose(rot_z(yaw) @ R_TOOL_DOWN, TOOL_HOME + rng.uniform(-TOOL_JITTER, TOOL_JITTER, 3))


@dataclass(frozen=True)
class SubTask:
    name: str
    afford: str  # affordance site
    reference: str  # what the oriented-yaw frame faces: "base" or a body name
    time_limit: float  # s
    nominal: tuple[float, float]  # training place of the task's object (m)

    def sample_start(self, split: str, rng: np.random.Generator) -> StartState:
        raise NotImplementedError

    def success(self, world: World) -> bool:
        raise NotImplementedError

    def failure(self, world: World) -> str | None:
        """A failure that ends the episode early (object dropped or tipped), or None."""
        if "cup" in world.bodies and world.tilt("cup") > np.deg2rad(60):
            return "out_of_distribution"
        return None

    def reference_point(self, world: World) -> np.ndarray:
        """World point the ``oriented-yaw`` frame faces at the episode's start."""
        if self.reference == "base":
            return np.zeros(3)
        return world.object_pose(self.reference)[:3, 3]


class RotateGraspCup(SubTask):
    """Push the cup's handle round until it faces the robot, then grasp it and lift.

    Start: the handle turned by up to ``YAW_RANGE`` from facing the robot, the
    tool at home. Success: the cup is held by its handle 2 cm or more above the
    table, the handle within ``FACING_TOL`` of facing the robot, the cup tilted
    less than 25 degrees.
    """

    YAW_RANGE = np.deg2rad(90.0)
    FACING_TOL = np.deg2rad(20.0)
    LIFT = 0.02

    def sample_start(self, split, rng):
        xy = _place(split, np.array(self.nominal), rng)
        yaw = facing_yaw(xy) + rng.uniform(-self.YAW_RANGE, self.YAW_RANGE)
        return StartState(_tool_start(rng), 0.0, {"cup": (xy[0], xy[1], yaw), "saucer": (0.85, 0.45, 0.0)})

    def handle_error(self, world: World) -> float:
        """Signed angle (rad) from the direction facing the robot to the handle's direction."""
        T = world.object_pose("cup")
        return wrap(np.arctan2(T[1, 0], T[0, 0]) - facing_yaw(T[:2, 3]))

    def success(self, world):
        z = world.object_pose("cup")[2, 3]
        return bool(
            z > self.LIFT
            and abs(self.handle_error(world)) < self.FACING_TOL
            and world.tilt("cup") < np.deg2rad(25)
            and world.robot.gripper_state() > 0.5
            and world.touching("cup", "panda0_")
        )


class PlaceCupOnSaucer(SubTask):
    """Carry the held cup over the saucer, lower it and let go.

    Start: the cup grasped by its handle at the tool's home pose; the saucer on
    the table. Success: the cup rests upright (tilt < 15 degrees) on the saucer,
    its centre within 2.5 cm of the saucer centre, released (gripper open, no
    finger contact).
    """

    CENTRE_TOL = 0.025

    def sample_start(self, split, rng):
        xy = _place(split, np.array(self.nominal), rng)
        tool = _tool_start(rng)
        if split == "ood":  # the cup's start relative to the saucer varies too
            tool[:2, 3] += rng.uniform(-0.05, 0.05, 2)
        return StartState(tool, 1.0, {"saucer": (xy[0], xy[1], rng.uniform(-np.pi, np.pi))}, held="cup")

    def success(self, world):
        cup, saucer = world.object_pose("cup"), world.site("saucer/centre")
        return bool(
            np.linalg.norm(cup[:2, 3] - saucer[:2, 3]) < self.CENTRE_TOL
            and abs(cup[2, 3] - saucer[2, 3]) < 0.012
            and world.tilt("cup") < np.deg2rad(15)
            and world.robot.gripper_state() < 0.5
            and not world.touching("cup", "panda0_")
        )

    def failure(self, world):
        if world.object_pose("cup")[2, 3] < -0.01 or world.tilt("cup") > np.deg2rad(60):
            return "out_of_distribution"
        return None


TASKS: dict[str, SubTask] = {
    t.name: t
    for t in (
        RotateGraspCup("rotate-grasp-cup", "cup/handle", "base", 30.0, (0.5, 0.0)),
        PlaceCupOnSaucer("place-cup-on-saucer", "saucer/centre", "cup", 20.0, (0.5, 0.12)),
    )
}


def get_task(name: str) -> SubTask:
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; available: {', '.join(TASKS)}")
    return TASKS[name]
