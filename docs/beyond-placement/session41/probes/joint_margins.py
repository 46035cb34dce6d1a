"""Probe (session 41): where a push on a moving base meets a joint limit. Runs one policy on one OOD start at a base
speed and prints, every fifth step from step 50 to 100, each arm joint's margin to its nearer limit (deg), the base's
offset from its centre (cm, the simulator's frame) and the sub-task's first object in the base's frame (cm).

usage: python joint_margins.py CKPT SEED SPEED [TASK]   (TASK: default rotate-grasp-cup)
"""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np  # noqa: E402

from acpl.perception.sources import make_env  # noqa: E402
from acpl.policy import load  # noqa: E402
from acpl.runtime import run_policy  # noqa: E402

ckpt, seed, speed = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
task = sys.argv[4] if len(sys.argv) > 4 else "rotate-grasp-cup"
policy = load(ckpt)
env = make_env(task, "ood", base_speed=speed, arm=policy.arm, start=policy.start_mode)
robot = env.world.robot
log = []


def on_step(_env=None):
    q, lo, hi = robot.q, robot.jnt_range[:, 0], robot.jnt_range[:, 1]
    log.append((env.steps, np.degrees(np.minimum(q - lo, hi - q)).round(1), (100 * robot.base_pose()[:2, 3]).round(1),
                (100 * env.world.object_pose(env.task.objects[0])[:3, 3]).round(1)))


r = run_policy(env, policy, seed, on_step=on_step).outcome
print(f"success {r.success}, {r.reason}, {r.steps} steps")
for step, margins, base, obj in log[50:100:5]:
    print(f"step {step}: joint margins {margins} deg; base {base} cm; {env.task.objects[0]} {obj} cm")
