"""Probe: which part of rotate-grasp-teapot's success predicate is missing when utilise-teapot's first segment is
handed over unfinished, or when its success comes and goes. Re-runs session 32's push_traces.py rows (training
seed 0, the library's sub-policies, no hand-over, to the time limit; same starts and noise, so the same actions)
and records after every executed action each condition of ``RotateGrasp.success``: the teapot's height (m), the
handle's angle from facing the robot (deg), the teapot's tilt (deg), held by the gripper, the gripper's state, the
handle's grasp site in the tool frame (mm, ``acpl.chain.in_hand_pose``), and the predicted progress.
Run: MUJOCO_GL=egl python teapot_conditions.py LIB OUT.json SPLIT SEED [SEED ...]  (torch at one thread)"""
import json
import os
import sys

import numpy as np
import torch

from acpl.chain import get_composition, in_hand_pose, load_chain, make_env, sample_start
from acpl.runtime import run_policy
from acpl.sim.tasks import get_task, held_by_gripper

torch.set_num_threads(1)
lib, out, split, seeds = sys.argv[1], sys.argv[2], sys.argv[3], [int(s) for s in sys.argv[4:]]
name = "utilise-teapot"
try:
    rows = json.load(open(out))
except FileNotFoundError:
    rows = []
push = load_chain(f"{lib}/{{task}}", name)[0]
task = get_composition(name)[0]
env = make_env(name, split, start=push.start_mode, arm=push.arm)
for s in seeds:
    rng = np.random.default_rng([s, 17])
    env.task = get_task(task)
    env.reset(seed=s, options={"start": sample_start(name, split, rng)})
    log = {"z": [], "handle_deg": [], "tilt_deg": [], "held": [], "gripper": [], "grasp_mm": [], "success": []}

    def on_step(e):
        t = e.task
        log["z"].append(round(float(e.world.object_pose(t.obj)[2, 3]), 4))
        log["handle_deg"].append(round(float(np.rad2deg(t.handle_error(e.world))), 1))
        log["tilt_deg"].append(round(float(np.rad2deg(e.world.tilt(t.obj))), 1))
        log["held"].append(bool(held_by_gripper(e.world, t.obj)))
        log["gripper"].append(round(float(e.world.robot.gripper_state()), 3))
        log["grasp_mm"].append([round(float(x) * 1000, 1) for x in in_hand_pose(e, t.obj)[:3, 3]])
        log["success"].append(bool(t.success(e.world, e.memo)))

    r = run_policy(env, push, s, reset=False, stop_on_success=False, on_step=on_step)
    rows.append({"split": split, "seed": s, "threshold": float(push.progress_threshold),
                 "progress": [round(float(p), 3) for p in r.progress], **log})
    print(split, s, len(log["z"]), r.outcome.reason, flush=True)
    with open(out + ".tmp", "w") as f:
        json.dump(rows, f)
    os.replace(out + ".tmp", out)
env.close()
