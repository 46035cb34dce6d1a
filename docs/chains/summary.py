"""The pooled table of chains.py's cells.

usage: summary.py CELLS_DIR
"""
import json, glob, os, sys
from collections import Counter
from acpl.evaluate import wilson_interval
root = sys.argv[1]
print("| composition | split | success (95% CI) | per seed | reached / done per sub-task | failures |")
print("|---|---|---|---|---|---|")
for name in ("cup-rearrangement", "add-sugar", "utilise-teapot", "serve-tea"):
    for split in ("ind", "ood"):
        cells = [json.load(open(f)) for f in sorted(glob.glob(f"{root}/{name}/s*-{split}.json"))]
        if not cells: continue
        k = sum(e["success"] for c in cells for e in c["per_episode"]); n = sum(c["episodes"] for c in cells)
        lo, hi = wilson_interval(k, n)
        per = " / ".join(f"{100*c['success_rate']:.0f}" for c in cells)
        tasks = list(cells[0]["reach_rate"])
        rd = ", ".join(f"{t}: {sum(t in e['reached'] for c in cells for e in c['per_episode'])}/{sum(t in e['done'] for c in cells for e in c['per_episode'])}" for t in tasks)
        fails = Counter(e["reason"] for c in cells for e in c["per_episode"] if not e["success"])
        print(f"| {name} | {split.upper()} | {100*k/n:.0f}% [{100*lo:.0f}%, {100*hi:.0f}%] ({k}/{n}) | {per} | {rd} | {', '.join(f'{r} {m}' for r, m in fails.most_common())} |")
