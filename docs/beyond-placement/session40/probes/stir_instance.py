"""Session 40: what a stir does on one held-out instance, step by step.

Runs a stir checkpoint from one evaluation start on one instance (0: the nominal tea set) and prints, every step
the bowl is near the cup, where the bowl is: its offset from the cup's axis (mm) and its height above the cup's
floor and below the rim (mm), whether StirSpoon counts it inside, the count so far, and how far the bowl has moved
in the hand since the sub-task began (mm; the spoon slipping or turning in the grasp).

Usage: python docs/beyond-placement/session40/probes/stir_instance.py CKPT SEED INSTANCE [CHANGE ...] > out.jsonl
A CHANGE puts one object of the instance back to the nominal set's (``cup=nominal``) or sets one of its
parameters (``spoon.handle_radius=0.004``), to tell which of the instance's differences the outcome follows;
``base_speed=0.05`` sways the robot's base (m/s, as ``acpl eval --moving-base``).
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

import acpl.perception.sources as sources
from acpl.compute import use_threads
from acpl.geometry import invert_pose
from acpl.sim.instances import instance
from acpl.policy import load
from acpl.runtime import run_policy


def main() -> None:
    ck, seed, k, changes = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
    speed = [float(c.split("=")[1]) for c in changes if c.startswith("base_speed=")]
    changes = [c for c in changes if not c.startswith("base_speed=")]
    use_threads(1)
    objects = sources.instance_objects

    def changed(names, k):
        out = objects(names, k)
        for c in changes:
            key, value = c.split("=")
            name, _, param = key.partition(".")
            out[name] = instance(name, 0) if value == "nominal" else dataclasses.replace(out[name], **{param: float(value)})
        return out

    sources.instance_objects = changed
    policy = load(ck)
    env = sources.make_env("stir-spoon", "ood", start=policy.start_mode, arm=getattr(policy, "arm", None), instance=k,
                           base_speed=speed[0] if speed else 0.0)
    rows, first = [], {}

    def on_step(env) -> None:
        w = env.world
        rim, bowl = w.site("cup/rim")[:3, 3], w.site("spoon/bowl")
        T_tool_bowl = invert_pose(w.robot.tool_pose()) @ bowl
        first.setdefault("p", T_tool_bowl[:3, 3].copy())
        d = bowl[:3, 3] - rim
        memo = env.memo
        rows.append({"step": len(rows) + 1, "off_mm": round(1000 * float(np.hypot(d[0], d[1])), 1),
                     "below_rim_mm": round(-1000 * float(d[2]), 1),
                     "inside": env.task.bowl_in_cup(w) is not None,
                     "angle": round(float(np.arctan2(d[1], d[0])), 3),
                     "turned": round(float(memo.get("turned", 0.0)), 2),
                     "slip_mm": round(1000 * float(np.linalg.norm(T_tool_bowl[:3, 3] - first["p"])), 1)})

    r = run_policy(env, policy, seed, on_step=on_step)
    print(json.dumps({"checkpoint": ck, "seed": seed, "instance": k, "changes": changes, "base_speed": speed[0] if speed else 0.0, "success": bool(r.outcome.success),
                      "reason": r.outcome.reason, "steps": r.outcome.steps}))
    for row in rows:
        if row["off_mm"] < 80:
            print(json.dumps(row))


if __name__ == "__main__":
    main()
