"""Probe (session 35): two variants' cells paired episode by episode (the same training seed and start), for
variants measured in different study folders (`acpl study --paired` pairs within one folder).

usage: python paired_cells.py CELLS_A CELLS_B TASK   (CELLS_*: a folder VARIANT/ holding TASK/sSEED-SPLIT.json)
"""
import glob, json, os, sys

a_dir, b_dir, task = sys.argv[1:4]
print(f"| split | pairs | {os.path.basename(a_dir)} | {os.path.basename(b_dir)} | both | only A | only B | neither |")
print("|---|---|---|---|---|---|---|---|")
for split in ("ind", "ood"):
    n = ab = oa = ob = ne = sa = sb = 0
    for fa in sorted(glob.glob(os.path.join(a_dir, task, f"s*-{split}.json"))):
        fb = os.path.join(b_dir, task, os.path.basename(fa))
        if not os.path.isfile(fb):
            continue
        A = {e["seed"]: e["success"] for e in json.load(open(fa))["per_episode"]}
        B = {e["seed"]: e["success"] for e in json.load(open(fb))["per_episode"]}
        for s in A.keys() & B.keys():
            n += 1; sa += A[s]; sb += B[s]
            ab += A[s] and B[s]; oa += A[s] and not B[s]; ob += B[s] and not A[s]; ne += not (A[s] or B[s])
    print(f"| {split.upper()} | {n} | {sa} | {sb} | {ab} | {oa} | {ob} | {ne} |")
