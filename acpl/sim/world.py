"""A running tea world: model, data, the Panda, and object state in world terms."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from acpl.errors import InputError
from acpl.geometry import axis_angle, invert_pose, make_pose, quat_to_matrix, rot_z
from acpl.sim.objects import GRASP_SITES, TEA_SET
from acpl.sim.robot import Panda, site_pose
from acpl.sim.scene import DEFAULT_ARM, build_model, check_arm

#: Tool orientation relative to an object grasped by its handle from above: tool x
#: points at the object's origin, tool z down, fingers closing across the handle.
R_OBJ_TOOL = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
#: Where an object that a start state does not place waits: the table's far edge.
PARKING = {"cup": (0.9, 0.45), "saucer": (0.9, -0.45), "teapot": (0.95, 0.2), "coaster": (0.95, -0.2),
           "basin": (0.75, 0.5), "spoon": (0.75, -0.5)}


def site_in_object(model: mujoco.MjModel, site: str) -> np.ndarray:
    """``T_obj_site``: an affordance site's fixed pose in its object's frame (from the model)."""
    sid = model.site(site).id
    return make_pose(quat_to_matrix(model.site_quat[sid]), model.site_pos[sid])


def body_of_site(model: mujoco.MjModel, site: str) -> str:
    """Name of the body (object) a site belongs to."""
    return model.body(model.site_bodyid[model.site(site).id]).name


@dataclass
class StartState:
    """Where everything starts. ``objects`` maps a body to (x, y, yaw) on the table;
    a ``held`` object starts grasped and its table entry is ignored."""

    T_world_tool: np.ndarray
    gripper: float
    objects: dict[str, tuple[float, float, float]]
    held: str | None = None
    #: full poses ``T_world_obj`` for objects not standing on the table (a spoon in its basin)
    poses: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    #: the ``held`` object's grasp turned by this much (rad) about the tool's y-axis (the axis the
    #: fingers close along) through the grasp point, as a held object that swung in the fingers
    #: sits: 0 is the one canonical grasp (``World.T_obj_tool_grasp``)
    held_turn: float = 0.0
    #: and tilted this much (rad) about the tool's x-axis through the grasp point, as a long handle
    #: that slid round in the fingers sits (a spoon whose bowl swings sideways)
    held_tilt: float = 0.0
    #: and shifted this much (m) along the tool's z-axis (towards the fingertips): a shallower grasp
    held_depth: float = 0.0


class World:
    """The simulator as both robot and perfect perception (the truth source)."""

    def __init__(self, objects=("cup", "saucer"), markers: bool = False, arm: str = DEFAULT_ARM,
                 base_motion=None):
        """``objects``: body names from the tea set, or a mapping name -> object
        (other sizes of a category, ``acpl.sim.instances``). ``markers``: ArUco stickers on
        the objects. ``arm``: the arm's joint gains (``acpl.sim.scene.ARM_GAINS``).
        ``base_motion``: the base moves so (an ``acpl.sim.base.BaseSway``); every pose the
        world reports or takes is then in the base's frame (see :mod:`acpl.sim.base`)."""
        if not isinstance(objects, dict):
            unknown = [n for n in objects if n not in TEA_SET]
            if unknown:
                raise InputError(f"unknown objects {unknown}; the tea set has {', '.join(TEA_SET)}")
            objects = {n: TEA_SET[n] for n in objects}
        self.objects = dict(objects)
        self.arm = check_arm(arm)
        self.base_motion = base_motion
        self.model = build_model(self.objects, markers=markers, arm=arm, moving_base=base_motion is not None)
        self.data = mujoco.MjData(self.model)
        self.robot = Panda(self.model, self.data, base_motion=base_motion)
        self.bodies = list(self.objects)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def T_obj_tool_grasp(self, name: str) -> np.ndarray:
        """Tool pose in the object's frame when it is held by its handle."""
        site = self.model.site(GRASP_SITES[name])
        return make_pose(R_OBJ_TOOL, site.pos)

    def reset(self, start: StartState, q_arm: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        if q_arm is None:
            self.robot.reset()
            mujoco.mj_forward(self.model, self.data)
            q_arm = self.robot.settle_ik(start.T_world_tool)
        self.robot.reset(q_arm, start.gripper)
        for name in self.bodies:
            # An object the sub-task does not place is parked at the table's far corner.
            x, y, yaw = start.objects.get(name, (*PARKING[name], 0.0))
            self.set_object_pose(name, make_pose(rot_z(yaw), [x, y, 0.0]))
        mujoco.mj_forward(self.model, self.data)
        if start.held is not None:
            R_turn = axis_angle(np.array([0.0, 1.0, 0.0]), start.held_turn)
            R_tilt = axis_angle(np.array([1.0, 0.0, 0.0]), start.held_tilt)
            T_tool_turned = make_pose(R_tilt @ R_turn, [0.0, 0.0, start.held_depth])
            T_world_obj = self.robot.tool_pose() @ T_tool_turned @ invert_pose(self.T_obj_tool_grasp(start.held))
            self.set_object_pose(start.held, T_world_obj)
            mujoco.mj_forward(self.model, self.data)
        for name, T_world_obj in start.poses.items():  # objects placed in or on others
            self.set_object_pose(name, T_world_obj)
        mujoco.mj_forward(self.model, self.data)
        # Let contacts and the grip settle before the episode's clock starts.
        for _ in range(15):
            self.robot.act(self.robot.tool_pose() if start.held else start.T_world_tool, start.gripper)
        self.data.time = 0.0
        self.robot.reset_monitor()

    def set_object_pose(self, name: str, T_world_obj: np.ndarray) -> None:
        """Put an object at ``T_world_obj`` (base frame), at rest."""
        if self.base_motion is not None:
            T_world_obj = self.robot.base_pose() @ T_world_obj  # into the simulator's fixed frame
        adr = self.model.joint(f"{name}/free").qposadr[0]
        self.data.qpos[adr : adr + 3] = T_world_obj[:3, 3]
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(T_world_obj[:3, :3]).ravel())
        self.data.qpos[adr + 3 : adr + 7] = q
        vadr = self.model.joint(f"{name}/free").dofadr[0]
        self.data.qvel[vadr : vadr + 6] = 0.0

    def object_pose(self, name: str) -> np.ndarray:
        """``T_world_obj``: the object's body frame (origin on its base, z up when upright)."""
        adr = self.model.joint(f"{name}/free").qposadr[0]
        q = self.data.qpos[adr : adr + 7]
        return self.robot.in_base(make_pose(quat_to_matrix(q[3:]), q[:3]))

    def site(self, name: str) -> np.ndarray:
        """``T_world_site`` (base frame)."""
        return self.robot.in_base(site_pose(self.model, self.data, name))

    def affordances(self) -> dict[str, np.ndarray]:
        """Every affordance frame in the scene, ``T_world_afford`` by site name."""
        out = {}
        for i in range(self.model.nsite):
            name = self.model.site(i).name
            if "/" in name:
                out[name] = self.robot.in_base(make_pose(self.data.site_xmat[i].reshape(3, 3), self.data.site_xpos[i]))
        return out

    def tilt(self, name: str) -> float:
        """Angle in radians between the object's z-axis and world z."""
        return float(np.arccos(np.clip(self.object_pose(name)[2, 2], -1.0, 1.0)))

    def touching(self, body_a: str, body_b_prefix: str) -> bool:
        """Whether any geom of body ``body_a`` touches a body whose name starts with the prefix."""
        m, d = self.model, self.data
        a = m.body(body_a).id
        for c in d.contact[: d.ncon]:
            b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
            for x, y in ((b1, b2), (b2, b1)):
                if x == a and m.body(y).name.startswith(body_b_prefix):
                    return True
        return False

    def render(self, renderer: mujoco.Renderer, camera: str = "scene") -> np.ndarray:
        renderer.update_scene(self.data, camera=camera)
        return renderer.render()
