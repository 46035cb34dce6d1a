"""Probe: the teapot push's scripted demonstrator with its fingers leaning towards the base during the push
(a subclass here, the library unchanged), from the study's 20 IND and 20 OOD starts (1000-1019): success, and
the elbow's (joint 4's) least room to its limit in the push and in the grasp that follows (degrees).
The lean turns the tool about the horizontal axis normal to the line from the base to the object's centre, so in
the oriented frame (z up, facing the base) it is one fixed rotation at every place. The grasp stays vertical.
Run: MUJOCO_GL=egl python lean_push.py > lean_push.txt"""
import numpy as np
from scipy.spatial.transform import Rotation

import acpl.sim.demo as D
from acpl.collect import record_episode
from acpl.geometry import make_pose
from acpl.sim.env import TeaEnv

phase = {"name": "push"}


def leaning(lean_deg: float):
    class LeanPush(D.RotateGraspDemo):
        def tool_at(self, angle, radius, z):
            T = super().tool_at(angle, radius, z)
            c = self.world.object_pose(self.task.obj)[:3, 3]
            r_hat = np.array([c[0], c[1], 0.0]) / np.linalg.norm(c[:2])
            R = Rotation.from_rotvec(np.radians(lean_deg) * np.cross([0.0, 0.0, 1.0], r_hat)).as_matrix()
            return make_pose(R @ T[:3, :3], T[:3, 3])

        def grasp_pose(self, name, dz=0.0):
            phase["name"] = "grasp"
            return super().grasp_pose(name, dz)

    return LeanPush


for lean in (0.0, 15.0):
    D.DEMONSTRATORS["rotate-grasp-teapot"] = leaning(lean)
    for split in ("ind", "ood"):
        env = TeaEnv("rotate-grasp-teapot", split)
        robot = env.world.robot
        lo, hi = robot.jnt_range[3]
        step = env.step_pose
        room = {"push": [], "grasp": []}

        def watched(*a, **k):
            out = step(*a, **k)
            q4 = robot.data.qpos[robot.qadr][3]
            room[phase["name"]].append(np.degrees(min(q4 - lo, hi - q4)))
            return out

        env.step_pose = watched
        ok, rows = 0, []
        for s in range(1000, 1020):
            for v in room.values():
                v.clear()
            phase["name"] = "push"
            ep = record_episode(env, s)
            T = env.world.object_pose("teapot")
            good = bool(ep["attrs"]["success"])
            ok += good
            push = min(room["push"]) if room["push"] else float("nan")
            grasp = min(room["grasp"]) if room["grasp"] else float("nan")
            rows.append((s, good, ep["attrs"].get("reason") or ep["attrs"].get("failure"), float(np.hypot(T[0, 3], T[1, 3])), push, grasp))
        print(f"lean {lean:.0f} deg, {split}: demonstrator succeeds {ok}/20; elbow room (deg), least over the push / "
              f"the grasp, median {np.nanmedian([r[4] for r in rows]):.1f} / {np.nanmedian([r[5] for r in rows]):.1f}")
        for s, good, fail, dist, push, grasp in rows:
            print(f"  {s} success {good} failure {fail} teapot {dist:.3f} m from the base: push {push:5.1f} grasp {grasp:5.1f}")
        env.close()
