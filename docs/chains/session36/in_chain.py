"""Probe (session 36): per sub-task, over chain cells (eval-task results.json files), how many chains reached it,
how many were done there, and the failures there.

usage: python in_chain.py RESULTS.json [RESULTS.json ...]
"""
import collections, json, sys

reached, done, fails, k, n = collections.Counter(), collections.Counter(), collections.defaultdict(collections.Counter), 0, 0
order = []
for path in sys.argv[1:]:
    for e in json.load(open(path))["per_episode"]:
        n += 1
        k += bool(e["success"])
        for t in e["reached"]:
            reached[t] += 1
            if t not in order:
                order.append(t)
        for t in e["done"]:
            done[t] += 1
        if e["failure"]:
            cls, task = e["failure"].split("@")
            why = (e.get("reason") or cls).split("@")[0]
            fails[task][why] += 1
print(f"chains: {k}/{n}")
print("| sub-task | reached | done | done / reached | failures there |")
print("|---|---|---|---|---|")
for t in order:
    f = ", ".join(f"{w} {c}" for w, c in fails[t].most_common())
    print(f"| {t} | {reached[t]} | {done[t]} | {100 * done[t] / reached[t]:.0f}% | {f} |")
