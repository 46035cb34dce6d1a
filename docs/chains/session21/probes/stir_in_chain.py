"""Probe: where the spoon's bowl sits in the tool frame when the stir begins, and how the stir goes,
in add-sugar chains (default+hold8 policies) against stir-spoon alone, OOD starts."""
import json, sys
import numpy as np
from acpl.chain import Handover, make_env as chain_env, run_chain
from acpl.evaluate import make_env
from acpl.geometry import invert_pose
from acpl.policy import load
from acpl.runtime import run_policy

seed_dir, out = sys.argv[1], sys.argv[2]
pick, stir = load(seed_dir.format(task="pick-spoon")), load(seed_dir.format(task="stir-spoon"))

def watcher(log):
    def on_step(e, task_name="stir-spoon"):
        if task_name != "stir-spoon":
            return
        T_tool_bowl = invert_pose(e.world.robot.tool_pose()) @ e.world.site("spoon/bowl")
        d = e.task.bowl_in_cup(e.world)
        bowl, rim = e.world.site("spoon/bowl")[:3, 3], e.world.site("cup/rim")[:3, 3]
        log.append({"p_tool_bowl_mm": (T_tool_bowl[:3, 3] * 1000).round(1).tolist(), "inside": d is not None,
                    "dz_mm": float((bowl[2] - rim[2]) * 1000), "r_mm": float(np.linalg.norm(bowl[:2] - rim[:2]) * 1000),
                    "turned": float(e.memo.get("turned", 0.0))})
    return on_step

res = {"chain": [], "alone": []}
env = chain_env("add-sugar", "ood", stir.start_mode, stir.arm)
for s in range(1000, 1025):
    log = []
    r = run_chain(env, "add-sugar", [pick, stir], s, handover=Handover(hold=8), on_step=watcher(log))
    res["chain"].append({"seed": s, "success": r.success, "reason": r.reason, "steps": log})
    json.dump(res, open(out, "w"))
env = make_env("stir-spoon", "ood", start=stir.start_mode, arm=stir.arm)
for s in range(1000, 1020):
    log = []
    r = run_policy(env, stir, s, on_step=watcher(log), progress_stop=float(stir.progress_threshold), progress_hold=8)
    res["alone"].append({"seed": s, "success": bool(r.outcome.success), "reason": r.outcome.reason, "steps": log})
    json.dump(res, open(out, "w"))
