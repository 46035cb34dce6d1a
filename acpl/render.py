"""``acpl render``: draw a demonstration or a policy rollout to MP4 or GIF."""

from __future__ import annotations

import os

import imageio.v3 as iio
import mujoco
import numpy as np

from acpl.errors import InputError
from acpl.sim.demo import DEMONSTRATORS
from acpl.sim.env import TeaEnv
from acpl.sim.scene import DEFAULT_ARM


def render(task: str, split: str, seed: int, out: str | None, policy: str | None = None, camera: str = "scene",
           every: int = 1, start: str = "approach", rerun: str | None = None, arm: str = DEFAULT_ARM) -> int:
    """Write the episode from ``reset(seed)`` to ``out`` (.mp4 or .gif) and/or to the rerun
    recording ``rerun`` (.rrd, see :mod:`acpl.view`); returns the steps drawn.
    A rollout starts as its policy's demonstrations did; ``start`` is the demonstration's
    start mode and ``arm`` its arm's joint gains (both the policy's when one is given).
    The scripted approach (part of the reset) is not drawn."""
    if out is None and rerun is None:
        raise InputError("give --out VIDEO (.mp4 or .gif), --rerun FILE.rrd, or both")
    ext = os.path.splitext(out)[1].lower() if out is not None else None
    if out is not None and ext not in (".mp4", ".gif"):
        raise InputError(f"--out must end in .mp4 or .gif, got {out!r}")
    if policy is not None:
        from acpl.policy import load

        policy_obj = load(policy)
        start, arm = policy_obj.start_mode, policy_obj.arm
    env = TeaEnv(task, split, start=start, arm=arm)
    renderer = mujoco.Renderer(env.world.model, 480, 640) if out is not None else None
    frames, drawn = [], [0]
    log = None
    if rerun is not None:
        from acpl.view import RerunLog

        log = RerunLog(rerun, env, frame=policy_obj.cfg.frame if policy is not None else "oriented")

    def snap():
        drawn[0] += 1
        if renderer is not None and env.steps % every == 0:
            frames.append(env.world.render(renderer, camera).copy())
        if log is not None:
            log.step()

    if policy is None:
        env.reset(seed=seed)
        snap()
        for T, g in DEMONSTRATORS[task](env.task, env.world, np.random.default_rng([seed, 1])).run():
            env.step_pose(T, g)
            snap()
    else:
        from acpl.runtime import run_policy

        env.reset(seed=seed)
        snap()
        first = env.steps + 1
        r = run_policy(env, policy_obj, seed, reset=False, on_step=lambda _: snap(),
                       on_chunk=None if log is None else (lambda T, _frame: log.chunk(T)))
        if log is not None:
            log.progress(first, r.progress)
    if log is not None:
        log.close()
    if renderer is None:
        return drawn[0]
    renderer.close()
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if ext == ".gif":
        iio.imwrite(out, np.stack(frames[::2]), duration=200, loop=0)
    else:
        iio.imwrite(out, np.stack(frames), fps=10, codec="libx264")
    return drawn[0]
