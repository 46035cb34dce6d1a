"""Session 38: where one training step of acpl's network goes (batch 64, one thread), and three ways to cut it,
each measured interleaved with what it would replace (the machine's speed drifts by a third within a minute, so
only interleaved pairs compare):

- the convolutions as one matrix product over shifted copies of the input (im2col) against oneDNN's, forward and
  backward;
- AdamW's ``fused=True`` against its loop over the network's tensors;
- the EMA's update in two foreach calls against its loop (the same operations: bit-identical).

Usage: python docs/generalisation/session38/probes/train_step.py [--repeats 40] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import copy
import json
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from acpl.compute import use_threads
from acpl.policy import EMA, PolicyConfig, _loss, _scheduler
from acpl.unet import ConditionalUnet1D


def im2col_forward(self: nn.Conv1d, x: torch.Tensor) -> torch.Tensor:
    """``nn.Conv1d.forward`` as one matrix product over the kernel's shifted copies of the input."""
    (k,), (s,), (p,) = self.kernel_size, self.stride, self.padding
    n = (x.shape[-1] + 2 * p - k) // s + 1
    xp = F.pad(x, (p, p)) if p else x
    taps = [xp[..., i:i + s * (n - 1) + 1:s] for i in range(k)]
    cols = taps[0] if k == 1 else torch.cat(taps, dim=1)
    y = torch.matmul(self.weight.permute(0, 2, 1).reshape(self.out_channels, -1), cols)
    return y + self.bias[:, None]


def loop_ema_update(ema: EMA, model: nn.Module) -> None:
    """The EMA update as it was before session 38: one mul_ and add_ per tensor."""
    ema.step += 1
    decay = min(0.9999, max(0.0, 1.0 - (1.0 + ema.step) ** -ema.power))
    with torch.no_grad():
        for pe, p in zip(ema.model.parameters(), model.parameters()):
            pe.mul_(decay).add_(p.detach(), alpha=1.0 - decay)


def interleaved(pair: dict, repeats: int) -> dict:
    times: dict[str, list[float]] = {k: [] for k in pair}
    for i in range(repeats + 3):
        for k, fn in pair.items():
            t0 = time.perf_counter()
            fn()
            if i >= 3:
                times[k].append(1e3 * (time.perf_counter() - t0))
    out = {k: round(float(np.median(t)), 2) for k, t in times.items()}
    a, b = list(times)
    out["ratio_median"] = round(float(np.median(np.array(times[b]) / np.array(times[a]))), 3)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=40)
    ap.add_argument("--out")
    args = ap.parse_args()
    use_threads(1)
    cfg = PolicyConfig()
    torch.manual_seed(0)
    model = ConditionalUnet1D(11, cfg.n_obs * 17, cfg.down_dims, cfg.step_embed_dim).train()
    sched, gen = _scheduler(cfg, "ddpm"), torch.Generator().manual_seed(0)
    S, A = torch.randn(cfg.batch_size, cfg.n_obs, 17), torch.randn(cfg.batch_size, cfg.horizon, 11)
    library = nn.Conv1d.forward

    def fwd_bwd(conv):
        def run():
            nn.Conv1d.forward = conv
            model.zero_grad(set_to_none=True)
            _loss(cfg, model, sched, S, A, gen).backward()
            nn.Conv1d.forward = library
        return run

    res = {"conv (forward + backward), ms": interleaved({"oneDNN": fwd_bwd(library), "im2col": fwd_bwd(im2col_forward)},
                                                          args.repeats)}
    _loss(cfg, model, sched, S, A, gen).backward()
    a, b = copy.deepcopy(model), copy.deepcopy(model)
    for m in (a, b):
        for p, q in zip(m.parameters(), model.parameters()):
            p.grad = q.grad.clone()
    loop = torch.optim.AdamW(a.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    fused = torch.optim.AdamW(b.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    res["AdamW step, ms"] = interleaved({"loop": loop.step, "fused": fused.step}, 5 * args.repeats)
    e1, e2 = EMA(model, cfg.ema_power), EMA(model, cfg.ema_power)
    res["EMA update, ms"] = interleaved({"loop": lambda: loop_ema_update(e1, model), "foreach": lambda: e2.update(model)},
                                        5 * args.repeats)
    res["EMA bit-identical"] = all(torch.equal(x, y) for x, y in zip(e1.model.parameters(), e2.model.parameters()))
    print(json.dumps(res, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
