"""rotate-grasp-cup from the chain's OOD starts, in the chain's world (cup + saucer) and alone (cup only)."""
import sys, numpy as np
from acpl.compute import use_threads
from acpl.chain import sample_start, make_env
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import get_task
from acpl.sim.world import StartState
use_threads(1)
pol = load(sys.argv[1])
seeds = [int(s) for s in sys.argv[2:]]
alone = TeaEnv("rotate-grasp-cup", "ood", start=pol.start_mode, arm=pol.arm)
chain = make_env("cup-rearrangement", "ood", start=pol.start_mode, arm=pol.arm)
for seed in seeds:
    st = sample_start("cup-rearrangement", "ood", np.random.default_rng([seed, 17]))
    res = []
    for name, env, objs in (("chain-world", chain, st.objects), ("cup-only", alone, {"cup": st.objects["cup"]})):
        env.task = get_task("rotate-grasp-cup")
        env.reset(seed=seed, options={"start": StartState(st.T_world_tool, 0.0, objs, poses=st.poses, meta=st.meta)})
        r = run_policy(env, pol, seed, reset=False)
        res.append(f"{name} {r.outcome.success} {r.outcome.reason} err_end {np.degrees(env.task.handle_error(env.world)):+.0f}")
    print(seed, " | ".join(res), flush=True)
