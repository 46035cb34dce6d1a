"""How the arm's joint gains change the scripted demonstrations, IND against OOD.

Usage: python benchmarks/bench_arm.py [--arms kitchen stiff] [--tasks ...] [--seeds 10] [--jobs 2] [--out FILE]

For each arm (``acpl.sim.scene.ARM_GAINS``), sub-task and split, the demonstrator runs on
``--seeds`` start states (the splits' own seeds, as ``bench_sim.py``). Per cell: success,
the median over episodes of the largest tilt of the sub-task's objects while they stand
(until lifted 1 cm; the push, for the rotate-grasp sub-tasks; deg), the median tracking lag
(distance between the commanded tool position and the tool's after each 10 Hz step, mm)
and the median episode length (steps). A push that tilts the object more at OOD than at
IND shows physics that differ between the splits under the same commands.
"""

from __future__ import annotations

import argparse
import os
import sys
from multiprocessing import Pool

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

from _results import write_results  # noqa: E402
from acpl.sim.demo import DEMONSTRATORS  # noqa: E402
from acpl.sim.env import TeaEnv  # noqa: E402
from acpl.sim.scene import ARM_GAINS  # noqa: E402
from acpl.sim.tasks import TASKS  # noqa: E402

FIRST_SEED = {"train": 0, "ind": 100_000, "ood": 200_000}
#: An object counts as standing (its tilt counts) until it is lifted this far (m).
STANDING = 0.01


def run_episode(env: TeaEnv, seed: int) -> dict:
    """One demonstration: success, largest tilt before the first grasp (deg), lags (m), steps."""
    env.reset(seed=seed)
    demo = DEMONSTRATORS[env.task.name](env.task, env.world, np.random.default_rng([seed, 1]))
    world = env.world
    z0 = {name: world.object_pose(name)[2, 3] for name in env.task.objects if name != env.start.held}
    tilt, lags, steps, info = 0.0, [], 0, {}
    for T_cmd, grip in demo.run():
        _, _, _, _, info = env.step_pose(T_cmd, grip)
        steps += 1
        lags.append(float(np.linalg.norm(T_cmd[:3, 3] - world.robot.tool_pose()[:3, 3])))
        standing = [n for n, z in z0.items() if world.object_pose(n)[2, 3] - z < STANDING]
        tilt = max([tilt] + [world.tilt(n) for n in standing])
        if info["outcome"].failure is not None:
            break
    success = bool(info) and (info["outcome"].success or env.task.success(env.world, env.memo))
    return {"seed": seed, "success": bool(success), "tilt_deg": float(np.degrees(tilt)),
            "lag_m": float(np.median(lags)) if lags else None, "steps": steps}


def run_cell(cell: tuple[str, str, str, int]) -> dict:
    arm, task, split, seeds = cell
    env = TeaEnv(task, split, arm=arm)
    first = FIRST_SEED[split]
    eps = [run_episode(env, s) for s in range(first, first + seeds)]
    tilts = [e["tilt_deg"] for e in eps]
    return {"arm": arm, "task": task, "split": split, "seeds": seeds,
            "success_rate": float(np.mean([e["success"] for e in eps])),
            "median_max_tilt_deg": float(np.median(tilts)),
            "median_lag_mm": 1000 * float(np.median([e["lag_m"] for e in eps])),
            "median_steps": float(np.median([e["steps"] for e in eps])),
            "failed_seeds": [e["seed"] for e in eps if not e["success"]], "episodes": eps}


def markdown(rows: list[dict]) -> str:
    lines = ["| arm | sub-task | split | success | median max tilt of a standing object (deg) | median lag (mm) | "
             "median steps |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        tilt = f"{r['median_max_tilt_deg']:.1f}"
        lines.append(f"| {r['arm']} | {r['task']} | {r['split']} | {round(r['success_rate'] * r['seeds'])}/{r['seeds']} | "
                     f"{tilt} | {r['median_lag_mm']:.1f} | {r['median_steps']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="*", default=list(ARM_GAINS), choices=list(ARM_GAINS))
    ap.add_argument("--tasks", nargs="*", default=["rotate-grasp-cup", "rotate-grasp-teapot"], choices=list(TASKS))
    ap.add_argument("--splits", nargs="*", default=["ind", "ood"], choices=list(FIRST_SEED))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/arm.json")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds must be at least 1, got {args.seeds}")
    cells = [(a, t, s, args.seeds) for a in args.arms for t in args.tasks for s in args.splits]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            rows = pool.map(run_cell, cells)
    else:
        rows = [run_cell(c) for c in cells]
    write_results(args.out, {"cells": rows, "gains": ARM_GAINS}, markdown(rows))


if __name__ == "__main__":
    main()
