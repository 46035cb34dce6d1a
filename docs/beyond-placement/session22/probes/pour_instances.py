"""Where a pour on a held-out teapot falls short (session 22): for each policy and instance, one OOD
episode's closest approach to the pouring condition (acpl.sim.tasks.PourTea.pouring): the spout tip's
horizontal distance to the rim centre, its height above the rim, and the teapot's tilt, at the step
where the most conditions held. Usage: python pour_instances.py STUDY_DIR"""
import os
import sys

import numpy as np

from acpl.perception.sources import make_env
from acpl.policy import load
from acpl.runtime import run_policy

out = sys.argv[1]
for variant in ("default", "default-grasp2"):
    policy = load(os.path.join(out, "checkpoints", variant, "pour-tea", "s0"))
    for k in (1, 3, 4, 7):
        seed = 1000 + (k - 1)  # acpl eval --instances 10: episode j runs on instance 1 + j mod 10
        env = make_env("pour-tea", "ood", instance=k)
        rows = []

        def watch(e, rows=rows):
            tip, rim = e.world.site("teapot/spout")[:3, 3], e.world.site("cup/rim")[:3, 3]
            rows.append((np.linalg.norm(tip[:2] - rim[:2]) * 1000, (tip[2] - rim[2]) * 1000,
                         np.degrees(e.world.tilt("teapot"))))

        r = run_policy(env, policy, seed, on_step=watch)
        a = np.array(rows)
        tilted = a[a[:, 2] >= 30.0]
        best = tilted[np.argmin(tilted[:, 0])] if len(tilted) else None
        print(f"{variant} instance {k} seed {seed}: {r.outcome.reason or 'success'}; max tilt {a[:, 2].max():.0f} deg; "
              f"steps tilted >= 30 deg: {len(tilted)}; there, closest tip {best[0]:.0f} mm from the rim centre, "
              f"{best[1]:.0f} mm above" if best is not None else f"{variant} instance {k}: never tilted 30 deg "
              f"({r.outcome.reason}); max tilt {a[:, 2].max():.0f}")
