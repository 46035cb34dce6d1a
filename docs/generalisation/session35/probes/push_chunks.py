"""Probe (session 35): at each predicted chunk while the tool is low, the handle's error now (deg) and where the
chunk's targets lie, every second one, as an angle about the teapot's centre from the tool's angle now (deg,
negative: in the push's direction), their height (m) and their distance from the centre (m).

usage: python push_chunks.py CKPT SPLIT SEED[:QUANTILE] ...
"""
import sys, numpy as np
from acpl.compute import use_threads
from acpl.evaluate import make_env
from acpl.policy import load
from acpl.runtime import run_policy
use_threads(1)
ck, split, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
pol = load(ck)
env = make_env("rotate-grasp-teapot", split, start=pol.start_mode, arm=pol.arm)
for spec in seeds:
    s, q = (int(spec.split(':')[0]), float(spec.split(':')[1])) if ':' in spec else (int(spec), None)
    env.reset(seed=s, options={'quantile': q})
    rows = []
    def chunk(T_ee, T_frame):
        c = env.world.object_pose("teapot")[:3, 3]
        tool = env.world.robot.tool_pose()[:3, 3]
        a_tool = np.arctan2(tool[1] - c[1], tool[0] - c[0])
        a = [np.rad2deg(np.angle(np.exp(1j * (np.arctan2(T[1, 3] - c[1], T[0, 3] - c[0]) - a_tool)))) for T in T_ee]
        r = [np.hypot(T[0, 3] - c[0], T[1, 3] - c[1]) for T in T_ee]
        rows.append((len(rows), float(np.rad2deg(env.task.handle_error(env.world))), a, [T[2, 3] for T in T_ee], r))
    res = run_policy(env, pol, s, on_chunk=chunk, reset=False)
    print(f"{spec}: {res.outcome.success} {res.outcome.reason}")
    for i, e, a, z, r in rows:
        if 0.075 > z[0] or min(z) < 0.075:
            print(f" chunk {i:2d} err {e:6.1f} | angle ahead " + " ".join(f"{x:5.1f}" for x in a[::2]) + " | z " + " ".join(f"{x:.2f}" for x in z[::3]) + f" | r {r[0]:.3f}-{r[-1]:.3f}")
