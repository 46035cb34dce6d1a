"""Summarise teapot_conditions.py's rows: at the library's hand-over (hold 8 +16, replayed on the recorded progress)
the state of each condition of rotate-grasp-teapot's success, the first step the sub-task is done, and the same
conditions at the first action of the hold (24 actions earlier). "held": both fingers touch the teapot
(``held_by_gripper``), which a push already makes true.
Run: python teapot_summary.py ../teapot_conditions_ood.json > teapot_summary.txt"""
import json
import sys

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from replay_more import hand_over_step  # noqa: E402

print("| start | hand-over step | done first at | height at hand-over (mm) | handle (deg) | tilt (deg) | held "
      "| at the hold's start: height (mm), handle (deg), held |")
print("|---|---|---|---|---|---|---|---|")
for r in json.load(open(sys.argv[1])):
    h = hand_over_step(r["progress"], r["threshold"], 8, 0.0, 16, False)
    first = next((i + 1 for i, ok in enumerate(r["success"]) if ok), None)
    i = (h or len(r["z"])) - 1
    j = max(i - 23, 0)
    print(f"| {r['seed']} | {h} | {first} | {r['z'][i] * 1000:.0f} | {r['handle_deg'][i]} | {r['tilt_deg'][i]} | "
          f"{r['held'][i]} | {r['z'][j] * 1000:.0f}, {r['handle_deg'][j]}, {r['held'][j]} |")
