"""Scripted demonstrator success per sub-task and split, and simulation speed.

Usage: python benchmarks/bench_sim.py [--seeds 100] [--tasks ...] [--jobs 2] [--out FILE]
Prints a table and writes JSON: success rate per (task, split) over the seeds,
failure classes (with the failing seeds), and control steps (50 Hz IK ticks)
per wall-clock second. ``--jobs`` runs cells in parallel processes; speed is
then per process, and lower than with one job where cores are shared.
"""

from __future__ import annotations

import argparse
import os
import time
from multiprocessing import Pool

os.environ.setdefault("MUJOCO_GL", "egl")


from tqdm import tqdm  # noqa: E402

from acpl.collect import record_episode  # noqa: E402
from acpl.jsonio import write_json  # noqa: E402
from acpl.sim.env import TICKS_PER_STEP, TeaEnv  # noqa: E402
from acpl.sim.tasks import TASKS  # noqa: E402


FIRST_SEED = {"train": 0, "ind": 100_000, "ood": 200_000}


def run_cell(cell: tuple[str, str, int]) -> dict:
    task, split, seeds = cell
    env = TeaEnv(task, split)
    ok, fails, failed_seeds, ticks, wall = 0, {}, [], 0, 0.0
    first = FIRST_SEED[split]
    for s in tqdm(range(first, first + seeds), desc=f"{task}/{split}", leave=False):
        t0 = time.perf_counter()
        ep = record_episode(env, s)
        wall += time.perf_counter() - t0
        ticks += len(ep["progress"]) * TICKS_PER_STEP
        ok += ep["attrs"]["success"]
        if not ep["attrs"]["success"]:
            f = ep["attrs"]["failure"] or "unfinished"
            fails[f] = fails.get(f, 0) + 1
            failed_seeds.append(s)
    return {"task": task, "split": split, "seeds": seeds, "success_rate": ok / seeds, "failures": fails,
            "failed_seeds": failed_seeds, "control_steps_per_s": ticks / wall,
            "sim_seconds_per_wall_second": ticks * 0.02 / wall}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--tasks", nargs="*", default=list(TASKS))
    ap.add_argument("--splits", nargs="*", default=["train", "ind", "ood"])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/sim.json")
    args = ap.parse_args()
    cells = [(t, s, args.seeds) for t in args.tasks for s in args.splits]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            rows = pool.map(run_cell, cells, chunksize=1)
    else:
        rows = [run_cell(c) for c in cells]
    print(f"{'task':<22} {'split':<6} {'seeds':>5} {'success':>8} {'ticks/s':>8} {'x real':>7}")
    for r in rows:
        print(f"{r['task']:<22} {r['split']:<6} {r['seeds']:>5} {r['success_rate']:>8.0%} "
              f"{r['control_steps_per_s']:>8.0f} {r['sim_seconds_per_wall_second']:>7.1f}")
    write_json(args.out, {"benchmark": "sim", "jobs": args.jobs, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
