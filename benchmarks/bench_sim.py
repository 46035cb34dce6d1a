"""Scripted demonstrator success per sub-task and split, and simulation speed.

Usage: python benchmarks/bench_sim.py [--seeds 100] [--tasks ...] [--out FILE]
Prints a table and writes JSON: success rate per (task, split) over the seeds,
failure classes, and control steps (50 Hz IK ticks) per wall-clock second.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


from tqdm import tqdm  # noqa: E402

from acpl.collect import record_episode  # noqa: E402
from acpl.sim.env import TICKS_PER_STEP, TeaEnv  # noqa: E402
from acpl.sim.tasks import TASKS  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--tasks", nargs="*", default=list(TASKS))
    ap.add_argument("--splits", nargs="*", default=["train", "ind", "ood"])
    ap.add_argument("--out", default="benchmarks/results/sim.json")
    args = ap.parse_args()
    rows = []
    for task in args.tasks:
        for split in args.splits:
            env = TeaEnv(task, split)
            ok, fails, ticks, wall = 0, {}, 0, 0.0
            first = {"train": 0, "ind": 100_000, "ood": 200_000}[split]
            for s in tqdm(range(first, first + args.seeds), desc=f"{task}/{split}"):
                t0 = time.perf_counter()
                ep = record_episode(env, s)
                wall += time.perf_counter() - t0
                ticks += len(ep["progress"]) * TICKS_PER_STEP
                ok += ep["attrs"]["success"]
                if not ep["attrs"]["success"]:
                    f = ep["attrs"]["failure"] or "unfinished"
                    fails[f] = fails.get(f, 0) + 1
            rows.append({"task": task, "split": split, "seeds": args.seeds, "success_rate": ok / args.seeds,
                         "failures": fails, "control_steps_per_s": ticks / wall,
                         "sim_seconds_per_wall_second": ticks * 0.02 / wall})
    print(f"{'task':<22} {'split':<6} {'seeds':>5} {'success':>8} {'ticks/s':>8} {'x real':>7}")
    for r in rows:
        print(f"{r['task']:<22} {r['split']:<6} {r['seeds']:>5} {r['success_rate']:>8.0%} "
              f"{r['control_steps_per_s']:>8.0f} {r['sim_seconds_per_wall_second']:>7.1f}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"benchmark": "sim", "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
