"""Policy speed on the CPU: one action chunk per sampler, and one training step.

Usage: python benchmarks/bench_policy.py [--repeats R] [--out FILE]
Prints a table and writes JSON. Chunk = 16 x 11 actions from 3 x 16-D states,
batch 1, with the default PolicyConfig (or --authors for DESIGN.md's [128, 256, 256]).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
import torch

from acpl.data import Normaliser
from acpl.policy import DiffusionPolicy, PolicyConfig, _diffusion_loss, _scheduler


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--authors", action="store_true", help="down_dims [128, 256, 256], step embedding 128")
    ap.add_argument("--rollouts", metavar="CKPT", help="also compare samplers' closed-loop success with this checkpoint")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--split", default="ind")
    ap.add_argument("--out", default="benchmarks/results/policy.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = PolicyConfig()
    if args.authors:
        cfg.down_dims, cfg.step_embed_dim = (128, 256, 256), 128
    norm_s = Normaliser(-np.ones(16), np.ones(16))
    norm_a = Normaliser(-np.ones(11), np.ones(11))
    pol = DiffusionPolicy(cfg, norm_s, norm_a)
    params = sum(p.numel() for p in pol.model.parameters())
    states = np.zeros((cfg.n_obs, 16))
    rows = []
    for sampler, steps in (("ddpm", 50), ("ddim", 10), ("ddim", 5), ("ddim", 1)):
        pol.predict(states, seed=0, sampler=sampler, steps=steps)  # warm-up
        ts = []
        for i in range(args.repeats):
            t0 = time.perf_counter()
            pol.predict(states, seed=i, sampler=sampler, steps=steps)
            ts.append(time.perf_counter() - t0)
        rows.append({"what": f"chunk {sampler}-{steps}", "median_ms": 1e3 * float(np.median(ts))})
    model, sched = pol.model, _scheduler(cfg, "ddpm")
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
    S = torch.randn(cfg.batch_size, cfg.n_obs, 16)
    A = torch.randn(cfg.batch_size, cfg.horizon, 11)
    gen = torch.Generator().manual_seed(0)
    ts = []
    for _ in range(args.repeats + 3):
        t0 = time.perf_counter()
        loss = _diffusion_loss(model, sched, S, A, gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
        ts.append(time.perf_counter() - t0)
    rows.append({"what": f"train step (batch {cfg.batch_size})", "median_ms": 1e3 * float(np.median(ts[3:]))})
    rows.append({"what": f"train {cfg.steps} steps (estimate)", "median_ms": float(np.median(ts[3:])) * cfg.steps * 1e3})
    print(f"model down_dims={list(cfg.down_dims)} params={params / 1e6:.2f}M threads={args.threads}")
    print(f"{'what':<34} {'median ms':>10}")
    for r in rows:
        print(f"{r['what']:<34} {r['median_ms']:>10.1f}")
    success = []
    if args.rollouts:
        from acpl.evaluate import evaluate
        from acpl.policy import load

        ck = load(args.rollouts)
        for sampler, steps in (("ddpm", 50), ("ddim", 10), ("ddim", 5)):
            ck.cfg.sampler = sampler
            if sampler == "ddim":
                ck.cfg.inference_steps = steps
            t0 = time.perf_counter()
            res = evaluate(ck, ck.task, args.split, args.episodes, seed=1000, progress=False)
            success.append({"sampler": f"{sampler}-{steps}", "success_rate": res["success_rate"],
                            "ci_low": res["ci_low"], "ci_high": res["ci_high"], "episodes": args.episodes,
                            "seconds": time.perf_counter() - t0})
        print(f"\nclosed-loop success, {ck.task} / {ck.cfg.frame} / {args.split}, same seeds")
        for r in success:
            print(f"{r['sampler']:<10} {r['success_rate']:>5.0%} [{r['ci_low']:.0%}, {r['ci_high']:.0%}]  {r['seconds']:.0f} s")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"benchmark": "policy", "params": params, "rollouts": success, "down_dims": list(cfg.down_dims),
                   "meta": {"machine": platform.machine(), "threads": args.threads, "repeats": args.repeats},
                   "rows": rows}, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
