"""Probe: the noise predictions of k independently trained networks averaged at every denoising step."""
import json, sys, time
import numpy as np, torch
from acpl.compute import use_threads
from acpl.evaluate import evaluate
from acpl.policy import load

class Mean(torch.nn.Module):
    """Member i sees the condition in its own normalisation: cond_i = a_i * cond + b_i."""
    def __init__(self, pols):
        super().__init__()
        self.nets = torch.nn.ModuleList([p.model for p in pols])
        n0 = pols[0].state_norm
        a, b = [], []
        for p in pols:
            ni = p.state_norm
            ai = n0._scale() / ni._scale()
            bi = ai + 2 * (n0.low - ni.low) / ni._scale() - 1
            a.append(np.tile(ai, p.cfg.n_obs)); b.append(np.tile(bi, p.cfg.n_obs))
        self.register_buffer("a", torch.as_tensor(np.array(a), dtype=torch.float32))
        self.register_buffer("b", torch.as_tensor(np.array(b), dtype=torch.float32))
    def forward(self, x, t, cond):
        out = self.nets[0](x, t, cond * self.a[0] + self.b[0])
        for i in range(1, len(self.nets)):
            out = out + self.nets[i](x, t, cond * self.a[i] + self.b[i])
        return out / len(self.nets)

use_threads(1)
split, out = sys.argv[1], sys.argv[2]
cks = sys.argv[3:]
pols = [load(c) for c in cks]
for p in pols[1:]:
    assert np.allclose(p.action_norm.high, pols[0].action_norm.high) and np.allclose(p.action_norm.low, pols[0].action_norm.low)
pol = pols[0]
pol.model = Mean(pols).eval()
t = time.perf_counter()
res = evaluate(pol, "rotate-grasp-teapot", split, 20, 1000, progress=False)
res["eval_seconds"] = time.perf_counter() - t
res["members"] = cks
json.dump(res, open(out, "w"), indent=1)
print(split, res["success_rate"], [(e["seed"], e["failure"], e["reason"]) for e in res["per_episode"] if not e["success"]])
