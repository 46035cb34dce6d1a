"""``acpl bench perception``: tracking rate and pose errors against the simulator's truth.

For each sub-task, scripted demonstrations run with a tracker updated at every
10 Hz step; at each step the estimate of the task's affordance frame is
compared with the truth. Reported per source: updates per second (median wall
time of one update: rendering and estimation), the fraction of steps the
task's object was seen, and position (mm) and rotation (degrees) errors of the
affordance frame, median and 90th percentile. Sources: ``aruco`` (stickers,
640x480), ``vision-oracle`` (mesh registration on the simulator's masks, two
cameras, 320x240 tracking, 640x480 detection) with the feature stage measured
beside it (SIFT reference points: how often and how well they find the
affordance point on the registered object), and ``vision`` (Grounding DINO,
SAM, DINOv2) when its weights load on this machine. The rotation error of a
rotationally symmetric object (saucer, coaster, basin) is its tilt error only:
its yaw cannot be seen.
"""

from __future__ import annotations

import time

import numpy as np

from acpl.geometry import transform_points
from acpl.jsonio import write_json
from acpl.perception.tracking import ArucoTracker, pose_error
from acpl.progress import progress_bar
from acpl.sim.demo import make_demonstrator
from acpl.perception.sources import make_env
from acpl.sim.env import TeaEnv
from acpl.sim.tasks import TASKS


def bench_aruco(tasks: list[str], episodes: int, split: str = "ood", seed: int = 500, progress: bool = True) -> dict:
    rows, t_update, t_detect = [], [], []
    for task in tasks:
        env = make_env(task, split, perception="aruco")
        tracker: ArucoTracker = env.tracker
        obj = tracker.object_of(env.task.afford)
        pos, rot, seen, n = [], [], 0, 0
        for s in progress_bar(range(seed, seed + episodes), desc=f"perception {task}", enabled=progress):
            env.reset(seed=s)
            demo = make_demonstrator(env.task, env.world, s)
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


SYMMETRIC = ("Saucer", "Coaster", "SugarBasin")


def _affordance_error(T_est: np.ndarray, T_true: np.ndarray, symmetric: bool) -> tuple[float, float]:
    e_p, e_r = pose_error(T_est, T_true)
    if symmetric:  # only the tilt: angle between the z axes
        e_r = float(np.rad2deg(np.arccos(np.clip(T_est[:3, 2] @ T_true[:3, 2], -1.0, 1.0))))
    return e_p, e_r


def _summary(values: list[float]) -> tuple[float | None, float | None]:
    return (float(np.median(values)), float(np.percentile(values, 90))) if values else (None, None)


def bench_vision(tasks: list[str], episodes: int, kind: str = "vision-oracle", split: str = "ood", seed: int = 500,
                 progress: bool = True, depth_noise: float = 0.0) -> dict:
    """Detection and tracking by mesh registration; the SIFT feature stage measured at each detection."""
    from acpl.perception.features import SiftFeatures
    from acpl.perception.vision import build_references, make_tracker, vote_affordance

    rows, t_update, t_detect = [], [], []
    for task in tasks:
        env = TeaEnv(task, split, perception=lambda world: make_tracker(world, kind, depth_noise))
        tracker = env.tracker
        site, obj = env.task.afford, tracker.object_of(env.task.afford)
        symmetric = type(env.world.objects[obj]).__name__ in SYMMETRIC
        sift = SiftFeatures()
        refs = build_references({obj: env.world.objects[obj]}, sift) if kind == "vision-oracle" else None
        pos, rot, seen, n, f_pos, f_found = [], [], 0, 0, [], 0
        untimed = tracker.update

        def timed_update(log: list[float]):
            def update():
                t0 = time.perf_counter()
                out = untimed()
                log.append(time.perf_counter() - t0)
                return out
            return update

        for s in progress_bar(range(seed, seed + episodes), desc=f"{kind} {task}", enabled=progress):
            tracker.update = timed_update(t_detect)  # at reset: detection of every object
            env.reset(seed=s)
            tracker.update = timed_update(t_update)
            if refs is not None and site in refs and obj in tracker.T_world_obj:
                views = tracker.views(detect=True)
                masks = [tracker.segmenter.segment(v, tracker.prompts[obj]) for v in views]
                p = vote_affordance(refs[site], sift, views, masks, tracker.T_world_obj[obj])
                if p is not None:
                    f_found += 1
                    p_world = transform_points(tracker.T_world_obj[obj], p)
                    f_pos.append(1000 * float(np.linalg.norm(p_world - env.world.site(site)[:3, 3])))
            demo = make_demonstrator(env.task, env.world, s)
            for T, g in demo.run():
                env.step_pose(T, g)  # includes one (timed) tracker update
                n += 1
                if tracker.age(obj) < 1e-9 and tracker.affordance(site) is not None:
                    seen += 1
                    e_p, e_r = _affordance_error(tracker.affordance(site), env.world.site(site), symmetric)
                    pos.append(e_p)
                    rot.append(e_r)
        tracker.close()
        (pm, p90), (rm, r90) = _summary(pos), _summary(rot)
        fm, f90 = _summary(f_pos)
        rows.append({"task": task, "object": obj, "steps": n, "seen_fraction": seen / max(n, 1),
                     "position_mm_median": pm, "position_mm_p90": p90, "rotation_deg_median": rm,
                     "rotation_deg_p90": r90, "symmetric": symmetric,
                     "sift_affordance_found": f"{f_found}/{episodes}" if refs is not None else None,
                     "sift_affordance_mm_median": fm})
    return {"source": kind, "resolution": [320, 240], "detect_resolution": [640, 480], "cameras": 2,
            "depth_noise_m_at_1m": depth_noise,
            "split": split, "episodes_per_task": episodes,
            "update_hz_median": float(1.0 / np.median(t_update)), "update_ms_median": float(1000 * np.median(t_update)),
            "detect_s_median": float(np.median(t_detect)), "tasks": rows}


def _print_rows(rows: list[dict]) -> None:
    print(f"{'task':<22} {'object':<8} {'seen':>6} {'pos mm med/p90':>16} {'rot deg med/p90':>16}")
    for r in rows:
        pe = "—" if r["position_mm_median"] is None else f"{r['position_mm_median']:.1f}/{r['position_mm_p90']:.1f}"
        re = "—" if r["rotation_deg_median"] is None else f"{r['rotation_deg_median']:.1f}/{r['rotation_deg_p90']:.1f}"
        extra = ""
        if r.get("sift_affordance_found") is not None:
            fm = r["sift_affordance_mm_median"]
            extra = f"   SIFT point found {r['sift_affordance_found']}" + ("" if fm is None else f", {fm:.0f} mm off")
        print(f"{r['task']:<22} {r['object']:<8} {r['seen_fraction']:>6.0%} {pe:>16} {re:>16}{extra}")


def run(out: str, episodes: int = 2, tasks: list[str] | None = None, progress: bool = True,
        sources: tuple[str, ...] = ("aruco", "vision-oracle", "vision"), depth_noise: float = 0.0) -> dict:
    tasks = tasks or list(TASKS)
    res = {"benchmark": "perception",
           "sources": [{"source": "truth", "note": "the simulator's sites: zero error by construction"}]}
    if "aruco" in sources:
        res["sources"].append(bench_aruco(tasks, episodes, progress=progress))
        _print_aruco(res["sources"][-1])
    for kind in ("vision-oracle", "vision"):
        if kind not in sources:
            continue
        try:
            v = bench_vision(tasks, episodes, kind, progress=progress, depth_noise=depth_noise)
        except OSError as e:  # the foundation models' weights are not on this machine
            res["sources"].append({"source": kind, "skipped": str(e).splitlines()[0]})
            print(f"{kind}: skipped ({str(e).splitlines()[0]})")
            continue
        res["sources"].append(v)
        print(f"{kind}: update (render depth + labels of 2 cameras at 320x240, register) {v['update_ms_median']:.1f} ms "
              f"= {v['update_hz_median']:.0f} Hz; detection of all objects {v['detect_s_median']:.2f} s (median)")
        _print_rows(v["tasks"])
    write_json(out, res)
    print(f"wrote {out}")
    return res


def _print_aruco(a: dict) -> None:
    print(f"aruco: update (render RGB + depth + detect) {a['update_ms_median']:.1f} ms = {a['update_hz_median']:.0f} Hz; "
          f"detection alone {a['detect_ms_median']:.1f} ms = {a['detect_hz_median']:.0f} Hz (median, 640x480)")
    _print_rows(a["tasks"])
