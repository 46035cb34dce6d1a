"""Probe: how far the demonstrator's commanded tool moves over 8 consecutive commands, near and at the end of
every demonstration (calibrates a "come to rest" condition on the chain hand-over).
Usage: demo_rest.py STORE... (session 31: the 20-demonstration stores of the cup sub-tasks, Fig. 6b's data/approach-even-n20)"""
import sys
import numpy as np
from acpl.data import load_store

for path in sys.argv[1:]:
    eps = load_store(path)
    ends, mid, ends_rot = [], [], []
    for ep in eps:
        p = ep.T_world_cmd[:, :3, 3]
        g = ep.gripper_cmd
        T = len(ep)
        disp = np.linalg.norm(p[7:] - p[:-7], axis=1)  # window t..t+7
        gch = np.abs(g[7:] - g[:-7])
        R = ep.T_world_cmd[:, :3, :3]
        rot = np.degrees(np.arccos(np.clip((np.einsum('tij,tij->t', R[7:], R[:-7]) - 1) / 2, -1, 1)))
        ends.append(disp[-1]); ends_rot.append(rot[-1])
        mid.append(np.median(disp[: int(0.8 * len(disp))]))
        # the last window (from the end) where the net displacement exceeded 1 cm
        moving = np.nonzero(disp > 0.01)[0]
        last_move = (moving[-1] + 8) if len(moving) else 0
        print(f"{path.split('/')[-1]} ep {ep.attrs.get('seed')} T {T} last-8 disp {disp[-1]*1000:.1f} mm rot {rot[-1]:.1f} deg "
              f"grip change {gch[-1]:.2f}; last >1cm window ends at step {last_move} ({T - last_move} steps before the end); "
              f"median 8-step disp in first 80%: {np.median(disp[: int(0.8 * len(disp))])*1000:.0f} mm")
