"""Probe (session 36): a variant's cells pooled over several study folders (sets of starts), with Wilson 95%
intervals, per training seed, and the failure classes.

usage: python pooled.py TASK CELLS_VARIANT_DIR [CELLS_VARIANT_DIR ...]   (each: a folder holding TASK/sSEED-SPLIT.json)
"""
import collections, glob, json, math, os, sys


def wilson(k, n, z=1.96):
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (100 * (c - h), 100 * (c + h))


task, dirs = sys.argv[1], sys.argv[2:]
for split in ("ind", "ood"):
    k = n = 0
    per_seed = collections.defaultdict(lambda: [0, 0])
    fails = collections.Counter()
    for d in dirs:
        for f in sorted(glob.glob(os.path.join(d, task, f"s*-{split}.json"))):
            seed = os.path.basename(f).split("-")[0]
            for e in json.load(open(f))["per_episode"]:
                n += 1; per_seed[seed][1] += 1
                if e["success"]:
                    k += 1; per_seed[seed][0] += 1
                else:
                    fails[e.get("reason") or e.get("failure") or "?"] += 1
    lo, hi = wilson(k, n)
    seeds = " / ".join(f"{a}/{b}" for _, (a, b) in sorted(per_seed.items()))
    print(f"{split.upper()}: {k}/{n} = {100 * k / max(n, 1):.0f}% [{lo:.0f}, {hi:.0f}]; per seed {seeds}; "
          f"failures {dict(fails)}")
