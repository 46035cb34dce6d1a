"""Probe (session 23): the same starts rerun with other sampler noise and other samplers,
one checkpoint. Offset 0 is the noise an evaluation cell uses.

    MUJOCO_GL=egl python sampler_noise.py CHECKPOINT rotate-grasp-teapot ind 1014,1002,1018 ddim:10,ddpm 3
"""
import sys
import time

from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv

ckpt, task, split = sys.argv[1], sys.argv[2], sys.argv[3]
starts = [int(s) for s in sys.argv[4].split(",")]
samplers = sys.argv[5].split(",")  # sampler[:steps]
repeats = int(sys.argv[6])
policy = load(ckpt)
env = TeaEnv(task, split, start=policy.start_mode, arm=policy.arm)


class Resampled:
    def __init__(self, p, sampler, steps, offset):
        self.p, self.cfg, self.progress_threshold = p, p.cfg, p.progress_threshold
        self.sampler, self.steps, self.offset = sampler, steps, offset

    def predict(self, states, seed=None):
        return self.p.predict(states, seed=None if seed is None else seed + self.offset, sampler=self.sampler,
                              steps=self.steps)


for spec in samplers:
    sampler, _, steps = spec.partition(":")
    for start in starts:
        t = time.time()
        ends = [run_policy(env, Resampled(policy, sampler, int(steps) if steps else None, k * 100003), start).outcome
                for k in range(repeats)]
        print(spec, start, " ".join("ok" if o.success else str(o.reason) for o in ends), f"{time.time() - t:.0f} s")
