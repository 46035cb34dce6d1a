"""Probe: the teapot push's scripted demonstrator from the study's evaluation starts (1000-1019),
its success and the least room each arm joint had to its limit over the episode (degrees).
Run: MUJOCO_GL=egl python demo_joint_room.py > demo_joint_room.txt"""
import numpy as np

from acpl.collect import record_episode
from acpl.sim.env import TeaEnv

for split in ("ind", "ood"):
    env = TeaEnv("rotate-grasp-teapot", split)
    robot = env.world.robot
    lo, hi = robot.jnt_range[:, 0], robot.jnt_range[:, 1]
    step = env.step_pose
    room: list = []

    def watched(*a, **k):
        out = step(*a, **k)
        q = robot.data.qpos[robot.qadr]
        room.append(np.minimum(q - lo, hi - q))
        return out

    env.step_pose = watched
    for s in range(1000, 1020):
        room.clear()
        ep = record_episode(env, s)
        r = np.rad2deg(np.min(room, axis=0))
        T = env.world.object_pose("teapot")
        print(f"{split} {s} success {bool(ep['attrs']['success'])} failure {ep['attrs'].get('failure')} "
              f"teapot at ({T[0, 3]:.3f}, {T[1, 3]:.3f}) least room per joint (deg) "
              + " ".join(f"{x:5.1f}" for x in r), flush=True)
