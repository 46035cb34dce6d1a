"""Replay hand-over rules on recorded first segments (push_traces.py's JSON): the chain's first sub-task was run
to its time limit with no hand-over, and the sampler's noise depends only on the chunk count, so each rule's
hand-over step, and whether the sub-task was done by then, is what the chain would have done at that step.
A rule: the threshold (the policy's, or a lower level), ``hold`` executed actions in a row at or above it (with a
``margin``, the hold starts at the threshold and then only needs threshold - margin: hysteresis), then ``delay`` more.
Classes of the first segment: handed over done (the chain goes on), handed over unfinished, done but never handed
over (no_hand_over), neither (a time-out or a failure).
Run: python replay_rules.py ../push_traces.json > replay_rules.txt (progress rounded to 3 decimals there; the
same table as the unrounded traces)"""
import json
import sys
from collections import Counter

RULES = {  # name: (threshold offset from the policy's, hold, margin, delay)
    "hold 8 (library)": (0.0, 8, 0.0, 0),
    "hold 8 +16": (0.0, 8, 0.0, 16),
    "hold 8, margin 0.03": (0.0, 8, 0.03, 0),
    "hold 8, margin 0.05": (0.0, 8, 0.05, 0),
    "hold 8, margin 0.10": (0.0, 8, 0.10, 0),
    "hold 8, margin 0.03 +16": (0.0, 8, 0.03, 16),
    "hold 8, margin 0.05 +16": (0.0, 8, 0.05, 16),
    "hold 8, margin 0.10 +16": (0.0, 8, 0.10, 16),
    "threshold -0.04, hold 8 +16": (-0.04, 8, 0.0, 16),
    "threshold -0.08, hold 8 +16": (-0.08, 8, 0.0, 16),
}


def hand_over_step(progress, threshold, hold, margin, delay):
    """Executed steps at the hand-over (None: none in the budget), as acpl.runtime.drive counts them."""
    above, due = 0, None
    for i, p in enumerate(progress):
        level = threshold if above == 0 else threshold - margin
        above = above + 1 if p >= level else 0
        if due is None and above >= hold:
            due = i + 1 + delay
        if due is not None and i + 1 >= due:
            return i + 1
    return len(progress) if due is not None else None


def classify(row, rule):
    off, hold, margin, delay = rule
    h = hand_over_step(row["progress"], row["threshold"] + off, hold, margin, delay)
    done = any(row["success"][: h if h is not None else len(row["success"])])
    if h is None:
        return "no_hand_over" if done else "not done"
    if not done:
        return "unfinished"
    return "done, held at the hand-over" if row["success"][h - 1] else "done, lost by the hand-over"


rows = json.load(open(sys.argv[1]))
groups = sorted({(r["composition"], r["split"]) for r in rows}, key=lambda g: (g[0], g[1] != "ind"))
classes = ["done, held at the hand-over", "done, lost by the hand-over", "unfinished", "no_hand_over", "not done"]
print("| rule | " + " | ".join(f"{c} {s.upper()}" for c, s in groups) + " | total handed over done |")
print("|---|" + "---|" * (len(groups) + 1))
for name, rule in RULES.items():
    cells, total = [], 0
    for g in groups:
        c = Counter(classify(r, rule) for r in rows if (r["composition"], r["split"]) == g)
        ok = c["done, held at the hand-over"] + c["done, lost by the hand-over"]
        total += ok
        cells.append(f"{ok} ({c['unfinished']} unf., {c['no_hand_over']} no h-o, {c['done, lost by the hand-over']} lost)")
    print(f"| {name} | " + " | ".join(cells) + f" | {total} |")
