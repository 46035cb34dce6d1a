"""Session 38: where utilise-teapot's teapot leaves the hand before the pour (chains that fail dropped@pour-tea).

Runs utilise-teapot (OOD, the default hand-over without repose, with or without the lift) and prints, for the push's
last steps and the pour's first, each step's gripper closure, whether the teapot is held (closed fingers touching it),
its grasp site's distance from the tool, its height and tilt, and whether the push's predicate holds.

Usage: python docs/chains/session38/probes/teapot_leaves.py 'CKPT/{task}' SEED [--lift]
"""

from __future__ import annotations

import sys

import numpy as np

from acpl.chain import GRASP_SITES, Handover, load_chain, make_env, run_chain
from acpl.sim.tasks import held_by_gripper


def main() -> None:
    ck, seed, *flags = sys.argv[1:]
    policies = load_chain(ck, "utilise-teapot")
    env = make_env("utilise-teapot", "ood")
    rows: list[tuple] = []

    def on_step(e, task):
        w = e.world
        d = np.linalg.norm(w.site(GRASP_SITES["teapot"])[:3, 3] - w.robot.tool_pose()[:3, 3])
        rows.append((task, e.steps, round(w.robot.gripper_state(), 2), held_by_gripper(w, "teapot"), round(1000 * d),
                     round(1000 * w.object_pose("teapot")[2, 3]), round(float(np.degrees(w.tilt("teapot")))),
                     bool(e.task.success(w, e.memo))))

    r = run_chain(env, "utilise-teapot", policies, int(seed), on_step=on_step,
                  handover=Handover("progress", 8, delay=16, margin=0.05, repose=False, lift="--lift" in flags))
    print(f"chain {seed}: {r.failure or 'success'} {r.reason or ''}")
    push = [i for i, row in enumerate(rows) if row[0] == "rotate-grasp-teapot"]
    first_done = next((i for i in push if rows[i][7]), None)
    show = range(max(0, (first_done or push[-1]) - 3), min(len(rows), push[-1] + 6))
    print("sub-task, step, gripper, held, grasp site from tool (mm), teapot z (mm), tilt (deg), predicate")
    for i in show:
        print(*rows[i])


if __name__ == "__main__":
    main()
