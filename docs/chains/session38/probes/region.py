"""Session 38: serve-tea's OOD starts spread wider than the sub-tasks' own OOD region (five objects do not fit apart
in it). For every sub-task a chain reaches, is the object it works at inside the sub-tasks' region
(``acpl.sim.tasks.OOD_REGION``) or only in serve-tea's (``acpl.chain.SERVE_OOD_REGION``)? And how often does the
sub-task fail there, in each case?

Usage: python docs/chains/session38/probes/region.py CELL.json [CELL.json ...]   (serve-tea OOD eval-task results)
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

import numpy as np

from acpl.chain import sample_start
from acpl.sim.tasks import OOD_REGION

#: the object whose place decides where each sub-task works (the cup sits on the saucer from the place on)
WHERE = {"rotate-grasp-cup": "cup", "place-cup-on-saucer": "saucer", "rotate-grasp-teapot": "teapot",
         "pour-tea": "saucer", "place-teapot": "coaster", "pick-spoon": "basin", "stir-spoon": "saucer"}


def inside(xy) -> bool:
    (x0, x1), (y0, y1) = OOD_REGION
    return bool(x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1)


def main() -> None:
    counts = defaultdict(lambda: [0, 0, 0, 0])  # task -> reached inside, failed inside, reached outside, failed outside
    for path in sys.argv[1:]:
        with open(path) as f:
            cell = json.load(f)
        for e in cell["per_episode"]:
            st = sample_start("serve-tea", "ood", np.random.default_rng([e["seed"], 17]))
            for task in e["reached"]:
                k = 0 if inside(st.objects[WHERE[task]][:2]) else 2
                counts[task][k] += 1
                counts[task][k + 1] += task not in e["done"] or (not e["success"] and task == e["reached"][-1])
    print("| sub-task | object | inside: reached, failed | only in serve-tea's region: reached, failed |")
    print("|---|---|---|---|")
    tot = [0, 0, 0, 0]
    for task, c in counts.items():
        tot = [a + b for a, b in zip(tot, c)]
        print(f"| {task} | {WHERE[task]} | {c[0]}, {c[1]} ({c[1] / max(1, c[0]):.0%}) | {c[2]}, {c[3]} ({c[3] / max(1, c[2]):.0%}) |")
    print(f"| all | | {tot[0]}, {tot[1]} ({tot[1] / max(1, tot[0]):.0%}) | {tot[2]}, {tot[3]} ({tot[3] / max(1, tot[2]):.0%}) |")


if __name__ == "__main__":
    main()
