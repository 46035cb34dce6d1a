"""Probe: where serve-tea's OOD chains place each object, against the sub-tasks' own OOD region. serve-tea spreads
its five objects over ``acpl.chain.SERVE_OOD_REGION`` (x 0.33-0.66 m, |y| <= 0.32 m), wider than the region every
sub-task was evaluated in alone (``acpl.sim.tasks.OOD_REGION``, x 0.38-0.62 m, |y| <= 0.25 m). For each chain of the
given results (eval-task serve-tea OOD, same chain seeds), whether the object its failing sub-task acts on stood
inside the sub-tasks' region, and the same count over all chains that reached that sub-task.
Run: python serve_regions.py RESULTS.json [RESULTS.json ...]"""
import json
import sys
from collections import Counter

import numpy as np

from acpl.chain import sample_start
from acpl.sim.tasks import OOD_REGION, get_task

(x0, x1), (y0, y1) = OOD_REGION
OBJECT = {"rotate-grasp-cup": "cup", "place-cup-on-saucer": "saucer", "rotate-grasp-teapot": "teapot",
          "pour-tea": "cup", "place-teapot": "coaster", "pick-spoon": "basin", "stir-spoon": "cup"}
reached, failed = Counter(), Counter()
for path in sys.argv[1:]:
    for e in json.load(open(path))["per_episode"]:
        start = sample_start("serve-tea", "ood", np.random.default_rng([e["seed"], 17]))
        inside = {o: bool(x0 <= x <= x1 and y0 <= y <= y1) for o, (x, y, _) in start.objects.items()}
        for t in e["reached"]:
            reached[t, inside[OBJECT[t]]] += 1
        if not e["success"]:
            t = e["reason"].split("@")[1]
            failed[t, inside[OBJECT[t]]] += 1
print("| sub-task | object | reached, object inside / outside | failed there, inside / outside |")
print("|---|---|---|---|")
for t, o in OBJECT.items():
    print(f"| {t} | {o} | {reached[t, True]} / {reached[t, False]} | {failed[t, True]} / {failed[t, False]} |")
