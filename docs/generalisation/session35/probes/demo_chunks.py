"""Probe (session 35): push_chunks.py's numbers for the demonstrations themselves: every 4th step while the tool is
low, the handle's error (deg, from the lid's centre, so a few deg from the task's own) and the next 16 commands
as angles about the teapot's centre from the tool's angle (deg) and heights (m).

usage: python demo_chunks.py DATASET
"""
import sys, numpy as np
from acpl.data import load_store
eps = load_store(sys.argv[1])
wrap = lambda a: (a + 180) % 360 - 180
for e in eps:
    c = e.extras['afford/teapot/lid'][:, :3, 3]; h = e.extras['afford/teapot/handle'][:, :3, 3]
    ang = lambda p, t: np.degrees(np.arctan2(p[1] - c[t, 1], p[0] - c[t, 0]))
    err = np.array([wrap(ang(h[t], t) - np.degrees(np.arctan2(-c[t, 1], -c[t, 0]))) for t in range(len(c))])
    tool = e.T_world_tool[:, :3, 3]; cmd = e.T_world_cmd[:, :3, 3]
    print(f"demo {e.attrs['seed']} start err {err[0]:.0f}")
    for t in range(0, len(c) - 16, 4):
        if tool[t, 2] > 0.08: continue
        a0 = ang(tool[t], t)
        ahead = [wrap(ang(cmd[t + k], t) - a0) for k in range(16)]
        print(f"  t {t:3d} err {err[t]:6.1f} | ahead " + " ".join(f"{x:5.1f}" for x in ahead[::2]) + " | z " + " ".join(f"{cmd[t+k,2]:.2f}" for k in range(0, 16, 3)))
