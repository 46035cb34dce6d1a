"""How well the arm works from a moving base (``acpl.sim.base``): tracking, and the demonstrator.

Usage: python benchmarks/bench_base.py [--speeds 0.02 0.05 0.1] [--arms kitchen stiff]
                                       [--tasks rotate-grasp-cup place-cup-on-saucer]
                                       [--episodes 10] [--jobs 2] [--out FILE]

Per arm and base speed (m/s, the sway's peak): the tool's drift in the room while the arm holds a
room-fixed target for 6 s with the base's motion compensated (median and largest, mm: the arm's
tracking lag is what is left), with the controller's feed-forward of the base's velocity
(``TeaEnv.base_feedforward``, the default) and without it, and for each sub-task the scripted demonstrator's OOD success on
``--episodes`` starts from seed 1000 (the starts a policy is measured on), with the base moving.
A policy cannot be expected to do better from a moving base than the demonstrator does.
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
from acpl.collect import record_episode  # noqa: E402
from acpl.perception.sources import make_env  # noqa: E402
from acpl.sim.scene import ARM_GAINS  # noqa: E402
from acpl.sim.tasks import TASKS  # noqa: E402

HOLD_STEPS = 60  # 6 s at 10 Hz: most of a sway's period at 5 cm/s


def tool_drift(arm: str, speed: float, feedforward: bool = True) -> list[float]:
    """The tool's distance (m) from a room-fixed target it holds, after each step."""
    env = make_env("pick-spoon", "ood", base_speed=speed, arm=arm)
    env.base_feedforward = feedforward
    env.reset(seed=1001)
    robot = env.world.robot
    T_sim_target = robot.base_pose() @ env.cmd
    drift = []
    for _ in range(HOLD_STEPS):
        env.step_pose(np.linalg.inv(robot.base_pose()) @ T_sim_target, 0.0)
        drift.append(float(np.linalg.norm((robot.base_pose() @ robot.tool_pose())[:3, 3] - T_sim_target[:3, 3])))
    return drift


def demonstrate(task: str, arm: str, speed: float, seed: int) -> bool:
    return record_episode(make_env(task, "ood", base_speed=speed, arm=arm), seed)["attrs"]["success"]


def run_cell(cell: tuple) -> dict:
    arm, speed, tasks, episodes = cell
    drift = tool_drift(arm, speed)
    lagging = tool_drift(arm, speed, feedforward=False)
    demos = {t: sum(demonstrate(t, arm, speed, 1000 + j) for j in range(episodes)) for t in tasks}
    return {"arm": arm, "speed": speed, "episodes": episodes, "median_drift_mm": 1000 * float(np.median(drift)),
            "largest_drift_mm": 1000 * float(np.max(drift)),
            "median_drift_no_feedforward_mm": 1000 * float(np.median(lagging)),
            "largest_drift_no_feedforward_mm": 1000 * float(np.max(lagging)), "demonstrator_successes": demos}


def markdown(rows: list[dict]) -> str:
    tasks = list(rows[0]["demonstrator_successes"])
    lines = ["| arm | base speed (cm/s) | tool drift holding a room-fixed target, median / largest (mm) | "
             "the same without the base feed-forward (mm) | "
             + " | ".join(f"demonstrator OOD, {t}" for t in tasks) + " |", "|---|---|---|---|" + "---|" * len(tasks)]
    for r in rows:
        lines.append(f"| {r['arm']} | {100 * r['speed']:g} | {r['median_drift_mm']:.2f} / {r['largest_drift_mm']:.2f} | "
                     f"{r['median_drift_no_feedforward_mm']:.2f} / {r['largest_drift_no_feedforward_mm']:.2f} | "
                     + " | ".join(f"{r['demonstrator_successes'][t]}/{r['episodes']}" for t in tasks) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--speeds", type=float, nargs="+", default=[0.02, 0.05, 0.1])
    p.add_argument("--arms", nargs="+", default=list(ARM_GAINS), choices=list(ARM_GAINS))
    p.add_argument("--tasks", nargs="+", default=["rotate-grasp-cup", "place-cup-on-saucer"], choices=list(TASKS))
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "base.json"))
    args = p.parse_args(argv)
    if args.episodes < 1 or any(not s > 0 for s in args.speeds):
        p.error("--episodes must be >= 1 and every speed > 0")
    cells = [(a, s, args.tasks, args.episodes) for a in args.arms for s in args.speeds]
    with Pool(min(args.jobs, len(cells))) as pool:
        rows = pool.map(run_cell, cells)
    write_results(args.out, {"rows": rows}, markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
