"""Session 39: the chance floor of each sub-task's success predicate.

A policy that learnt nothing: acpl's policy class on a sub-task's own demonstrations (its normaliser, its frame,
its start), trained for 3 steps on a tiny network, so its actions are draws from the demonstrations' normalised
range and nothing more. Evaluated closed loop like any checkpoint. A predicate such a policy meets says little about
a trained one that meets it too.

Usage: python docs/generalisation/session39/probes/random_floor.py DATA_ROOT SPLIT EPISODES TASK [TASK ...] > out.jsonl
(DATA_ROOT holds the study's data folders: a sub-task's demonstrations are the first DATA_ROOT/*/TASK found)
"""

from __future__ import annotations

import glob
import json
import os
import sys
from collections import Counter

from acpl.compute import use_threads
from acpl.evaluate import evaluate
from acpl.policy import PolicyConfig, load, train


def main() -> None:
    root, split, episodes, *tasks = sys.argv[1:]
    use_threads(1)
    for task in tasks:
        data = sorted(glob.glob(os.path.join(root, "*", task)))[0]
        ck = f"/tmp/random-floor/{task}"
        if not os.path.isfile(os.path.join(ck, "history.json")):
            cfg = PolicyConfig(steps=3, down_dims=(8, 16, 32), batch_size=8, noise_copies=1, val_fraction=0.0,
                               plateau_restarts=0)
            train(data, cfg, ck, progress=False, threads=1)
        res = evaluate(load(ck), task, split, int(episodes), 1000, progress=False)
        print(json.dumps({"task": task, "split": split, "data": data, "episodes": res["episodes"],
                          "success_rate": res["success_rate"], "ci": [res["ci_low"], res["ci_high"]],
                          "reasons": dict(Counter(e.get("reason") for e in res["per_episode"]))}), flush=True)


if __name__ == "__main__":
    main()
