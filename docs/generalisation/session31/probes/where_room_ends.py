"""Probe: where over the teapot push's scripted demonstration (OOD starts near the base) the elbow has least room to
its limit: the step, the tool's position, and the room at the first step (the approach's pre-pose).
Run: MUJOCO_GL=egl python where_room_ends.py > where_room_ends.txt"""
import numpy as np
from acpl.collect import record_episode
from acpl.sim.env import TeaEnv
env = TeaEnv("rotate-grasp-teapot", "ood")
robot = env.world.robot
lo, hi = robot.jnt_range[3]
step = env.step_pose
room = []
def watched(*a, **k):
    out = step(*a, **k)
    q4 = robot.data.qpos[robot.qadr][3]
    room.append((np.degrees(min(q4 - lo, hi - q4)), robot.tool_pose()[:3, 3].copy()))
    return out
env.step_pose = watched
for s in (1004, 1009, 1010, 1007, 1016):
    room.clear()
    ep = record_episode(env, s)
    r = np.array([x[0] for x in room]); i = int(np.argmin(r))
    q4 = np.degrees(robot.data.qpos[robot.qadr][3])
    print(s, f"T {len(r)} room at step 0 {r[0]:.1f}, least {r[i]:.1f} at step {i} tool at {np.round(room[i][1],3)} (|xy| {np.hypot(*room[i][1][:2]):.3f}); room at 25/50/75% {np.percentile(r,25):.1f}/{np.percentile(r,50):.1f}/{np.percentile(r,75):.1f}")
