"""Fig. 3's failures on the cup's push by the handle's turn at each OOD start.

Usage: MUJOCO_GL=egl python fig3_turns.py STUDY_DIR   (a folder holding cells/VARIANT/rotate-grasp-cup/sN-ood.json)

The turn is the signed angle (deg) from the direction facing the robot to the handle at the start, recomputed
from the evaluation seed as the environment draws it (gymnasium seeds its generator as numpy's default_rng).
"""
import glob
import json
import sys

import numpy as np

from acpl.sim.tasks import facing_yaw, get_task, wrap

task = get_task("rotate-grasp-cup")
turns = {}
for seed in range(1000, 1020):
    st = task.sample_start("ood", np.random.default_rng(seed))
    x, y, yaw = st.objects[task.obj]
    turns[seed] = float(np.rad2deg(wrap(yaw - facing_yaw(np.array([x, y])))))
print("turn at each OOD start:", {k: round(v) for k, v in turns.items()})
for v in ["fig3-fixed", "fig3-any", "ee-fig3-fixed", "ee-fig3-any", "global-fig3-fixed", "global-fig3-any"]:
    for p in sorted(glob.glob(f"{sys.argv[1]}/cells/{v}/rotate-grasp-cup/s*-ood.json")):
        c = json.load(open(p))
        fails = [e["seed"] for e in c["per_episode"] if not e["success"]]
        groups = {"< -20": lambda t: t < -20, "-20..20": lambda t: abs(t) <= 20, "> 20": lambda t: t > 20}
        counts = ", ".join(f"{g} {sum(f(turns[s]) for s in fails)}/{sum(f(t) for t in turns.values())}"
                           for g, f in groups.items())
        print(f"{v} s{c['train_seed']}: {len(fails)} failures by turn (failed/starts): {counts}; "
              f"turns {sorted(round(turns[s]) for s in fails)}")
