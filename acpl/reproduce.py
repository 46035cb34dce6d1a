"""``acpl reproduce``: collect, train every frame, evaluate IND and OOD, write the report.

Layout of ``--out DIR``::

    data/TASK/                       the 10 training demonstrations (zarr + summary.json)
    checkpoints/TASK/FRAME/          one policy per sub-task and frame (reused on rerun)
    results/TASK/FRAME/SPLIT.json    evaluation of each cell (reused on rerun)
    table1.json  report.md  fig3_trajectories.png  fig8_failures.png

Every stage skips work whose output already exists, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass


from acpl import frames as F

#: The paper's Table 1 (real robot, 10 demonstrations, 11 trials): IND, OOD success.
PAPER_TABLE1 = {
    "rotate-grasp-cup": {"oriented": (0.818, 0.818), "end-effector": (0.455, 0.455), "global": (0.455, 0.0)},
    "place-cup-on-saucer": {"oriented": (1.0, 1.0), "end-effector": (1.0, 1.0), "global": (0.091, 0.0)},
}


@dataclass
class Plan:
    tasks: tuple[str, ...]
    frames: tuple[str, ...]
    demos: int
    episodes: int
    steps: int


QUICK = Plan(("place-cup-on-saucer", "rotate-grasp-cup"), ("oriented", "oriented-yaw", "global"), 10, 10, 1500)
FULL = Plan(("place-cup-on-saucer", "rotate-grasp-cup"), F.FRAMES, 10, 50, 3000)


def _json(path: str, obj) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=2)
    os.replace(tmp, path)


def run(args: argparse.Namespace) -> int:
    plan = FULL if getattr(args, "full", False) else QUICK
    return reproduce(plan, args.out)


def reproduce(plan: Plan, out: str, progress: bool = True) -> int:
    from acpl.collect import collect
    from acpl.evaluate import evaluate, start_state_coverage
    from acpl.policy import PolicyConfig, load, train

    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    rows = []
    for task in plan.tasks:
        data = os.path.join(out, "data", task)
        if not os.path.isfile(os.path.join(data, "summary.json")):
            t = time.perf_counter()
            collect(task, plan.demos, "train", 0, data, progress=progress)
            timings[f"collect {task}"] = time.perf_counter() - t
        for frame in plan.frames:
            ck = os.path.join(out, "checkpoints", task, frame)
            if not os.path.isfile(os.path.join(ck, "history.json")):
                t = time.perf_counter()
                train(data, PolicyConfig(frame=frame, steps=plan.steps), ck, progress=progress)
                timings[f"train {task}/{frame}"] = time.perf_counter() - t
            policy = None
            for split in ("ind", "ood"):
                res_path = os.path.join(out, "results", task, frame, f"{split}.json")
                if not os.path.isfile(res_path):
                    policy = policy or load(ck)
                    t = time.perf_counter()
                    res = evaluate(policy, task, split, plan.episodes, seed=1000, progress=progress)
                    timings[f"eval {task}/{frame}/{split}"] = time.perf_counter() - t
                    _json(res_path, res)
                with open(res_path) as f:
                    res = json.load(f)
                if "coverage" not in res:  # why a cell fails: how far its starts extrapolate
                    policy = policy or load(ck)
                    res["coverage"] = start_state_coverage(policy, task, split, [e["seed"] for e in res["per_episode"]])
                    _json(res_path, res)
                rows.append({k: res[k] for k in ("task", "frame", "split", "episodes", "success_rate",
                                                 "ci_low", "ci_high", "failures", "coverage")})
    _json(os.path.join(out, "table1.json"), rows)
    from acpl.report import write_report

    write_report(out, rows, plan, PAPER_TABLE1, time.perf_counter() - t0, timings)
    print(f"report: {os.path.join(out, 'report.md')}")
    return 0
