"""``acpl bench perception``: tracking rate and pose errors against the simulator's truth.

For each sub-task, scripted demonstrations run with an ArUco tracker updated at
every 10 Hz step; at each step the estimate of the task's affordance frame is
compared with the truth. Reported per source: updates per second (median wall
time of render + detect, and of detection alone on the rendered 640x480 image),
the fraction of steps the task's object was seen, and position (mm) and rotation
(degrees) errors of the affordance frame, median and 90th percentile.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np
from tqdm import tqdm

from acpl.perception.tracking import ArucoTracker, pose_error
from acpl.sim.demo import DEMONSTRATORS
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import TASKS


def bench_aruco(tasks: list[str], episodes: int, split: str = "ood", seed: int = 500, progress: bool = True) -> dict:
    rows, t_update, t_detect = [], [], []
    for task in tasks:
        env = TeaEnv(task, split, perception="aruco")
        tracker: ArucoTracker = env.tracker
        obj = tracker.object_of(env.task.afford)
        pos, rot, seen, n = [], [], 0, 0
        for s in tqdm(range(seed, seed + episodes), desc=f"perception {task}", disable=not progress):
            env.reset(seed=s)
            demo = DEMONSTRATORS[task](env.task, env.world, np.random.default_rng([s, 1]))
            for T, g in demo.run():
                env.step_pose(T, g)  # updates the tracker once
                t0 = time.perf_counter()
                rgb, depth = tracker.camera.rgb(), tracker.camera.depth()
                t1 = time.perf_counter()
                tracker.detector.detect(rgb, depth)
                t2 = time.perf_counter()
                t_update.append(t2 - t0)
                t_detect.append(t2 - t1)
                n += 1
                if tracker.age(obj) < 1e-9:  # seen at this step
                    seen += 1
                    e_p, e_r = pose_error(tracker.affordance(env.task.afford), env.world.site(env.task.afford))
                    pos.append(e_p)
                    rot.append(e_r)
        tracker.close()
        rows.append({"task": task, "object": obj, "steps": n, "seen_fraction": seen / max(n, 1),
                     "position_mm_median": float(np.median(pos)) if pos else None,
                     "position_mm_p90": float(np.percentile(pos, 90)) if pos else None,
                     "rotation_deg_median": float(np.median(rot)) if rot else None,
                     "rotation_deg_p90": float(np.percentile(rot, 90)) if rot else None})
    return {"source": "aruco", "resolution": [640, 480], "split": split, "episodes_per_task": episodes,
            "update_hz_median": float(1.0 / np.median(t_update)),
            "detect_hz_median": float(1.0 / np.median(t_detect)),
            "update_ms_median": float(1000 * np.median(t_update)),
            "detect_ms_median": float(1000 * np.median(t_detect)), "tasks": rows}


def run(out: str, episodes: int = 2, tasks: list[str] | None = None, progress: bool = True) -> dict:
    tasks = tasks or list(TASKS)
    res = {"benchmark": "perception",
           "sources": [{"source": "truth", "note": "the simulator's sites: zero error by construction"},
                       bench_aruco(tasks, episodes, progress=progress)]}
    a = res["sources"][1]
    print(f"aruco: update (render RGB + depth + detect) {a['update_ms_median']:.1f} ms = {a['update_hz_median']:.0f} Hz; "
          f"detection alone {a['detect_ms_median']:.1f} ms = {a['detect_hz_median']:.0f} Hz (median, 640x480)")
    print(f"{'task':<22} {'object':<8} {'seen':>6} {'pos mm med/p90':>16} {'rot deg med/p90':>16}")
    for r in a["tasks"]:
        pe = "—" if r["position_mm_median"] is None else f"{r['position_mm_median']:.1f}/{r['position_mm_p90']:.1f}"
        re = "—" if r["rotation_deg_median"] is None else f"{r['rotation_deg_median']:.1f}/{r['rotation_deg_p90']:.1f}"
        print(f"{r['task']:<22} {r['object']:<8} {r['seen_fraction']:>6.0%} {pe:>16} {re:>16}")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w") as f:
        json.dump(res, f, indent=2)
    print(f"wrote {out}")
    return res
