"""One teapot push from a start with both executions of the same network (the default's 8 actions a chunk,
ACT's ensembling): the handle's turn from facing the robot, the arm joint nearest its limit and its margin,
and the tool's distance from the base, every 6 steps; then the outcome.

Usage (session 27): MUJOCO_GL=egl python push_ensemble_limit.py CHECKPOINT SEED SPLIT [M ...]
(M: temporal_ensemble values; 'none' for the default's execution)
"""
import sys

import numpy as np

from acpl.policy import load as load_policy
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.robot import ARM_JOINTS

ck, seed, split = sys.argv[1], int(sys.argv[2]), sys.argv[3]
for m in sys.argv[4:] or ["none", "0.01"]:
    pol = load_policy(ck)
    if m != "none":
        pol.cfg.temporal_ensemble, pol.cfg.n_action_steps = float(m), 1
    env = TeaEnv("rotate-grasp-teapot", split)
    env.reset(seed=seed)
    model = env.world.model
    jids = [model.joint(j).id for j in ARM_JOINTS]
    lim = np.array([model.jnt_range[j] for j in jids])
    log = []

    def on_step(e):
        q = np.array([e.world.data.qpos[model.jnt_qposadr[j]] for j in jids])
        margin = np.minimum(q - lim[:, 0], lim[:, 1] - q)
        p = e.world.robot.tool_pose()[:3, 3]
        log.append((e.steps, np.rad2deg(e.task.handle_error(e.world)), int(np.argmin(margin)) + 1,
                    np.rad2deg(margin.min()), float(np.linalg.norm(p[:2]))))

    res = run_policy(env, pol, seed=seed, reset=False, on_step=on_step)
    T = env.world.object_pose("teapot")
    print(f"m={m}: {res.outcome}; teapot at {np.linalg.norm(T[:2, 3]):.3f} m from the base")
    for step, turn, joint, margin, r in log[::6] + [log[-1]]:
        print(f"  step {step:3d} handle {turn:+6.1f} deg, joint {joint} {margin:5.1f} deg from its limit, tool {r:.3f} m out")
