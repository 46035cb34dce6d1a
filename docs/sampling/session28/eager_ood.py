import json, sys, time
from acpl.compute import use_threads
from acpl.evaluate import evaluate
from acpl.policy import load
use_threads(1)
s = int(sys.argv[1])
p = load(f"/work/out28/study/checkpoints/default/rotate-grasp-teapot/s{s}")
p.backend = sys.argv[2]
t = time.perf_counter()
r = evaluate(p, "rotate-grasp-teapot", "ood", 20, 1000, progress=False)
r["eval_seconds"] = time.perf_counter() - t
json.dump(r, open(f"/work/out28/{sys.argv[2]}-s{s}-ood.json", "w"), indent=1)
