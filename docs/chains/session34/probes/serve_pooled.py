"""Pool serve-tea results over training seeds, two variants side by side: chains finished, per sub-task the chains
that reached it and were done there, the reasons of the failures there, and (where recorded) the repose's moves.
Run: python serve_pooled.py A0.json,A1.json,... B0.json,B1.json,...  (the same seeds in the same order)"""
import json
import sys
from collections import Counter

import numpy as np

from acpl.chain import get_composition
from acpl.evaluate import wilson_interval

variants = [[json.load(open(p)) for p in arg.split(",")] for arg in sys.argv[1:3]]
tasks = get_composition("serve-tea")
for name, cells in zip("AB", variants):
    eps = [e for c in cells for e in c["per_episode"]]
    k = sum(e["success"] for e in eps)
    lo, hi = wilson_interval(k, len(eps))
    print(f"{name}: {k}/{len(eps)} = {k / len(eps):.0%} [{lo:.0%}, {hi:.0%}], per seed "
          + " / ".join(str(sum(e["success"] for e in c["per_episode"])) for c in cells))
    for t in tasks:
        reached = sum(t in e["reached"] for e in eps)
        done = sum(t in e["done"] for e in eps)
        why = Counter(e["reason"].split("@")[0] for e in eps if not e["success"] and e["reason"].endswith("@" + t))
        print(f"  {t}: reached {reached}, done {done}, failed there {sum(why.values())}: {dict(why)}")
    moves = [a for e in eps for a in e.get("reposed_deg", {}).values()]
    if moves:
        made = [a for a in moves if a is not None]
        print(f"  reposes: {len(made)} made of {len(moves)} (the rest: the joint path would move the tool too far); "
              f"largest joint move median {np.median(made):.0f} deg, range {min(made):.0f}-{max(made):.0f}")
pa = {(i, e["seed"]): e["success"] for i, c in enumerate(variants[0]) for e in c["per_episode"]}
pb = {(i, e["seed"]): e["success"] for i, c in enumerate(variants[1]) for e in c["per_episode"]}
print("paired: only A", sum(pa[k] and not pb[k] for k in pa), "only B", sum(pb[k] and not pa[k] for k in pa))
