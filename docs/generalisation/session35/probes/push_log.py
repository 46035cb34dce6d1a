"""Probe (session 35): a step log of one teapot push every 10 steps: the handle's error from facing (deg),
the tool's height, its horizontal and vertical offset from the handle's grasp site (m), the gripper, the teapot's height.
With $CLOCK_K set, the clock the network sees is multiplied by it (default 1: unchanged).

usage: [CLOCK_K=0.85] python push_log.py CKPT SPLIT SEED[:QUANTILE] ...   (QUANTILE: the start yaw at that quantile
of the range, as acpl collect's even spread places the demonstrations)
"""
import json, sys
import numpy as np
from acpl.compute import use_threads
from acpl.evaluate import make_env
from acpl.policy import load
from acpl.runtime import run_policy
use_threads(1)
ck, split, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
pol = load(ck)
import os
from acpl import frames as F
K = float(os.environ.get('CLOCK_K', '1'))
_predict = pol.predict


def predict(states, *a, **k):
    states = np.array(states, dtype=float)
    states[..., F.StateLayout.CLOCK] *= K
    return _predict(states, *a, **k)


pol.predict = predict
env = make_env("rotate-grasp-teapot", split, start=pol.start_mode, arm=pol.arm)
for spec in seeds:
    log = []
    s, q = (int(spec.split(':')[0]), float(spec.split(':')[1])) if ':' in spec else (int(spec), None)
    env.reset(seed=s, options={'quantile': q})
    def step(e):
        T_tool = e.world.robot.tool_pose(); T_h = e.world.site("teapot/handle"); T_pot = e.world.object_pose("teapot")
        d = T_tool[:3, 3] - T_h[:3, 3]
        log.append((float(np.rad2deg(e.task.handle_error(e.world))), float(T_tool[2, 3]), float(np.hypot(d[0], d[1])),
                    float(d[2]), float(e.world.robot.gripper_state()),
                    float(T_pot[2, 3])))
    r = run_policy(env, pol, s, on_step=step, reset=False)
    L = np.array(log)
    print(f"seed {s} success {r.outcome.success} {r.outcome.reason} steps {len(L)} start_err {L[0,0]:.0f}")
    for i in range(0, len(L), 10):
        print(f"  {i:3d} err {L[i,0]:6.1f} z {L[i,1]:.3f} dxy {L[i,2]:.3f} dz {L[i,3]:+.3f} grip {L[i,4]:.3f} potz {L[i,5]:.3f}")
