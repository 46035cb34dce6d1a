"""Where an evaluation episode's time goes, and evaluation throughput, per sampler.

Usage: python benchmarks/bench_episode.py CKPT[:SAMPLER[-STEPS]][:BACKEND] ... [--task T]
           [--split ood] [--episodes 5] [--out FILE]

Each argument is a checkpoint folder, optionally with a sampler and step count to
sample it with (``ckpt:ddpm-50``, ``ckpt:ddim-10``, ``flowckpt:flow-1``) and
a backend (acpl.backend): ``:eager`` runs the module itself (acpl before issue 13), ``:jit``
its TorchScript trace, ``:onnx`` ONNX Runtime; without one, ``auto``.
Every variant runs the same episodes (evaluation seeds 1000, 1001, ...) on one
thread; wall time is split into the policy (``DiffusionPolicy.predict``), physics
(``mujoco.mj_step``), IK (``Panda.solve_ik``: mink and its QP), frames (state and
action encoding in ``acpl.frames``) and the rest (task checks, observation, Python).
Prints a table, writes JSON and Markdown beside each other.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from acpl import frames as F  # noqa: E402
from acpl.backend import BACKENDS  # noqa: E402
from acpl.compute import use_threads  # noqa: E402
from acpl.policy import load  # noqa: E402
from acpl.runtime import run_policy  # noqa: E402
from acpl.sim.env import TeaEnv  # noqa: E402
from acpl.sim.robot import Panda  # noqa: E402
from _results import write_results  # noqa: E402  (benchmarks/, beside this script)

PARTS = ("policy", "physics", "ik", "frames")


class Timers:
    """Wall time spent inside wrapped functions, by part (nested calls are not double-counted
    because the wrapped functions do not call each other)."""

    def __init__(self):
        self.seconds = dict.fromkeys(PARTS, 0.0)
        self._undo = []

    def wrap(self, owner, name: str, part: str) -> None:
        fn = getattr(owner, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[part] += time.perf_counter() - t0

        setattr(owner, name, timed)
        self._undo.append((owner, name, fn))

    def restore(self) -> None:
        for owner, name, fn in reversed(self._undo):
            setattr(owner, name, fn)
        self._undo.clear()


def parse_variant(arg: str) -> tuple[str, str | None, int | None, str]:
    """``CKPT[:SAMPLER[-STEPS]][:BACKEND]`` -> (checkpoint, sampler, steps, backend); the backend
    (acpl.backend: onnx, jit, eager) defaults to auto."""
    parts = arg.split(":")
    ck, rest = parts[0], parts[1:]
    named = [r for r in rest if r in BACKENDS]
    backend = named[-1] if named else "auto"
    rest = [r for r in rest if r not in BACKENDS]
    sampler, steps = None, None
    if rest:
        name, _, n = rest[0].partition("-")
        sampler, steps = name, (int(n) if n else None)
    return ck, sampler, steps, backend


def measure(arg: str, task: str | None, split: str, episodes: int) -> dict:
    ck, sampler, steps, backend = parse_variant(arg)
    policy = load(ck)
    if sampler is not None:
        policy.cfg.sampler = policy.check_sampler(sampler)
    if steps is not None and policy.cfg.sampler != "ddpm":
        policy.cfg.inference_steps = steps
    policy.backend = backend
    policy.predict(np.zeros((policy.cfg.n_obs, policy.state_dim)), seed=0)  # builds the network outside the timing
    task = task or policy.task
    env = TeaEnv(task, split, start=policy.start_mode)
    timers = Timers()
    timers.wrap(policy, "predict", "policy")
    timers.wrap(mujoco, "mj_step", "physics")
    timers.wrap(Panda, "solve_ik", "ik")
    for name in ("frame_pose", "encode_state", "decode_action"):
        timers.wrap(F, name, "frames")
    rows = []
    t_all = time.perf_counter()
    try:
        for seed in range(1000, 1000 + episodes):
            before = dict(timers.seconds)
            t0 = time.perf_counter()
            r = run_policy(env, policy, seed)
            rows.append({"seed": seed, "success": bool(r.outcome.success), "steps": int(r.outcome.steps),
                         "chunks": r.chunks, "seconds": time.perf_counter() - t0,
                         **{p: timers.seconds[p] - before[p] for p in PARTS}})
    finally:
        timers.restore()
    total = time.perf_counter() - t_all
    label = policy.cfg.sampler + ("" if policy.cfg.sampler == "ddpm" else f"-{policy.cfg.inference_steps}")
    if policy.cfg.sampler == "ddpm":
        label += f"-{policy.cfg.train_timesteps}"
    label += f" {policy.network_backend(1)}"
    steps_all = sum(r["steps"] for r in rows)
    out = {"variant": arg, "label": label, "task": task, "split": split, "episodes": episodes,
           "success": sum(r["success"] for r in rows), "seconds": total, "steps": steps_all,
           "chunks": sum(r["chunks"] for r in rows), "episodes_per_s": episodes / total,
           "ms_per_step": 1e3 * total / steps_all, "per_episode": rows}
    out["share"] = {p: sum(r[p] for r in rows) / total for p in PARTS}
    out["share"]["other"] = 1.0 - sum(out["share"].values())
    out["ms_per_chunk"] = 1e3 * sum(r["policy"] for r in rows) / max(1, out["chunks"])
    return out


def markdown(res: dict) -> str:
    lines = [f"One evaluation episode's time, 1 thread, {res['meta']['machine']} ({res['meta']['cpus']} cores); "
             f"the same {res['runs'][0]['episodes']} seeds (1000...) for every row.", "",
             "| task / split | sampler | success | steps | episodes / s | ms / step | ms / chunk | "
             "policy | physics | IK | frames | other |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        s = r["share"]
        lines.append(f"| {r['task']} / {r['split']} | {r['label']} | {r['success']}/{r['episodes']} | {r['steps']} | "
                     f"{r['episodes_per_s']:.3f} | {r['ms_per_step']:.1f} | {r['ms_per_chunk']:.1f} | "
                     + " | ".join(f"{100 * s[p]:.0f}%" for p in (*PARTS, "other")) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="+", metavar="CKPT[:SAMPLER[-STEPS]][:BACKEND]")
    ap.add_argument("--task", help="default: each checkpoint's own")
    ap.add_argument("--split", default="ood", choices=["ind", "ood", "train"])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--out", default="benchmarks/results/episode.json")
    args = ap.parse_args()
    use_threads(1)
    runs = []
    for v in args.variants:
        runs.append(measure(v, args.task, args.split, args.episodes))
        r = runs[-1]
        print(f"{r['label']}: {r['episodes_per_s']:.3f} episodes/s, {r['ms_per_step']:.1f} ms/step, "
              + ", ".join(f"{p} {100 * x:.0f}%" for p, x in r["share"].items()), flush=True)
    res = {"benchmark": "episode", "runs": runs,
           "meta": {"machine": platform.machine(), "cpus": os.cpu_count(), "threads": 1}}
    write_results(args.out, res, markdown(res))


if __name__ == "__main__":
    main()
