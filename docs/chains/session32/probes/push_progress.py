"""Probe: what the cup's push predicts once it is done, in the cup-rearrangement chains that end
`no_hand_over@rotate-grasp-cup` under the library's hand-over (hold 8, no delay; training seed 0, the library's
sub-policies, chain seeds of session 31's delay cells). For each chain: the step the push's success first held, its
threshold, the predicted progress from then on (median, max), the longest run of executed actions at or above the
threshold, and how many actions of the segment passed it.
Run: MUJOCO_GL=egl python push_progress.py LIB > push_progress.txt   (LIB: a folder of {task} checkpoints)"""
import sys

import numpy as np

from acpl.chain import Handover, load_chain, make_env, run_chain

lib = sys.argv[1]
policies = load_chain(f"{lib}/{{task}}", "cup-rearrangement")
push = policies[0]
thr = float(push.progress_threshold)
for split, seeds in (("ind", (1106, 1114, 1118)), ("ood", (1106, 1118, 1121))):
    env = make_env("cup-rearrangement", split, start=push.start_mode, arm=push.arm)
    for s in seeds:
        first = {"n": 0}

        def watch(e, task):  # called after every executed step of the push: its index in the segment
            if task == "rotate-grasp-cup":
                if "step" not in first and e.task.success(e.world, e.memo):
                    first["step"] = first["n"]
                first["n"] += 1

        r = run_chain(env, "cup-rearrangement", policies, s, handover=Handover(hold=8, delay=0), on_step=watch)
        p = np.array(r.progress[0][1])
        above = p >= thr
        runs, n = [], 0
        for a in above:
            n = n + 1 if a else 0
            runs.append(n)
        k = first.get("step")
        after = p[k:] if k is not None else p[:0]
        print(f"{split} {s}: {r.reason}; threshold {thr:.3f}; push done at step {k} of {len(p)}; progress after "
              f"done median {np.median(after) if len(after) else float('nan'):.3f} max "
              f"{after.max() if len(after) else float('nan'):.3f}; actions >= threshold {int(above.sum())}, longest "
              f"run {max(runs) if runs else 0}; last 40 (x100): {' '.join(f'{int(100 * x)}' for x in p[-40:])}",
              flush=True)
    env.close()
