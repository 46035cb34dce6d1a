"""Probe: the first sub-task of a chain (the cup's push in cup-rearrangement, the teapot's in utilise-teapot) run
from the chain's own start to its time limit with no hand-over, recording every executed action's predicted
progress and whether the sub-task's success predicate holds after it. Written as JSON (one row a chain), so that
hand-over rules can be replayed on the same traces offline (replay_rules.py). Training seed 0, the library's
sub-policies, chain seeds 1000-1024 (the study's, not the fresh 1100-1124 / 1200-1224 that confirm a rule).
Run: MUJOCO_GL=egl python push_traces.py LIB OUT.json [COMPOSITION ...]   (rows are added to OUT.json as they come;
a row already there is kept)"""
import json
import os
import sys

import numpy as np

from acpl.chain import get_composition, load_chain, make_env, sample_start
from acpl.runtime import run_policy
from acpl.sim.tasks import get_task

lib, out = sys.argv[1], sys.argv[2]
try:
    rows = json.load(open(out))
except FileNotFoundError:
    rows = []
have = {(r["composition"], r["split"], r["seed"]) for r in rows}
for name in sys.argv[3:] or ("cup-rearrangement", "utilise-teapot"):
    push = load_chain(f"{lib}/{{task}}", name)[0]
    task = get_composition(name)[0]
    for split in ("ind", "ood"):
        env = make_env(name, split, start=push.start_mode, arm=push.arm)
        for s in range(1000, 1025):
            if (name, split, s) in have:
                continue
            rng = np.random.default_rng([s, 17])
            env.task = get_task(task)
            env.reset(seed=s, options={"start": sample_start(name, split, rng)})
            ok = []
            r = run_policy(env, push, s, reset=False, stop_on_success=False,
                           on_step=lambda e: ok.append(bool(e.task.success(e.world, e.memo))))
            rows.append({"composition": name, "task": task, "split": split, "seed": s,
                         "threshold": float(push.progress_threshold), "progress": [float(p) for p in r.progress],
                         "success": ok, "reason": r.outcome.reason})
            print(name, split, s, len(ok), r.outcome.reason, "done at", ok.index(True) if any(ok) else None, flush=True)
            with open(out + ".tmp", "w") as f:
                json.dump(rows, f)
            os.replace(out + ".tmp", out)
        env.close()
