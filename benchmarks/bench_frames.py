"""Encode 1 M world-frame poses into each task frame; prints a table, writes JSON.

Usage: python benchmarks/bench_frames.py [--poses N] [--repeats R] [--out FILE]
One pose = one time step: its tool pose, affordance pose and end-effector target are
validated once, turned into the frame, and encoded (state 16/19-D, action 11-D).
The steps are grouped in histories of 3 observations, as the policy sees them.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from acpl import frames as F
from acpl import geometry as g
from acpl.jsonio import write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=4096, help="histories per batch")
    ap.add_argument("--out", default="benchmarks/results/frames.json")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n_hist = args.poses // 3
    T_tool = g.make_pose(g.random_rotation(rng, (n_hist, 3)), rng.normal(size=(n_hist, 3, 3)))
    T_aff = g.make_pose(g.random_rotation(rng, (n_hist, 3)), rng.normal(size=(n_hist, 3, 3)))
    grip = np.zeros((n_hist, 3))
    T_ee = T_tool.copy()
    anchor = rng.normal(size=(n_hist, 3)) + 3.0
    rows = []
    for frame in F.FRAMES:
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            # Chunks of 4096 histories keep the arrays in cache (3x faster than one
            # 1 M batch here); each pose is validated once, as the data pipeline does.
            for s in range(0, n_hist, args.chunk):
                sl = slice(s, s + args.chunk)
                for T, name in ((T_tool[sl], "T_world_tool"), (T_aff[sl], "T_world_afford"),
                                (T_ee[sl], "T_world_ee")):
                    g.check_pose(T, name)
                T_frame = F.frame_pose(frame, T_tool[sl], T_aff[sl], anchor[sl], check=False)
                F.encode_state(frame, T_frame, T_tool[sl], T_aff[sl], grip[sl], check=False)
                F.encode_action(T_frame, T_ee[sl], grip[sl], grip[sl], check=False)
            times.append(time.perf_counter() - t0)
        rows.append({"frame": frame, "poses": 3 * n_hist, "median_s": float(np.median(times)),
                     "min_s": float(np.min(times))})
    print(f"{'frame':<14} {'poses':>9} {'median s':>9} {'min s':>7}")
    for r in rows:
        print(f"{r['frame']:<14} {r['poses']:>9} {r['median_s']:>9.3f} {r['min_s']:>7.3f}")
    meta = {"machine": platform.machine(), "threads": torch.get_num_threads(), "repeats": args.repeats,
            "chunk": args.chunk}
    write_json(args.out, {"benchmark": "frames", "meta": meta, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
