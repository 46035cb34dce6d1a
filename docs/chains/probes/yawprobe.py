"""rotate-grasp-cup alone, OOD placements, the handle forced to a given error from facing."""
import sys, numpy as np
from acpl.compute import use_threads
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import facing_yaw, _place, _tool_start
from acpl.sim.world import StartState
use_threads(1)
pol = load(sys.argv[1]); lo, hi = float(sys.argv[2]), float(sys.argv[3]); n = int(sys.argv[4])
task = sys.argv[5] if len(sys.argv) > 5 else "rotate-grasp-cup"
obj = "cup" if task == "rotate-grasp-cup" else "teapot"
env = TeaEnv(task, "ood", start=pol.start_mode, arm=pol.arm)
ok = []
for i in range(n):
    rng = np.random.default_rng([i, 99])
    xy = _place("ood", np.array(env.task.nominal), rng)
    err = np.radians(rng.uniform(lo, hi))
    st = StartState(_tool_start(rng), 0.0, {obj: (xy[0], xy[1], facing_yaw(xy) + err)})
    env.reset(seed=2000 + i, options={"start": st})
    r = run_policy(env, pol, 2000 + i, reset=False)
    ok.append(r.outcome.success)
    print(i, "err %+.0f" % np.degrees(err), r.outcome.success, r.outcome.reason, flush=True)
print(f"{sys.argv[1]} [{lo},{hi}]: {sum(ok)}/{n}")
