"""The spoon in the tool at stir-spoon's start: after pick-spoon in a chain vs stir's own starts."""
import sys, numpy as np
from acpl.compute import use_threads
from acpl.chain import make_env, sample_start
from acpl.geometry import invert_pose
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import get_task
use_threads(1)
pick = load(sys.argv[1])
def spoon_in_tool(env):
    T = invert_pose(env.world.robot.tool_pose()) @ env.world.object_pose("spoon")
    return T[:3, 3] * 100, np.degrees(np.arccos(np.clip(T[2, 2], -1, 1)))
alone = TeaEnv("stir-spoon", "train", start="approach", arm=pick.arm)
for s in range(3):
    alone.reset(seed=s); p, tilt = spoon_in_tool(alone); print("stir's own start", s, np.round(p, 1), "cm, tilt %.0f" % tilt)
env = make_env("add-sugar", sys.argv[2], start="approach", arm=pick.arm)
for seed in [int(x) for x in sys.argv[3:]]:
    env.task = get_task("pick-spoon")
    env.reset(seed=seed, options={"start": sample_start("add-sugar", sys.argv[2], np.random.default_rng([seed, 17]))})
    r = run_policy(env, pick, seed, reset=False)
    env.begin(get_task("stir-spoon"))
    p, tilt = spoon_in_tool(env)
    print("chain", seed, r.outcome.success, np.round(p, 1), "cm, tilt %.0f" % tilt, flush=True)
