"""Probe (session 30): each evaluation start's handle turn beside how many trainings succeed there.

For each push sub-task and split, resets the environment at the study's evaluation seeds (the approach start, the
kitchen arm) and reads the handle's signed turn from facing the robot (deg, RotateGrasp.handle_error), then counts,
for each named cells folder (VARIANT=DIR, DIR holding TASK/sSEED-SPLIT.json), the training seeds that succeed at that
start. Writes a JSON and prints a Markdown table per sub-task and split, sorted by the turn.

usage: python by_turn.py OUT.json NAME=CELLS_DIR ... [--tasks TASK ...] [--seeds 1000 ... ]
"""
import glob
import json
import os
import sys

import numpy as np

from acpl.evaluate import make_env


def main(argv):
    out, args = argv[0], argv[1:]
    tasks = ["rotate-grasp-cup", "rotate-grasp-teapot"]
    if "--tasks" in args:
        i = args.index("--tasks")
        tasks, args = args[i + 1:], args[:i]
    folders = dict(a.split("=", 1) for a in args)
    rows = {}
    for task in tasks:
        for split in ("ind", "ood"):
            outcome = {}  # variant -> seed -> list of successes over training seeds
            for name, folder in folders.items():
                for path in sorted(glob.glob(os.path.join(folder, task, f"s*-{split}.json"))):
                    for ep in json.load(open(path))["per_episode"]:
                        outcome.setdefault(name, {}).setdefault(ep["seed"], []).append(bool(ep["success"]))
            seeds = sorted({s for v in outcome.values() for s in v})
            if not seeds:
                continue
            env = make_env(task, split, start="approach", arm="kitchen")
            table = []
            for s in seeds:
                env.reset(seed=s)
                turn = float(np.rad2deg(env.task.handle_error(env.world)))
                table.append({"seed": s, "turn_deg": round(turn, 1),
                              **{n: [sum(v.get(s, [])), len(v.get(s, []))] for n, v in outcome.items()}})
            table.sort(key=lambda r: r["turn_deg"])
            rows[f"{task}/{split}"] = table
            names = list(outcome)
            print(f"\n{task} {split}\n\n| start | handle turn (deg) | " + " | ".join(names) + " |")
            print("|---|---|" + "---|" * len(names))
            for r in table:
                print(f"| {r['seed']} | {r['turn_deg']:+.1f} | " + " | ".join(f"{r[n][0]}/{r[n][1]}" for n in names) + " |")
    with open(out, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
