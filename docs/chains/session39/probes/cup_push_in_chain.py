"""Session 39: serve-tea's first sub-task, the cup's push, in the chain's world against the same push alone.

For each chain seed: the serve-tea OOD start (every object placed), the push policy run as the chain's first
segment (the default hand-over: hold 8 +16, margin 0.05) and, beside it, judged on success alone (no hand-over:
can the push succeed there at all). Then the transplant: rotate-grasp-cup's own world (its objects only) with the
cup where the chain has it, the same policy. Per run: outcome, reason, steps, the closest any other object came to
moving (cm), the cup's place and yaw relative to the direction facing the base.

Usage: python docs/chains/session39/probes/cup_push_in_chain.py CKPT SEED [SEED ...] > out.jsonl
"""

from __future__ import annotations

import json
import sys

import numpy as np

from acpl.chain import Handover, make_env, sample_start
from acpl.perception.sources import make_env as make_task_env
from acpl.policy import load
from acpl.runtime import run_policy
from acpl.sim.tasks import facing_yaw, get_task
from acpl.sim.world import StartState

TASK = "rotate-grasp-cup"


def _moved_cm(env, before: dict) -> dict:
    return {o: round(float(np.linalg.norm(env.world.object_pose(o)[:2, 3] - p)) * 100, 1) for o, p in before.items()}


def _segment(env, policy, seed: int, start: StartState, handover: Handover | None) -> dict:
    env.task = get_task(TASK)
    env.reset(seed=seed, options={"start": start})
    before = {o: env.world.object_pose(o)[:2, 3].copy() for o in start.objects if o != "cup"}
    seen = {"success": False}

    def watch(e, seen=seen):
        seen["success"] |= e.task.success(e.world, e.memo)

    if handover is None:
        r = run_policy(env, policy, seed, reset=False, on_step=watch, stop_on_success=True)
    else:
        r = run_policy(env, policy, seed, reset=False, on_step=watch, stop_on_success=False,
                       progress_stop=float(policy.progress_threshold), progress_hold=handover.hold,
                       progress_delay=handover.delay, progress_margin=handover.margin)
    return {"done": bool(seen["success"]), "outcome": str(r.outcome.reason), "steps": int(r.outcome.steps),
            "handed_over": bool(getattr(r, "handed_over", False)), "others_moved_cm": _moved_cm(env, before),
            "q_deg_end": np.round(np.degrees(env.world.robot.q), 1).tolist()}


def main() -> None:
    ck, *seeds = sys.argv[1:]
    policy = load(ck)
    chain_env = make_env("serve-tea", "ood")
    alone = make_task_env(TASK, "ood", start=policy.start_mode, arm=policy.arm)
    for seed in map(int, seeds):
        st = sample_start("serve-tea", "ood", np.random.default_rng([seed, 17]))
        x, y, yaw = st.objects["cup"]
        row = {"seed": seed, "cup_xy": [round(x, 3), round(y, 3)], "cup_r": round(float(np.hypot(x, y)), 3),
               "cup_yaw_rel_deg": round(float(np.degrees(yaw - facing_yaw(np.array([x, y]))) % 360), 1)}
        row["chain"] = _segment(chain_env, policy, seed, st, Handover("progress", 8, delay=16, margin=0.05))
        row["chain_success_only"] = _segment(chain_env, policy, seed, st, None)
        own = alone.task.sample_start("ood", np.random.default_rng(seed))
        objs = {o: v for o, v in own.objects.items() if o != "cup"}
        row["alone"] = _segment(alone, policy, seed, StartState(own.T_world_tool, 0.0, {"cup": (x, y, yaw), **objs}, meta=own.meta), None)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
