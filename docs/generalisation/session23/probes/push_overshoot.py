"""Probe (session 23): one rotate-grasp-teapot rollout logged step by step.

Prints, at every chunk, the handle's angle from facing the robot (deg), the tool's
position relative to the teapot (cm, world axes) and the RMS spread (mm) of 16 other
samples' first 8 positions drawn from the same observations (a multimodality check),
and writes every step to ``push_overshoot_<split>_<start>.json``.

    MUJOCO_GL=egl python push_overshoot.py CHECKPOINT ind 1014
"""
import json
import sys

import numpy as np

from acpl.frames import ActionLayout as A
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv

ckpt, split, start = sys.argv[1], sys.argv[2], int(sys.argv[3])
K = 16
policy = load(ckpt)
log: dict = {"steps": [], "chunks": []}


class Logged:
    """The policy, with each chunk's alternatives drawn and logged beside it."""

    def __init__(self, p):
        self.p, self.cfg, self.progress_threshold = p, p.cfg, p.progress_threshold

    def predict(self, states, seed=None):
        chunk = self.p.predict(states, seed=seed)
        alt = self.p.predict(np.repeat(states[None], K, 0), seed=(seed or 0) + 12345)
        pos = alt[:, : self.cfg.n_action_steps, A.POSITION]
        spread = float(np.sqrt(((pos - pos.mean(0)) ** 2).sum(-1).mean()))
        log["chunks"].append({"step": len(log["steps"]), "spread_mm": 1000 * spread,
                              "alt_end_frame": alt[:, self.cfg.n_action_steps - 1, A.POSITION].tolist(),
                              "end_frame": chunk[self.cfg.n_action_steps - 1, A.POSITION].tolist()})
        return chunk


env = TeaEnv("rotate-grasp-teapot", split, start=policy.start_mode, arm=policy.arm)


def on_step(env):
    T = env.world.object_pose(env.task.obj)
    log["steps"].append({"handle_deg": float(np.rad2deg(env.task.handle_error(env.world))),
                         "tool_rel_m": (env.world.robot.tool_pose()[:3, 3] - T[:3, 3]).tolist(),
                         "teapot_z_m": float(T[2, 3])})


r = run_policy(env, Logged(policy), start, on_step=on_step)
log["outcome"] = {"success": r.outcome.success, "reason": str(r.outcome.reason), "steps": r.outcome.steps}
with open(f"push_overshoot_{split}_{start}.json", "w") as f:
    json.dump(log, f)
print(log["outcome"])
for c in log["chunks"]:
    s = log["steps"][min(c["step"], len(log["steps"]) - 1)]
    print(f"step {c['step']:3d}  handle {s['handle_deg']:+6.1f} deg  tool - teapot "
          f"{np.round(np.array(s['tool_rel_m']) * 100, 1)} cm  spread {c['spread_mm']:4.1f} mm")
