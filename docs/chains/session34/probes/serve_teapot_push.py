"""Probe: serve-tea's teapot push, per step: the arm's joints and their distance to their limits (deg), the tool's
pose, the teapot's pose and its handle's angle from facing the robot. Runs serve-tea (the library's sub-policies in
LIB, today's hand-over) on the given chain seeds and stops after the teapot's push (or at the chain's end).
Run: MUJOCO_GL=egl python serve_teapot_push.py LIB OUT.json SPLIT SEED [SEED ...]  (torch at one thread)"""
import json
import os
import sys

import numpy as np
import torch

from acpl.chain import Handover, load_chain, make_env, run_chain
from acpl.geometry import yaw_of

torch.set_num_threads(1)
lib, out, split, seeds = sys.argv[1], sys.argv[2], sys.argv[3], [int(s) for s in sys.argv[4:]]
name = "serve-tea"
try:
    rows = json.load(open(out))
except FileNotFoundError:
    rows = []
policies = load_chain(f"{lib}/{{task}}", name)
env = make_env(name, split, start=policies[0].start_mode, arm=policies[0].arm)


class Past(Exception):
    pass


for s in seeds:
    log = {"q_deg": [], "limit_gap_deg": [], "tool": [], "teapot": [], "handle_deg": [], "tilt_deg": []}

    def on_step(e, task_name):
        if task_name == "pour-tea":
            raise Past
        if task_name != "rotate-grasp-teapot":
            return
        r = e.world.robot
        q = r.q
        gap = np.minimum(q - r.jnt_range[:, 0], r.jnt_range[:, 1] - q)
        T = r.in_base(r.tool_pose())
        P = r.in_base(e.world.object_pose("teapot"))
        log["q_deg"].append([round(float(x), 1) for x in np.rad2deg(q)])
        log["limit_gap_deg"].append([round(float(x), 1) for x in np.rad2deg(gap)])
        log["tool"].append([round(float(x), 4) for x in T[:3, 3]] + [round(float(np.rad2deg(yaw_of(T[:3, :3]))), 1)])
        log["teapot"].append([round(float(x), 4) for x in P[:3, 3]] + [round(float(np.rad2deg(yaw_of(P[:3, :3]))), 1)])
        log["handle_deg"].append(round(float(np.rad2deg(e.task.handle_error(e.world))), 1))
        log["tilt_deg"].append(round(float(np.rad2deg(e.world.tilt("teapot"))), 1))

    try:
        res = run_chain(env, name, policies, s, handover=Handover(), on_step=on_step)
        reason = res.reason or "success"
    except Past:
        reason = "push handed over"
    rows.append({"split": split, "seed": s, "reason": reason, **log})
    print(split, s, len(log["q_deg"]), reason, flush=True)
    with open(out + ".tmp", "w") as f:
        json.dump(rows, f)
    os.replace(out + ".tmp", out)
env.close()
