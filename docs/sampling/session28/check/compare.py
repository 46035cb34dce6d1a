"""Trace against ONNX Runtime on the same networks, starts and sampler seeds (run from this folder)."""
import json

from acpl.evaluate import sign_test

for task in ("rotate-grasp-cup", "place-cup-on-saucer", "pour-tea"):
    for split in ("ind", "ood"):
        jit = onnx = only_jit = only_onnx = steps_same = 0
        for s in range(3):
            a = json.load(open(f"trace/{task}/s{s}-{split}.json"))["per_episode"]
            b = json.load(open(f"onnx/{task}/s{s}-{split}.json"))["per_episode"]
            for x, y in zip(a, b):
                jit += x["success"]
                onnx += y["success"]
                only_jit += x["success"] and not y["success"]
                only_onnx += y["success"] and not x["success"]
                steps_same += x["steps"] == y["steps"]
        print(f"{task} {split}: trace {jit}/60, onnx {onnx}/60; only trace {only_jit}, only onnx {only_onnx} "
              f"(p {sign_test(only_onnx, only_jit):.2f}); same length {steps_same}/60")
