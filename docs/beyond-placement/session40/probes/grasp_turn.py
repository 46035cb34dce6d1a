"""Session 40: how far a held spoon moves in the hand under one motion, per instance.

From OOD start 1001 the hand (holding the spoon, as a stir starts) is driven down 16, 32, ... 96 mm in six 10 Hz
steps (the policy's descent on instance 2); after each step it prints the spoon's displacement in the tool frame (mm)
and its turn (deg). Rows: the nominal spoon, instance 2's, instance 2's with the nominal 4.0 mm handle, instance 3's.

Usage: python docs/beyond-placement/session40/probes/grasp_turn.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

import acpl.perception.sources as sources
from acpl.geometry import invert_pose
from acpl.sim.instances import instance_objects


def main() -> None:
    for k, radius in ((0, None), (2, None), (2, 0.004), (3, None)):
        sources.instance_objects = lambda names, k, r=radius: {
            n: dataclasses.replace(o, handle_radius=r) if (n == "spoon" and r) else o
            for n, o in instance_objects(names, k).items()}
        env = sources.make_env("stir-spoon", "ood", start="approach", instance=k)
        env.reset(seed=1001)
        w = env.world
        T0 = invert_pose(w.robot.tool_pose()) @ w.object_pose("spoon")
        T = w.robot.tool_pose().copy()
        rows = []
        for step in range(6):
            target = T.copy()
            target[2, 3] -= 0.016 * (step + 1)
            env.step_pose(target, 1.0)
            Tk = invert_pose(w.robot.tool_pose()) @ w.object_pose("spoon")
            dR = T0[:3, :3].T @ Tk[:3, :3]
            turn = np.rad2deg(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
            rows.append((round(1000 * float(np.linalg.norm(Tk[:3, 3] - T0[:3, 3])), 1), round(float(turn), 2)))
        print(f"instance {k}, handle radius {radius or 'as drawn'}: (mm, deg) per step {rows}")


if __name__ == "__main__":
    main()
