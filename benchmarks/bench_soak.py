"""A soak: many consecutive evaluation episodes in one process, and its memory over time.

Usage: python benchmarks/bench_soak.py CKPT [--episodes 500] [--task T] [--split ood]
           [--sampler S] [--inference-steps N] [--out benchmarks/results/soak.json]

Runs ``--episodes`` episodes of one sub-task back to back on one ``TeaEnv`` (evaluation
seeds 1000, 1001, ...), the way ``acpl eval`` runs them, one thread, and reads the
process's resident memory (RSS) before the first episode, after the first 10 (traces
built, caches warm) and every 25 episodes. Growth is measured from the warm point to
the end; a leak in the loop (an episode's arrays kept, a scheduler or trace rebuilt
per chunk, MuJoCo data not reused) shows as growth that scales with the episodes.
A flow checkpoint sampled in one step keeps 500 episodes to about ten minutes.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from acpl.compute import use_threads  # noqa: E402
from acpl.interface import CONTROL_PERIOD  # noqa: E402
from acpl.policy import load  # noqa: E402
from acpl.runtime import run_policy  # noqa: E402
from acpl.sim.env import TeaEnv  # noqa: E402
from _results import write_results  # noqa: E402  (benchmarks/, beside this script)

WARM_EPISODES = 10
EVERY = 25


def rss_mb() -> float:
    """Resident memory of this process now (Linux), else its peak (elsewhere), in MB."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def soak(checkpoint: str, episodes: int, task: str | None, split: str, sampler: str | None,
         inference_steps: int | None) -> dict:
    use_threads(1)
    policy = load(checkpoint)
    if sampler is not None:
        policy.cfg.sampler = policy.check_sampler(sampler)
    if inference_steps is not None:
        policy.cfg.inference_steps = inference_steps
    task = task or policy.task
    env = TeaEnv(task, split, start=policy.start_mode)
    samples = [(0, rss_mb())]
    successes, steps = 0, 0
    t0 = time.perf_counter()
    for i in range(episodes):
        r = run_policy(env, policy, seed=1000 + i)
        successes += bool(r.outcome.success)
        steps += len(r.tool_path) - 1
        if i + 1 == WARM_EPISODES or (i + 1) % EVERY == 0 or i + 1 == episodes:
            samples.append((i + 1, rss_mb()))
            print(f"episode {i + 1}/{episodes}: rss {samples[-1][1]:.1f} MB, success {successes}/{i + 1}", flush=True)
    seconds = time.perf_counter() - t0
    warm = next((mb for n, mb in samples if n >= min(WARM_EPISODES, episodes)), samples[-1][1])
    return {
        "checkpoint": checkpoint, "task": task, "split": split, "sampler": policy.cfg.sampler,
        "inference_steps": policy.cfg.inference_steps, "episodes": episodes, "successes": successes,
        "steps": steps, "seconds": seconds, "episodes_per_second": episodes / seconds,
        "simulated_seconds": steps * CONTROL_PERIOD, "rss_start_mb": samples[0][1], "rss_warm_mb": warm,
        "rss_end_mb": samples[-1][1], "growth_mb": samples[-1][1] - warm,
        "rss_samples": [{"episodes": n, "rss_mb": mb} for n, mb in samples],
        "machine": f"{platform.machine()} ({os.cpu_count()} cores), {platform.python_version()}",
    }


def markdown(res: dict) -> str:
    per = np.diff([s["rss_mb"] for s in res["rss_samples"]][1:]) if len(res["rss_samples"]) > 2 else []
    return "\n".join([
        f"Soak: {res['episodes']} consecutive {res['task']} / {res['split']} episodes in one process "
        f"({res['sampler']}, {res['machine']}, 1 thread); {res['steps']} control steps "
        f"({res['simulated_seconds'] / 60:.1f} simulated minutes) in {res['seconds'] / 60:.1f} min.",
        "",
        "| episodes | success | RSS start MB | RSS after 10 MB | RSS end MB | growth after warm-up MB | "
        "largest step between samples MB |",
        "|---|---|---|---|---|---|---|",
        f"| {res['episodes']} | {res['successes']}/{res['episodes']} | {res['rss_start_mb']:.1f} | "
        f"{res['rss_warm_mb']:.1f} | {res['rss_end_mb']:.1f} | {res['growth_mb']:+.1f} | "
        f"{(max(per) if len(per) else 0.0):+.1f} |",
    ])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--task", help="default: the checkpoint's own")
    ap.add_argument("--split", default="ood", choices=["ind", "ood", "train"])
    ap.add_argument("--sampler", help="default: the checkpoint's own")
    ap.add_argument("--inference-steps", type=int)
    ap.add_argument("--out", default="benchmarks/results/soak.json")
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error(f"--episodes must be at least 1, got {args.episodes}")
    res = soak(args.checkpoint, args.episodes, args.task, args.split, args.sampler, args.inference_steps)
    write_results(args.out, res, markdown(res))


if __name__ == "__main__":
    main()
