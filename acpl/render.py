"""``acpl render``: draw a demonstration or a policy rollout to MP4 or GIF."""

from __future__ import annotations

import os

import imageio.v3 as iio
import mujoco
import numpy as np

from acpl.errors import InputError
from acpl.sim.demo import make_demonstrator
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
    if out is not None:
        _check_video(out)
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

        log = RerunLog(rerun, env, frame=policy_obj.cfg.frame if policy is not None else "oriented",
                       hold_frame=bool(policy_obj.cfg.hold_frame) if policy is not None else env.task.afford_grasped)

    def snap():
        drawn[0] += 1
        if renderer is not None and env.steps % every == 0:
            frames.append(env.world.render(renderer, camera).copy())
        if log is not None:
            log.step()

    if policy is None:
        env.reset(seed=seed)
        snap()
        for T, g in make_demonstrator(env.task, env.world, seed).run():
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
    write_video(out, frames)
    return drawn[0]


def _check_video(out: str) -> None:
    if os.path.splitext(out)[1].lower() not in (".mp4", ".gif"):
        raise InputError(f"--out must end in .mp4 or .gif, got {out!r}")


def write_video(out: str, frames: list[np.ndarray]) -> None:
    """Frames drawn at 10 Hz to ``out``: an MP4 (H.264) at 10 fps, or a GIF of every other frame at 5 fps."""
    _check_video(out)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if os.path.splitext(out)[1].lower() == ".gif":
        iio.imwrite(out, np.stack(frames[::2]), duration=200, loop=0)
    else:
        iio.imwrite(out, np.stack(frames), fps=10, codec="libx264")


def render_chain(composition: str, split: str, seed: int, checkpoints: str, out: str, frame: str = "oriented",
                 camera: str = "scene", handover=None) -> dict:
    """Draw one chained episode of ``composition`` (``acpl.chain.run_chain``) to ``out``
    (.mp4 or .gif), each frame captioned with the sub-task running, its hand-over signal
    (its predicted progress, or under the ``done`` rule its done detector's P(done)) and
    the threshold it hands over at. ``checkpoints`` as
    :func:`acpl.chain.load_chain` reads it. The scripted approach before each
    sub-task is not drawn. Returns the chain's result as a dict."""
    from dataclasses import asdict

    from acpl.chain import Handover, get_composition, load_chain, make_env, run_chain

    _check_video(out)
    tasks = get_composition(composition)
    policies = load_chain(checkpoints, composition, frame)
    env = make_env(composition, split, start=getattr(policies[0], "start_mode", "approach"),
                   arm=getattr(policies[0], "arm", DEFAULT_ARM))
    renderer = mujoco.Renderer(env.world.model, 480, 640)
    shots: list[tuple[np.ndarray, str]] = []
    handover = handover or Handover()
    r = run_chain(env, composition, policies, seed, handover=handover,
                  on_step=lambda e, task: shots.append((e.world.render(renderer, camera).copy(), task)))
    renderer.close()
    by_done = handover.rule == "done"
    thresholds = dict(zip(tasks, (float(p.done_detector.threshold if by_done else p.progress_threshold)
                                  for p in policies)))
    progress = [p for _, seg in (r.done_signal if by_done else r.progress) for p in seg]
    frames = [caption(img, f"{tasks.index(task) + 1}/{len(tasks)} {task}",
                      progress[k] if k < len(progress) else None, thresholds[task])
              for k, (img, task) in enumerate(shots)]
    result = "success" if r.success else f"failed: {r.reason}"
    frames += [caption(shots[-1][0], result, None, None)] * 10 if shots else []  # hold the last frame a second
    write_video(out, frames)
    return asdict(r)


def caption(img: np.ndarray, text: str, progress: float | None, threshold: float | None) -> np.ndarray:
    """``img`` (H, W, 3 RGB) with ``text`` on a dark band at the top and, given a
    progress, a bar filled to it with the hand-over threshold marked."""
    import cv2

    out = img.copy()
    h, w = out.shape[:2]
    out[:34] = (out[:34] * 0.35).astype(out.dtype)
    cv2.putText(out, text, (10, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    if progress is not None:
        x0, x1, y0, y1 = w - 230, w - 70, 10, 24
        cv2.rectangle(out, (x0, y0), (x1, y1), (200, 200, 200), 1)
        cv2.rectangle(out, (x0, y0), (x0 + int((x1 - x0) * min(max(progress, 0.0), 1.0)), y1), (90, 200, 90), -1)
        if threshold is not None:
            xt = x0 + int((x1 - x0) * threshold)
            cv2.line(out, (xt, y0 - 3), (xt, y1 + 3), (240, 80, 80), 2)
        cv2.putText(out, f"{progress:.2f}", (x1 + 8, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out
