"""Probe (a what-if, not acpl's behaviour): serve-tea OOD chains of the session-21 default's seed-0 policies
with the IK's posture target set back to the arm's home configuration at every hand-over, before the
approach, against the same chains as acpl runs them. Prints each chain's outcome and the elbow's
(joint 4's) margin to its limit when the teapot's push begins."""
import sys
import numpy as np
from acpl.chain import Handover, get_composition, make_env, run_chain
from acpl.policy import load
from acpl.sim.env import TeaEnv
from acpl.sim.robot import Q_HOME

root, seeds = sys.argv[1], [int(s) for s in sys.argv[2].split(",")]
tasks = get_composition("serve-tea")
policies = [load(f"{root}/checkpoints/{'default-grasp2' if t == 'pour-tea' else 'default'}/{t}/s0") for t in tasks]
begin = TeaEnv.begin


def begin_from_home_posture(self, task):
    q = np.zeros(self.world.robot.ik_model.nq)
    q[:7] = Q_HOME
    self.world.robot.posture.set_target(q)
    begin(self, task)


for mode in ("as-is", "posture-reset"):
    TeaEnv.begin = begin if mode == "as-is" else begin_from_home_posture
    env = make_env("serve-tea", "ood", policies[0].start_mode, policies[0].arm)
    lo, hi = env.world.robot.jnt_range[:, 0], env.world.robot.jnt_range[:, 1]
    for s in seeds:
        seen = {}
        def on_step(e, task):
            if task == "rotate-grasp-teapot" and "elbow" not in seen:
                q = e.world.robot.q
                seen["elbow"] = round(float(np.degrees(min(q[3] - lo[3], hi[3] - q[3]))), 1)
        r = run_chain(env, "serve-tea", policies, s, handover=Handover(hold=8), on_step=on_step)
        print(mode, s, r.success, r.reason, "elbow margin at the teapot's push (deg):", seen.get("elbow"), flush=True)
