import json, os, sys, time
from acpl.compute import use_threads
from acpl.evaluate import evaluate
from acpl.policy import load
use_threads(1)
task, s, split, backend = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
out = f"/work/out28/ort3/{backend}/{task}/s{s}-{split}.json"
if not os.path.isfile(out):
    p = load(f"/work/out28/ort3/checkpoints/default/{task}/s{s}")
    p.backend = backend
    t = time.perf_counter()
    r = evaluate(p, task, split, 20, 1000, progress=False)
    r["eval_seconds"] = time.perf_counter() - t
    os.makedirs(os.path.dirname(out), exist_ok=True)
    json.dump(r, open(out, "w"), indent=1)
