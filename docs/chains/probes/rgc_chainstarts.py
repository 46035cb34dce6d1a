"""rotate-grasp-cup from the cup-rearrangement chain starts (seeds 1000-1024), in the chain's world:
the first segment of the chain under the oracle hand-over, alone. usage: CKPT SPLIT OUT.json"""
import json, sys, numpy as np
from acpl.compute import use_threads
from acpl.chain import make_env, sample_start
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.tasks import get_task
use_threads(1)
pol = load(sys.argv[1]); split = sys.argv[2]
env = make_env("cup-rearrangement", split, start=pol.start_mode, arm=pol.arm)
rows = []
for seed in range(1000, 1025):
    env.task = get_task("rotate-grasp-cup")
    st = sample_start("cup-rearrangement", split, np.random.default_rng([seed, 17]))
    env.reset(seed=seed, options={"start": st})
    e0 = float(np.degrees(env.task.handle_error(env.world)))
    r = run_policy(env, pol, seed, reset=False)
    rows.append({"seed": seed, "success": bool(r.outcome.success), "reason": r.outcome.reason, "handle_start_deg": e0})
    print(seed, "%+.0f" % e0, r.outcome.success, r.outcome.reason, flush=True)
json.dump({"checkpoint": sys.argv[1], "split": split, "successes": sum(x["success"] for x in rows), "episodes": len(rows),
           "per_episode": rows}, open(sys.argv[3], "w"), indent=1)
