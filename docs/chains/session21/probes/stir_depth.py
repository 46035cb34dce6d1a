"""Probe: stir-spoon alone, OOD starts, ending as a chain's last segment does (at its progress
threshold held 8 actions, or on success) or as a single sub-task (success or time-out), from
the canonical grasp or one shifted towards the fingertips (held_depth, mm)."""
import json, sys
import numpy as np
from acpl.policy import load
from acpl.evaluate import make_env
from acpl.runtime import run_policy

ck, out = sys.argv[1], sys.argv[2]
modes = [(float(d), stop == "stop") for d, stop in (m.split(":") for m in sys.argv[3].split(","))]
policy = load(ck)
env = make_env("stir-spoon", "ood", start=policy.start_mode, arm=policy.arm)
res = {}
for d, stop in modes:
    rows = []
    for s in range(1000, 1020):
        env.reset(seed=s, options={"held_depth": d / 1000.0})
        seen = {"ok": False}
        def watch(e, seen=seen):
            seen["ok"] |= e.task.success(e.world, e.memo)
        r = run_policy(env, policy, s, reset=False, on_step=watch,
                       progress_stop=float(policy.progress_threshold) if stop else None, progress_hold=8)
        rows.append({"seed": s, "success": bool(seen["ok"]), "reason": r.outcome.reason, "steps": r.outcome.steps})
    res[f"{d}:{'stop' if stop else 'run'}"] = rows
    print(d, stop, np.mean([r["success"] for r in rows]), [(r["seed"], r["steps"]) for r in rows if not r["success"]], flush=True)
    json.dump(res, open(out, "w"))
