"""Summarise teapot_conditions.py's rows: at the library's hand-over (hold 8 +16, replayed on the recorded progress)
the state of each condition of rotate-grasp-teapot's success, the first step the sub-task is done, and at the first
action of the hold (24 actions earlier) the gripper and where the handle's grasp site is in the tool frame.
The gripper's state: 1 closed on nothing (the push is made with closed fingers), 0 open, about 0.84 closed on the
handle. "held" (``held_by_gripper``: closed and touching) is also true of closed fingers pushing the handle.
The demonstrations (training seed 0's ten) open at progress 0.53-0.70, close on the handle at about 0.88 with its
grasp site at (0, 0, 4-5) mm in the tool frame, and lift.
Run: python teapot_summary.py ../teapot_conditions_ood.json > teapot_summary.txt"""
import json
import sys

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from replay_more import hand_over_step  # noqa: E402

print("| start | hand-over step | done first at | at hand-over: height (mm), handle (deg), gripper | "
      "hold's start: gripper | hold's start: grasp site in the tool frame (mm) | opened before the hold |")
print("|---|---|---|---|---|---|---|")
for r in json.load(open(sys.argv[1])):
    h = hand_over_step(r["progress"], r["threshold"], 8, 0.0, 16, False)
    first = next((i + 1 for i, ok in enumerate(r["success"]) if ok), None)
    i = (h or len(r["z"])) - 1
    j = max(i - 23, 0)
    opened = any(g < 0.2 for g in r["gripper"][10:j + 1])  # after the approach's first steps
    print(f"| {r['seed']} | {h} | {first or 'never'} | {r['z'][i] * 1000:.0f}, {r['handle_deg'][i]}, {r['gripper'][i]:.2f} | "
          f"{r['gripper'][j]:.2f} | {tuple(r['grasp_mm'][j])} | {'yes' if opened else 'no'} |")
