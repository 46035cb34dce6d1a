"""Pair two chains runs of a study folder chain by chain (the same networks and chain starts): for every
composition and split both cells have, the chains both finish, only A, only B, neither, the two-sided sign
test's p, and how each run's failures end (paired_eval_task.pair). Usage: paired_chains.py STUDY_DIR RUN_A RUN_B"""
import glob
import json
import os
import sys

from paired_eval_task import pair

out, run_a, run_b = sys.argv[1:4]
print(f"| composition | split | seed | {run_a} | {run_b} | both / only A / only B / neither | sign p | A's failures | B's failures |")
print("|---|---|---|---|---|---|---|---|---|")
for path_a in sorted(glob.glob(os.path.join(out, "chains", run_a, "*", "*.json"))):
    comp, cell = path_a.split(os.sep)[-2:]
    path_b = os.path.join(out, "chains", run_b, comp, cell)
    if not os.path.isfile(path_b):
        continue
    a, b = (json.load(open(p)) for p in (path_a, path_b))
    seed, split = cell[:-5].split("-")
    print(f"| {comp} | {split.upper()} | {seed} | {pair(a, b)}")
