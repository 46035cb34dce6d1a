"""Probe: does the stir touch the sugar basin in add-sugar chains? (default+hold8 policies, seed 0, OOD)"""
import sys
from acpl.chain import Handover, make_env, run_chain
from acpl.policy import load

pat = sys.argv[1]
pick, stir = load(pat.format(task="pick-spoon")), load(pat.format(task="stir-spoon"))
env = make_env("add-sugar", "ood", stir.start_mode, stir.arm)
for s in map(int, sys.argv[2].split(",")):
    hits = {"spoon": 0, "arm": 0, "steps": 0}
    def on_step(e, task):
        if task != "stir-spoon":
            return
        hits["steps"] += 1
        hits["spoon"] += e.world.touching("basin", "spoon")
        hits["arm"] += e.world.touching("basin", "panda0_")
    r = run_chain(env, "add-sugar", [pick, stir], s, handover=Handover(hold=8), on_step=on_step)
    print(s, r.success, r.reason, hits, flush=True)
