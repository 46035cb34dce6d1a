"""Policy speed on the CPU, one table from one run: the authors' network, Diffusion
Policy's low-dim default and acpl's, each sampler, at batch 1.

Usage: python benchmarks/bench_policy.py [--repeats R] [--out FILE] [--no-contended]

Rows: parameters, one network forward (eager, traced and on ONNX Runtime), one action chunk
(16 x 11 actions from 3 x 17-D states, through ``DiffusionPolicy.predict``) per sampler on the
trace and on ONNX Runtime (:mod:`acpl.backend`), one training step (batch 64), and the chunk's
speed-up over the authors' setting (their network, DDPM-50, eager) measured in the same run. Then acpl's network on 1 and 2
threads, on an idle machine and with one other busy process per core minus one
("contended": what a laptop running anything else sees). Medians; JSON and Markdown
beside each other (``--out``, ``.md``). Success of each sampler: ``acpl study`` with
``studies/generalisation.json`` (variants flow-1, flow-4, ddim-10, ddim-1).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import time

import numpy as np
import torch

from acpl.backend import onnx_available
from acpl.compute import use_threads
from acpl.data import Normaliser
from acpl.policy import EMA, NO_SITES, DiffusionPolicy, PolicyConfig, _loss, _scheduler, optimise, optimiser, state_dim
from _results import write_results  # benchmarks/, beside this script

#: (name, down_dims, step embedding) of the networks compared
NETWORKS = (
    ("authors", (128, 256, 256), 128),  # DESIGN.md: the authors' config
    ("dp-lowdim", (256, 512, 1024), 256),  # Diffusion Policy's low-dim default
    ("acpl", PolicyConfig().down_dims, PolicyConfig().step_embed_dim),
)
#: (label, sampler, steps): DDPM-50 is the reference
SAMPLERS = (("ddpm-50", "ddpm", 50), ("ddim-10", "ddim", 10), ("ddim-1", "ddim", 1),
            ("flow-4", "flow", 4), ("flow-2", "flow", 2), ("flow-1", "flow", 1))


def _median_ms(fn, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def _policy(down_dims, embed, sampler: str) -> DiffusionPolicy:
    """A policy of acpl's default settings with no recording behind it (so no declared held site)."""
    cfg = PolicyConfig(down_dims=tuple(down_dims), step_embed_dim=embed, sampler=sampler, **NO_SITES)
    torch.manual_seed(0)
    d = state_dim(cfg)
    return DiffusionPolicy(cfg, Normaliser(-np.ones(d), np.ones(d)), Normaliser(-np.ones(11), np.ones(11)))


def _train_step_ms(pol: DiffusionPolicy, repeats: int) -> float:
    """One step of ``acpl train``'s loop: the loss, its backward, the optimiser and the EMA update."""
    cfg, model = pol.cfg, pol.model
    sched = _scheduler(cfg, "ddpm")
    opt, ema = optimiser(model, cfg), EMA(model, cfg.ema_power)
    S = torch.randn(cfg.batch_size, cfg.n_obs, pol.state_dim)
    A = torch.randn(cfg.batch_size, cfg.horizon, 11)
    gen = torch.Generator().manual_seed(0)
    model.train()

    def step():
        optimise(opt, ema, model, _loss(cfg, model, sched, S, A, gen), None)

    ms = _median_ms(step, repeats)
    model.eval()
    return ms


def _chunk_ms(pol: DiffusionPolicy, sampler: str, steps: int, repeats: int, backend: str = "jit") -> float:
    pol.backend = backend
    states = np.zeros((pol.cfg.n_obs, pol.state_dim))
    seeds = iter(range(10**6))
    return _median_ms(lambda: pol.predict(states, seed=next(seeds), sampler=sampler, steps=steps), repeats)


def _spin(stop) -> None:
    """A busy process: what "one other busy process" means in the contended rows."""
    x = 0
    while not stop.is_set():
        x += 1


def networks_table(repeats: int) -> list[dict]:
    rows = []
    use_threads(1)
    for name, dims, embed in NETWORKS:
        pol = _policy(dims, embed, "ddpm")
        flow = _policy(dims, embed, "flow")
        flow.model.load_state_dict(pol.model.state_dict())  # same weights: the samplers cost the same per step
        params = sum(p.numel() for p in pol.model.parameters())
        big = params > 5e6
        r = max(3, repeats // (4 if big else 1))
        x, t, c = torch.zeros(1, 16, 11), torch.zeros(1), torch.zeros(1, pol.cfg.n_obs * pol.state_dim)
        with torch.inference_mode():
            fwd_eager = _median_ms(lambda: pol.model(x, t, c), 10 * r)
            pol.backend = "jit"
            traced = pol.network(1)
            fwd_traced = _median_ms(lambda: traced(x, t, c), 10 * r)
            fwd_onnx = None
            if onnx_available():
                pol.backend = "onnx"
                exported = pol.network(1)
                fwd_onnx = _median_ms(lambda: exported(x, t, c), 10 * r)
        row = {"network": name, "down_dims": list(dims), "params": params, "threads": 1,
               "forward_ms": fwd_eager, "forward_traced_ms": fwd_traced, "forward_onnx_ms": fwd_onnx,
               "train_step_ms": _train_step_ms(pol, max(3, r // 2)), "chunk_ms": {}}
        row["chunk_ms"]["ddpm-50 eager"] = _chunk_ms(pol, "ddpm", 50, max(3, r // 3), backend="eager")
        for backend in ("jit", "onnx") if onnx_available() else ("jit",):
            for label, sampler, steps in SAMPLERS:
                p = flow if sampler == "flow" else pol
                key = label if backend == "jit" else f"{label} onnx"
                row["chunk_ms"][key] = _chunk_ms(p, sampler, steps, r if steps > 1 else 10 * r, backend=backend)
        rows.append(row)
        print(f"  {name}: {params / 1e6:.2f} M parameters, forward {fwd_eager:.2f} ms (traced {fwd_traced:.2f}, "
              f"onnx {fwd_onnx or float('nan'):.2f}), flow-1 chunk {row['chunk_ms']['flow-1']:.2f} ms", flush=True)
    ref = next(r for r in rows if r["network"] == "authors")["chunk_ms"]["ddpm-50 eager"]
    for r in rows:
        r["speedup_vs_authors"] = {k: ref / v for k, v in r["chunk_ms"].items()}
    return rows


def threads_table(repeats: int, contended: bool) -> list[dict]:
    """acpl's network: DDPM-50, flow-2 and flow-1 chunks on each backend and a training step, on 1
    and 2 threads, idle and (optionally) with busy processes on the other cores."""
    name, dims, embed = NETWORKS[-1]
    pol, flow = _policy(dims, embed, "ddpm"), _policy(dims, embed, "flow")
    rows = []
    loads = [0] + ([max(1, (os.cpu_count() or 2) - 1)] if contended else [])
    backends = ("jit", "onnx") if onnx_available() else ("jit",)
    for busy in loads:
        stop = mp.Event()
        procs = [mp.Process(target=_spin, args=(stop,), daemon=True) for _ in range(busy)]
        for p in procs:
            p.start()
        try:
            for threads in (1, 2):
                use_threads(threads)
                r = max(3, repeats // (3 if busy and threads > 1 else 1))
                train_ms = _train_step_ms(pol, r)
                for backend in backends:
                    pol._networks.clear()  # an exported graph keeps the thread count it was built with
                    flow._networks.clear()
                    rows.append({"busy_processes": busy, "threads": threads, "backend": backend,
                                 "ddpm-50_chunk_ms": _chunk_ms(pol, "ddpm", 50, max(3, r // 3), backend),
                                 "flow-2_chunk_ms": _chunk_ms(flow, "flow", 2, 5 * r, backend),
                                 "flow-1_chunk_ms": _chunk_ms(flow, "flow", 1, 5 * r, backend),
                                 "train_step_ms": train_ms})
                    print(f"  busy {busy}, {threads} thread(s): {rows[-1]}", flush=True)
        finally:
            stop.set()
            for p in procs:
                p.join()
    use_threads(1)
    return rows


def markdown(res: dict) -> str:
    labels = ["ddpm-50 eager"] + [s[0] for s in SAMPLERS]
    lines = [f"Policy speed, batch 1, 1 thread, {res['meta']['machine']} ({res['meta']['cpus']} cores), "
             f"torch {res['meta']['torch']}; medians of {res['meta']['repeats']} repeats. "
             "Chunk = one `DiffusionPolicy.predict` (traced network unless 'eager'); "
             "x = speed-up over the authors' setting (their network, DDPM-50, eager) in this run.", "",
             "| network | down_dims | params | forward ms (eager / traced) | train step ms (batch 64) | "
             + " | ".join(f"{lab} chunk ms (x)" for lab in labels) + " |",
             "|---|---|---|---|---|" + "---|" * len(labels)]
    for r in res["networks"]:
        cells = [f"{r['chunk_ms'][lab]:.1f} ({r['speedup_vs_authors'][lab]:.0f}x)" for lab in labels]
        lines.append(f"| {r['network']} | {r['down_dims']} | {r['params'] / 1e6:.2f} M | {r['forward_ms']:.2f} / "
                     f"{r['forward_traced_ms']:.2f} | {r['train_step_ms']:.0f} | " + " | ".join(cells) + " |")
    if all(r.get("forward_onnx_ms") is not None for r in res["networks"]):
        onnx = [s[0] for s in SAMPLERS]
        lines += ["", "The same networks and samplers on ONNX Runtime (`backend: onnx`, acpl.backend; one thread); "
                  "x against the same reference:", "",
                  "| network | forward ms (onnx) | " + " | ".join(f"{lab} chunk ms (x)" for lab in onnx) + " |",
                  "|---|---|" + "---|" * len(onnx)]
        for r in res["networks"]:
            cells = [f"{r['chunk_ms'][lab + ' onnx']:.1f} ({r['speedup_vs_authors'][lab + ' onnx']:.0f}x)" for lab in onnx]
            lines.append(f"| {r['network']} | {r['forward_onnx_ms']:.2f} | " + " | ".join(cells) + " |")
    if res["threads"]:
        lines += ["", "acpl's network on 1 and 2 threads, idle and with busy processes on the other cores:", "",
                  "| busy processes | threads | backend | DDPM-50 chunk ms | flow-2 chunk ms | flow-1 chunk ms | "
                  "train step ms |", "|---|---|---|---|---|---|---|"]
        for r in res["threads"]:
            lines.append(f"| {r['busy_processes']} | {r['threads']} | {r['backend']} | "
                         f"{r['ddpm-50_chunk_ms']:.1f} | {r['flow-2_chunk_ms']:.2f} | "
                         f"{r['flow-1_chunk_ms']:.2f} | {r['train_step_ms']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--no-contended", action="store_true", help="skip the rows with busy processes")
    ap.add_argument("--out", default="benchmarks/results/policy.json")
    args = ap.parse_args()
    print("networks (1 thread):", flush=True)
    nets = networks_table(args.repeats)
    print("threads:", flush=True)
    threads = threads_table(args.repeats, not args.no_contended)
    res = {"benchmark": "policy", "networks": nets, "threads": threads,
           "meta": {"machine": platform.machine(), "cpus": os.cpu_count(), "torch": torch.__version__,
                    "repeats": args.repeats}}
    write_results(args.out, res, markdown(res))


if __name__ == "__main__":
    main()
