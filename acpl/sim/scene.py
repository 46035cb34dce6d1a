"""The MuJoCo world: a Franka Panda on a table, tea-set objects, four cameras
(``scene`` for viewing, ``perception`` for pose tracking, ``perception_side``
at the robot's left for the vision pipeline's second view, ``wrist`` on the hand).

World frame = robot base frame: origin at the Panda's base, z up, x towards the
table's far edge. The table top is the plane z = 0. The Panda model with meshes
ships in the gymnasium-robotics wheel (kitchen_franka, MIT/Apache); we patch it
with the datasheet limit of joint 4, gravity compensation, a grasp site between
the finger pads and a firmer, realistic-friction gripper (see DESIGN.md).
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping
from functools import lru_cache
from typing import NamedTuple

import mujoco

from acpl.errors import InputError
from acpl.sim.markers import add_markers
from acpl.sim.objects import TEA_SET

#: Grasp site between the finger pads, in link7 coordinates (pads span z 0.20-0.25).
GRASP_SITE_Z = 0.226
#: Datasheet limit of joint 4 (the kitchen model stops at -0.4). Joint 6 keeps the
#: kitchen range, which is the datasheet range shifted by that model's link offset.
JOINT4_RANGE = (-3.0718, -0.0698)
#: The cameras that perceive (``acpl.perception``): in front of the robot, at the table's left, at its right.
PERCEPTION_CAMERAS = ("perception", "perception_side", "perception_right")
ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("robot:panda0_finger_joint1", "robot:panda0_finger_joint2")
#: Finger position gain (N/m): about 18 N squeeze on a 1 cm handle, per DESIGN.md.
FINGER_KP = 3500.0
FINGER_TORSIONAL_FRICTION = 0.005


class ArmGains(NamedTuple):
    """Factors on the kitchen_franka model's joint position gains (kp 870 N m/rad on
    joints 1-4, 120 on the wrist joints 5-7; no velocity gain, joint damping 100 / 10)."""

    joints_1_4: float
    joints_5_7: float


#: The arm's joint gains, by name. ``kitchen``: the model's own; it tracks a moving target
#: 8-9 mm behind, and its Cartesian stiffness changes with the arm's configuration, so
#: a push from near the base sinks and tilts the object where the same push at the
#: training place does not. ``stiff``: twice kp on joints 1-4 (lag 3.5-4 mm, pushes alike
#: over the table); a stiffer wrist too lets a held teapot slip in the fingers (the pour's
#: demonstrator fails). ``benchmarks/bench_arm.py`` measures both; docs/generalisation.
ARM_GAINS = {"kitchen": ArmGains(1.0, 1.0), "stiff": ArmGains(2.0, 1.0)}
DEFAULT_ARM = "kitchen"


def check_arm(arm: str) -> str:
    """``arm`` if it names an entry of :data:`ARM_GAINS`, else an :class:`InputError`."""
    if arm not in ARM_GAINS:
        raise InputError(f"unknown arm {arm!r}; choose from {', '.join(ARM_GAINS)}")
    return arm


@lru_cache(maxsize=1)
def franka_dir() -> str:
    # find_spec locates the wheel without importing it (its import prints notices).
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("acpl.sim needs gymnasium-robotics for the Panda meshes: pip install gymnasium-robotics")
    root = list(spec.submodule_search_locations)[0]
    return os.path.join(root, "envs/assets/kitchen_franka/franka_assets")


def _robot_xml(body_xml: str = "", with_scene: bool = True) -> str:
    d = franka_dir()
    scene = ""
    if with_scene:
        scene = f"""
    <light pos="0.5 -0.6 1.6" dir="-0.1 0.5 -1" diffuse="0.7 0.7 0.7" castshadow="false"/>
    <light pos="0.5 0.6 1.6" dir="-0.1 -0.5 -1" diffuse="0.4 0.4 0.4" castshadow="false"/>
    <geom name="table" type="box" size="0.45 0.6 0.02" pos="0.6 0 -0.02" rgba="0.55 0.42 0.3 1"
          friction="0.6 0.005 0.0001"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.76" rgba="0.3 0.33 0.36 1"/>
    <camera name="scene" pos="1.25 0 0.65" xyaxes="0 1 0 -0.45 0 0.89" fovy="50"/>
    <camera name="perception" pos="0.78 0 0.48" xyaxes="0 1 0 -0.829 0 0.559" fovy="45"/>
    <camera name="perception_side" pos="0.48 0.5 0.42" xyaxes="-0.999 -0.040 0 0.024 -0.594 0.804" fovy="60"/>
    <camera name="perception_right" pos="0.48 -0.5 0.42" xyaxes="0.999 -0.040 0 0.024 0.594 0.804" fovy="60"/>
    {body_xml}"""
    return f"""<mujoco model="acpl_tea">
  <include file="{d}/assets.xml"/>
  <compiler meshdir="{d}/meshes" angle="radian"/>
  <option timestep="0.002" cone="elliptic" impratio="10" noslip_iterations="10"/>
  <size memory="64M"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="0"/></visual>
  <include file="{d}/actuator.xml"/>
  <worldbody>
    <include file="{d}/chain.xml"/>{scene}
  </worldbody>
</mujoco>"""


def _patch_robot(spec: mujoco.MjSpec, arm: str = DEFAULT_ARM) -> None:
    gains = ARM_GAINS[check_arm(arm)]
    for i, joint in enumerate(ARM_JOINTS):
        scale = gains.joints_1_4 if i < 4 else gains.joints_5_7
        act = spec.actuator(joint.removeprefix("robot:"))
        act.gainprm[0] *= scale
        act.biasprm[1] *= scale
    for body in spec.bodies:
        if body.name.startswith("panda0_"):
            body.gravcomp = 1.0
    spec.joint("robot:panda0_joint4").range = JOINT4_RANGE
    link7 = spec.body("panda0_link7")
    link7.add_site(name="grasp", pos=[0, 0, GRASP_SITE_Z], euler=[0, 0, -0.785398], size=[0.005] * 3)
    link7.add_camera(name="wrist", pos=[0.06, 0, 0.12], euler=[0, 0, -0.785398], fovy=70)
    for name in ("r_gripper_finger_joint", "l_gripper_finger_joint"):
        act = spec.actuator(name)
        act.gainprm[0] = FINGER_KP
        act.biasprm[1] = -FINGER_KP
    for geom in spec.geoms:
        if geom.classname.name == "panda_finger" or (geom.parent.name or "").endswith("finger"):
            geom.friction = [1.0, FINGER_TORSIONAL_FRICTION, 0.0001]


#: The slide joints (and their servos, after the arm's nine actuators) of a moving base.
BASE_JOINTS = ("panda0_base_x", "panda0_base_y")


def _add_moving_base(spec: mujoco.MjSpec) -> None:
    """Put the Panda's base on two horizontal slide joints, each with a stiff position
    servo (:data:`acpl.sim.base.BASE_KP`, ``BASE_KV``); see :mod:`acpl.sim.base`."""
    from acpl.sim.base import BASE_KP, BASE_KV

    base = spec.body("panda0_link0")
    for name, axis in zip(BASE_JOINTS, ([1, 0, 0], [0, 1, 0])):
        base.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, range=[-0.3, 0.3], limited=True)
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=BASE_KP, kv=BASE_KV)


def build_model(objects: Mapping[str, object] | None = None, markers: bool = False,
                arm: str = DEFAULT_ARM, moving_base: bool = False) -> mujoco.MjModel:
    """Compile the tea world with ``objects`` (body name -> object from
    :mod:`acpl.sim.objects`; default: the whole tea set). ``markers`` puts an
    ArUco sticker on each object (visual only; see :mod:`acpl.sim.markers`).
    ``arm`` names the arm's joint gains (:data:`ARM_GAINS`). ``moving_base`` puts the
    base on servoed slide joints (:data:`BASE_JOINTS`; :mod:`acpl.sim.base`)."""
    objects = TEA_SET if objects is None else objects
    bodies = [obj.mjcf(name) for name, obj in objects.items()]
    spec = mujoco.MjSpec.from_string(_robot_xml("\n    ".join(bodies)))
    _patch_robot(spec, arm)
    if moving_base:
        _add_moving_base(spec)
    if markers:
        add_markers(spec, dict(objects))
    return spec.compile()


@lru_cache(maxsize=1)
def build_ik_model() -> mujoco.MjModel:
    """The arm alone, for inverse kinematics (objects' free joints stay out of the QP)."""
    spec = mujoco.MjSpec.from_string(_robot_xml(with_scene=False))
    _patch_robot(spec)
    return spec.compile()
