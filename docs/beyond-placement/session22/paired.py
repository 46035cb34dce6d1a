"""Fig. 9 on the pour and the stir, session 22: the default's policies against the library's on the
same held-out instances and starts (paired by training seed and evaluation seed). Reads a study folder's
cells; prints a Markdown table. Usage: python paired.py STUDY_DIR"""
import json
import os
import sys

from acpl.evaluate import wilson_interval

out = sys.argv[1]
pairs = {"pour-tea": ("default-instances", "grasp2-instances"), "stir-spoon": ("default-instances", "stir-grasp-instances")}


def cell(variant, task, seed):
    path = os.path.join(out, "cells", variant, task, f"s{seed}-ood.json")
    return json.load(open(path)) if os.path.isfile(path) else None


print("| sub-task | variant | success on instances (95% CI) | per seed | per instance (pooled) |")
print("|---|---|---|---|---|")
for task, variants in pairs.items():
    both = {}
    for v in variants:
        cells = [c for s in (0, 1, 2) if (c := cell(v, task, s))]
        if not cells:
            continue
        k = sum(int(e["success"]) for c in cells for e in c["per_episode"])
        n = sum(c["episodes"] for c in cells)
        lo, hi = wilson_interval(k, n)
        per = {}
        for c in cells:
            for i, r in c.get("instances", {}).items():
                a = per.setdefault(int(i), [0, 0])
                a[0] += r["successes"]
                a[1] += r["episodes"]
        print(f"| {task} | {v} | {100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] ({k}/{n}) | "
              + " / ".join(f"{100 * c['success_rate']:.0f}" for c in cells) + " | "
              + ", ".join(f"{i}: {a}/{b}" for i, (a, b) in sorted(per.items())) + " |")
        both[v] = {(c["train_seed"], e["seed"]): bool(e["success"]) for c in cells for e in c["per_episode"]}
    if len(both) == 2:
        a, b = (both[v] for v in variants)
        keys = sorted(set(a) & set(b))
        only_a = sum(a[x] and not b[x] for x in keys)
        only_b = sum(b[x] and not a[x] for x in keys)
        print(f"|  | paired ({len(keys)} episodes) | only {variants[0]}: {only_a}, only {variants[1]}: {only_b}, "
              f"both: {sum(a[x] and b[x] for x in keys)}, neither: {sum(not a[x] and not b[x] for x in keys)} | | |")
