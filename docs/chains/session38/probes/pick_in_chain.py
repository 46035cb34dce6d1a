"""Session 38: pick-spoon as serve-tea reaches it, against pick-spoon alone from the same basin and spoon.

For each chain seed: run serve-tea (OOD, the default hand-over without repose) and keep the world when pick-spoon
begins (after its approach): the spoon's pose in the basin's frame, its tilt, the tool in the spoon's handle frame,
the arm's joints. Then, while pick-spoon runs, the spoon's tilt and whether it is held. Then the transplant:
pick-spoon alone (its own world: the basin and the spoon only) with the basin where the chain had it and the spoon
at the chain's yaw, run by the same policy.

Usage: python docs/chains/session38/probes/pick_in_chain.py 'CKPT/{task}' SEED [SEED ...] > out.jsonl
"""

from __future__ import annotations

import json
import sys

import numpy as np

from acpl.chain import Handover, load_chain, make_env, run_chain, sample_start
from acpl.geometry import invert_pose, rotation_angle
from acpl.perception.sources import make_env as make_task_env
from acpl.runtime import run_policy
from acpl.sim.tasks import spoon_in_basin
from acpl.sim.world import StartState


def _yaw(T: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(T[1, 0], T[0, 0])))


def snapshot(env) -> dict:
    w = env.world
    T_basin, T_spoon = w.object_pose("basin"), w.object_pose("spoon")
    T_basin_spoon = invert_pose(T_basin) @ T_spoon
    T_handle_tool = invert_pose(w.site("spoon/handle")) @ w.robot.tool_pose() if "spoon/handle" in w.affordances() \
        else None
    return {"basin_xy": np.round(T_basin[:2, 3], 3).tolist(), "spoon_yaw_deg": round(_yaw(T_spoon), 1),
            "spoon_in_basin_mm": np.round(T_basin_spoon[:3, 3] * 1000, 1).tolist(),
            "spoon_tilt_deg": round(float(np.degrees(w.tilt("spoon"))), 1),
            "tool_in_handle_mm": None if T_handle_tool is None else np.round(T_handle_tool[:3, 3] * 1000, 1).tolist(),
            "tool_in_handle_deg": None if T_handle_tool is None else round(float(np.degrees(rotation_angle(T_handle_tool[:3, :3]))), 1),
            "q_deg": np.round(np.degrees(w.robot.q), 1).tolist()}


def main() -> None:
    ck, *seeds = sys.argv[1:]
    policies = load_chain(ck, "serve-tea")
    pick = policies[5]
    env = make_env("serve-tea", "ood")
    alone = make_task_env("pick-spoon", "ood", start=pick.start_mode, arm=pick.arm)
    for seed in map(int, seeds):
        seen: dict = {"start": None, "max_tilt": 0.0, "held": False}

        def on_step(e, task, seen=seen):
            if task != "pick-spoon":
                return
            if seen["start"] is None:
                seen["start"] = snapshot(e)
            seen["max_tilt"] = max(seen["max_tilt"], float(np.degrees(e.world.tilt("spoon"))))
        r = run_chain(env, "serve-tea", policies, seed, on_step=on_step,
                      handover=Handover("progress", 8, delay=16, margin=0.05, repose=False))
        row = {"seed": seed, "chain": r.failure or "success", "reached_pick": "pick-spoon" in r.reached,
               "pick_done": "pick-spoon" in r.done, "chain_pick": seen["start"],
               "chain_pick_max_tilt_deg": round(seen["max_tilt"], 1)}
        if seen["start"] is not None:  # the transplant: pick-spoon alone, the chain's basin and spoon yaw
            st = sample_start("serve-tea", "ood", np.random.default_rng([seed, 17]))
            bx, by, byaw = st.objects["basin"]
            yaw = np.arctan2(st.poses["spoon"][1, 0], st.poses["spoon"][0, 0])
            alone.reset(seed=seed, options={"start": StartState(
                alone.task.sample_start("ood", np.random.default_rng(seed)).T_world_tool, 0.0,
                {"basin": (bx, by, byaw)}, poses={"spoon": spoon_in_basin(np.array([bx, by]), yaw)})})
            start = snapshot(alone)
            res = run_policy(alone, pick, seed, reset=False)
            row["alone"] = {"success": bool(res.outcome.success), "failure": str(res.outcome.reason), "start": start}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
