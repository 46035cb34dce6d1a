"""Probe (kinematics only, no physics): the elbow's (joint 4's) room to its limit when the tool stands at the
teapot's push height at distances from the base, vertical or with its fingers tilted back towards the base.

Session 28 found the teapot push's OOD joint limits where the demonstrator itself has 0-1.5 deg of elbow room
(teapot 0.32-0.36 m from the base) and named a push with the fingers tilted back as the untried fix. This asks
how much room a tilt of 15 or 30 deg would give, before anyone builds that demonstrator.
Run: MUJOCO_GL=egl python tilt_room.py > tilt_room.txt"""
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from acpl.geometry import make_pose, rot_z
from acpl.sim.env import TeaEnv
from acpl.sim.robot import Q_HOME
from acpl.sim.tasks import R_TOOL_DOWN

env = TeaEnv("rotate-grasp-teapot", "ood")
env.reset(seed=1000)
robot = env.world.robot
teapot = env.world.objects["teapot"]
z = teapot.handle_centre[2] + 0.01  # the push's height above the table (RotateGraspDemo.run)
lo, hi = robot.jnt_range[3]
print(f"push height {z:.3f} m; joint 4 range [{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg")
print("r (m) | tool yaw rel. radial (deg) | tilt (deg) | IK error (mm) | joint 4 room (deg) | fingers' lean")
for r in (0.30, 0.34, 0.38, 0.45, 0.55):
    for bearing in (0.0,):
        b = np.radians(bearing)
        p = np.array([r * np.cos(b), r * np.sin(b), z])
        for yaw_rel in (0.0, 90.0, 180.0):
            for tilt in (0.0, 15.0, -15.0, 30.0, -30.0):
                # tilt about the horizontal axis normal to the radial direction; the printed lean says which way the
                # fingers point: positive, towards the base (the wrist further out); negative, away from it
                R = rot_z(b + np.radians(yaw_rel)) @ R_TOOL_DOWN
                axis = np.array([-np.sin(b), np.cos(b), 0.0])  # horizontal, normal to the radial line
                R = Rotation.from_rotvec(-np.radians(tilt) * axis).as_matrix() @ R
                T = make_pose(R, p)
                robot.reset(Q_HOME)
                q = robot.solve_ik(T, Q_HOME.copy(), iterations=400)
                robot.data.qpos[robot.qadr] = q
                mujoco.mj_forward(robot.model, robot.data)
                err = np.linalg.norm(robot.tool_pose()[:3, 3] - p) * 1000
                z_tool = robot.tool_pose()[:3, 2]
                room = np.degrees(min(q[3] - lo, hi - q[3]))
                print(f"{r:.2f} bearing {bearing:4.0f} | {yaw_rel:5.0f} | {tilt:4.0f} | {err:6.1f} | {room:6.1f}"
                      f"   (fingers' radial lean {np.degrees(np.arcsin(-(z_tool[:2] @ p[:2]) / r)):+.0f} deg)")
