"""Pair two chains runs of a study folder chain by chain (the same networks and chain starts): for every
composition and split both cells have, the chains both finish, only A, only B, neither, the two-sided sign
test's p, and how each run's failures end. Usage: paired_chains.py STUDY_DIR RUN_A RUN_B"""
import glob
import json
import os
import sys
from collections import Counter
from math import comb


def sign_p(a: int, b: int) -> float:
    n, k = a + b, min(a, b)
    return 1.0 if n == 0 else min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2 ** n)


out, run_a, run_b = sys.argv[1:4]
print(f"| composition | split | seed | {run_a} | {run_b} | both / only A / only B / neither | sign p | A's failures | B's failures |")
print("|---|---|---|---|---|---|---|---|---|")
for path_a in sorted(glob.glob(os.path.join(out, "chains", run_a, "*", "*.json"))):
    comp, cell = path_a.split(os.sep)[-2:]
    path_b = os.path.join(out, "chains", run_b, comp, cell)
    if not os.path.isfile(path_b):
        continue
    a, b = (json.load(open(p)) for p in (path_a, path_b))
    ea = {e["seed"]: e for e in a["per_episode"]}
    eb = {e["seed"]: e for e in b["per_episode"]}
    seeds = sorted(set(ea) & set(eb))
    both = sum(ea[s]["success"] and eb[s]["success"] for s in seeds)
    oa = sum(ea[s]["success"] and not eb[s]["success"] for s in seeds)
    ob = sum(eb[s]["success"] and not ea[s]["success"] for s in seeds)
    fa = Counter(ea[s]["reason"] for s in seeds if not ea[s]["success"])
    fb = Counter(eb[s]["reason"] for s in seeds if not eb[s]["success"])
    seed, split = cell[:-5].split("-")
    fmt = lambda c: ", ".join(f"{k} {v}" for k, v in c.most_common()) or "-"  # noqa: E731
    print(f"| {comp} | {split.upper()} | {seed} | {both + oa}/{len(seeds)} | {both + ob}/{len(seeds)} | "
          f"{both} / {oa} / {ob} / {len(seeds) - both - oa - ob} | {sign_p(oa, ob):.2f} | {fmt(fa)} | {fmt(fb)} |")
