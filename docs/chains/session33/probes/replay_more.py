"""Replay more hand-over rules on session 32's recorded first segments (../../session32/push_traces.json; see
../../session32/probes/replay_rules.py for the method): longer holds with no delay, and a delay that is cancelled
when the progress drops below the hold's level before it runs out. Cells: handed over done and still done at the
hand-over (u: handed over unfinished, n: done but never handed over, l: done, lost by the hand-over).
Run: python replay_more.py ../../session32/push_traces.json > replay_more.txt"""
import json
import sys
from collections import Counter

RULES = {  # name: (hold, margin, delay, cancel the delay on a drop)
    "hold 8 +16 (library)": (8, 0.0, 16, False),
    "hold 8 +16, cancelled on a drop": (8, 0.0, 16, True),
    "hold 8, margin 0.05 +16": (8, 0.05, 16, False),
    "hold 8, margin 0.05 +16, cancelled on a drop": (8, 0.05, 16, True),
    "hold 8, margin 0.10 +16, cancelled on a drop": (8, 0.10, 16, True),
    "hold 16": (16, 0.0, 0, False),
    "hold 24": (24, 0.0, 0, False),
    "hold 16, margin 0.05": (16, 0.05, 0, False),
    "hold 24, margin 0.05": (24, 0.05, 0, False),
    "hold 24, margin 0.10": (24, 0.10, 0, False),
}


def hand_over_step(progress, threshold, hold, margin, delay, cancel):
    above, due = 0, None
    for i, p in enumerate(progress):
        level = threshold if above == 0 else threshold - margin
        above = above + 1 if p >= level else 0
        if cancel and due is not None and above == 0:
            due = None
        if due is None and above >= hold:
            due = i + 1 + delay
        if due is not None and i + 1 >= due:
            return i + 1
    return len(progress) if due is not None else None


def classify(row, rule):
    h = hand_over_step(row["progress"], row["threshold"], *rule)
    done = any(row["success"][: h if h is not None else len(row["success"])])
    if h is None:
        return "n" if done else "not done"
    if not done:
        return "u"
    return "ok" if row["success"][h - 1] else "l"


if __name__ == "__main__":
    rows = json.load(open(sys.argv[1]))
    groups = sorted({(r["composition"], r["split"]) for r in rows}, key=lambda g: (g[0], g[1] != "ind"))
    print("| rule | " + " | ".join(f"{c} {s.upper()}" for c, s in groups) + " | total done and held |")
    print("|---|" + "---|" * (len(groups) + 1))
    for name, rule in RULES.items():
        cells, total = [], 0
        for g in groups:
            c = Counter(classify(r, rule) for r in rows if (r["composition"], r["split"]) == g)
            total += c["ok"]
            cells.append(f"{c['ok']} (u {c['u']}, n {c['n']}, l {c['l']})")
        print(f"| {name} | " + " | ".join(cells) + f" | {total} |")
