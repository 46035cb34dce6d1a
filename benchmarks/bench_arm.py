"""How the arm's joint gains change the scripted demonstrations, IND against OOD.

Usage: python benchmarks/bench_arm.py [--arms kitchen stiff] [--tasks ...] [--seeds 20] [--first-seed 1000]
                                      [--jobs 2] [--out FILE]

For each arm (``acpl.sim.scene.ARM_GAINS``), sub-task and split, the demonstrator runs on
``--seeds`` start states from ``--first-seed`` (default: the evaluation seeds of
``acpl study``, so a start here is a start a policy is measured on). Per cell: success;
the largest tilt of the sub-task's standing objects during its first phase, until the
gripper command first changes (the push of the rotate-grasp sub-tasks), median and
largest over the episodes (deg); the median tracking lag (distance between the commanded
tool position and the tool's after each 10 Hz step, mm); the median episode length
(steps). A push that tilts the object more at OOD than at IND shows physics that differ
between the splits under the same commands.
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
from acpl.sim.demo import make_demonstrator  # noqa: E402
from acpl.sim.env import TeaEnv  # noqa: E402
from acpl.sim.scene import ARM_GAINS  # noqa: E402
from acpl.sim.tasks import TASKS  # noqa: E402

SPLITS = ("train", "ind", "ood")


def run_episode(env: TeaEnv, seed: int) -> dict:
    """One demonstration: success, largest tilt of a standing object in the first phase (rad -> deg),
    the median lag (m), steps."""
    env.reset(seed=seed)
    demo = make_demonstrator(env.task, env.world, seed)
    world = env.world
    standing = [name for name in env.task.objects if name != env.start.held]
    tilt, lags, steps, info, first_grip, first_phase = 0.0, [], 0, {}, None, True
    for T_cmd, grip in demo.run():
        closed = grip >= 0.5
        first_grip = closed if first_grip is None else first_grip
        first_phase = first_phase and closed == first_grip
        _, _, _, _, info = env.step_pose(T_cmd, grip)
        steps += 1
        lags.append(float(np.linalg.norm(T_cmd[:3, 3] - world.robot.tool_pose()[:3, 3])))
        if first_phase:
            tilt = max([tilt] + [world.tilt(n) for n in standing])
        if info["outcome"].failure is not None:
            break
    success = bool(info) and (info["outcome"].success or env.task.success(env.world, env.memo))
    return {"seed": seed, "success": bool(success), "tilt_deg": float(np.degrees(tilt)),
            "lag_m": float(np.median(lags)) if lags else None, "steps": steps}


def run_cell(cell: tuple[str, str, str, int, int]) -> dict:
    arm, task, split, first, seeds = cell
    env = TeaEnv(task, split, arm=arm)
    eps = [run_episode(env, s) for s in range(first, first + seeds)]
    tilts = [e["tilt_deg"] for e in eps]
    return {"arm": arm, "task": task, "split": split, "seeds": seeds,
            "success_rate": float(np.mean([e["success"] for e in eps])),
            "median_max_tilt_deg": float(np.median(tilts)), "largest_tilt_deg": float(np.max(tilts)),
            "median_lag_mm": 1000 * float(np.median([e["lag_m"] for e in eps])),
            "median_steps": float(np.median([e["steps"] for e in eps])),
            "failed_seeds": [e["seed"] for e in eps if not e["success"]], "episodes": eps}


def markdown(rows: list[dict]) -> str:
    lines = ["| arm | sub-task | split | success | first-phase tilt, median / largest (deg) | median lag (mm) | "
             "median steps |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['arm']} | {r['task']} | {r['split']} | {round(r['success_rate'] * r['seeds'])}/{r['seeds']} | "
                     f"{r['median_max_tilt_deg']:.1f} / {r['largest_tilt_deg']:.1f} | {r['median_lag_mm']:.1f} | "
                     f"{r['median_steps']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="*", default=list(ARM_GAINS), choices=list(ARM_GAINS))
    ap.add_argument("--tasks", nargs="*", default=["rotate-grasp-cup", "rotate-grasp-teapot"], choices=list(TASKS))
    ap.add_argument("--splits", nargs="*", default=["ind", "ood"], choices=SPLITS)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1000, help="the first start seed (acpl study evaluates from 1000)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/arm.json")
    args = ap.parse_args()
    if args.seeds < 1:
        ap.error(f"--seeds must be at least 1, got {args.seeds}")
    cells = [(a, t, s, args.first_seed, args.seeds) for a in args.arms for t in args.tasks for s in args.splits]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            rows = pool.map(run_cell, cells)
    else:
        rows = [run_cell(c) for c in cells]
    write_results(args.out, {"cells": rows, "gains": ARM_GAINS}, markdown(rows))


if __name__ == "__main__":
    main()
