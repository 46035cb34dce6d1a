"""Probe (session 36): a chain library folder (one checkpoint per sub-task, for `acpl eval-task --checkpoints
'LIB/{task}'`) whose teapot push is a study variant sampled with other inference settings: the checkpoint is copied
and its stored sampling and execution settings replaced, as the study does for a variant that samples another's
checkpoints (acpl.study.INFERENCE_SETTINGS). The other sub-tasks are linked.

usage: python make_lib.py LIB TEAPOT_CKPT OTHER_LIB   (OTHER_LIB: a folder of the other sub-tasks' checkpoints)
"""
import json, os, shutil, sys

lib, teapot, other = sys.argv[1:4]
os.makedirs(lib, exist_ok=True)
for task in os.listdir(other):
    if task != "rotate-grasp-teapot" and not os.path.exists(os.path.join(lib, task)):
        os.symlink(os.path.realpath(os.path.join(other, task)), os.path.join(lib, task))
dst = os.path.join(lib, "rotate-grasp-teapot")
shutil.rmtree(dst, ignore_errors=True)
shutil.copytree(teapot, dst, ignore=shutil.ignore_patterns("train_state.*", ".lock"))
path = os.path.join(dst, "config.json")
cfg = json.load(open(path))
cfg["policy"].update({"inference_steps": 2, "n_action_steps": 1, "temporal_ensemble": 0.01})
json.dump(cfg, open(path, "w"), indent=2)
print(lib, {k: cfg["policy"][k] for k in ("sampler", "inference_steps", "n_action_steps", "temporal_ensemble", "mirror")})
