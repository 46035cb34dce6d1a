"""One teapot push from a start, with and without temporal ensembling on the same network: the handle's
turn from facing the robot every 3 steps around the stop, and the outcome.

Usage (session 26): MUJOCO_GL=egl python push_ensemble.py CHECKPOINT SEED SPLIT [M ...]
(M: temporal_ensemble values; 'none' for the default's 8 actions a chunk)
"""
import sys

import numpy as np

from acpl.policy import load as load_policy
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv

ck, seed, split = sys.argv[1], int(sys.argv[2]), sys.argv[3]
for m in sys.argv[4:] or ["none", "0.01"]:
    pol = load_policy(ck)
    if m != "none":
        pol.cfg.temporal_ensemble, pol.cfg.n_action_steps = float(m), 1
    env = TeaEnv("rotate-grasp-teapot", split)
    log = []
    res = run_policy(env, pol, seed=seed, on_step=lambda e: log.append(np.rad2deg(e.task.handle_error(e.world))))
    turn = np.array(log)
    first = int(np.argmax(np.abs(turn) < 6.0)) if (np.abs(turn) < 6.0).any() else None
    print(f"m={m}: {res.outcome}; chunks {res.chunks}; handle from {turn[0]:+.1f} deg, min |turn| {np.abs(turn).min():.1f}, "
          f"first within 6 deg at step {first}, final {turn[-1]:+.1f}")
    if first is not None:
        print("  around the stop (every 3rd step):", " ".join(f"{x:+.0f}" for x in turn[max(0, first - 12):first + 30:3]))
