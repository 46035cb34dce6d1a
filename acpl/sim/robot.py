"""The Panda as a robot interface: end-effector targets in, physics out.

``Panda.act(T_world_target, gripper)`` runs one control tick: differential IK
with mink (joint position and velocity limits respected) moves the joint
position targets towards the tool target, then physics runs ``substeps`` steps.
Tracking is watched: when the tool stays farther than ``JOINT_LIMIT_POS_TOL`` /
``JOINT_LIMIT_ROT_TOL`` from its target for ``JOINT_LIMIT_TIME`` seconds while
a joint sits within ``LIMIT_MARGIN`` of its limit, ``joint_limit`` is raised.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from acpl.geometry import invert_pose, make_pose, rotation_angle
from acpl.interface import GRIPPER_CLOSED
from acpl.sim.scene import ARM_JOINTS, BASE_JOINTS, FINGER_JOINTS, build_ik_model

CONTROL_DT = 0.02  # s, 50 Hz IK
#: Panda joint velocity limits (rad/s, datasheet).
VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
JOINT_LIMIT_POS_TOL = 0.02  # m
JOINT_LIMIT_ROT_TOL = np.deg2rad(10.0)
JOINT_LIMIT_TIME = 1.0  # s
LIMIT_MARGIN = np.deg2rad(2.0)
FINGER_OPEN = 0.04  # m per finger
#: Home joint configuration (rad): tool at (0.35, 0, 0.25), pointing down, x forward.
Q_HOME = np.array([0.219, -0.553, -0.227, -2.77, -0.149, 0.653, 0.117])


def servo_lag(model: mujoco.MjModel) -> float:
    """How far (s) the arm's tool trails a target that moves steadily in the base's frame: the
    shoulder and elbow servos' time constant (joint damping over position gain, joints 1-4, the
    joints that place the tool) plus the control tick in which a new target takes effect. A
    position servo ``tau = kp (q* - q) - d qdot`` follows a ramp ``q*`` at ``d / kp`` behind. On a
    moving base the arm's controller leads each target by the base's motion over this time
    (:meth:`acpl.sim.env.TeaEnv._drive`); ``benchmarks/bench_base.py`` measures what is left."""
    lags = []
    for joint in ARM_JOINTS[:4]:
        act = model.actuator(joint.removeprefix("robot:")).id
        lags.append(model.dof_damping[model.joint(joint).dofadr[0]] / model.actuator_gainprm[act, 0])
    return float(np.median(lags)) + CONTROL_DT


def site_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    """``T_world_site`` of a named site, (4, 4)."""
    sid = model.site(name).id
    return make_pose(data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid])


class Panda:
    """Drives the Panda in a compiled tea world ``model`` (see :mod:`acpl.sim.scene`).

    Poses in and out are in the robot's base frame (acpl's world frame). On a moving
    base (a model built with ``moving_base``), ``base_motion`` (an
    :class:`acpl.sim.base.BaseSway`) drives the base's servos every control tick."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, substeps: int | None = None,
                 base_motion=None):
        self.model, self.data = model, data
        self.substeps = substeps or int(round(CONTROL_DT / model.opt.timestep))
        moving = all(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) >= 0 for j in BASE_JOINTS)
        if base_motion is not None and not moving:
            raise ValueError("a base motion needs a model built with moving_base=True")
        self.base_motion = base_motion
        self.base_qadr = np.array([model.joint(j).qposadr[0] for j in BASE_JOINTS]) if moving else None
        self.base_act = np.array([model.actuator(j).id for j in BASE_JOINTS]) if moving else None
        self.base_dofadr = np.array([model.joint(j).dofadr[0] for j in BASE_JOINTS]) if moving else None
        link0 = model.body("panda0_link0")
        if moving and (np.any(link0.pos != 0.0) or np.any(link0.quat != [1.0, 0.0, 0.0, 0.0])):
            raise ValueError("a moving base needs the arm's link0 at the model's origin (base_pose assumes it)")
        self.qadr = np.array([model.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.finger_qadr = np.array([model.joint(j).qposadr[0] for j in FINGER_JOINTS])
        self.jnt_range = np.array([model.joint(j).range for j in ARM_JOINTS])
        self.lag = servo_lag(model)
        self.ik_model = build_ik_model()
        self.config = mink.Configuration(self.ik_model)
        self.task = mink.FrameTask("grasp", "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3)
        self.posture = mink.PostureTask(self.ik_model, cost=1e-3)
        self.limits = [
            mink.ConfigurationLimit(self.ik_model),
            mink.VelocityLimit(self.ik_model, dict(zip(ARM_JOINTS, VELOCITY_LIMITS))),
        ]
        self.reset_monitor()

    # ---- state -----------------------------------------------------------------
    def reset(self, q_arm: np.ndarray = Q_HOME, gripper: float = 0.0) -> None:
        """Put the arm at ``q_arm`` with the gripper open (0) or closed (1), at rest."""
        self.data.qpos[self.qadr] = q_arm
        self.data.qpos[self.finger_qadr] = FINGER_OPEN * (1.0 - gripper)
        self.data.ctrl[:7] = q_arm
        self.data.ctrl[7:9] = FINGER_OPEN * (1.0 - gripper)
        if self.base_qadr is not None:  # the base back at the origin of the simulator's frame
            self.data.qpos[self.base_qadr] = 0.0
            self.data.ctrl[self.base_act] = 0.0
        q_ik = np.zeros(self.ik_model.nq)
        q_ik[:7] = q_arm
        self.posture.set_target(q_ik)
        self.q_home = np.array(q_arm, dtype=np.float64)  # the episode's start: the IK's posture target
        self.reset_monitor()

    def reset_monitor(self) -> None:
        self.bad_time = 0.0

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    def base_pose(self) -> np.ndarray:
        """``T_sim_base``: the base in the simulator's fixed frame (identity on a fixed base)."""
        if self.base_qadr is None:
            return np.eye(4)
        # from the slide joints themselves (valid before mj_forward): the base's body frame is
        # the simulator's at zero slide (the kitchen model puts link0 at the origin)
        x, y = self.data.qpos[self.base_qadr]
        return make_pose(np.eye(3), [x, y, 0.0])

    def base_velocity(self) -> np.ndarray:
        """The base's velocity (vx, vy) in the simulator's fixed frame (m/s), as its odometry
        reports it: the slide joints' velocities (zeros on a fixed base)."""
        if self.base_dofadr is None:
            return np.zeros(2)
        return self.data.qvel[self.base_dofadr].copy()

    def in_base(self, T_sim_x: np.ndarray) -> np.ndarray:
        """``T_base_x`` (acpl's ``T_world_x``) from a pose in the simulator's fixed frame."""
        return T_sim_x if self.base_qadr is None else invert_pose(self.base_pose()) @ T_sim_x

    def tool_pose(self) -> np.ndarray:
        """``T_world_tool``: the grasp site between the finger pads, in the base frame."""
        return self.in_base(site_pose(self.model, self.data, "grasp"))

    def gripper_state(self) -> float:
        """Finger closure in [0, 1]: 0 fully open, 1 fully closed."""
        return float(1.0 - self.data.qpos[self.finger_qadr].mean() / FINGER_OPEN)

    # ---- control ---------------------------------------------------------------
    def solve_ik(self, T_world_target: np.ndarray, q: np.ndarray, iterations: int = 1) -> np.ndarray:
        """Joint targets one control tick towards ``T_world_target`` from ``q``."""
        q_ik = np.zeros(self.ik_model.nq)
        q_ik[:7] = q
        self.config.update(q_ik)
        self.task.set_target(mink.SE3.from_matrix(T_world_target))
        for _ in range(iterations):
            v = mink.solve_ik(self.config, [self.task, self.posture], CONTROL_DT, "daqp", 1e-3, limits=self.limits)
            self.config.integrate_inplace(v, CONTROL_DT)
        return self.config.q[:7].copy()

    def act(self, T_world_target: np.ndarray, gripper: float) -> bool:
        """One control tick. ``gripper`` >= ``GRIPPER_CLOSED`` closes. Returns True while the
        tracking monitor sees no joint-limit stall."""
        self.data.ctrl[:7] = self.solve_ik(T_world_target, self.q)
        self.data.ctrl[7:9] = 0.0 if gripper >= GRIPPER_CLOSED else FINGER_OPEN
        if self.base_motion is not None:
            self.data.ctrl[self.base_act] = self.base_motion.offset(self.data.time + CONTROL_DT)
        mujoco.mj_step(self.model, self.data, self.substeps)
        return self._monitor(T_world_target)

    def _monitor(self, T_world_target: np.ndarray) -> bool:
        T = self.tool_pose()
        pos_err = np.linalg.norm(T[:3, 3] - T_world_target[:3, 3])
        rot_err = rotation_angle(T[:3, :3].T @ T_world_target[:3, :3])
        q = self.q
        at_limit = np.any((q - self.jnt_range[:, 0] < LIMIT_MARGIN) | (self.jnt_range[:, 1] - q < LIMIT_MARGIN))
        if at_limit and (pos_err > JOINT_LIMIT_POS_TOL or rot_err > JOINT_LIMIT_ROT_TOL):
            self.bad_time += CONTROL_DT
        else:
            self.bad_time = 0.0
        return self.bad_time < JOINT_LIMIT_TIME

    def settle_ik(self, T_world_target: np.ndarray, iterations: int = 300) -> np.ndarray:
        """Joint configuration reaching ``T_world_target`` from the current one (no physics)."""
        return self.solve_ik(T_world_target, self.q, iterations)

    def home_posture(self, T_world_target: np.ndarray, iterations: int = 300) -> np.ndarray:
        """Joint configuration (7,) reaching ``T_world_target`` from the episode's start configuration
        (no physics): the posture the arm has there when it came from its start, as every sub-task's
        demonstrations that begin with an empty gripper do. The 7-joint arm reaches one tool pose in
        many postures; a chain that ran other sub-tasks before leaves it in another one."""
        return self.solve_ik(T_world_target, self.q_home, iterations)

    def joint_path_deviation(self, q_to: np.ndarray, T_world_target: np.ndarray, samples: int = 21) -> float:
        """The largest distance (m) of the tool from ``T_world_target``'s position along the straight
        joint-space path from the current configuration to ``q_to`` (kinematics only, on a scratch copy:
        the simulation is not touched)."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.data.qpos
        q_from, worst = self.q, 0.0
        for a in np.linspace(0.0, 1.0, samples):
            data.qpos[self.qadr] = (1.0 - a) * q_from + a * np.asarray(q_to)
            mujoco.mj_kinematics(self.model, data)
            p = self.in_base(site_pose(self.model, data, "grasp"))[:3, 3]
            worst = max(worst, float(np.linalg.norm(p - T_world_target[:3, 3])))
        return worst

    def act_joints(self, q_target: np.ndarray, gripper: float) -> None:
        """One control tick towards joint position targets ``q_target`` (7,) (rad), without IK: a
        joint-space move. The caller keeps the targets inside the joint ranges."""
        self.data.ctrl[:7] = q_target
        self.data.ctrl[7:9] = 0.0 if gripper >= GRIPPER_CLOSED else FINGER_OPEN
        if self.base_motion is not None:
            self.data.ctrl[self.base_act] = self.base_motion.offset(self.data.time + CONTROL_DT)
        mujoco.mj_step(self.model, self.data, self.substeps)
        self.reset_monitor()
