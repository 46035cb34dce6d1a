"""``acpl render``: draw a demonstration or a policy rollout to MP4 or GIF."""

from __future__ import annotations

import os

import imageio.v3 as iio
import mujoco
import numpy as np

from acpl.errors import InputError
from acpl.sim.demo import DEMONSTRATORS
from acpl.sim.env import TeaEnv


def render(task: str, split: str, seed: int, out: str, policy: str | None = None, camera: str = "scene",
           every: int = 1, start: str = "approach") -> int:
    """Write the episode from ``reset(seed)`` to ``out`` (.mp4 or .gif); returns frames written.
    A rollout starts as its policy's demonstrations did; ``start`` is the demonstration's
    start mode. The scripted approach (part of the reset) is not drawn."""
    ext = os.path.splitext(out)[1].lower()
    if ext not in (".mp4", ".gif"):
        raise InputError(f"--out must end in .mp4 or .gif, got {out!r}")
    if policy is not None:
        from acpl.policy import load

        policy_obj = load(policy)
        start = policy_obj.start_mode
    env = TeaEnv(task, split, start=start)
    renderer = mujoco.Renderer(env.world.model, 480, 640)
    frames = []

    def snap():
        if env.steps % every == 0:
            frames.append(env.world.render(renderer, camera).copy())

    if policy is None:
        env.reset(seed=seed)
        snap()
        for T, g in DEMONSTRATORS[task](env.task, env.world, np.random.default_rng([seed, 1])).run():
            env.step_pose(T, g)
            snap()
    else:
        from acpl.runtime import run_policy

        run_policy(env, policy_obj, seed, on_step=lambda _: snap())
    renderer.close()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if ext == ".gif":
        iio.imwrite(out, np.stack(frames[::2]), duration=200, loop=0)
    else:
        iio.imwrite(out, np.stack(frames), fps=10, codec="libx264")
    return len(frames)
