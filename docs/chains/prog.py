"""Predicted progress against the task's own success in the first segment of cup-rearrangement (OOD).

usage: prog.py CHECKPOINT SEED... (run in the repository root, MUJOCO_GL=egl)
"""
import numpy as np, sys
from acpl.compute import use_threads
from acpl.chain import make_env, sample_start
from acpl.sim.tasks import get_task
from acpl.policy import load
from acpl.runtime import run_policy
use_threads(1)
pol = load(sys.argv[1])  # a rotate-grasp-cup checkpoint
env = make_env("cup-rearrangement", "ood", start="approach", arm="kitchen")
for seed in [int(s) for s in sys.argv[2:]]:
    rng = np.random.default_rng([seed, 17])
    env.task = get_task("rotate-grasp-cup")
    env.reset(seed=seed, options={"start": sample_start("cup-rearrangement", "ood", rng)})
    succ = []
    r = run_policy(env, pol, seed, reset=False, on_step=lambda e: succ.append(e.task.success(e.world, e.memo)),
                   progress_stop=float(pol.progress_threshold), stop_on_success=False)
    p = np.array(r.progress)
    first = int(np.argmax(succ)) if any(succ) else None
    print(f"seed {seed}: handed_over={r.handed_over} steps={len(p)} first success step={first} thr={pol.progress_threshold:.3f}")
    print("   progress every 10 steps:", np.round(p[::10], 2).tolist())
    print("   handle err at end (deg): %.1f, grasped=%s" % (np.degrees(env.task.handle_error(env.world)), succ[-1]))
