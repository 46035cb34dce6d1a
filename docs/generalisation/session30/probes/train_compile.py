"""Ratio probe (session 30): one training step of acpl's default U-Net, eager against torch.compile (inductor), 1 thread.

Run beside a study on the 2-core machine: ratios only, not timings. Output: train_compile.txt."""
import time, torch
from acpl.policy import PolicyConfig
from acpl.unet import ConditionalUnet1D
from acpl import frames as F
torch.set_num_threads(1)
cfg = PolicyConfig(frame="oriented", clock=True)
sd = 18
torch.manual_seed(0)
model = ConditionalUnet1D(F.ACTION_DIM, cfg.n_obs * sd, cfg.down_dims, cfg.step_embed_dim, cfg.kernel, cfg.groups)
opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
B = cfg.batch_size
x = torch.randn(B, cfg.horizon, F.ACTION_DIM); s = torch.randn(B, cfg.n_obs * sd); t = torch.randint(0, 100, (B,))
cm = torch.compile(model)
def step(m):
    opt.zero_grad(set_to_none=True)
    loss = torch.nn.functional.mse_loss(m(x, t, s), x)
    loss.backward(); opt.step()
t0 = time.perf_counter(); step(cm); print("compile s", round(time.perf_counter() - t0, 1))
res = {0: [], 1: []}
for rep in range(5):
    for k, m in ((0, model), (1, cm)):
        for _ in range(3): step(m)
        t0 = time.perf_counter()
        for _ in range(10): step(m)
        res[k].append((time.perf_counter() - t0) / 10 * 1000)
import statistics as st
print("eager", [round(v,1) for v in res[0]], st.median(res[0]))
print("compiled", [round(v,1) for v in res[1]], st.median(res[1]))
