"""Chained compositions from the study's default (clock-lr2e-3) checkpoints, one process per job.

usage: chains.py OUT COMPOSITION SEED SPLIT EPISODES -> OUT/chains/COMPOSITION/sSEED-SPLIT.json
"""
import os, sys, time
from acpl.compute import use_threads
from acpl.chain import evaluate_chain, get_composition
from acpl.jsonio import write_json
from acpl.policy import load

use_threads(1)
out, name, seed, split, episodes = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
path = os.path.join(out, "chains", name, f"s{seed}-{split}.json")
if os.path.isfile(path):
    sys.exit(0)
pols = [load(os.path.join(out, "checkpoints", "clock-lr2e-3", t, f"s{seed}")) for t in get_composition(name)]
t = time.perf_counter()
res = evaluate_chain(name, pols, split, episodes, 1000, progress=False)
res.update({"variant": "clock-lr2e-3", "train_seed": seed, "eval_seconds": time.perf_counter() - t,
            "thresholds": [float(p.progress_threshold) for p in pols]})
write_json(path, res)
print(name, seed, split, res["success_rate"], res["failures"], flush=True)
