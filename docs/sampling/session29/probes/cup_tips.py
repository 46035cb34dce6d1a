"""Probe (session 29): how the flow networks tip the cup at the OOD starts turned furthest.

For each policy and start, one episode with a step log: the cup's tilt, the handle's error from facing the
robot, and the tool relative to the cup (height above the table, horizontal distance from the cup's axis).
Printed per episode: outcome, the largest tilt and the step it happened, and over the push (the steps before
the handle first comes within 20 deg of facing) the lowest tool height and the nearest tool-axis distance.

usage: python cup_tips.py OUT.json NAME=CKPT[:STEPS[:ENSEMBLE_M]] ... -- SEED ...
"""
import json, sys
import numpy as np
from acpl.compute import use_threads
from acpl.evaluate import make_env
from acpl.policy import load
from acpl.runtime import run_policy

use_threads(1)
out, args = sys.argv[1], sys.argv[2:]
cut = args.index("--")
specs, seeds = args[:cut], [int(s) for s in args[cut + 1:]]
env = None
rows = []
for spec in specs:
    name, rest = spec.split("=", 1)
    parts = rest.split(":")
    pol = load(parts[0])
    if len(parts) > 1 and parts[1]:
        pol.cfg.inference_steps = int(parts[1])
    if len(parts) > 2:
        pol.cfg.temporal_ensemble, pol.cfg.n_action_steps = float(parts[2]), 1
    env = env or make_env("rotate-grasp-cup", "ood", start=pol.start_mode, arm=pol.arm)
    for s in seeds:
        log = []

        def step(e):
            T_cup, T_tool = e.world.object_pose("cup"), e.world.robot.tool_pose()
            d = T_tool[:3, 3] - T_cup[:3, 3]
            log.append((float(np.rad2deg(e.world.tilt("cup"))), float(np.rad2deg(e.task.handle_error(e.world))),
                        float(T_tool[2, 3]), float(np.hypot(d[0], d[1]))))

        r = run_policy(env, pol, s, on_step=step)
        L = np.array(log)
        near = np.nonzero(np.abs(L[:, 1]) < 20)[0]
        push = L[: near[0] + 1] if len(near) else L
        row = {"policy": name, "seed": s, "success": bool(r.outcome.success), "reason": r.outcome.reason,
               "steps": len(L), "max_tilt_deg": float(L[:, 0].max()), "max_tilt_step": int(L[:, 0].argmax()),
               "start_error_deg": float(L[0, 1]), "push_steps": len(push),
               "push_min_tool_z": float(push[:, 2].min()), "push_min_axis_dist": float(push[:, 3].min()),
               "tilt_over_10_at": int(np.argmax(L[:, 0] > 10)) if (L[:, 0] > 10).any() else None}
        rows.append(row)
        print(json.dumps(row), flush=True)
json.dump(rows, open(out, "w"), indent=1)
