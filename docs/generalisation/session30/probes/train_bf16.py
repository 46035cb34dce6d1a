"""Ratio probe (session 30): one training step (forward, backward, AdamW) of acpl's default U-Net, fp32 against bf16 autocast, 1 thread.

Run beside a study on the 2-core machine: ratios only, not timings. Output: train_bf16.txt."""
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
def step(bf):
    opt.zero_grad(set_to_none=True)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf):
        out = model(x, t, s)
    loss = torch.nn.functional.mse_loss(out.float(), x)
    loss.backward(); opt.step()
res = {False: [], True: []}
for rep in range(6):
    for bf in (False, True):
        for _ in range(3): step(bf)
        t0 = time.perf_counter()
        for _ in range(10): step(bf)
        res[bf].append((time.perf_counter() - t0) / 10 * 1000)
import statistics as st
print("fp32 ms/step", [round(v,1) for v in res[False]], "median", round(st.median(res[False]),1))
print("bf16 ms/step", [round(v,1) for v in res[True]], "median", round(st.median(res[True]),1))
