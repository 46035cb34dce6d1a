"""Probe (session 35): every step from LO to HI of one push: the handle's error (deg), the tool's angle about the
teapot's centre from the handle's (deg), its height and distance from the centre (m), the centre itself, the gripper.

usage: python push_steps.py CKPT SPLIT SEED[:QUANTILE] LO HI
"""
import sys, numpy as np
from acpl.compute import use_threads
from acpl.evaluate import make_env
from acpl.policy import load
from acpl.runtime import run_policy
use_threads(1)
ck, split, spec, lo, hi = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
pol = load(ck)
env = make_env("rotate-grasp-teapot", split, start=pol.start_mode, arm=pol.arm)
s, q = (int(spec.split(':')[0]), float(spec.split(':')[1])) if ':' in spec else (int(spec), None)
env.reset(seed=s, options={'quantile': q})
wrap = lambda a: (a + 180) % 360 - 180
rows = []
def step(e):
    c = e.world.object_pose("teapot")[:3, 3]; h = e.world.site("teapot/handle")[:3, 3]; tool = e.world.robot.tool_pose()[:3, 3]
    a = lambda p: np.degrees(np.arctan2(p[1] - c[1], p[0] - c[0]))
    rows.append((float(np.rad2deg(e.task.handle_error(e.world))), wrap(a(tool) - a(h)), tool[2], np.hypot(*(tool - c)[:2]), c[0], c[1], e.world.robot.gripper_state()))
res = run_policy(env, pol, s, on_step=step, reset=False)
print(res.outcome)
for i in range(lo, min(hi, len(rows))):
    r = rows[i]
    print(f"{i:3d} err {r[0]:6.1f} tool-handle {r[1]:6.1f} z {r[2]:.3f} r {r[3]:.3f} c ({r[4]:.3f},{r[5]:.3f}) g {r[6]:.2f}")
