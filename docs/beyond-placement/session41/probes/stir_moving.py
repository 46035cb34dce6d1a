"""Probe (session 41): why the stir times out on a moving base. Runs one policy on one OOD start at a base speed and
logs, every 10 Hz step, the bowl's place in the grasp frame (mm), the grasp's distance from the arm's command (mm), the bowl's place in the cup (radius from the cup's axis, mm; angle about it, deg), the stir's
running count and whether it restarted (StirSpoon.track's rule), and the bowl's height over the rim.

usage: python stir_moving.py CKPT SEED SPEED [OUT.json]
"""
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np  # noqa: E402

from acpl.policy import load  # noqa: E402
from acpl.runtime import run_policy  # noqa: E402
from acpl.perception.sources import make_env  # noqa: E402
from acpl.sim.tasks import StirSpoon  # noqa: E402

ckpt, seed, speed = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
log = []
track = StirSpoon.track


def logged(self, world, memo):
    before = memo.get("turned", 0.0)
    track(self, world, memo)
    d = self.bowl_in_cup(world)
    after = memo.get("turned", 0.0)
    robot = world.robot
    T_world_grasp = robot.tool_pose()
    T_grasp_bowl = np.linalg.inv(T_world_grasp) @ world.site("spoon/bowl")
    log.append({"bowl_in_grasp_mm": (1000 * T_grasp_bowl[:3, 3]).round(1).tolist(),
                "tracking_mm": None if env.cmd is None else 1000 * float(np.linalg.norm(env.cmd[:3, 3] - T_world_grasp[:3, 3])),
                "in": d is not None, "r_mm": None if d is None else 1000 * float(np.linalg.norm(d[:2])),
                "angle": None if d is None else float(np.degrees(np.arctan2(d[1], d[0]))),
                "turned_deg": float(np.degrees(after)), "restart": bool(before and not after)})
    return None


StirSpoon.track = logged
policy = load(ckpt)
env = make_env("stir-spoon", "ood", base_speed=speed, arm=policy.arm, start=policy.start_mode)
r = run_policy(env, policy, seed).outcome
restarts = sum(e["restart"] for e in log)
inside = sum(e["in"] for e in log)
best = max(abs(e["turned_deg"]) for e in log)
print(f"seed {seed} speed {speed}: success {r.success} steps {r.steps}; steps inside {inside} of {len(log)}; "
      f"restarts {restarts}; largest count {best:.0f} deg")
for i, e in enumerate(log):
    if e["restart"]:
        prev = log[i - 1]
        print(f"  restart at step {i}: angle {prev['angle']} -> {e['angle']}, count before {prev['turned_deg']:.0f} deg, r {e['r_mm']}")
if len(sys.argv) > 4:
    json.dump({"result": {"success": bool(r.success), "steps": r.steps}, "log": log}, open(sys.argv[4], "w"), indent=1)
