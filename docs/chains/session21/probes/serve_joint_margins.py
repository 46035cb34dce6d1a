"""Probe: each serve-tea segment's first arm configuration, as the margin (deg) of every joint to its
limit, in chains of the session-21 default's seed-0 policies (the pour default-grasp2's), OOD."""
import sys
import numpy as np
from acpl.chain import Handover, get_composition, make_env, run_chain
from acpl.policy import load

root = sys.argv[1]  # a study folder
tasks = get_composition("serve-tea")
policies = [load(f"{root}/checkpoints/{'default-grasp2' if t == 'pour-tea' else 'default'}/{t}/s0") for t in tasks]
env = make_env("serve-tea", "ood", policies[0].start_mode, policies[0].arm)
lo, hi = env.world.robot.jnt_range[:, 0], env.world.robot.jnt_range[:, 1]
for s in map(int, sys.argv[2].split(",")):
    first = {}
    def on_step(e, task):
        if task not in first:
            q = e.world.robot.q
            first[task] = np.degrees(np.minimum(q - lo, hi - q)).round(0).astype(int).tolist()
    r = run_chain(env, "serve-tea", policies, s, handover=Handover(hold=8), on_step=on_step)
    print(s, r.reason, flush=True)
    for t, m in first.items():
        print("   ", t, "joint margins (deg)", m, flush=True)
