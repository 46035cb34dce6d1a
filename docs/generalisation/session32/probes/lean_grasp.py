"""Probe: the teapot push's scripted demonstrator with its *grasp* (the approach above the handle, the descent,
the close and the lift) leaning towards the base by 0, 10 or 15 deg (a subclass here, the library unchanged; the
push stays upright), from the study's 20 IND and 20 OOD starts (1000-1019): success, the teapot's tilt at the end,
and the elbow's (joint 4's) least room to its limit over the push and over the grasp (degrees).
The lean turns the tool about the horizontal axis normal to the line from the base to the grasp point (the
fingers' closing axis once the handle faces the robot), fingertips towards the base, so in the oriented frame
(z up, facing the base) it is one fixed rotation at every place.
Run: MUJOCO_GL=egl python lean_grasp.py > lean_grasp.txt"""
import numpy as np
from scipy.spatial.transform import Rotation

import acpl.sim.demo as D
from acpl.collect import record_episode
from acpl.geometry import make_pose
from acpl.sim.env import TeaEnv

phase = {"name": "push"}


def leaning(lean_deg: float):
    class LeanGrasp(D.RotateGraspDemo):
        def grasp_pose(self, name, dz=0.0):
            phase["name"] = "grasp"
            T = super().grasp_pose(name, dz)
            r_hat = np.array([T[0, 3], T[1, 3], 0.0]) / np.linalg.norm(T[:2, 3])
            R = Rotation.from_rotvec(np.radians(lean_deg) * np.cross([0.0, 0.0, 1.0], r_hat)).as_matrix()
            return make_pose(R @ T[:3, :3], T[:3, 3])

    return LeanGrasp


for lean in (0.0, 10.0, 15.0):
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
            rows.append((s, good, ep["attrs"].get("reason") or ep["attrs"].get("failure"), float(np.hypot(T[0, 3], T[1, 3])),
                         float(np.degrees(env.world.tilt("teapot"))), push, grasp))
        print(f"lean {lean:.0f} deg, {split}: demonstrator succeeds {ok}/20; elbow room (deg), least over the push / "
              f"the grasp, median {np.nanmedian([r[5] for r in rows]):.1f} / {np.nanmedian([r[6] for r in rows]):.1f}, "
              f"least {np.nanmin([r[5] for r in rows]):.1f} / {np.nanmin([r[6] for r in rows]):.1f}")
        for s, good, fail, dist, tilt, push, grasp in rows:
            print(f"  {s} success {good} failure {fail} teapot {dist:.3f} m from the base, tilt {tilt:4.1f}: push {push:5.1f} grasp {grasp:5.1f}", flush=True)
        env.close()
