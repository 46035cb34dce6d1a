"""Session 38: when serve-tea's spoon (and its basin) leave their start, by sub-task and phase.

Runs serve-tea (OOD, the default hand-over without repose) and prints, for every sub-task, how far the spoon's
handle site and the basin have moved from where the chain started them (mm), measured before its approach, after
its approach, and at its end.

Usage: python docs/chains/session38/probes/spoon_moves.py 'CKPT/{task}' SEED [SEED ...]
"""

from __future__ import annotations

import sys

import numpy as np

from acpl.chain import Handover, load_chain, make_env, run_chain


def main() -> None:
    ck, *seeds = sys.argv[1:]
    policies = load_chain(ck, "serve-tea")
    env = make_env("serve-tea", "ood")
    begin = env.begin
    for seed in map(int, seeds):
        marks: list[tuple[str, str, float, float, float]] = []
        ref: dict = {}

        def mark(task: str, phase: str) -> None:
            w = env.world
            spoon, basin = w.site("spoon/handle")[:3, 3], w.object_pose("basin")[:3, 3]
            ref.setdefault("spoon", spoon)
            ref.setdefault("basin", basin)
            marks.append((task, phase, 1000 * np.linalg.norm(spoon - ref["spoon"]),
                          1000 * np.linalg.norm(basin - ref["basin"]), 1000 * env.world.robot.tool_pose()[2, 3]))

        def traced_begin(task, repose=False):
            if marks:
                mark(marks[-1][0], "end")
            mark(task.name, "before approach")
            begin(task, repose)
            mark(task.name, "after approach")

        env.begin = traced_begin
        ref.clear()
        r = run_chain(env, "serve-tea", policies, seed,
                      handover=Handover("progress", 8, delay=16, margin=0.05, repose=False))
        mark(marks[-1][0] if marks else "rotate-grasp-cup", "end")
        env.begin = begin
        print(f"chain {seed}: {r.failure or 'success'}")
        for task, phase, ds, db, z in marks:
            print(f"  {task:20s} {phase:16s} spoon moved {ds:6.1f} mm  basin moved {db:6.1f} mm  tool z {z:5.0f} mm")


if __name__ == "__main__":
    main()
